"""Gaussian mixture models, PCA and Gaussian mixture regression (float64, C++ engine).

:class:`GaussianMixture` fits ``p(x) = sum_k w_k N(x; mu_k, Sigma_k)`` by EM with
full or diagonal covariances, in scikit-learn's conventions (``weights_``,
``means_``, ``covariances_``, ``converged_``, ``n_iter_``, ``lower_bound_``;
``fit``, ``score_samples``, ``score``, ``bic``, ``aic``, ``predict_proba``,
``predict``, ``sample``). :func:`select_by_bic` picks the number of components.
:class:`PCA` keeps a fraction of the variance. :class:`GMR` conditions a fitted
mixture on some of its dimensions and predicts the others (the mean of
``p(x_out | x_in)``).

All heavy work runs in C++ on every core with the GIL released; results are
deterministic for a given ``seed`` and ``threads``. Fitted objects are saved
with :func:`assocvae._io.save_bundle` (``.npz`` + JSON header, never pickle).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._estimator import Estimator, check_input, not_fitted
from ._io import load_bundle, refuse_malformed, save_bundle
from ._pca import PCA
from ._settings import engine_settings
from ._validate import as_array, check_choice, check_int

__all__ = [
    "GaussianMixture",
    "ConvergenceWarning",
    "RegularizationWarning",
    "select_by_bic",
    "PCA",
    "GMR",
]

_C = _core.gmm
_COV_TYPES = ("full", "diag")
#: The engine's EM settings (cpp/gmm/gmm.hpp): defaults and checks live there.
_FIT = _C.FitOptions()


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the log-likelihood settled within ``tol``."""


class RegularizationWarning(UserWarning):
    """A covariance was singular and got extra regularisation on its diagonal."""


def _seed(seed: object) -> int:
    if seed is None:
        return int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0])
    if isinstance(seed, np.random.RandomState):
        return int(seed.randint(0, 2**63 - 1, dtype=np.int64))
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**63 - 1))
    return check_int(seed, "seed", min_value=0, max_value=2**64 - 1)


def _check_seed(x: object, name: str) -> int | np.random.RandomState | np.random.Generator | None:
    """An int >= 0, None, or a numpy RandomState/Generator (drawn from at fit time)."""
    if x is None or isinstance(x, (np.random.RandomState, np.random.Generator)):
        return x
    return check_int(x, name, min_value=0, max_value=2**64 - 1)


def _resolve_seed(seed: object, random_state: object) -> int | np.random.RandomState | np.random.Generator | None:
    """scikit-learn's ``random_state`` is accepted as another name for ``seed``."""
    seed = _check_seed(seed, "seed")
    random_state = _check_seed(random_state, "random_state")
    if seed is None:
        return random_state
    if random_state is None or random_state is seed:
        return seed
    if isinstance(seed, int) and isinstance(random_state, int) and seed == random_state:
        return seed
    raise ValueError(
        f"seed={seed!r} and random_state={random_state!r}: give one of them "
        "(random_state is scikit-learn's name for seed)"
    )


def _progress_bar(enabled: bool, total: int, desc: str) -> Any:
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, leave=False)


#: The settings :meth:`GaussianMixture.settings` writes and :meth:`GaussianMixture.from_arrays` reads.
_SETTINGS = (
    "n_components",
    "covariance_type",
    "tol",
    "reg_covar",
    "max_iter",
    "n_init",
    "init_params",
    "kmeans_iter",
    "kmeans_tol",
    "kmeans_refine",
    "seed",
    "threads",
)


