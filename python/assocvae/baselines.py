"""The paper's GMM baselines (Figure 5): mixtures on the joint vector (x_v, x_m).

Four variants: full or diagonal covariances, each on the raw concatenation or
after PCA of each modality (99 % of the variance kept on the images and on the
motions separately, then the mixture on the concatenated codes). The number of
components is chosen by BIC over a list of candidates; the paper's best values
are 10 (full) and 350 (diagonal), reachable with ``candidates_full=(10,)`` and
``candidates_diag=(350,)`` (the defaults are smaller, sized for a laptop).
A motion is predicted from an image by Gaussian mixture regression: the mean
of ``p(x_m | x_v)``, mapped back through the motion PCA where one is used.
Motions may be standardised or not: the mixture works in whatever units it
is given and predictions come back in the same units.
"""

from __future__ import annotations

import inspect
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._estimator import Estimator, RegressorScore, check_input, not_fitted
from ._io import load_bundle, refuse_malformed, save_bundle
from ._validate import as_array, check_float, check_int

if TYPE_CHECKING:
    from .robot import Arm
from .gmm import (
    GMR,
    PCA,
    ConvergenceWarning,
    GaussianMixture,
    RegularizationWarning,
    select_by_bic,
)

__all__ = [
    "PaperBaseline",
    "VARIANTS",
    "fit_paper_baselines",
    "nearest_neighbours",
    "NearestNeighbourBaseline",
    "ClassMeanOracle",
]

#: Variant name -> (covariance type, PCA on each modality).
VARIANTS = {
    "full": ("full", False),
    "diag": ("diag", False),
    "full+pca": ("full", True),
    "diag+pca": ("diag", True),
}


class _RecordsArm:
    """The arm a baseline's motions belong to: :attr:`robot` (``assocvae.robot.arm_record``), saved with it.

    ``save(path, arm=...)`` records ``arm`` (else :attr:`robot`, when set);
    ``load(path, arm=...)`` reads the record (a file without one: Baxter's,
    the only arm there was) and refuses another ``arm``.
    """

    #: The record of the arm (name, fingerprint, plane), or None when not known (not fitted by the pipeline).
    robot: dict | None = None

    def _record_meta(self, arm: Arm | None) -> dict[str, Any]:
        if arm is not None:
            from .robot import arm_record

            self.robot = arm_record(arm)
        return {"robot": self.robot} if self.robot is not None else {}

    def _read_record(self, meta: Mapping[str, Any], arm: Arm | None, path: str | os.PathLike) -> None:
        from .robot import check_arm, recorded_arm

        self.robot = recorded_arm(meta)
        if arm is not None:
            check_arm(self.robot, arm, str(path))

    def check_arm(self, arm: Arm) -> None:
        """Refuse ``arm`` unless the record names it (:class:`assocvae.robot.ArmMismatchError`); no record: Baxter."""
        from .robot import check_arm, legacy_record

        check_arm(self.robot if self.robot is not None else legacy_record(), arm, repr(self))


