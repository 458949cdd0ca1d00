"""Evaluation of image -> motion models (the paper's Figure 5 metrics).

Two errors per test sample:

- **basis-space error**: the Euclidean distance between predicted and true
  basis weights x_m (147 values, original units), as in the paper;
- **Cartesian error**: predicted weights -> joint trajectory (basis
  functions) -> forward kinematics -> pen path, compared point by point with
  the pen path of the true motion, averaged over the time steps, in mm.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ._validate import as_array

__all__ = [
    "basis_error",
    "motion_paths",
    "cartesian_error_mm",
    "ModelScore",
    "score_predictions",
    "figure5_table",
]


def basis_error(pred_xm, true_xm) -> np.ndarray:
    """Per-sample Euclidean distance ``||pred - true||`` in basis-weight space -> (N,)."""
    p = as_array(pred_xm, "pred_xm", ndim=2)
    t = as_array(true_xm, "true_xm", ndim=2)
    if p.shape != t.shape:
        raise ValueError(f"pred_xm: shape {p.shape} does not match true_xm {t.shape}")
    return np.linalg.norm(p - t, axis=1)


def _weights(xm, name, features, arm) -> np.ndarray:
    w = as_array(xm, name, ndim=2)
    width = arm.n_joints * features.n_weights
    if w.shape[1] != width:
        raise ValueError(f"{name}: expected shape (N, {width}) ({arm.n_joints} joints x {features.n_weights} "
                         f"weights), got {w.shape}")
    return w


def motion_paths(xm, features, arm, *, threads: int = 0) -> np.ndarray:
    """Basis weights (N, n*(K+1)) -> pen paths (N, T, 3) in metres through the bases and FK."""
    w = _weights(xm, "xm", features, arm)
    q = features.evaluate(w, threads=threads)
    n, t, j = q.shape
    return np.asarray(arm.position(q.reshape(n * t, j), threads=threads)).reshape(n, t, 3)


def cartesian_error_mm(pred_xm, true_paths, features, arm, *, threads: int = 0) -> np.ndarray:
    """Per-sample mean distance (mm) between the pen paths of ``pred_xm`` and ``true_paths`` (N, T, 3)."""
    truth = as_array(true_paths, "true_paths", ndim=3)
    paths = motion_paths(_weights(pred_xm, "pred_xm", features, arm), features, arm, threads=threads)
    if paths.shape != truth.shape:
        raise ValueError(f"true_paths: expected shape {paths.shape}, got {truth.shape}")
    return 1000.0 * np.linalg.norm(paths - truth, axis=2).mean(axis=1)


@dataclass
class ModelScore:
    """Errors of one model on one test set (means over samples; std over samples)."""

    name: str
    basis_error: float
    basis_error_std: float
    cartesian_mm: float
    cartesian_mm_std: float
    n_test: int
    seconds_fit: float = float("nan")
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def score_predictions(
    name: str,
    pred_xm,
    true_xm,
    true_paths,
    features,
    arm,
    *,
    seconds_fit: float = float("nan"),
    settings: Mapping | None = None,
) -> ModelScore:
    """Both errors of predictions ``pred_xm`` against the true weights and pen paths."""
    b = basis_error(pred_xm, true_xm)
    c = cartesian_error_mm(pred_xm, true_paths, features, arm)
    return ModelScore(
        name=name,
        basis_error=float(b.mean()),
        basis_error_std=float(b.std()),
        cartesian_mm=float(c.mean()),
        cartesian_mm_std=float(c.std()),
        n_test=int(len(b)),
        seconds_fit=float(seconds_fit),
        settings=dict(settings or {}),
    )


def _fmt(mean: float, std: float) -> str:
    return f"{mean:.3f} ± {std:.3f}"


def figure5_table(scores_by_seed: Sequence[Sequence[ModelScore]]) -> str:
    """Markdown table of the Figure 5 comparison.

    ``scores_by_seed``: one list of :class:`ModelScore` per seed (same model
    names). Columns: mean over seeds of the per-seed mean error, ± std over
    seeds (or over samples with a single seed).
    """
    if not scores_by_seed or not scores_by_seed[0]:
        raise ValueError("scores_by_seed: is empty")
    names = [s.name for s in scores_by_seed[0]]
    rows = ["| model | basis-space error | Cartesian error [mm] | test samples | fit time [s] |",
            "| --- | --- | --- | --- | --- |"]
    for i, name in enumerate(names):
        per_seed = [seed[i] for seed in scores_by_seed]
        b = np.array([s.basis_error for s in per_seed])
        c = np.array([s.cartesian_mm for s in per_seed])
        if len(per_seed) > 1:
            bs, cs = b.std(ddof=1), c.std(ddof=1)
        else:
            bs, cs = per_seed[0].basis_error_std, per_seed[0].cartesian_mm_std
        t = np.array([s.seconds_fit for s in per_seed])
        rows.append(f"| {name} | {_fmt(b.mean(), bs)} | {_fmt(c.mean(), cs)} | {per_seed[0].n_test} | "
                    f"{np.nanmean(t) if np.isfinite(t).any() else float('nan'):.1f} |")
    return "\n".join(rows)


Predictor = Callable[[np.ndarray], np.ndarray]
