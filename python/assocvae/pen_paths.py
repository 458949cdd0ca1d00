"""Pen paths: the path the arm's pen tip takes for a motion, and the image it draws.

:func:`motion_paths` turns basis weights x_m into pen paths (the bases give the
joint trajectory, forward kinematics the tip's positions); :func:`render_paths`
draws pen paths with the training renderer, so that the path of the true
motion reproduces the training image. The metrics of :mod:`assocvae.experiments`,
ink matching (:mod:`assocvae.inkmatch`), ink tracing (:mod:`assocvae.inference`)
and the simulator build on them; both are also in :mod:`assocvae.experiments`,
where they were first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array

if TYPE_CHECKING:
    from .motion import BasisFeatures
    from .robot import Arm, WritingPlane

__all__ = ["motion_paths", "render_paths"]


def _weights(xm: ArrayLike, name: str, features: BasisFeatures, arm: Arm) -> np.ndarray:
    w = as_array(xm, name, ndim=2)
    width = arm.n_joints * features.n_weights
    if w.shape[1] != width:
        raise ValueError(
            f"{name}: expected shape (N, {width}) ({arm.n_joints} joints x {features.n_weights} weights), got {w.shape}"
        )
    return w


def motion_paths(xm: ArrayLike, features: BasisFeatures, arm: Arm, *, threads: int = 0) -> np.ndarray:
    """Basis weights (N, n*(K+1)) -> pen paths (N, T, 3) in metres through the bases and FK."""
    w = _weights(xm, "xm", features, arm)
    q = features.evaluate(w, threads=threads)
    n, t, j = q.shape
    return np.asarray(arm.position(q.reshape(n * t, j), threads=threads)).reshape(n, t, 3)


def _paths_arg(paths: ArrayLike, name: str) -> np.ndarray:
    p = as_array(paths, name, ndim=3)
    if p.shape[2] not in (2, 3) or p.shape[1] < 1:
        raise ValueError(
            f"{name}: expected pen paths of shape (N, T, 3) (or (N, T, 2) in the writing plane), got {p.shape}"
        )
    return p


def render_paths(
    paths: ArrayLike, *, threads: int = 0, plane: WritingPlane | None = None, normalise: bool = True
) -> np.ndarray:
    """Pen paths (N, T, 3) (base frame, m) -> (N, 784) images with the training renderer.

    The path is mapped back to letter coordinates on ``plane`` (the arm's
    writing plane, default Baxter's; the inverse of
    :func:`assocvae.robot.writing_targets`), normalised into [-1.5, 1.5] as
    training strokes are, and drawn by :func:`assocvae.data.render`, so the
    image of the true motion's pen path reproduces the training image. (The
    normalisation removes the plane's origin and scale: every horizontal
    plane with the same letter map gives the same image.) ``normalise=False``
    draws the letter coordinates as written instead: a letter written off
    centre or at another size than the training letters (which the writing
    targets place centred, their longer side 3 units) is drawn so.
    """
    from .data import normalize, render
    from .robot.plane import BAXTER_PLANE

    p = _paths_arg(paths, "paths")
    if p.shape[2] != 3:
        raise ValueError(f"paths: expected (N, T, 3) pen paths in metres, got {p.shape}")
    uv = (plane if plane is not None else BAXTER_PLANE).letter_coordinates(p)
    return render(normalize(uv) if normalise else uv, threads=threads)
