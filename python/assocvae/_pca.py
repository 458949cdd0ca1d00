"""Principal component analysis keeping a fraction of the variance (float64, C++ engine).

:class:`PCA` is the projection of the paper's GMM baselines (0.99 of the
variance); it is also :class:`assocvae.gmm.PCA`, where it has always been.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._estimator import Estimator, check_input, not_fitted
from ._io import load_bundle, refuse_malformed, save_bundle
from ._validate import as_array, check_float, check_int

__all__ = ["PCA"]

_C = _core.gmm


class PCA(Estimator):
    """Principal component analysis keeping a fraction of the variance.

    ``variance`` in (0, 1]: keep the fewest leading directions whose explained
    variance reaches that fraction (the paper: 0.99); or fix ``n_components``.
    ``transform(X) = (X - mean_) @ components_.T``;
    ``inverse_transform(Z) = Z @ components_ + mean_``. The arguments are
    stored as given and checked by :meth:`fit` (scikit-learn's conventions:
    ``get_params`` / ``set_params``, a transformer in its tags).
    """

    _fitted_attr = "components_"
    _transformer = True

    def __init__(self, variance: float = 0.99, *, n_components: int | None = None, threads: int = 0) -> None:
        self.variance = variance
        self.n_components = n_components
        self.threads = threads

    def fit(self, X: ArrayLike, y: object = None) -> PCA:
        """Estimate mean and principal directions from ``X`` (N, D); returns ``self``."""
        variance = check_float(self.variance, "variance", min_value=0.0, max_value=1.0, strict_min=True)
        n_comp = None if self.n_components is None else check_int(self.n_components, "n_components", min_value=1)
        threads = check_int(self.threads, "threads", min_value=0)
        check_input(X, "X")
        X = as_array(X, "X", ndim=2)
        if X.shape[0] < 2:
            raise ValueError(f"X: PCA needs at least 2 samples, got n_samples={X.shape[0]}")
        if n_comp is not None and n_comp > min(X.shape):
            raise ValueError(f"n_components: must be <= min(N, D) = {min(X.shape)}, got {n_comp}")
        r = _C.pca_fit(X, variance, n_comp or 0, threads)
        self._set(r["mean"], r["components"], r["explained_variance"], float(r["total_variance"]), threads)
        return self

    def _set(self, mean: np.ndarray, components: np.ndarray, explained: np.ndarray, total: float, threads: int) -> None:
        self.mean_ = mean
        self.components_ = components
        self.explained_variance_ = explained
        self.total_variance_ = float(total)
        tv = self.total_variance_ if self.total_variance_ > 0 else 1.0
        self.explained_variance_ratio_ = self.explained_variance_ / tv
        self.n_components_ = int(self.components_.shape[0])
        self.n_features_in_ = int(self.components_.shape[1])
        self._threads = threads

    def _check_fitted(self) -> None:
        if not hasattr(self, "components_"):
            raise not_fitted("this PCA is not fitted yet: call fit(X) first")

    def transform(self, X: ArrayLike) -> np.ndarray:
        """Project ``X`` (N, D) onto the kept directions: (N, ``n_components_``)."""
        self._check_fitted()
        check_input(X, "X", n_features=self.n_features_in_, model="PCA")
        X = as_array(X, "X", shape=(None, self.n_features_in_))
        return _C.pca_transform(self.mean_, self.components_, X, self._threads)

    def fit_transform(self, X: ArrayLike, y: object = None) -> np.ndarray:
        """``fit(X)`` then ``transform(X)``."""
        return self.fit(X).transform(X)

    def inverse_transform(self, Z: ArrayLike) -> np.ndarray:
        """Map codes (N, ``n_components_``) back to the data space (N, D)."""
        self._check_fitted()
        Z = as_array(Z, "Z", shape=(None, self.n_components_))
        return _C.pca_inverse(self.mean_, self.components_, Z, self._threads)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The fitted state as named arrays (for bundles)."""
        self._check_fitted()
        return {
            f"{prefix}mean": self.mean_,
            f"{prefix}components": self.components_,
            f"{prefix}explained_variance": self.explained_variance_,
            f"{prefix}total_variance": np.array(self.total_variance_),
        }

    @classmethod
    def from_arrays(
        cls, arrays: Mapping[str, ArrayLike], prefix: str = "", variance: float = 0.99, threads: int = 0
    ) -> PCA:
        """Rebuild a fitted PCA from :meth:`to_arrays` output."""
        variance = check_float(variance, "variance", min_value=0.0, max_value=1.0, strict_min=True)
        p = cls(variance, threads=check_int(threads, "threads", min_value=0))
        for k in ("mean", "components", "explained_variance", "total_variance"):
            if f"{prefix}{k}" not in arrays:
                raise ValueError(f"PCA arrays: {prefix}{k} is missing")
        components = as_array(arrays[f"{prefix}components"], f"{prefix}components", ndim=2)
        mean = as_array(arrays[f"{prefix}mean"], f"{prefix}mean", shape=(components.shape[1],))
        explained = as_array(
            arrays[f"{prefix}explained_variance"],
            f"{prefix}explained_variance",
            shape=(components.shape[0],),
            min_value=0.0,
        )
        tv = as_array(arrays[f"{prefix}total_variance"], f"{prefix}total_variance", ndim=(0, 1), min_value=0.0)
        if tv.size != 1:
            raise ValueError(f"{prefix}total_variance: expected one number, got shape {tv.shape}")
        p._set(mean, components, explained, float(tv.reshape(())), p.threads)
        return p

    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted PCA to ``path``."""
        return save_bundle(path, self.to_arrays(), kind="pca", version=1, meta={"variance": self.variance})

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> PCA:
        """Read a PCA written by :meth:`save`."""
        arrays, header = load_bundle(path, kind="pca", versions=(1,))
        return cls.from_arrays(arrays, variance=header["meta"].get("variance", 0.99))
