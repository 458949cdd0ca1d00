"""Pen paths that follow the ink of a letter image.

A 28x28 training image is the pen path drawn with a thin pen (0.8 pixel
wide) and cropped to its ink, so the ink is the path's shape to within a
pixel; what it does not show is where the pen starts, which way it runs and
in what order it passes the crossings. :func:`fit_path` takes a start path
that supplies those (the associative VAE's prediction, or the rule-based
:func:`rule_path`) and moves it onto the ink, by alternating two steps a
fixed number of times:

1. every path point gets a target on the ink: the intensity-weighted centroid
   of the ink pixels within a Gaussian window of ``radius`` pixels around it
   (the ridge of the stroke, to a fraction of a pixel); and every ink pixel
   pulls the path point nearest to it (so no part of the ink is left
   unwritten);
2. the path is the least-squares solution of those pulls, a curvature
   penalty (``smooth``) and a weak pull to the start path (``prior``), then
   resampled to equal arc-length steps, as the training letters are.

Pixel coordinates are (column, row) of the image with pixel ``k`` spanning
``[k, k + 1)``; :func:`pixel_path` and :func:`letter_path` convert from and
to letter coordinates (y up, normalised as the training strokes are).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, check_float, check_int
from ..data import resample

__all__ = [
    "InkSet",
    "ink_points",
    "ink_count",
    "images_and_masks",
    "pixel_path",
    "letter_path",
    "resample_path",
    "rule_path",
    "fit_path",
    "path_ink_cost",
    "INK_THRESHOLD",
]

SIDE = 28
#: Pixels at or above this value are ink for the tracer (the anti-aliased thin pen leaves
#: values of 0.2-0.6 where a stroke passes between pixel centres).
INK_THRESHOLD = 0.15
#: The renderer's geometry (``assocvae.data.render``): canvas pixels per letter unit, pen width.
_PPU = 400.0 / 3.0
_PEN = 12.0


@dataclass(frozen=True)
class InkSet:
    """The ink of N images as padded point sets: ``points (N, P, 2)`` pixel centres,
    ``weights (N, P)`` their intensities (0 for padding), ``count (N,)``."""

    points: np.ndarray
    weights: np.ndarray
    count: np.ndarray


def _images(x: ArrayLike, name: str = "images") -> np.ndarray:
    a = as_array(x, name, dtype=np.float32, ndim=(2, 3), min_value=0.0, max_value=1.0)
    a = a.reshape(a.shape[0], -1)
    if a.shape[1] != SIDE * SIDE:
        raise ValueError(f"{name}: expected 28x28 images ((N, 784) or (N, 28, 28)), got {np.shape(x)}")
    return a


def images_and_masks(images: ArrayLike, masks: ArrayLike | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Images (N, 784) or (N, 28, 28) in [0, 1] and optional masks of their shape, checked -> (N, 784) float32."""
    x = _images(images)
    if masks is None:
        return x, None
    m = _images(masks, "masks")
    if m.shape != x.shape:
        raise ValueError(f"masks: expected shape {x.shape} (one mask per image), got {m.shape}")
    return x, m


def _visible_ink(x: np.ndarray, m: np.ndarray | None, threshold: float) -> np.ndarray:
    return (x if m is None else np.where(m > 0.5, x, 0.0)) >= threshold


def ink_count(images: ArrayLike, *, masks: ArrayLike | None = None) -> np.ndarray:
    """(N,) the number of (visible) ink pixels of each image, as the tracer counts them."""
    x, m = images_and_masks(images, masks)
    return _visible_ink(x, m, INK_THRESHOLD).sum(axis=1)


def ink_points(images: ArrayLike, *, threshold: float = INK_THRESHOLD, masks: ArrayLike | None = None) -> InkSet:
    """The ink pixels of ``images`` (N, 784): centres and intensities (``masks``: 1 = visible)."""
    x, m = images_and_masks(images, masks)
    threshold = check_float(threshold, "threshold", min_value=0.0, strict_min=True, max_value=1.0)
    on = _visible_ink(x, m, threshold)
    count = on.sum(axis=1)
    p = max(int(count.max(initial=0)), 1)
    points = np.zeros((len(x), p, 2))
    weights = np.zeros((len(x), p))
    rows, cols = np.divmod(np.arange(SIDE * SIDE), SIDE)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=1)
    for i in range(len(x)):
        idx = np.flatnonzero(on[i])
        points[i, : len(idx)] = centres[idx]
        weights[i, : len(idx)] = x[i, idx]
    return InkSet(points, weights, count)


def pixel_path(uv: ArrayLike) -> np.ndarray:
    """Letter coordinates (N, T, 2) -> where the renderer draws them: (column, row) pixels of the 28x28 image."""
    a = as_array(uv, "uv", ndim=3)
    lo, hi = a.min(axis=1, keepdims=True), a.max(axis=1, keepdims=True)
    c = 0.5 * (lo + hi)
    side = (hi - lo).max(axis=2, keepdims=True) * _PPU + _PEN  # crop side, canvas pixels
    s = SIDE / side
    out = np.empty_like(a)
    out[..., 0] = ((a[..., 0] - c[..., 0]) * _PPU) * s[..., 0] + SIDE / 2
    out[..., 1] = ((c[..., 1] - a[..., 1]) * _PPU) * s[..., 0] + SIDE / 2
    return out


