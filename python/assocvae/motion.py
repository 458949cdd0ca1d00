"""Motion features: basis-function weights of joint trajectories, and standardisation.

Each joint trajectory, sampled at ``n_steps`` phases ``z`` evenly in [0, 1],
is approximated by a constant offset plus ``n_basis`` basis functions:

* ``"sigmoid"`` (the paper's choice): ``1 / (1 + exp(-tau (z - t0_k)))``,
  ``tau = 2 K``, ``t0_k = k / K`` (evenly in ``[1/K, 1]``);
* ``"gaussian"``: ``exp(-(z - mu_k)^2 / sigma)``, ``mu_k`` evenly in
  ``[0.1, 0.9]``, ``sigma = 1/K``, normalised to sum to one at every ``z``.

The weights are the minimum-norm least-squares fit through a pseudo-inverse
computed once (SVD). **Weight layout** (joint-major): for ``n`` joints and
``W = n_basis + 1`` weights per joint, ``w[j * W + 0]`` is the offset of joint
``j`` and ``w[j * W + k]`` (``k = 1..K``) the weight of its basis ``k``; with
``K = 20`` and 7 joints this is the 147-dimensional ``x_m``.

:class:`Standardizer` holds per-dimension mean and standard deviation as
plain arrays (``to_arrays``/``from_arrays``, ``save``/``load``) so that they
travel with data sets and models.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._io import load_bundle, refuse_malformed, save_bundle
from ._validate import as_array, check_choice, check_float, check_int

__all__ = ["BasisFeatures", "Standardizer", "weight_index"]

_KINDS = ("sigmoid", "gaussian")


def weight_index(joint: int, basis: int, n_basis: int = 20) -> int:
    """Position of weight ``basis`` (0 = offset, 1..K = bases) of ``joint`` in the flat vector."""
    n_basis = check_int(n_basis, "n_basis", min_value=1)
    joint = check_int(joint, "joint", min_value=0)
    basis = check_int(basis, "basis", min_value=0, max_value=n_basis)
    return joint * (n_basis + 1) + basis


class BasisFeatures:
    """Least-squares basis-function encoding of joint trajectories (batched in C++).

    ``fit(q)`` maps trajectories ``(N, T, n)`` (or one ``(T, n)``) to weights
    ``(N, n (K + 1))``; ``evaluate(w)`` maps weights back to trajectories.
    """

    def __init__(self, kind: str = "sigmoid", n_basis: int = 20, n_steps: int = 100, rcond: float = 1e-10) -> None:
        self.kind = check_choice(kind, "kind", _KINDS)
        self.n_basis = check_int(n_basis, "n_basis", min_value=1, max_value=1000)
        self.n_steps = check_int(n_steps, "n_steps", min_value=2, max_value=100000)
        self.rcond = check_float(rcond, "rcond", min_value=0.0, max_value=0.5)
        self._core = _core.motion.BasisFeatures(self.kind, self.n_basis, self.n_steps, self.rcond)

    @property
    def n_weights(self) -> int:
        """Weights per joint (``n_basis + 1``)."""
        return self.n_basis + 1

    @property
    def design(self) -> np.ndarray:
        """``(n_steps, n_basis + 1)`` design matrix ``[1, phi_1(z), ..., phi_K(z)]``."""
        return np.asarray(self._core.design)

    @property
    def pinv(self) -> np.ndarray:
        """``(n_basis + 1, n_steps)`` pseudo-inverse of the design matrix."""
        return np.asarray(self._core.pinv)

    @property
    def rank(self) -> int:
        """Numerical rank of the design matrix (``n_basis`` for normalised Gaussians)."""
        return int(self._core.rank)

    @property
    def phase(self) -> np.ndarray:
        """The sample phases ``z`` ``(n_steps,)``."""
        return np.linspace(0.0, 1.0, self.n_steps)

    def __repr__(self) -> str:
        return f"BasisFeatures(kind={self.kind!r}, n_basis={self.n_basis}, n_steps={self.n_steps})"

    def fit(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Trajectories ``(N, T, n)`` or ``(T, n)`` -> weights ``(N, n W)`` or ``(n W,)``."""
        a = as_array(q, "q", ndim=(2, 3))
        single = a.ndim == 2
        if single:
            a = a[None]
        if a.shape[1] != self.n_steps:
            raise ValueError(
                f"q: expected {self.n_steps} time steps on axis {0 if single else 1}, got shape "
                f"{a.shape[1:] if single else a.shape}"
            )
        w = self._core.fit(a, check_int(threads, "threads", min_value=0))
        return w[0] if single else w

    def evaluate(self, w: ArrayLike, threads: int = 0) -> np.ndarray:
        """Weights ``(N, n W)`` or ``(n W,)`` -> trajectories ``(N, T, n)`` or ``(T, n)``."""
        a = as_array(w, "w", ndim=(1, 2))
        single = a.ndim == 1
        if single:
            a = a[None]
        if a.shape[1] % self.n_weights:
            raise ValueError(f"w: length {a.shape[1]} is not a multiple of {self.n_weights} weights per joint")
        q = self._core.evaluate(a, check_int(threads, "threads", min_value=0))
        return q[0] if single else q

    def reconstruct(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """``evaluate(fit(q))``: the trajectory as the bases represent it."""
        return self.evaluate(self.fit(q, threads), threads)

    def to_config(self) -> dict:
        """Settings that rebuild this encoder (JSON-serialisable)."""
        return {
            "kind": self.kind,
            "n_basis": self.n_basis,
            "n_steps": self.n_steps,
            "rcond": self.rcond,
        }

    @classmethod
    def from_config(cls, config: dict) -> BasisFeatures:
        """Rebuild from :meth:`to_config`."""
        if not isinstance(config, dict):
            raise TypeError(f"config: expected a dict, got {type(config).__name__}")
        return cls(**config)


class Standardizer:
    """Per-dimension standardisation ``(x - mean) / std``.

    Dimensions whose standard deviation is below ``min_std`` keep ``std = 1``
    (so constant features map to zero and back exactly).
    """

    KIND = "standardizer"
    VERSION = 1

    def __init__(self, mean: ArrayLike | None = None, std: ArrayLike | None = None) -> None:
        if (mean is None) != (std is None):
            raise ValueError("mean and std: give both or neither")
        self.mean: np.ndarray | None = None
        self.std: np.ndarray | None = None
        if mean is not None:
            m = as_array(mean, "mean", ndim=1)
            s = as_array(std, "std", shape=(m.shape[0],))
            if np.any(s <= 0):
                raise ValueError("std: every entry must be > 0")
            self.mean, self.std = m, s

    @property
    def fitted(self) -> bool:
        """Whether mean and std are set."""
        return self.mean is not None

    @property
    def dim(self) -> int:
        """Number of dimensions D."""
        mean, _ = self._need()
        return int(mean.shape[0])

    def __repr__(self) -> str:
        return f"Standardizer(dim={self.dim})" if self.fitted else "Standardizer(unfitted)"

    def _need(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, std)``; refuses an unfitted standardizer."""
        if self.mean is None or self.std is None:  # set together
            raise RuntimeError("Standardizer: call fit() first")
        return self.mean, self.std

    def fit(self, x: ArrayLike, min_std: float = 1e-12) -> Standardizer:
        """Estimate mean and std over the rows of ``x (N, D)``."""
        a = as_array(x, "x", ndim=2)
        min_std = check_float(min_std, "min_std", min_value=0.0)
        self.mean = a.mean(axis=0)
        s = a.std(axis=0)
        self.std = np.where(s > min_std, s, 1.0)
        return self

    def _x(self, x: ArrayLike, name: str) -> np.ndarray:
        self._need()
        a = as_array(x, name, ndim=(1, 2))
        if a.shape[-1] != self.dim:
            raise ValueError(f"{name}: expected {self.dim} dimensions on the last axis, got shape {a.shape}")
        return a

    def transform(self, x: ArrayLike) -> np.ndarray:
        """``(x - mean) / std`` for ``x (N, D)`` or ``(D,)``."""
        return (self._x(x, "x") - self.mean) / self.std

    def inverse_transform(self, z: ArrayLike) -> np.ndarray:
        """``z * std + mean``."""
        return self._x(z, "z") * self.std + self.mean

    def fit_transform(self, x: ArrayLike, min_std: float = 1e-12) -> np.ndarray:
        """``fit(x)`` then ``transform(x)``."""
        return self.fit(x, min_std).transform(x)

    def to_arrays(self, prefix: str = "") -> dict:
        """``{prefix + 'mean': ..., prefix + 'std': ...}`` for saving with other arrays."""
        mean, std = self._need()
        return {prefix + "mean": mean.copy(), prefix + "std": std.copy()}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, ArrayLike], prefix: str = "") -> Standardizer:
        """Rebuild from the arrays of :meth:`to_arrays` (any mapping of arrays)."""
        try:
            return cls(arrays[prefix + "mean"], arrays[prefix + "std"])
        except KeyError as exc:
            raise ValueError(f"arrays: missing {exc.args[0]!r}") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write to a checksummed bundle (atomically)."""
        return save_bundle(path, self.to_arrays(), kind=self.KIND, version=self.VERSION)

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> Standardizer:
        """Read a file written by :meth:`save` (checksum verified)."""
        arrays, _ = load_bundle(path, kind=cls.KIND, versions=(cls.VERSION,))
        return cls.from_arrays(arrays)