class PaperBaseline(RegressorScore, Estimator, _RecordsArm):
    """One baseline variant: optional PCAs, the joint mixture and its GMR.

    ``predict(images) -> motions``; ``settings`` holds the variant, the chosen
    number of components, the BIC table, the PCA sizes and fit diagnostics.

    Made two ways: from fitted parts, ``PaperBaseline(name, gmm, pca_images,
    pca_motions, n_image, n_motion, settings)`` (what :func:`fit_paper_baselines`
    and :meth:`load` do), or as a scikit-learn regressor,
    ``PaperBaseline("full+pca", candidates=(2, 5)).fit(images, motions)``,
    which runs :func:`fit_paper_baselines` for the variant ``name`` with the
    keyword arguments (``candidates`` None: that function's defaults for the
    covariance type). Its parameters (``get_params``, ``clone``) are ``name``
    and those keywords; the fitted parts are what ``fit`` makes (``gmm``,
    ``gmr``, ``pca_images``, ``pca_motions``, ``n_image``, ``n_motion``,
    ``settings``, ``n_features_in_``). :meth:`score` is the R^2 of the motions.
    """

    _estimator_type = "regressor"
    _fitted_attr = "gmr"
    _tag_overrides = {"target_multi_output": True}
    _param_names = (
        "name",
        "candidates",
        "pca_variance",
        "tol",
        "reg_covar",
        "max_iter",
        "n_init",
        "seed",
        "threads",
        "progress",
    )

    def __init__(
        self,
        name: str = "full",
        gmm: GaussianMixture | None = None,
        pca_images: PCA | None = None,
        pca_motions: PCA | None = None,
        n_image: int | None = None,
        n_motion: int | None = None,
        settings: dict | None = None,
        *,
        candidates: Sequence[int] | None = None,
        pca_variance: float = 0.99,
        tol: float = 1e-3,
        reg_covar: float = 1e-6,
        max_iter: int = 100,
        n_init: int = 1,
        seed: int = 0,
        threads: int = 0,
        progress: bool = False,
    ) -> None:
        self.name = name
        self.candidates = candidates
        self.pca_variance = pca_variance
        self.tol = tol
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.seed = seed
        self.threads = threads
        self.progress = progress
        self.gmm = gmm
        self.pca_images = pca_images
        self.pca_motions = pca_motions
        if gmm is not None:
            if n_image is None or n_motion is None:
                raise ValueError("n_image and n_motion: must be given with gmm")
            self._assemble(gmm, pca_images, pca_motions, n_image, n_motion, settings or {})
        elif name not in VARIANTS:
            raise ValueError(f"name: must be one of {', '.join(VARIANTS)}, got {name!r}")

    def _assemble(
        self,
        gmm: GaussianMixture,
        pca_images: PCA | None,
        pca_motions: PCA | None,
        n_image: int,
        n_motion: int,
        settings: dict,
    ) -> None:
        if self.name not in VARIANTS:
            raise ValueError(f"name: must be one of {', '.join(VARIANTS)}, got {self.name!r}")
        self.gmm = gmm
        self.pca_images = pca_images
        self.pca_motions = pca_motions
        self.n_image = int(n_image)
        self.n_motion = int(n_motion)
        self.settings = dict(settings)
        dv = pca_images.n_components_ if pca_images is not None else n_image
        dm = pca_motions.n_components_ if pca_motions is not None else n_motion
        if gmm.means_.shape[1] != dv + dm:
            raise ValueError(f"gmm: expected {dv + dm} features, got {gmm.means_.shape[1]}")
        self.gmr = GMR(gmm, np.arange(dv), np.arange(dv, dv + dm))
        self.n_features_in_ = self.n_image

    def fit(self, images: ArrayLike, motions: ArrayLike) -> PaperBaseline:
        """Fit the variant ``name`` on images (N, Dv) and motions (N, Dm) (:func:`fit_paper_baselines`); ``self``."""
        if self.name not in VARIANTS:
            raise ValueError(f"name: must be one of {', '.join(VARIANTS)}, got {self.name!r}")
        check_input(images, "images")
        check_input(motions, "motions")
        cov = VARIANTS[self.name][0]
        cands = self.candidates
        if cands is None:  # the function's defaults for this covariance type
            cands = inspect.signature(fit_paper_baselines).parameters[f"candidates_{cov}"].default
        fitted = fit_paper_baselines(
            images,
            motions,
            variants=(self.name,),
            pca_variance=self.pca_variance,
            tol=self.tol,
            reg_covar=self.reg_covar,
            max_iter=self.max_iter,
            n_init=self.n_init,
            seed=self.seed,
            threads=self.threads,
            progress=bool(self.progress),
            candidates_full=tuple(cands),  # the other covariance type's list is not used
            candidates_diag=tuple(cands),
        )[self.name]
        assert fitted.gmm is not None  # made from fitted parts
        self._assemble(
            fitted.gmm, fitted.pca_images, fitted.pca_motions, fitted.n_image, fitted.n_motion, fitted.settings
        )
        return self

    def predict(self, images: ArrayLike) -> np.ndarray:
        """Predicted motions (N, n_motion) for images (N, n_image)."""
        self._require_fitted("fit(images, motions)")
        assert self.gmm is not None  # set with gmr
        check_input(images, "images", n_features=self.n_image, model="PaperBaseline")
        X = as_array(images, "images", shape=(None, self.n_image))
        Z = self.pca_images.transform(X) if self.pca_images is not None else X
        M = self.gmr.predict(Z)
        return self.pca_motions.inverse_transform(M) if self.pca_motions is not None else M

    def save(self, path: str | os.PathLike, *, arm: Arm | None = None) -> Path:
        """Write the baseline (mixture, PCAs, settings, the arm's record) to one checksummed bundle."""
        self._require_fitted("fit(images, motions)")
        assert self.gmm is not None  # set with gmr
        arrays = self.gmm.to_arrays("gmm/")
        if self.pca_images is not None:
            arrays.update(self.pca_images.to_arrays("pca_images/"))
        if self.pca_motions is not None:
            arrays.update(self.pca_motions.to_arrays("pca_motions/"))
        meta = {
            "name": self.name,
            "n_image": self.n_image,
            "n_motion": self.n_motion,
            "gmm": self.gmm.settings(),
            "settings": self.settings,
            **self._record_meta(arm),
        }
        return save_bundle(path, arrays, kind="gmm-baseline", version=1, meta=meta)

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike, *, arm: Arm | None = None) -> PaperBaseline:
        """Read a baseline written by :meth:`save`; with ``arm``, refuse it unless the file was made for it."""
        arrays, header = load_bundle(path, kind="gmm-baseline", versions=(1,))
        meta = header["meta"]
        gmm = GaussianMixture.from_arrays(arrays, meta["gmm"], "gmm/")
        pv = PCA.from_arrays(arrays, "pca_images/") if "pca_images/mean" in arrays else None
        pm = PCA.from_arrays(arrays, "pca_motions/") if "pca_motions/mean" in arrays else None
        out = cls(meta["name"], gmm, pv, pm, meta["n_image"], meta["n_motion"], meta["settings"])
        out._read_record(meta, arm, path)
        return out

    def __repr__(self) -> str:
        if not self.__sklearn_is_fitted__():
            return super().__repr__()
        assert self.gmm is not None  # set with gmr
        return f"PaperBaseline({self.name!r}, K={self.gmm.means_.shape[0]}, D={self.gmm.means_.shape[1]})"


