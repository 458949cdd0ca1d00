"""Motions whose pen path follows the ink: the model supplies what the image does not show.

:func:`follow_ink` takes the images and a *prior* motion per image (the
associative VAE's, ink-matched: where the pen starts, which way and in what
order it writes, how it is timed), moves the prior's pen path onto the ink
(:func:`assocvae.inference.trace.fit_path`), and has the arm write the
result as the training motions were made: the path, normalised as training
strokes are, becomes the writing targets, then IK + iLQR + the basis fit
(:func:`assocvae.ilqr.write_letters`). :func:`trace_without_model` does the
same from the rule-based start path (the "ink traced, no learning" rows).

A second start, on whole images: the prior's fit can stay caught on a wrong
reading of the ink (a prior of another letter, a stroke it does not have).
So the ink is also fitted from the rule-based start path, and where that fit
explains the ink better by more than :data:`RULE_MARGIN` pixels of ink cost
it replaces the prior's, run in the prior's direction (reversed when the
reversed path lies nearer the prior's fit): the shape then comes from the
ink, the start and direction still from the model (:attr:`InkTrace.from_rule`).

Fallbacks, per image, recorded in :attr:`InkTrace.fallback`: an image with no
(visible) ink, a traced path shorter than two pixels (a dot) and a letter the
arm cannot write (IK or iLQR failed) keep the prior motion as it is.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, check_float, check_int
from . import trace

if TYPE_CHECKING:
    from ..motion import BasisFeatures
    from ..robot import Arm

__all__ = [
    "InkTrace",
    "follow_ink",
    "trace_without_model",
    "DEFAULT_ITERATIONS",
    "DEFAULT_ILQR_ITERATIONS",
    "RULE_MARGIN",
    "FALLBACKS",
]

#: Iterations of :func:`assocvae.inference.trace.fit_path` by default (``benchmarks/quality_trace.py``).
DEFAULT_ITERATIONS = 30
#: iLQR iterations when the arm writes a traced path by default. The training motions were solved
#: with the solver's 25; on 400 unseen-writer letters 15 write the same pen path (tracking 0.0083 mm
#: against 0.0057) at a torque effort 0.94 of the true motions' (25: 0.73), in 7.6 ms a letter
#: instead of 10.4 on 2 threads (``benchmarks/bench_trace.py``, benchmarks/results/inference.md).
DEFAULT_ILQR_ITERATIONS = 15
#: Pixels of ink cost (:func:`~assocvae.inference.trace.path_ink_cost`) by which the fit from the
#: rule-based start must beat the prior's to replace it (module doc). Chosen among 0, 0.025, 0.05, 0.1
#: and 0.2 on 1,500 validation letters of the paper preset's split: 0 takes the rule's fit for half the
#: letters and loses 0.5 mm of DTW; from 0.05 up coherence falls (benchmarks/results/inference.md).
RULE_MARGIN = 0.025
#: What :attr:`InkTrace.fallback` codes mean.
FALLBACKS = {
    0: "traced",
    1: "no visible ink: the prior motion",
    2: "a dot: the prior motion",
    3: "the arm could not write it: the prior motion",
}


@dataclass(frozen=True)
class InkTrace:
    """Outcome of :func:`follow_ink` for N images.

    Attributes:
        motions: (N, motion_dim) basis weights of the written motions (original units).
        letters: (N, 100, 2) the letter coordinates the arm was asked to write.
        pixels: (N, 100, 2) the fitted pen path in the image's pixels (column, row).
        start_cost: (N,) ink cost (:func:`~assocvae.inference.trace.path_ink_cost`, pixels) of the prior.
        cost: (N,) ink cost of the fitted path.
        tracking_mm: (N,) mean distance of the written pen path from its targets (NaN on a fallback).
        effort: (N,) the iLQR torque effort term of the written motion (NaN on a fallback).
        fallback: (N,) int codes of :data:`FALLBACKS` (0: traced).
        from_rule: (N,) bool: the path is the fit from the rule-based start, run the prior's way
            (module doc), not the prior's own fit.
    """

    motions: np.ndarray
    letters: np.ndarray
    pixels: np.ndarray
    start_cost: np.ndarray
    cost: np.ndarray
    tracking_mm: np.ndarray
    effort: np.ndarray
    fallback: np.ndarray
    from_rule: np.ndarray


def _take_rule_fits(
    px: np.ndarray, cost: np.ndarray, alt: np.ndarray, alt_cost: np.ndarray, margin: float
) -> np.ndarray:
    """Replace (in place) the fitted paths ``px`` whose fit from the rule-based start ``alt`` costs
    ``margin`` less ink, run the way of the path they replace; return which were replaced."""
    take = alt_cost < cost - margin
    if take.any():
        a, p = alt[take], px[take]
        forward = np.linalg.norm(a - p, axis=2).mean(axis=1)
        backward = np.linalg.norm(a[:, ::-1] - p, axis=2).mean(axis=1)
        px[take] = np.where((backward < forward)[:, None, None], a[:, ::-1], a)
        cost[take] = alt_cost[take]
    return take


def _write(
    images: np.ndarray,
    start_px: np.ndarray,
    prior_xm: np.ndarray | None,
    features: BasisFeatures,
    arm: Arm,
    masks: np.ndarray | None,
    iterations: int,
    threads: int,
    ilqr_iterations: int = DEFAULT_ILQR_ITERATIONS,
    rule_margin: float | None = None,
) -> InkTrace:
    from ..ilqr import SolverOptions, write_letters

    n = len(images)
    from_rule = np.zeros(n, bool)
    if rule_margin is not None and masks is None and iterations > 0:
        # the two fits side by side (the engine lets go of the GIL): the prior's in a worker thread,
        # the rule's start path (numpy) and its fit here; each on half the threads
        half = max(1, (threads or os.cpu_count() or 1) // 2)
        with ThreadPoolExecutor(1) as pool:
            job = pool.submit(trace.fit_path, images, start_px, iterations=iterations, threads=half)
            alt = trace.fit_path(images, trace.rule_path(images), iterations=iterations, threads=half)
            px = job.result()
        cost = trace.path_ink_cost(px, images, threads=threads)
        from_rule = _take_rule_fits(px, cost, alt, trace.path_ink_cost(alt, images, threads=threads), rule_margin)
    else:
        px = trace.fit_path(images, start_px, masks=masks, iterations=iterations, threads=threads)
        cost = trace.path_ink_cost(px, images, masks=masks, threads=threads)
    start_cost = trace.path_ink_cost(trace.resample_path(start_px, px.shape[1]), images, masks=masks, threads=threads)
    length = np.linalg.norm(np.diff(px, axis=1), axis=2).sum(axis=1)
    fallback = np.where(trace.ink_count(images, masks=masks) == 0, 1, np.where(length < 2.0, 2, 0))
    letters = trace.letter_path(px)
    width = arm.n_joints * features.n_weights
    motions = np.zeros((n, width)) if prior_xm is None else np.array(prior_xm, dtype=np.float64)
    tracking = np.full(n, np.nan)
    effort = np.full(n, np.nan)
    go = np.flatnonzero(fallback == 0)
    if len(go):
        options = SolverOptions(max_iterations=ilqr_iterations)
        sol = write_letters(
            letters[go], arm, basis=features.kind, n_basis=features.n_basis, options=options, threads=threads
        )
        ok = np.asarray(sol.ok, bool)
        xm = np.asarray(sol.extra["xm"], np.float64)
        motions[go[ok]] = xm[ok]
        tracking[go[ok]] = sol.mean_error_mm[ok]
        effort[go[ok]] = sol.effort_cost[ok]
        fallback[go[~ok]] = 3
    if prior_xm is None and (fallback > 0).any():
        raise ValueError(
            "images: "
            + "; ".join(f"image {i}: {FALLBACKS[int(f)]}" for i, f in enumerate(fallback) if f)[:500]
            + " (no prior motion to fall back on without a model)"
        )
    return InkTrace(motions, letters, px, start_cost, cost, tracking, effort, fallback.astype(np.int8), from_rule)


def follow_ink(
    images: ArrayLike,
    prior: ArrayLike,
    features: BasisFeatures,
    arm: Arm,
    *,
    masks: ArrayLike | None = None,
    iterations: int = DEFAULT_ITERATIONS,
    ilqr_iterations: int = DEFAULT_ILQR_ITERATIONS,
    rule_margin: float | None = RULE_MARGIN,
    threads: int = 0,
) -> InkTrace:
    """Motions for ``images`` (N, 784) that write their ink, started from ``prior`` basis weights (N, D).

    See the module doc. ``features``/``arm``: the basis and arm of the prior
    motions (as saved with the model). ``masks`` (1 = visible): the visible ink
    is followed, the hidden part of the letter keeps the prior's shape.
    ``ilqr_iterations``: iLQR's iterations when the arm writes the path
    (:data:`DEFAULT_ILQR_ITERATIONS`; the training motions had 25; fewer is
    faster and costs torque effort, not tracking: the web app's 5).
    ``rule_margin``: the second start of the module doc (None: the prior's fit only; never with
    ``masks``, where the rule would not know the hidden part).
    """
    from ..pen_paths import motion_paths

    x, m = trace.images_and_masks(images, masks)
    iterations = check_int(iterations, "iterations", min_value=0, max_value=10000)
    ilqr_iterations = check_int(ilqr_iterations, "ilqr_iterations", min_value=1, max_value=10000)
    if rule_margin is not None:
        rule_margin = check_float(rule_margin, "rule_margin", min_value=0.0, max_value=1e6)
    xm = as_array(prior, "prior", ndim=2)
    width = arm.n_joints * features.n_weights
    if xm.shape != (len(x), width):
        raise ValueError(
            f"prior: expected shape ({len(x)}, {width}) (one motion per image: {arm.n_joints} joints x "
            f"{features.n_weights} weights), got {xm.shape}"
        )
    paths = motion_paths(xm, features, arm, threads=threads)
    start = trace.pixel_path(arm.writing_plane.letter_coordinates(paths))
    return _write(x, start, xm, features, arm, m, iterations, threads, ilqr_iterations, rule_margin)


def trace_without_model(
    images: ArrayLike,
    features: BasisFeatures,
    arm: Arm,
    *,
    iterations: int = DEFAULT_ITERATIONS,
    threads: int = 0,
) -> InkTrace:
    """Motions that write the ink of ``images`` with no model: the start path of
    :func:`~assocvae.inference.trace.rule_path` (a fixed rule for the start and direction).
    An image that cannot be traced (blank, a dot, not writable) raises ValueError."""
    x, _ = trace.images_and_masks(images, None)
    iterations = check_int(iterations, "iterations", min_value=0, max_value=10000)
    return _write(x, trace.rule_path(x), None, features, arm, None, iterations, threads)
