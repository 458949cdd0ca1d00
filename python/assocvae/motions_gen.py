"""Motion data generation: handwriting set -> (image, arm motion) pairs.

For every letter: Cartesian targets on the arm's writing plane, path IK seeded
from the plane's ``q0`` (Baxter's: :data:`assocvae.robot.WRITING_Q0`), the
writing iLQR (:mod:`assocvae.ilqr`)
and the basis-function weights x_m of the optimised joint trajectories -- all
in one C++ pass per chunk of samples over every core, with the GIL released.

:func:`generate_motions` works in chunks: a progress bar advances between
chunks, and with ``out=`` every finished chunk is saved atomically into
``<out>.parts/``; a restarted run with the same input and settings reuses the
finished chunks, so an interrupted generation resumes where it stopped. The
result is the same for any thread count and chunk size.

:class:`MotionPairs` is the result (file kind ``"motion-pairs"``): images,
strokes, joint trajectories, Cartesian paths and targets, x_m with its
standardisation statistics, labels, writers, basis settings, the per-sample
solver report, and the failed samples (index and reason) -- failures are
listed, never dropped silently.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from . import ilqr as _ilqr
from ._motion_pairs import MotionPairs, _generate_local, _plan, _solve_chunk, load_handwriting
from ._validate import check_int

if TYPE_CHECKING:
    from .data import HandwritingSet, Sample
    from .robot import Arm

__all__ = ["MotionPairs", "generate_motions", "load_handwriting", "augmented_pairs"]


def generate_motions(
    dataset: HandwritingSet | Mapping[str, ArrayLike] | str | os.PathLike,
    *,
    arm: Arm | None = None,
    out: str | os.PathLike | None = None,
    cost: _ilqr.WritingCost | None = None,
    options: _ilqr.SolverOptions | None = None,
    basis: str = "sigmoid",
    n_basis: int = 20,
    chunk_size: int = 256,
    threads: int = 0,
    progress: bool = True,
    resume: bool = True,
    keep_parts: bool = False,
    max_mean_error_mm: float | None = None,
    max_max_error_mm: float | None = None,
    ray: str | bool | None = None,
) -> MotionPairs:
    """IK + iLQR + basis features for every letter of ``dataset``.

    ``dataset``: a handwriting set (``.strokes (N, T, 2)`` in [-1.5, 1.5] with
    y up, ``.images (N, 784)``, ``.labels``, ``.writers``), a mapping with
    those keys, or the path of a handwriting set file. ``arm``: an
    :class:`assocvae.robot.Arm` (default Baxter's right arm with the pen tip).
    ``out``: where to save the :class:`MotionPairs` (chunks go to
    ``<out>.parts/`` while running; reused on restart when ``resume`` and the
    settings and input match; removed at the end unless ``keep_parts``). With
    ``resume``, an ``out`` already written for the same letters and settings
    is loaded and returned as it is.
    A sample fails -- and is listed in ``failed_index``/``failed_reason``,
    not in the pairs -- when its IK does not reach every target, the solve
    breaks down, or its tracking error exceeds the optional
    ``max_mean_error_mm``/``max_max_error_mm``; non-convergence within the
    iteration cap is not a failure, it is recorded in ``report['converged']``.
    ``ray``: solve the chunks as tasks on a Ray cluster instead (``"local"`` or
    True: a local instance; ``"auto"`` or ``"HOST:PORT"``: join one; the
    optional extra ``cluster``): the same result, the same chunk files
    (:func:`assocvae.cluster.generate_motions_ray`).
    """
    if ray is not None and ray is not False:
        from .cluster import generate_motions_ray

        return generate_motions_ray(
            dataset, ray=ray, arm=arm, out=out, cost=cost, options=options, basis=basis, n_basis=n_basis,
            chunk_size=chunk_size, progress=progress, resume=resume, keep_parts=keep_parts,
            max_mean_error_mm=max_mean_error_mm, max_max_error_mm=max_max_error_mm,
        )  # fmt: skip
    plan = _plan(
        dataset,
        arm=arm,
        out=out,
        cost=cost,
        options=options,
        basis=basis,
        n_basis=n_basis,
        chunk_size=chunk_size,
        threads=threads,
        max_mean_error_mm=max_mean_error_mm,
        max_max_error_mm=max_max_error_mm,
    )
    # looked up here at call time, so that the local path's solver can be swapped in this module (the tests do)
    return _generate_local(plan, progress=progress, resume=resume, keep_parts=keep_parts, solve=_solve_chunk)


def augmented_pairs(
    samples: Sequence[Sample],
    *,
    per_letter: int = 2,
    seed: int = 0,
    out: str | os.PathLike | None = None,
    meta: Mapping[str, Any] | None = None,
    threads: int = 0,
    progress: bool = True,
) -> MotionPairs:
    """Motion pairs of sigma-lognormal re-syntheses of the letters ``samples`` (the originals not included).

    ``per_letter`` re-syntheses per letter on average, balanced over the classes
    (``ceil(per_letter * N / classes)`` of each, :func:`assocvae.data.augment` with
    ``include_originals=False``); letters without a sampling rate are taken as
    equally spaced in time (:func:`assocvae.data.timed`). The motions come from
    :func:`generate_motions` (resumable in ``out``). This is the augmentation
    factor of the study of issue 9 (``benchmarks/quality_real.py``) and of the
    sweep setting ``augment``.
    """
    from . import data

    per_letter = check_int(per_letter, "per_letter", min_value=1, max_value=1000)
    src = data.timed(samples)
    if not src:
        raise ValueError("augmented_pairs: no letters to augment")
    per_class = int(np.ceil(per_letter * len(src) / len({s.label for s in src})))
    aug = data.augment(src, per_class, seed=seed, include_originals=False, threads=threads, progress=progress)
    hs = data.HandwritingSet.from_samples(
        aug, meta=dict(meta or {"source": "augmented"}), threads=threads, progress=progress
    )
    return generate_motions(hs, out=out, threads=threads, progress=progress)