def fit_paper_baselines(
    images: ArrayLike,
    motions: ArrayLike,
    *,
    variants: Sequence[str] = tuple(VARIANTS),
    candidates_full: Sequence[int] = (2, 5, 10),
    candidates_diag: Sequence[int] = (10, 25, 50, 100),
    pca_variance: float = 0.99,
    tol: float = 1e-3,
    reg_covar: float = 1e-6,
    max_iter: int = 100,
    n_init: int = 1,
    seed: int = 0,
    threads: int = 0,
    progress: bool = True,
    verbose: int = 0,
    cache_dir: str | os.PathLike | None = None,
) -> dict[str, PaperBaseline]:
    """Fit the paper's GMM baselines on paired images (N, Dv) and motions (N, Dm).

    Returns ``{variant name: PaperBaseline}`` for every name in ``variants``
    (see :data:`VARIANTS`). Each variant selects its number of components by
    BIC over ``candidates_full`` or ``candidates_diag``. Convergence and
    regularisation warnings of the individual fits are collected in each
    baseline's ``settings["warnings"]`` rather than raised.

    ``cache_dir``: keep every fitted candidate there and reuse it when the same
    fit is asked again (see :func:`assocvae.gmm.select_by_bic`), so a stopped
    selection resumes at the first candidate it had not finished.
    """
    X_v = as_array(images, "images", ndim=2)
    X_m = as_array(motions, "motions", ndim=2)
    if X_v.shape[0] != X_m.shape[0]:
        raise ValueError(f"images and motions: different numbers of samples ({X_v.shape[0]} and {X_m.shape[0]})")
    names = list(variants)
    if not names:
        raise ValueError("variants: must not be empty")
    for n in names:
        if n not in VARIANTS:
            raise ValueError(f"variants: unknown {n!r}; choose from {', '.join(VARIANTS)}")
    pca_variance = check_float(pca_variance, "pca_variance", min_value=0.0, max_value=1.0, strict_min=True)
    seed = check_int(seed, "seed", min_value=0)
    N = X_v.shape[0]
    for label, cands in (("candidates_full", candidates_full), ("candidates_diag", candidates_diag)):
        cl = [check_int(k, f"{label}[]", min_value=1) for k in cands]
        if not cl:
            raise ValueError(f"{label}: must not be empty")
        if max(cl) > N:
            raise ValueError(f"{label}: {max(cl)} components for only {N} samples")

    pcas = None
    if any(VARIANTS[n][1] for n in names):
        pv = PCA(pca_variance, threads=threads).fit(X_v)
        pm = PCA(pca_variance, threads=threads).fit(X_m)
        Z = np.hstack([pv.transform(X_v), pm.transform(X_m)])
        pcas = (pv, pm, Z)
    raw = np.hstack([X_v, X_m]) if any(not VARIANTS[n][1] for n in names) else None

    out: dict[str, PaperBaseline] = {}
    for n in names:
        cov, use_pca = VARIANTS[n]
        pca = pcas if use_pca else None  # pcas is set whenever a variant uses PCA
        data = pca[2] if pca is not None else raw
        assert data is not None  # raw is set whenever a variant does not use PCA
        cands = candidates_full if cov == "full" else candidates_diag
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            best, table = select_by_bic(
                data,
                cands,
                covariance_type=cov,
                progress=progress,
                tol=tol,
                reg_covar=reg_covar,
                max_iter=max_iter,
                n_init=n_init,
                seed=seed,
                threads=threads,
                verbose=verbose,
                cache_dir=cache_dir,
            )
        mine = (ConvergenceWarning, RegularizationWarning)
        ours = [w for w in caught if issubclass(w.category, mine)]
        for w in caught:  # anything else is passed on
            if w not in ours:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        settings = {
            "variant": n,
            "covariance_type": cov,
            "pca": use_pca,
            "pca_variance": pca_variance if use_pca else None,
            "pca_image_components": pca[0].n_components_ if pca is not None else None,
            "pca_motion_components": pca[1].n_components_ if pca is not None else None,
            "n_components": best.n_components,
            "bic": {str(k): v for k, v in table.items()},
            "converged": best.converged_,
            "n_iter": best.n_iter_,
            "lower_bound": best.lower_bound_,
            "n_samples": N,
            "warnings": sorted({str(w.message) for w in ours}),
        }
        out[n] = PaperBaseline(
            n,
            best,
            pca[0] if pca is not None else None,
            pca[1] if pca is not None else None,
            X_v.shape[1],
            X_m.shape[1],
            settings,
        )
    return out