class GaussianMixture(Estimator):
    """Gaussian mixture fitted by EM (scikit-learn's conventions).

    The arguments are stored as given and checked by :meth:`fit`;
    ``get_params`` / ``set_params``, ``clone`` and scikit-learn's
    ``check_estimator`` work on it (a density estimator in its tags).
    Pickling keeps the fitted arrays; :meth:`save` writes the package's
    checksummed file.

    Parameters
    ----------
    n_components : number of components K (>= 1).
    covariance_type : ``"full"`` (one D x D matrix per component) or ``"diag"``.
    tol : stop when the mean log-likelihood changes by less than ``tol``.
    reg_covar : added to the covariance diagonals at every M-step (>= 0).
    max_iter : EM iteration cap per start.
    n_init : number of starts; the one with the best lower bound is kept.
    init_params : how each start is made, with scikit-learn's names:
        ``"kmeans"`` (default, as scikit-learn's): greedy k-means++ seeding
        (2 + log K candidates per step, the one lowering the potential most
        kept), then Lloyd iterations until no label changes or the centres
        move by less than ``kmeans_tol`` times the mean feature variance (at
        most ``kmeans_iter``), then (``kmeans_refine``) rounds of
        split-and-merge moves each followed by Lloyd, then one M-step from the
        hard labels;
        ``"k-means++"``: the seeds alone, every sample labelled by its nearest
        seed; ``"random"``: uniform random responsibilities normalised per
        sample; ``"random_from_data"``: K distinct random samples as centres,
        nearest-centre labels. (scikit-learn's ``"k-means++"`` and
        ``"random_from_data"`` make their M-step from the K chosen samples
        alone, components of variance ``reg_covar`` whose first E-step is this
        same nearest-centre assignment; here that step is skipped.)
    kmeans_iter : cap on the Lloyd iterations of ``"kmeans"`` (scikit-learn's
        KMeans ``max_iter``).
    kmeans_tol : Lloyd's relative tolerance on the total squared centre shift
        (scikit-learn's KMeans ``tol``).
    kmeans_refine : after Lloyd, while the best 2-means split of one cluster
        lowers the k-means cost more than merging the cheapest pair of two
        others raises it, do both and run Lloyd again (at most 3 rounds of
        ceil(K / 10) moves). Every move lowers the cost; it repairs what
        Lloyd cannot (two centres in one cluster and one centre over two),
        which scikit-learn's KMeans leaves. False: seeding and Lloyd only.
    weights_init, means_init, precisions_init, covariances_init : start EM from
        these parameters instead (weights and means plus exactly one of
        precisions/covariances: (K, D, D) for full, (K, D) for diag).
    warm_start : start each ``fit`` from the previous solution when fitted.
    seed : seed of the initialisation (None: fresh entropy); an int, or a numpy
        ``RandomState``/``Generator`` to draw one from at each ``fit``.
    random_state : scikit-learn's name for ``seed`` (give either; both with
        different values is a ValueError).
    threads : worker threads (0: all cores).
    verbose : print one line per start when > 0.
    progress : show a progress bar over EM iterations.

    """

    _estimator_type = "DensityEstimator"
    _fitted_attr = "means_"

    def __init__(
        self,
        n_components: int = 1,
        *,
        covariance_type: str = "full",
        tol: float = _FIT.tol,
        reg_covar: float = _FIT.reg_covar,
        max_iter: int = _FIT.max_iter,
        n_init: int = _FIT.n_init,
        init_params: str = _FIT.init_params,
        kmeans_iter: int = _FIT.kmeans_iter,
        kmeans_tol: float = _FIT.kmeans_tol,
        kmeans_refine: bool = _FIT.kmeans_refine,
        weights_init: ArrayLike | None = None,
        means_init: ArrayLike | None = None,
        precisions_init: ArrayLike | None = None,
        covariances_init: ArrayLike | None = None,
        warm_start: bool = False,
        seed: int | None = None,
        random_state: int | None = None,
        threads: int = 0,
        verbose: int = 0,
        progress: bool = False,
    ) -> None:
        self.n_components = n_components
        self.covariance_type = covariance_type
        self.tol = tol
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.init_params = init_params
        self.kmeans_iter = kmeans_iter
        self.kmeans_tol = kmeans_tol
        self.kmeans_refine = kmeans_refine
        self.weights_init = weights_init
        self.means_init = means_init
        self.precisions_init = precisions_init
        self.covariances_init = covariances_init
        self.warm_start = warm_start
        self.seed = seed
        self.random_state = random_state
        self.threads = threads
        self.verbose = verbose
        self.progress = progress

    # ------------------------------------------------------------------ params
    def _options(self) -> dict[str, Any]:
        """The constructor's arguments checked (ValueError / TypeError naming the argument), as plain values."""
        opts = engine_settings(
            _C.FitOptions,
            tol=self.tol,
            reg_covar=self.reg_covar,
            max_iter=self.max_iter,
            n_init=self.n_init,
            init_params=self.init_params,
            kmeans_iter=self.kmeans_iter,
            kmeans_tol=self.kmeans_tol,
            kmeans_refine=bool(self.kmeans_refine),
            threads=self.threads,
        )
        return {
            "n_components": check_int(self.n_components, "n_components", min_value=1, max_value=1_000_000),
            "covariance_type": check_choice(self.covariance_type, "covariance_type", _COV_TYPES),
            "tol": opts.tol,
            "reg_covar": opts.reg_covar,
            "max_iter": opts.max_iter,
            "n_init": opts.n_init,
            "init_params": opts.init_params,
            "kmeans_iter": opts.kmeans_iter,
            "kmeans_tol": opts.kmeans_tol,
            "kmeans_refine": opts.kmeans_refine,
            "threads": opts.threads,
            "seed": _resolve_seed(self.seed, self.random_state),
            "verbose": check_int(int(self.verbose), "verbose", min_value=0),
        }

    def _initial(self, K: int, covariance_type: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The checked ``weights_init`` / ``means_init`` / ``*_init`` start, or None when not given."""
        given = [a is not None for a in (self.weights_init, self.means_init)]
        n_cov = (self.precisions_init is not None) + (self.covariances_init is not None)
        if not (any(given) or n_cov):
            return None
        if not all(given) or n_cov != 1:
            raise ValueError(
                "weights_init, means_init and exactly one of precisions_init/covariances_init must be given together"
            )
        return self._check_params(
            self.weights_init, self.means_init, self.precisions_init, self.covariances_init, K, covariance_type
        )

    def _check_params(
        self,
        weights: ArrayLike | None,
        means: ArrayLike | None,
        precisions: ArrayLike | None,
        covariances: ArrayLike | None,
        K: int,
        covariance_type: str,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        means = as_array(means, "means_init", shape=(K, None))
        D = means.shape[1]
        weights = as_array(weights, "weights_init", shape=(K,), min_value=0.0)
        if np.any(weights <= 0) or abs(weights.sum() - 1.0) > 1e-6:
            raise ValueError("weights_init: must be positive and sum to 1")
        shape = (K, D, D) if covariance_type == "full" else (K, D)
        if covariances is not None:
            cov = as_array(covariances, "covariances_init", shape=shape)
        else:
            prec = as_array(precisions, "precisions_init", shape=shape)
            if covariance_type == "diag":
                if np.any(prec <= 0):
                    raise ValueError("precisions_init: diagonal precisions must be > 0")
                cov = 1.0 / prec
            else:
                try:
                    np.linalg.cholesky(prec)
                except np.linalg.LinAlgError:
                    raise ValueError("precisions_init: must be symmetric positive definite") from None
                cov = np.linalg.inv(prec)
                cov = 0.5 * (cov + np.transpose(cov, (0, 2, 1)))
        if covariance_type == "diag":
            if np.any(cov <= 0):
                raise ValueError("covariances_init: diagonal variances must be > 0")
        else:
            if not np.allclose(cov, np.transpose(cov, (0, 2, 1)), rtol=1e-8, atol=1e-12):
                raise ValueError("covariances_init: must be symmetric")
            try:
                np.linalg.cholesky(cov)
            except np.linalg.LinAlgError:
                raise ValueError("covariances_init: must be positive definite") from None
        return np.ascontiguousarray(weights / weights.sum()), means, np.ascontiguousarray(cov)

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise not_fitted("this GaussianMixture is not fitted yet: call fit(X) first")

    def _check_X(self, X: ArrayLike, name: str = "X") -> np.ndarray:
        self._check_fitted()
        D = self.means_.shape[1]
        check_input(X, name, n_features=D, model="GaussianMixture")
        return as_array(X, name, shape=(None, D))

    def _set(self, weights: ArrayLike, means: ArrayLike, covariances: ArrayLike, opts: Mapping[str, Any]) -> None:
        self.weights_ = np.asarray(weights, dtype=np.float64)
        self.means_ = np.asarray(means, dtype=np.float64)
        self.covariances_ = np.asarray(covariances, dtype=np.float64)
        self.n_features_in_ = self.means_.shape[1]
        #: the checked settings of the fit (the constructor's arguments may change after it)
        self._fitted = dict(opts)

    @property
    def precisions_(self) -> np.ndarray:
        """Inverse covariances ((K, D, D) full, (K, D) diag)."""
        self._check_fitted()
        if self._fitted["covariance_type"] == "diag":
            return 1.0 / self.covariances_
        return np.linalg.inv(self.covariances_)

    @property
    def precisions_cholesky_(self) -> np.ndarray:
        """scikit-learn's ``precisions_cholesky_``: ``L_k^{-T}`` with ``Sigma_k = L_k L_k^T``."""
        self._check_fitted()
        if self._fitted["covariance_type"] == "diag":
            return 1.0 / np.sqrt(self.covariances_)
        L = np.linalg.cholesky(self.covariances_)
        eye = np.broadcast_to(np.eye(L.shape[1]), L.shape)
        return np.transpose(np.linalg.solve(L, eye), (0, 2, 1))

    # --------------------------------------------------------------------- fit
    def fit(self, X: ArrayLike, y: object = None) -> GaussianMixture:
        """Estimate the parameters by EM; returns ``self``. ``y`` is ignored.

        The constructor's arguments are checked here (ValueError / TypeError naming the argument).
        """
        o = self._options()
        K, cov_type = o["n_components"], o["covariance_type"]
        check_input(X, "X")
        X = as_array(X, "X", ndim=2)
        N, D = X.shape
        if N < 2:
            raise ValueError(f"X: at least 2 samples are needed, got n_samples={N}")
        if N < K:
            raise ValueError(f"X: n_samples={N} must be >= n_components={K}")
        init = self._initial(K, cov_type)
        start = None
        if self.warm_start and hasattr(self, "means_") and self.means_.shape[0] == K:
            start = (self.weights_, self.means_, self.covariances_)
        elif init is not None:
            start = init
        if start is not None and start[1].shape[1] != D:
            raise ValueError(f"X: expected {start[1].shape[1]} features (from the initial means), got {D}")
        n_runs = 1 if start is not None else o["n_init"]
        bar = _progress_bar(bool(self.progress), n_runs * o["max_iter"], "GMM EM")
        state = {"init": 0}

        def cb(init: int, it: int, lb: float) -> bool:
            if bar is not None:
                if init != state["init"]:
                    bar.update(o["max_iter"] * init - bar.n)
                    state["init"] = init
                bar.update(1)
                bar.set_postfix(loglik=f"{lb:.4f}")
            if o["verbose"] > 1:
                print(f"[GaussianMixture] init {init} iter {it} mean log-likelihood {lb:.6f}")
            return True

        callback = cb if (bar is not None or o["verbose"] > 1) else None
        try:
            if start is not None:
                opts = engine_settings(
                    _C.FitOptions, max_iter=o["max_iter"], tol=o["tol"], reg_covar=o["reg_covar"], threads=o["threads"]
                )
                r = _C.fit_from(X, *start, cov_type, opts, callback)
            else:
                opts = engine_settings(
                    _C.FitOptions,
                    max_iter=o["max_iter"],
                    tol=o["tol"],
                    reg_covar=o["reg_covar"],
                    n_init=o["n_init"],
                    init_params=o["init_params"],
                    kmeans_iter=o["kmeans_iter"],
                    kmeans_tol=o["kmeans_tol"],
                    kmeans_refine=o["kmeans_refine"],
                    seed=_seed(o["seed"]),
                    threads=o["threads"],
                )
                r = _C.fit(X, K, cov_type, opts, callback)
        finally:
            if bar is not None:
                bar.close()
        self._set(r["weights"], r["means"], r["covariances"], o)
        self.converged_ = bool(r["converged"])
        self.n_iter_ = int(r["n_iter"])
        self.lower_bound_ = float(r["lower_bound"])
        self.lower_bounds_ = np.asarray(r["history"], dtype=np.float64)
        self.best_init_ = int(r["best_init"])
        if o["verbose"]:
            print(
                f"[GaussianMixture] K={K} {cov_type}: {self.n_iter_} iterations, "
                f"converged={self.converged_}, lower bound {self.lower_bound_:.6f}"
            )
        if r["repaired"]:
            warnings.warn(
                f"{r['repaired']} covariance(s) were singular and got extra regularisation; "
                "consider a larger reg_covar",
                RegularizationWarning,
                stacklevel=2,
            )
        if r["empty"]:
            warnings.warn(
                f"{r['empty']} component(s) explain (almost) no samples; consider fewer components",
                RegularizationWarning,
                stacklevel=2,
            )
        if not self.converged_:
            warnings.warn(
                f"EM did not converge within max_iter={o['max_iter']} iterations "
                f"(tol={o['tol']}); increase max_iter or tol",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    def fit_predict(self, X: ArrayLike, y: object = None) -> np.ndarray:
        """Fit, then return the component labels of ``X``."""
        return self.fit(X).predict(X)

    # ------------------------------------------------------------------ scores
    def _log_prob(self, X: np.ndarray, normalize: bool) -> tuple[np.ndarray, np.ndarray]:
        out, lse, _ = _C.log_prob(
            self.weights_,
            self.means_,
            self.covariances_,
            self._fitted["covariance_type"],
            X,
            normalize,
            self._fitted["threads"],
        )
        return out, lse

    def score_samples(self, X: ArrayLike) -> np.ndarray:
        """Log-likelihood ``log p(x_i)`` of every sample, shape (N,)."""
        X = self._check_X(X)
        return _C.score_samples(
            self.weights_, self.means_, self.covariances_, self._fitted["covariance_type"], X, self._fitted["threads"]
        )

    def score(self, X: ArrayLike, y: object = None) -> float:
        """Mean log-likelihood of ``X``."""
        return float(np.mean(self.score_samples(X)))

    def predict_proba(self, X: ArrayLike) -> np.ndarray:
        """Responsibilities ``p(k | x_i)``, shape (N, K)."""
        return np.exp(self._log_prob(self._check_X(X), True)[0])

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Most likely component of every sample, shape (N,)."""
        return np.argmax(self._log_prob(self._check_X(X), False)[0], axis=1)

    def n_parameters(self) -> int:
        """Free parameters: weights K-1, means K*D, covariances K*D*(D+1)/2 (full) or K*D."""
        self._check_fitted()
        K, D = self.means_.shape
        cov = K * D * (D + 1) // 2 if self._fitted["covariance_type"] == "full" else K * D
        return int(cov + K * D + K - 1)

    def bic(self, X: ArrayLike) -> float:
        """Bayesian information criterion ``-2 log L + p log N`` (lower is better)."""
        X = self._check_X(X)
        return float(-2.0 * self.score(X) * X.shape[0] + self.n_parameters() * math.log(X.shape[0]))

    def aic(self, X: ArrayLike) -> float:
        """Akaike information criterion ``-2 log L + 2 p`` (lower is better)."""
        X = self._check_X(X)
        return float(-2.0 * self.score(X) * X.shape[0] + 2.0 * self.n_parameters())

    def sample(self, n_samples: int = 1, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``(X, labels)``: ``n_samples`` points and the component of each."""
        self._check_fitted()
        n = check_int(n_samples, "n_samples", min_value=1, max_value=100_000_000)
        X, y = _C.sample(self.weights_, self.means_, self.covariances_, self._fitted["covariance_type"], n, _seed(seed))
        return X, y.astype(np.int64)

    # -------------------------------------------------------------------- I/O
    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The fitted parameters as named arrays (for bundles)."""
        self._check_fitted()
        return {
            f"{prefix}weights": self.weights_,
            f"{prefix}means": self.means_,
            f"{prefix}covariances": self.covariances_,
        }

    def settings(self) -> dict:
        """The constructor settings (checked) and fit diagnostics as plain JSON values."""
        o = self._fitted if hasattr(self, "_fitted") else self._options()
        d = {k: o[k] for k in _SETTINGS}
        d["seed"] = o["seed"] if o["seed"] is None or isinstance(o["seed"], int) else None
        if hasattr(self, "converged_"):
            d.update(converged=self.converged_, n_iter=self.n_iter_, lower_bound=self.lower_bound_)
        return d

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, ArrayLike], settings: dict, prefix: str = "") -> GaussianMixture:
        """Rebuild a fitted mixture from :meth:`to_arrays` output and :meth:`settings`."""
        g = cls(**{k: settings[k] for k in _SETTINGS if k in settings})
        o = g._options()
        w, mu, cov = (arrays[f"{prefix}{n}"] for n in ("weights", "means", "covariances"))
        w, mu, cov = g._check_params(w, mu, None, cov, o["n_components"], o["covariance_type"])
        g._set(w, mu, cov, o)
        for k in ("converged", "n_iter", "lower_bound"):
            if k in settings:
                setattr(g, k + "_", settings[k])
        return g

    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted mixture to ``path`` (checksummed ``.npz``)."""
        return save_bundle(path, self.to_arrays(), kind="gmm", version=1, meta=self.settings())

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> GaussianMixture:
        """Read a mixture written by :meth:`save`."""
        arrays, header = load_bundle(path, kind="gmm", versions=(1,))
        return cls.from_arrays(arrays, header["meta"])


def select_by_bic(
    X: ArrayLike,
    candidates: Sequence[int],
    *,
    covariance_type: str = "full",
    progress: bool = True,
    cache_dir: str | os.PathLike | None = None,
    **kwargs: Any,
) -> tuple[GaussianMixture, dict[int, float]]:
    """Fit one mixture per candidate number of components; keep the lowest BIC.

    ``kwargs`` go to :class:`GaussianMixture`. Candidates larger than the number
    of samples are refused. Returns ``(best model, {K: BIC})``.

    ``cache_dir``: keep every fitted candidate there (one file per number of
    components, named after a digest of ``X`` and the settings) and reuse it
    when the same fit is asked again, so a long selection that was stopped
    resumes at the first candidate it had not finished. A reused candidate
    repeats the convergence and regularisation warnings its fit gave.
    """
    X = as_array(X, "X", ndim=2)
    cands = [check_int(k, "candidates[]", min_value=1) for k in candidates]
    if not cands:
        raise ValueError("candidates: must not be empty")
    if max(cands) > X.shape[0]:
        raise ValueError(f"candidates: {max(cands)} components for only {X.shape[0]} samples")
    digest = None
    if cache_dir is not None:
        import hashlib
        import json

        cache_dir = Path(cache_dir)
        cache_dir.mkdir(parents=True, exist_ok=True)
        h = hashlib.sha256(repr((X.shape, X.dtype.str)).encode())
        h.update(np.ascontiguousarray(X).tobytes())
        h.update(json.dumps({"cov": covariance_type, **kwargs}, sort_keys=True, default=str).encode())
        digest = h.hexdigest()[:16]
    best, table = None, {}
    bar = _progress_bar(progress, len(cands), f"BIC ({covariance_type})")
    try:
        for k in cands:
            if digest is None or cache_dir is None:  # both set together
                g = GaussianMixture(k, covariance_type=covariance_type, **kwargs).fit(X)
            else:
                g = _cached_fit(cache_dir / f"K{k}_{digest}.npz", X, k, covariance_type, kwargs)
            table[k] = g.bic(X)
            if best is None or table[k] < table[best.n_components]:
                best = g
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    assert best is not None  # cands is not empty
    return best, table


_CANDIDATE_KIND = "gmm-candidate"
_OWN_WARNINGS = {"ConvergenceWarning": ConvergenceWarning, "RegularizationWarning": RegularizationWarning}


def _cached_fit(path: Path, X: np.ndarray, k: int, covariance_type: str, kwargs: dict) -> GaussianMixture:
    """The mixture saved at ``path`` (its fit's warnings repeated), or a new fit saved there."""
    if path.exists():
        try:
            arrays, header = load_bundle(path, kind=_CANDIDATE_KIND, versions=(1,))
            g = GaussianMixture.from_arrays(arrays, header["meta"]["gmm"])
            for cat, msg in header["meta"].get("warnings", []):
                warnings.warn(msg, _OWN_WARNINGS.get(cat, UserWarning), stacklevel=3)
            return g
        except (ValueError, KeyError, TypeError):  # unreadable or foreign: fit again
            pass
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = GaussianMixture(k, covariance_type=covariance_type, **kwargs).fit(X)
    said = []
    for w in caught:  # passed on as they came; the package's own ones are kept with the fit
        if w.category.__name__ in _OWN_WARNINGS:
            said.append([w.category.__name__, str(w.message)])
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    save_bundle(path, g.to_arrays(), kind=_CANDIDATE_KIND, version=1, meta={"gmm": g.settings(), "warnings": said})
    return g


def _dims(d: ArrayLike, name: str, D: int) -> list[int]:
    a = as_array(d, name, dtype=np.int64, ndim=1)
    if np.any(a < 0) or np.any(a >= D):
        raise ValueError(f"{name}: indices must be in [0, {D}), got min {a.min()} max {a.max()}")
    if len(np.unique(a)) != len(a):
        raise ValueError(f"{name}: repeated indices")
    return [int(v) for v in a]


class GMR:
    """Gaussian mixture regression: predict ``x_out`` from ``x_in`` with a fitted mixture.

    ``p(x_out | x_in) = sum_k h_k(x_in) N(m_k(x_in), S_k)`` with gating
    ``h_k`` proportional to ``w_k N(x_in; mu_k,in, Sigma_k,in,in)``, component
    means ``m_k = mu_k,out + Sigma_k,out,in Sigma_k,in,in^{-1} (x_in - mu_k,in)``
    and covariances ``S_k = Sigma_k,out,out - Sigma_k,out,in Sigma_k,in,in^{-1} Sigma_k,in,out``.
    The prediction is the mixture mean ``sum_k h_k m_k``.
    """

    def __init__(
        self, gmm: GaussianMixture, in_dims: ArrayLike, out_dims: ArrayLike, *, threads: int | None = None
    ) -> None:
        if not isinstance(gmm, GaussianMixture):
            raise TypeError(f"gmm: expected a GaussianMixture, got {type(gmm).__name__}")
        gmm._check_fitted()
        D = gmm.means_.shape[1]
        self.gmm = gmm
        self.in_dims = _dims(in_dims, "in_dims", D)
        self.out_dims = _dims(out_dims, "out_dims", D)
        if set(self.in_dims) & set(self.out_dims):
            raise ValueError("in_dims and out_dims: must be disjoint")
        self.threads = gmm._fitted["threads"] if threads is None else check_int(threads, "threads", min_value=0)
        cov_type = gmm._fitted["covariance_type"]
        self._args = (gmm.weights_, gmm.means_, gmm.covariances_, cov_type, self.in_dims, self.out_dims)

    @overload
    def predict(
        self, X_in: ArrayLike, *, return_gating: Literal[False] = False, return_components: Literal[False] = False
    ) -> np.ndarray: ...
    @overload
    def predict(
        self, X_in: ArrayLike, *, return_gating: bool = False, return_components: bool = False
    ) -> np.ndarray | tuple[np.ndarray, ...]: ...
    def predict(
        self, X_in: ArrayLike, *, return_gating: bool = False, return_components: bool = False
    ) -> np.ndarray | tuple[np.ndarray, ...]:
        """Conditional mean (N, len(out_dims)) of ``x_out`` given ``X_in`` (N, len(in_dims)).

        With ``return_gating`` also the log gating weights (N, K); with
        ``return_components`` also the per-component means (N, K, len(out_dims)).
        """
        X = as_array(X_in, "X_in", ndim=(1, 2))
        if X.ndim == 1:
            X = X[None, :]
        if X.shape[1] != len(self.in_dims):
            raise ValueError(f"X_in: expected shape (N, {len(self.in_dims)}) (len(in_dims)), got {X.shape}")
        mean, gating, comps = _C.gmr_predict(*self._args, X, bool(return_gating), bool(return_components), self.threads)
        extra = [a for a, want in ((gating, return_gating), (comps, return_components)) if want]
        return (mean, *extra) if extra else mean

    def conditional(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mu_out (K, O), A (K, O, I), S (K, O, O))``: affine maps, conditional covariances."""
        return _C.gmr_conditional(*self._args)

    def predict_covariance(self, X_in: ArrayLike) -> np.ndarray:
        """Covariance of the conditional mixture for every row: (N, O, O)."""
        mean, log_h, comps = self.predict(X_in, return_gating=True, return_components=True)
        _, _, S = self.conditional()
        h = np.exp(log_h)
        second = np.einsum("nk,kab->nab", h, S) + np.einsum("nk,nka,nkb->nab", h, comps, comps)
        return second - mean[:, :, None] * mean[:, None, :]
