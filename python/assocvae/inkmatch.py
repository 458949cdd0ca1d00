"""Ink matching: choose the motion whose written letter looks like the image.

Eq. (6) decodes the motion from the mean of q(z | x_v). The decoder's output
is a conditional mean: writers of the same letter differ in timing and speed
profile, and the mean of their basis weights is a smaller, smoother curve
than any of them (``docs/design.md``, "Ink matching"). The basis-space error
rewards that mean; a person reading the written letter does not.

Ink matching searches the shared latent space near q(z | x_v) with the
cross-entropy method for the latent whose *decoded motion*, executed by the
arm and rendered with the training renderer (:func:`assocvae.experiments.render_paths`),
leaves ink closest to the image's:

    z* = argmin_z  D(render(FK(motion_decoder(z))), x_v) + h * lift(z)

with D the symmetric chamfer distance between the two ink sets
(:func:`ink_distance`, in pixels) and lift the pen's mean height off the
paper in the same pixels (``height`` h: the rendered path ignores the
height, a real pen inks only on the paper). The pen path is drawn where and as large
as it is written (``render_paths(..., normalise=False)``): the training
letters are written centred and at one size, so a letter of the right shape
but the wrong size or place is not a match. The search starts at the encoder mean
(``start``: other latents, e.g. the eq. (8) completion of an occluded image)
with a per-dimension spread of ``spread`` posterior standard deviations, and
returns the best latent seen, the start included, so its cost is never above
the start's. With ``masks`` only visible pixels enter D.

:func:`match_ink` runs every image of a batch at once: each iteration
decodes ``samples`` latents per image, evaluates their pen paths and renders
them in the engine, and refits the proposal to the ``elite`` cheapest.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array, check_float, check_int

if TYPE_CHECKING:
    from .motion import BasisFeatures
    from .robot import Arm
    from .vae import AssociativeVAE

__all__ = ["InkMatch", "ink_distance", "match_ink", "DEFAULT_ITERATIONS", "DEFAULT_HEIGHT"]

SIDE = 28
#: Iterations of :func:`match_ink` that ``assocvae run``/``infer`` use by default, before the ink
#: tracing (:mod:`assocvae.inference`): on unseen UniPen writers the traced letters are as good from
#: 2 iterations as from 5 (shape 1.81 / 1.77 mm, DTW 5.52 / 5.41 mm on 2,035 letters,
#: ``benchmarks/quality_trace.py``) and the whole inference fits its 20 ms a letter
#: (``benchmarks/bench_trace.py``; both in benchmarks/results/inference.md).
DEFAULT_ITERATIONS = 2
#: Weight of the pen's mean height off the paper (in pixels of the letter box) in the cost: the ink
#: of a real arm needs contact; 5 keeps 96 % of the steps within 0.5 mm of the paper on the default
#: synthetic report (71 % without), with the same shape error (``benchmarks/results/quality_real.md``).
DEFAULT_HEIGHT = 5.0
_FAR = float(SIDE * np.sqrt(2.0))  # the cost of ink that has no counterpart at all


def _distance_maps(ink: np.ndarray) -> np.ndarray:
    """(N, 28, 28) bool ink -> (N, 28, 28) float32 Euclidean distance (px) to the nearest ink pixel."""
    import cv2

    out = np.full(ink.shape, _FAR, dtype=np.float32)
    for i, a in enumerate(ink):
        if a.any():
            out[i] = cv2.distanceTransform((~a).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return out


def _images(x: ArrayLike, name: str) -> np.ndarray:
    a = as_array(x, name, dtype=np.float32, ndim=(2, 3))
    a = a.reshape(a.shape[0], -1)
    if a.shape[1] != SIDE * SIDE:
        raise ValueError(f"{name}: expected {SIDE}x{SIDE} images ((N, 784) or (N, 28, 28)), got {np.shape(x)}")
    return a


def _chamfer(
    rendered_ink: np.ndarray, target_ink: np.ndarray, target_maps: np.ndarray, visible: np.ndarray | None
) -> np.ndarray:
    """Symmetric mean nearest-ink distance (px) between rendered and target ink sets.

    ``rendered_ink`` (..., 28, 28); the target's ink, distance maps and ``visible`` broadcast
    against it (e.g. (m, 28, 28) targets for (K, m, 28, 28) candidates), without copies.
    """
    r = rendered_ink if visible is None else rendered_ink & visible
    t = target_ink if visible is None else target_ink & visible
    t = np.broadcast_to(t, r.shape)
    nr, nt = r.sum(axis=(-2, -1)), t.sum(axis=(-2, -1))
    rendered_maps = _distance_maps(rendered_ink.reshape(-1, SIDE, SIDE)).reshape(rendered_ink.shape)
    to_target = (r * target_maps).sum(axis=(-2, -1)) / np.maximum(nr, 1)
    to_rendered = (t * rendered_maps).sum(axis=(-2, -1)) / np.maximum(nt, 1)
    d = 0.5 * (np.where(nr > 0, to_target, _FAR) + np.where(nt > 0, to_rendered, _FAR))
    return np.where((nr == 0) & (nt == 0), 0.0, d)


def ink_distance(
    images_a: ArrayLike, images_b: ArrayLike, *, masks: ArrayLike | None = None, threshold: float = 0.5
) -> np.ndarray:
    """Per-image symmetric chamfer distance (pixels) between the ink of two image sets.

    The ink of an image is its pixels above ``threshold``. The distance is
    the mean of (the mean distance from each ink pixel of ``a`` to the nearest
    ink pixel of ``b``) and the same from ``b`` to ``a``: 0 for the same ink,
    the shift for a shifted copy, 0 where both are blank and ``28 * sqrt(2)``
    where only one is. ``masks`` (1 = visible, same shape): ink on hidden
    pixels is not counted (the nearest ink may still lie there).
    """
    a, b = _images(images_a, "images_a"), _images(images_b, "images_b")
    if a.shape != b.shape:
        raise ValueError(f"images_a {a.shape} and images_b {b.shape}: shapes differ")
    threshold = check_float(threshold, "threshold", min_value=0.0, max_value=1.0)
    vis = None
    if masks is not None:
        vis = _images(masks, "masks").reshape(-1, SIDE, SIDE) > 0.5
        if vis.shape[0] != a.shape[0]:
            raise ValueError(f"masks: expected {a.shape[0]} masks, got {vis.shape[0]}")
    ia = a.reshape(-1, SIDE, SIDE) > threshold
    ib = b.reshape(-1, SIDE, SIDE) > threshold
    return _chamfer(ia, ib, _distance_maps(ib), vis).astype(np.float64)


@dataclass(frozen=True)
class InkMatch:
    """Outcome of :func:`match_ink` for N images.

    Attributes:
        motions: (N, motion_dim) decoded motions of the best latents, original units.
        latents: (N, latent_dim) the best latents z*.
        cost: (N,) their cost: ink distance to the image plus ``height`` times the pen's mean
            lift off the paper (pixels).
        start_cost: (N,) the cost of the start latents' motions (eq. 6 when the start is the mean).
        history: (iterations, N) the best cost after each iteration.
    """

    motions: np.ndarray
    latents: np.ndarray
    cost: np.ndarray
    start_cost: np.ndarray
    history: np.ndarray


def match_ink(
    model: AssociativeVAE,
    images: ArrayLike,
    features: BasisFeatures,
    arm: Arm,
    *,
    masks: ArrayLike | None = None,
    start: ArrayLike | None = None,
    iterations: int = DEFAULT_ITERATIONS,
    samples: int = 32,
    elite: int | None = None,
    spread: float = 2.0,
    height: float = DEFAULT_HEIGHT,
    seed: int = 0,
    chunk: int = 256,
    threads: int = 0,
) -> InkMatch:
    """Motions for ``images`` (N, 784) whose rendered pen paths match the images' ink (module doc).

    ``features``/``arm``: the basis and arm the model's motions are for (as
    saved with the model). ``masks`` (1 = visible) restricts the match to the
    visible pixels; ``start`` (N, latent_dim) replaces the encoder means as the
    starting latents. ``iterations`` 0 returns the start's motions. Each
    iteration draws ``samples`` latents per image from a diagonal Gaussian
    (initially the start with ``spread`` times the posterior standard
    deviations of q(z | x_v)) and refits it to the ``elite`` cheapest
    (default ``samples // 5``, at least 2: 6 of 32).
    ``height`` weighs the pen's mean height off the paper (pixels of the
    letter box) against the ink distance. Images are processed ``chunk`` at a time; each image's result depends only
    on that image (its mask and start) and ``seed``, not on the batch it is in
    nor its place there.
    """
    from .pen_paths import motion_paths, render_paths

    x = _images(images, "images")
    n = x.shape[0]
    iterations = check_int(iterations, "iterations", min_value=0, max_value=1000)
    samples = check_int(samples, "samples", min_value=2, max_value=4096)
    elite = (
        min(samples, max(2, samples // 5))
        if elite is None
        else check_int(elite, "elite", min_value=1, max_value=samples)
    )
    spread = check_float(spread, "spread", min_value=0.0, strict_min=True, max_value=100.0)
    height = check_float(height, "height", min_value=0.0, max_value=1e6)
    seed = check_int(seed, "seed", min_value=0)
    chunk = check_int(chunk, "chunk", min_value=1)
    threads = check_int(threads, "threads", min_value=0)
    vis = None
    if masks is not None:
        vis = _images(masks, "masks").reshape(-1, SIDE, SIDE) > 0.5
        if vis.shape[0] != n:
            raise ValueError(f"masks: expected {n} masks (one per image), got {vis.shape[0]}")
    mean, log_var = model.encode(np.where(vis.reshape(n, -1), x, 0.0) if vis is not None else x, "image")
    d = mean.shape[1]
    if start is not None:
        mean = as_array(start, "start", dtype=np.float32, shape=(n, d))
    sd = (spread * np.exp(0.5 * log_var)).astype(np.float32)
    pixel_m = 3.0 * arm.writing_plane.scale / SIDE  # the 28-pixel box spans 3 letter units
    target = x.reshape(n, SIDE, SIDE) > 0.5
    target_maps = _distance_maps(target)

    def costs(z: np.ndarray, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """Latents (K, m, d) of images ``rows`` -> (costs (K, m), motions (K, m, D))."""
        k, m = z.shape[:2]
        motions = model.decode(z.reshape(k * m, d), "motion")
        paths = motion_paths(motions, features, arm, threads=threads)
        ink = render_paths(paths, threads=threads, plane=arm.writing_plane, normalise=False)
        # the pen's mean height off the paper, in pixels of the letter box (the ink needs contact)
        lift = np.abs(paths[..., 2] - arm.writing_plane.origin[2]).mean(axis=1) / pixel_m
        ink = ink.reshape(k, m, SIDE, SIDE) > 0.5
        v = None if vis is None else vis[rows]
        c = _chamfer(ink, target[rows], target_maps[rows], v) + height * lift.reshape(k, m)
        return c, motions.reshape(k, m, -1)

    # one random stream per image, seeded by its content: an image's result does not depend on the
    # others in the batch nor on its place there
    keys = [x[i].tobytes() + (b"" if vis is None else vis[i].tobytes()) + mean[i].tobytes() for i in range(n)]
    streams = [np.random.default_rng((seed, zlib.crc32(k))) for k in keys]
    best_z = mean.copy()
    best_c = np.empty(n)
    best_m = np.empty((n, 0), dtype=np.float32)
    start_c = np.empty(n)
    history = np.empty((iterations, n))
    for s in range(0, n, chunk):
        rows = slice(s, min(s + chunk, n))
        c0, m0 = costs(mean[rows][None], rows)
        start_c[rows], best_c[rows] = c0[0], c0[0]
        if best_m.shape[1] == 0:
            best_m = np.empty((n, m0.shape[2]), dtype=m0.dtype)
        best_m[rows] = m0[0]
        mu, sig = mean[rows].copy(), sd[rows].copy()
        for it in range(iterations):
            eps = np.stack([streams[i].standard_normal((samples, d)) for i in range(rows.start, rows.stop)], axis=1)
            z = (mu[None] + sig[None] * eps).astype(np.float32)
            c, m = costs(z, rows)
            order = np.argsort(c, axis=0, kind="stable")
            top = np.take_along_axis(z, order[:elite, :, None], axis=0)
            mu, sig = top.mean(axis=0), np.maximum(top.std(axis=0), 1e-3 * sd[rows])
            i = order[0]
            cols = np.arange(c.shape[1])
            better = c[i, cols] < best_c[rows]
            best_c[rows] = np.where(better, c[i, cols], best_c[rows])
            best_z[rows] = np.where(better[:, None], z[i, cols], best_z[rows])
            best_m[rows] = np.where(better[:, None], m[i, cols], best_m[rows])
            history[it, rows] = best_c[rows]
    return InkMatch(motions=best_m, latents=best_z, cost=best_c, start_cost=start_c, history=history)