# --------------------------------------------------------------------------- trivial predictors
#
# Two predictors that say whether a model learned anything (no latent space,
# no mixture): the motion of the nearest training letter(s), and the mean
# motion of the true class (an oracle: it is given the label).

_METRICS = ("euclidean", "cosine")


def nearest_neighbours(
    query: ArrayLike,
    reference: ArrayLike,
    k: int = 1,
    *,
    metric: str = "euclidean",
    chunk: int = 512,
    exclude_self: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest rows of ``reference`` (M, D) for each row of ``query`` (N, D).

    Returns ``(distances (N, k), indices (N, k))``, nearest first; ties are
    broken by the lower reference index, so the result depends only on the
    inputs. Candidates are found with float32 matrix products
    (``||q||^2 - 2 q r^T + ||r||^2``; cosine: ``1 - q r^T / (|q| |r|)``) and
    then re-ranked with distances computed directly in float64, so the
    rounding of the products cannot change which neighbours are returned
    unless two distances differ by less than about 1e-5 of their size.
    ``exclude_self``: query and reference are the same rows and a row is not
    its own neighbour (leave-one-out).
    """
    metric = _check_metric(metric)
    R = as_array(reference, "reference", ndim=2)
    Q = as_array(query, "query", shape=(None, R.shape[1]))
    k = check_int(k, "k", min_value=1, max_value=R.shape[0] - (1 if exclude_self else 0))
    chunk = check_int(chunk, "chunk", min_value=1)
    if exclude_self and Q.shape[0] != R.shape[0]:
        raise ValueError(
            f"exclude_self: query ({Q.shape[0]} rows) and reference ({R.shape[0]} rows) must be the same rows"
        )
    if metric == "cosine":

        def unit(A: np.ndarray, name: str) -> np.ndarray:
            n = np.linalg.norm(A, axis=1, keepdims=True)
            if np.any(n == 0):
                raise ValueError(
                    f"{name}: the cosine distance is undefined for an all-zero row "
                    f"(row {int(np.flatnonzero(n[:, 0] == 0)[0])})"
                )
            return A / n

        R, Q = unit(R, "reference"), unit(Q, "query")
    R32 = np.ascontiguousarray(R, dtype=np.float32)
    r2 = np.einsum("ij,ij->i", R, R).astype(np.float32)
    extra = min(R.shape[0] - k, 8)  # candidates beyond k re-ranked exactly
    m = k + extra + (1 if exclude_self else 0)
    m = min(m, R.shape[0])
    dist = np.empty((Q.shape[0], k))
    idx = np.empty((Q.shape[0], k), dtype=np.int64)
    for s in range(0, Q.shape[0], chunk):
        q = Q[s : s + chunk]
        q32 = q.astype(np.float32)
        d = r2[None, :] - 2.0 * (q32 @ R32.T)  # ||q||^2 is the same for a whole row
        if exclude_self:
            d[np.arange(len(q)), np.arange(s, s + len(q))] = np.inf
        cand = (
            np.argpartition(d, m - 1, axis=1)[:, :m]
            if m < R.shape[0]
            else np.broadcast_to(np.arange(R.shape[0]), (len(q), R.shape[0])).copy()
        )
        diff = R[cand] - q[:, None, :]
        exact = np.sqrt(np.einsum("nmd,nmd->nm", diff, diff))
        if metric == "cosine":
            exact = 0.5 * exact**2  # 1 - cos for unit vectors
        if exclude_self:
            exact[cand == np.arange(s, s + len(q))[:, None]] = np.inf
        order = np.lexsort((cand, exact), axis=1)[:, :k]
        dist[s : s + len(q)] = np.take_along_axis(exact, order, axis=1)
        idx[s : s + len(q)] = np.take_along_axis(cand, order, axis=1)
    return dist, idx


def _check_metric(metric: str) -> str:
    if metric not in _METRICS:
        raise ValueError(f"metric: must be one of {', '.join(_METRICS)}, got {metric!r}")
    return metric


class NearestNeighbourBaseline(RegressorScore, Estimator, _RecordsArm):
    """Predict a motion from the k training images nearest to the input image.

    ``k = 1`` copies the nearest training letter's motion; ``k > 1`` averages
    the k motions (``weights="uniform"``) or weights them by inverse distance
    (``"distance"``). Distances are taken on the pixels (``embedding="pixels"``)
    or on a learned embedding: ``embedding="pca:N"`` projects the images on
    their first N principal components (fitted on the training images).
    Exact search (see :func:`nearest_neighbours`). Saved with the training
    set it searches, so a saved file is about as large as the training data.

    A scikit-learn regressor: the arguments are stored as given and checked
    by :meth:`fit`; ``fit(images, motions)``, ``predict(images)``,
    :meth:`score` the R^2 of the motions.
    """

    kind = "nn-baseline"
    _estimator_type = "regressor"
    _fitted_attr = "motions_"
    _tag_overrides = {"target_multi_output": True}

    def __init__(
        self,
        k: int = 1,
        *,
        metric: str = "euclidean",
        weights: str = "uniform",
        embedding: str = "pixels",
        threads: int = 0,
    ) -> None:
        self.k = k
        self.metric = metric
        self.weights = weights
        self.embedding = embedding
        self.threads = threads

    def _checked(self) -> dict[str, Any]:
        """The constructor's arguments checked (ValueError / TypeError naming the argument)."""
        if self.weights not in ("uniform", "distance"):
            raise ValueError(f"weights: must be uniform or distance, got {self.weights!r}")
        return {
            "k": check_int(self.k, "k", min_value=1),
            "metric": _check_metric(self.metric),
            "weights": self.weights,
            "embedding": self._check_embedding(self.embedding),
            "threads": check_int(self.threads, "threads", min_value=0),
        }

    @staticmethod
    def _check_embedding(embedding: object) -> str:
        if embedding == "pixels":
            return embedding
        if isinstance(embedding, str) and embedding.startswith("pca:"):
            try:
                n = int(embedding[4:])
            except ValueError:
                n = 0
            if n >= 1:
                return f"pca:{n}"
        raise ValueError(f"embedding: must be 'pixels' or 'pca:N' with N >= 1, got {embedding!r}")

    @property
    def name(self) -> str:
        """The row name in Figure 5 tables, e.g. ``"nearest neighbour (pixels)"``."""
        c = self.settings()
        on = "pixels" if c["embedding"] == "pixels" else f"PCA-{c['embedding'][4:]} codes"
        what = "nearest neighbour" if c["k"] == 1 else f"mean of {c['k']} nearest neighbours"
        return f"{what} ({on})"

    def _embed(self, X: np.ndarray) -> np.ndarray:
        return X if self.pca is None else self.pca.transform(X)

    def fit(self, images: ArrayLike, motions: ArrayLike) -> NearestNeighbourBaseline:
        """Keep the training pairs (N, Dv) images and (N, Dm) motions; returns ``self``."""
        c = self._checked()
        check_input(images, "images")
        check_input(motions, "motions")
        X = as_array(images, "images", ndim=2)
        M = as_array(motions, "motions", ndim=2)
        if X.shape[0] != M.shape[0]:
            raise ValueError(f"images and motions: different numbers of samples ({X.shape[0]} and {M.shape[0]})")
        if X.shape[0] < c["k"]:
            raise ValueError(f"k: {c['k']} neighbours for only {X.shape[0]} training samples")
        self.pca = None
        if c["embedding"] != "pixels":
            n = int(c["embedding"][4:])
            if n > min(X.shape):
                raise ValueError(f"embedding: {n} components for data of shape {X.shape}")
            self.pca = PCA(n_components=n, threads=c["threads"]).fit(X)
        self._fitted = c
        self.images_ = X.astype(np.float32)
        self.motions_ = M
        self.codes_ = self._embed(X)
        self.n_features_in_ = int(X.shape[1])
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "motions_"):
            raise not_fitted("this baseline is not fitted yet: call fit(images, motions) first")

    def kneighbors(self, images: ArrayLike, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(distances (N, k), training indices (N, k))`` of the nearest training images."""
        self._check_fitted()
        D = self.images_.shape[1]
        check_input(images, "images", n_features=D, model="NearestNeighbourBaseline")
        X = as_array(images, "images", shape=(None, D))
        c = self._fitted
        return nearest_neighbours(self._embed(X), self.codes_, c["k"] if k is None else k, metric=c["metric"])

    def predict(self, images: ArrayLike) -> np.ndarray:
        """Predicted motions (N, Dm)."""
        d, idx = self.kneighbors(images)
        M = self.motions_[idx]  # (N, k, Dm)
        if self._fitted["k"] == 1:
            return M[:, 0].copy()
        if self._fitted["weights"] == "uniform":
            return M.mean(axis=1)
        w = 1.0 / np.maximum(d, 1e-12)
        exact = d[:, :1] <= 1e-12  # an exact match takes all the weight
        w = np.where(exact.any(axis=1, keepdims=True), (d <= 1e-12).astype(float), w)
        return np.einsum("nk,nkd->nd", w / w.sum(axis=1, keepdims=True), M)

    def settings(self) -> dict:
        """The settings as a dict (k, metric, weights, embedding), as the report lists them (checked)."""
        c = self._fitted if hasattr(self, "_fitted") else self._checked()
        return {k: c[k] for k in ("k", "metric", "weights", "embedding")}

    def save(self, path: str | os.PathLike, *, arm: Arm | None = None) -> Path:
        """Write the baseline (its settings, the training pairs it searches, the arm's record) to one bundle."""
        self._check_fitted()
        arrays = {"images": self.images_, "motions": self.motions_}
        if self.pca is not None:
            arrays.update(self.pca.to_arrays("pca/"))
        meta = {**self.settings(), **self._record_meta(arm)}
        return save_bundle(path, arrays, kind=self.kind, version=1, meta=meta)

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike, *, arm: Arm | None = None) -> NearestNeighbourBaseline:
        """Read a baseline written by :meth:`save`; with ``arm``, refuse it unless the file was made for it."""
        arrays, header = load_bundle(path, kind=cls.kind, versions=(1,))
        meta = header["meta"]
        nn = cls(meta["k"], metric=meta["metric"], weights=meta["weights"], embedding=meta["embedding"])
        nn.images_ = as_array(arrays["images"], "images", dtype=np.float32, ndim=2)
        nn.motions_ = as_array(arrays["motions"], "motions", shape=(nn.images_.shape[0], None))
        nn._fitted = nn._checked()
        nn.pca = PCA.from_arrays(arrays, "pca/") if nn._fitted["embedding"] != "pixels" else None
        nn.codes_ = nn._embed(nn.images_.astype(np.float64))
        nn.n_features_in_ = int(nn.images_.shape[1])
        nn._read_record(meta, arm, path)
        return nn


class ClassMeanOracle(RegressorScore, Estimator, _RecordsArm):
    """Predict the mean training motion of the image's true class.

    An **oracle**: it needs the true label of every test image, which no
    image -> motion model is given; tables mark its row as such. It bounds
    what knowing only *which* letter it is can achieve.

    As a scikit-learn regressor its input X is the labels, not the images:
    ``fit(labels, motions)``, ``predict(labels)``, :meth:`score` (labels,
    motions) the R^2 of the motions; so in a cross-validation beside the
    image models it gets ``X=labels`` and the same ``y``, ``groups`` and
    ``cv`` (the folds are the same). ``fit(motions, labels)``, the order it
    always took, still works: a 1-D first argument with a 2-D second one is
    read as (labels, motions), anything else as (motions, labels).
    """

    kind = "class-mean-oracle"
    name = "class mean (oracle: true label given)"
    _estimator_type = "regressor"
    _fitted_attr = "means_"
    _tag_overrides = {
        "target_multi_output": True,
        "input_one_d_array": True,
        "input_two_d_array": False,
        "input_string": True,
        "input_categorical": True,
    }

    def __init__(self) -> None:
        pass

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> ClassMeanOracle:
        """Per-class mean of the motions (N, Dm) grouped by the labels (N,): ``fit(labels, motions)`` or
        ``fit(motions, labels)`` (see the class doc); returns ``self``."""
        labels: Any
        motions: Any
        if _ndim(X) == 1 and _ndim(y) == 2:
            labels, motions = X, y
        else:
            motions, labels = X, y
        check_input(motions, "motions")
        M = as_array(motions, "motions", ndim=2)
        if labels is None:
            raise TypeError("labels: expected an array of class labels, got None")
        lab = np.asarray(labels)
        if lab.shape != (M.shape[0],):
            raise ValueError(f"labels: expected shape ({M.shape[0]},), got {lab.shape}")
        classes, inv = np.unique(lab.astype(str), return_inverse=True)
        means = np.zeros((len(classes), M.shape[1]))
        np.add.at(means, inv, M)
        self.counts_ = np.bincount(inv, minlength=len(classes))
        self.classes_ = classes
        self.means_ = means / self.counts_[:, None]
        self.n_features_in_ = 1
        return self

    def predict(self, labels: ArrayLike) -> np.ndarray:
        """Mean motions (N, Dm) of the given classes; an unseen class is a ValueError."""
        if not hasattr(self, "means_"):
            raise not_fitted("this baseline is not fitted yet: call fit(labels, motions) first")
        lab = np.asarray(labels).astype(str).reshape(-1)
        pos = np.searchsorted(self.classes_, lab)
        pos = np.minimum(pos, len(self.classes_) - 1)
        bad = self.classes_[pos] != lab
        if bad.any():
            raise ValueError(
                f"labels: class {str(lab[np.flatnonzero(bad)[0]])!r} was not in the training data "
                f"(known: {''.join(self.classes_) if all(len(c) == 1 for c in self.classes_) else list(self.classes_)})"
            )
        return self.means_[pos].copy()

    def save(self, path: str | os.PathLike, *, arm: Arm | None = None) -> Path:
        """Write the class means (and the arm's record) to one bundle."""
        if not hasattr(self, "means_"):
            raise not_fitted("this baseline is not fitted yet: call fit(labels, motions) first")
        return save_bundle(
            path,
            {"means": self.means_, "counts": self.counts_},
            kind=self.kind,
            version=1,
            meta={"classes": [str(c) for c in self.classes_], **self._record_meta(arm)},
        )

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike, *, arm: Arm | None = None) -> ClassMeanOracle:
        """Read class means written by :meth:`save`; with ``arm``, refuse it unless the file was made for it."""
        arrays, header = load_bundle(path, kind=cls.kind, versions=(1,))
        classes = header["meta"].get("classes")
        means = as_array(arrays["means"], "means", ndim=2)
        if not isinstance(classes, list) or len(classes) != means.shape[0]:
            raise ValueError(f"{path}: the class list does not match the {means.shape[0]} class means")
        o = cls()
        o.classes_ = np.array(classes, dtype=str)
        if np.any(o.classes_[:-1] >= o.classes_[1:]):
            raise ValueError(f"{path}: the class list is not sorted and unique")
        o.means_ = means
        o.counts_ = as_array(arrays["counts"], "counts", dtype=np.int64, shape=(means.shape[0],), min_value=1)
        o.n_features_in_ = 1
        o._read_record(header["meta"], arm, path)
        return o


def _ndim(x: Any) -> int:
    """``np.ndim(x)``, or -1 where ``x`` is not an array (ragged lists and the like)."""
    try:
        return int(np.ndim(x))
    except (TypeError, ValueError):
        return -1