def resample_path(p: ArrayLike, n: int) -> np.ndarray:
    """Paths (N, T, 2) -> (N, n, 2) at equal arc-length steps (a path of zero length: its first point);
    :func:`assocvae.data.resample`, the training strokes' resampling."""
    return resample(as_array(p, "paths", ndim=3), n, normalize=False)


def letter_path(pixels: ArrayLike, n: int = 100) -> np.ndarray:
    """Pixel paths (N, T, 2) -> letter coordinates (N, n, 2): y up, ``n`` equal arc-length steps,
    centred on the mean and scaled into [-1.5, 1.5], as training strokes are
    (:func:`assocvae.data.resample`)."""
    p = as_array(pixels, "pixels", ndim=3)
    return resample(np.stack([p[..., 0], -p[..., 1]], axis=2), n)


def fit_path(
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
    threads: int = 0,
) -> np.ndarray:
    """Move start paths (N, T, 2) (pixels) onto the ink of ``images`` (N, 784) -> (N, points, 2) pixels.

    See the module doc; the loop runs in the engine (``cpp/data/trace.cpp``,
    about a millisecond a letter on one core), ``threads`` letters at a time.
    ``masks`` (1 = visible): only visible ink pulls, and the path keeps its
    start shape where the ink is hidden (the prior's weight rises to 1 on
    points with no visible ink within 2 pixels). A blank image (or a mask
    that hides all the ink) returns the start path, resampled.
    """
    from .._core import data as _data

    iterations = check_int(iterations, "iterations", min_value=0, max_value=10000)
    radius = check_float(radius, "radius", min_value=0.05, max_value=28.0)
    coverage = check_float(coverage, "coverage", min_value=0.0, max_value=1e6)
    smooth = check_float(smooth, "smooth", min_value=0.0, max_value=1e6)
    prior = check_float(prior, "prior", min_value=0.0, max_value=1e6)
    points = check_int(points, "points", min_value=3, max_value=10000)
    threads = check_int(threads, "threads", min_value=0, max_value=4096)
    x, m = images_and_masks(images, masks)
    p0 = as_array(start, "start", ndim=3)
    if p0.shape[0] != len(x) or p0.shape[2] != 2:
        raise ValueError(f"start: expected shape ({len(x)}, T, 2) (one pixel path per image), got {p0.shape}")
    p0 = resample_path(p0, points)
    return _data.fit_path(
        x,
        p0,
        masks=m,
        iterations=iterations,
        radius=radius,
        coverage=coverage,
        smooth=smooth,
        prior=prior,
        threshold=INK_THRESHOLD,
        threads=threads,
    )


def path_ink_cost(
    paths: ArrayLike, images: ArrayLike, *, masks: ArrayLike | None = None, threads: int = 0
) -> np.ndarray:
    """Symmetric weighted Chamfer distance (pixels) between pixel paths (N, T, 2) and the images' ink.

    Half the mean distance from a path point to the nearest ink pixel plus half
    the intensity-weighted mean distance from an ink pixel to the nearest path
    point; ``28 * sqrt(2)`` for an image without (visible) ink. In the engine.
    """
    from .._core import data as _data

    x, m = images_and_masks(images, masks)
    threads = check_int(threads, "threads", min_value=0, max_value=4096)
    p = as_array(paths, "paths", ndim=3)
    if p.shape[0] != len(x) or p.shape[2] != 2 or p.shape[1] < 1:
        raise ValueError(f"paths: expected shape ({len(x)}, T, 2) (one pixel path per image), got {p.shape}")
    return _data.path_ink_cost(x, p, masks=m, threshold=INK_THRESHOLD, threads=threads)


def rule_path(images: ArrayLike, *, points: int = 100) -> np.ndarray:
    """A start path from the ink alone (no model): pixels (N, points, 2).

    The fixed rule of the "ink traced, no learning" rows: start at the ink
    pixel with the fewest ink neighbours (an end of a stroke), the one nearest
    the top-left corner among those, then walk to the nearest ink pixel not yet
    visited until all are visited. A blank image gives the image centre.
    """
    ink = ink_points(images, threshold=0.3)
    out = np.empty((len(ink.count), points, 2))
    for i, m in enumerate(ink.count):
        c = ink.points[i, :m]
        if m == 0:
            out[i] = SIDE / 2
            continue
        if m == 1:
            out[i] = c[0]
            continue
        d = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
        degree = (d < 1.5).sum(axis=1) - 1
        ends = np.flatnonzero(degree == degree.min())
        cur = ends[np.argmin(c[ends, 0] + c[ends, 1])]
        seen = np.zeros(m, bool)
        order = [cur]
        seen[cur] = True
        for _ in range(m - 1):
            dd = np.where(seen, np.inf, d[cur])
            cur = int(np.argmin(dd))
            seen[cur] = True
            order.append(cur)
        out[i] = resample_path(c[order][None], points)[0]
    return out
