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

import os
import warnings
from collections.abc import Sequence

import numpy as np

from ._io import load_bundle, save_bundle, refuse_malformed
from ._validate import as_array, check_float, check_int
from .gmm import (
    GMR,
    PCA,
    ConvergenceWarning,
    GaussianMixture,
    RegularizationWarning,
    select_by_bic,
)

__all__ = ["PaperBaseline", "VARIANTS", "fit_paper_baselines"]

#: Variant name -> (covariance type, PCA on each modality).
VARIANTS = {
    "full": ("full", False),
    "diag": ("diag", False),
    "full+pca": ("full", True),
    "diag+pca": ("diag", True),
}


class PaperBaseline:
    """One fitted baseline: optional PCAs, the joint mixture and its GMR.

    ``predict(images) -> motions``; ``settings`` holds the variant, the chosen
    number of components, the BIC table, the PCA sizes and fit diagnostics.
    """

    def __init__(self, name: str, gmm: GaussianMixture, pca_images: PCA | None,
                 pca_motions: PCA | None, n_image: int, n_motion: int, settings: dict):
        if name not in VARIANTS:
            raise ValueError(f"name: must be one of {', '.join(VARIANTS)}, got {name!r}")
        self.name = name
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

    def predict(self, images) -> np.ndarray:
        """Predicted motions (N, n_motion) for images (N, n_image)."""
        X = as_array(images, "images", shape=(None, self.n_image))
        Z = self.pca_images.transform(X) if self.pca_images is not None else X
        M = self.gmr.predict(Z)
        return self.pca_motions.inverse_transform(M) if self.pca_motions is not None else M

    def save(self, path: str | os.PathLike):
        """Write the baseline (mixture, PCAs, settings) to one checksummed bundle."""
        arrays = self.gmm.to_arrays("gmm/")
        if self.pca_images is not None:
            arrays.update(self.pca_images.to_arrays("pca_images/"))
        if self.pca_motions is not None:
            arrays.update(self.pca_motions.to_arrays("pca_motions/"))
        meta = {"name": self.name, "n_image": self.n_image, "n_motion": self.n_motion,
                "gmm": self.gmm.settings(), "settings": self.settings}
        return save_bundle(path, arrays, kind="gmm-baseline", version=1, meta=meta)

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> PaperBaseline:
        """Read a baseline written by :meth:`save`."""
        arrays, header = load_bundle(path, kind="gmm-baseline", versions=(1,))
        meta = header["meta"]
        gmm = GaussianMixture.from_arrays(arrays, meta["gmm"], "gmm/")
        pv = PCA.from_arrays(arrays, "pca_images/") if "pca_images/mean" in arrays else None
        pm = PCA.from_arrays(arrays, "pca_motions/") if "pca_motions/mean" in arrays else None
        return cls(meta["name"], gmm, pv, pm, meta["n_image"], meta["n_motion"], meta["settings"])

    def __repr__(self) -> str:
        return (f"PaperBaseline({self.name!r}, K={self.gmm.n_components}, "
                f"D={self.gmm.means_.shape[1]})")


def fit_paper_baselines(
    images,
    motions,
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
) -> dict[str, PaperBaseline]:
    """Fit the paper's GMM baselines on paired images (N, Dv) and motions (N, Dm).

    Returns ``{variant name: PaperBaseline}`` for every name in ``variants``
    (see :data:`VARIANTS`). Each variant selects its number of components by
    BIC over ``candidates_full`` or ``candidates_diag``. Convergence and
    regularisation warnings of the individual fits are collected in each
    baseline's ``settings["warnings"]`` rather than raised.
    """
    X_v = as_array(images, "images", ndim=2)
    X_m = as_array(motions, "motions", ndim=2)
    if X_v.shape[0] != X_m.shape[0]:
        raise ValueError(f"images and motions: different numbers of samples "
                         f"({X_v.shape[0]} and {X_m.shape[0]})")
    names = list(variants)
    if not names:
        raise ValueError("variants: must not be empty")
    for n in names:
        if n not in VARIANTS:
            raise ValueError(f"variants: unknown {n!r}; choose from {', '.join(VARIANTS)}")
    pca_variance = check_float(pca_variance, "pca_variance", min_value=0.0, max_value=1.0,
                               strict_min=True)
    seed = check_int(seed, "seed", min_value=0)
    N = X_v.shape[0]
    for label, cands in (("candidates_full", candidates_full),
                         ("candidates_diag", candidates_diag)):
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
        data = pcas[2] if use_pca else raw
        cands = candidates_full if cov == "full" else candidates_diag
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            best, table = select_by_bic(
                data, cands, covariance_type=cov, progress=progress, tol=tol,
                reg_covar=reg_covar, max_iter=max_iter, n_init=n_init, seed=seed,
                threads=threads, verbose=verbose)
        mine = (ConvergenceWarning, RegularizationWarning)
        ours = [w for w in caught if issubclass(w.category, mine)]
        for w in caught:  # anything else is passed on
            if w not in ours:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        settings = {
            "variant": n, "covariance_type": cov, "pca": use_pca,
            "pca_variance": pca_variance if use_pca else None,
            "pca_image_components": pcas[0].n_components_ if use_pca else None,
            "pca_motion_components": pcas[1].n_components_ if use_pca else None,
            "n_components": best.n_components, "bic": {str(k): v for k, v in table.items()},
            "converged": best.converged_, "n_iter": best.n_iter_,
            "lower_bound": best.lower_bound_, "n_samples": N,
            "warnings": sorted({str(w.message) for w in ours}),
        }
        out[n] = PaperBaseline(n, best, pcas[0] if use_pca else None,
                               pcas[1] if use_pca else None, X_v.shape[1], X_m.shape[1], settings)
    return out
