"""The pen-path fit of assocvae.inference.trace in numpy: the oracle the engine's loop is tested against.

The same algorithm as ``cpp/data/trace.cpp`` (module doc of ``assocvae.inference.trace``) written
with whole-array operations and a dense solve; only the Gaussian window differs (the engine cuts it
at e^-20 of its peak), so the two agree to about 1e-4 pixels.
"""

from __future__ import annotations

import numpy as np
from assocvae.inference.trace import SIDE, ink_points, resample_path
from numpy.typing import ArrayLike


def _second_difference(t: int) -> np.ndarray:
    d = np.zeros((t - 2, t))
    i = np.arange(t - 2)
    d[i, i], d[i, i + 1], d[i, i + 2] = 1.0, -2.0, 1.0
    return d.T @ d


def fit_path_reference(
    images: ArrayLike,
    start: ArrayLike,
    *,
    masks: ArrayLike | None = None,
    iterations: int = 30,
    radius: float = 0.8,
    coverage: float = 1.0,
    smooth: float = 2.5,
    prior: float = 0.01,
    points: int = 100,
) -> np.ndarray:
    """``assocvae.inference.trace.fit_path`` without its argument checks, in numpy."""
    ink = ink_points(images, masks=masks)
    n = len(ink.count)
    p0 = np.asarray(start, dtype=np.float64)
    if p0.shape[0] != n or p0.shape[2] != 2:
        raise ValueError(f"start: expected shape ({n}, T, 2) (one pixel path per image), got {p0.shape}")
    p0 = resample_path(p0, points)
    p = p0.copy()
    K = _second_difference(points) * smooth
    eye = np.eye(points)
    c, w = ink.points, ink.weights  # (n, P, 2), (n, P)
    has = ink.count > 0
    hidden = masks is not None
    for _ in range(iterations):
        d2 = ((p[:, :, None, :] - c[:, None, :, :]) ** 2).sum(-1)  # (n, T, P)
        # 1. the ridge near each path point
        k = w[:, None, :] * np.exp(-0.5 * d2 / radius**2)
        ks = k.sum(axis=2)
        near = np.take_along_axis(c, np.argmin(np.where(w[:, None, :] > 0, d2, np.inf), axis=2)[..., None], axis=1)
        ridge = np.where(ks[..., None] > 1e-3, (k @ c) / np.maximum(ks, 1e-12)[..., None], near)
        a = np.ones((n, points))
        if hidden:
            # no visible ink near: the point keeps to the start path instead
            far = d2.min(axis=2, initial=np.inf, where=w[:, None, :] > 0) > 4.0
            a = np.where(far, 0.0, 1.0)
        # 2. each ink pixel pulls its nearest path point
        j = np.argmin(d2, axis=1)  # (n, P)
        pull_w = np.zeros((n, points))
        pull_c = np.zeros((n, points, 2))
        rows = np.repeat(np.arange(n), c.shape[1])
        np.add.at(pull_w, (rows, j.ravel()), (coverage * w).ravel())
        np.add.at(pull_c, (rows, j.ravel()), (coverage * w)[..., None].reshape(-1, 1) * c.reshape(-1, 2))
        pw = np.where(a > 0, prior, np.maximum(prior, 1.0))
        diag = a + pull_w + pw
        A = K[None] + diag[:, :, None] * eye[None]
        b = a[..., None] * ridge + pull_c + pw[..., None] * p0
        new = np.linalg.solve(A, b)
        p = np.where(has[:, None, None], resample_path(new, points), p)
    return p


def path_ink_cost_reference(paths: ArrayLike, images: ArrayLike, *, masks: ArrayLike | None = None) -> np.ndarray:
    """Symmetric weighted Chamfer distance (pixels) between pixel paths (N, T, 2) and the images' ink.

    Half the mean distance from a path point to the nearest ink pixel plus half
    the intensity-weighted mean distance from an ink pixel to the nearest path
    point; ``28 * sqrt(2)`` for an image without (visible) ink.
    """
    ink = ink_points(images, masks=masks)
    p = np.asarray(paths, dtype=np.float64)
    if p.shape[0] != len(ink.count) or p.shape[2] != 2:
        raise ValueError(f"paths: expected shape ({len(ink.count)}, T, 2) (one pixel path per image), got {p.shape}")
    c, w = ink.points, ink.weights
    d = np.sqrt(((p[:, :, None, :] - c[:, None, :, :]) ** 2).sum(-1))
    to_ink = np.where(w[:, None, :] > 0, d, np.inf).min(axis=2).mean(axis=1)
    to_path = (d.min(axis=1) * w).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-12)
    out = 0.5 * (to_ink + to_path)
    return np.where(ink.count > 0, out, SIDE * np.sqrt(2.0))
