"""Writing with an arm: the pen's orientation on the arm's writing plane and the IK of letters.

The plane itself (:class:`WritingPlane`, :data:`BAXTER_PLANE`, :data:`PANDA_PLANE`,
the letter <-> base-frame maps) is in :mod:`assocvae.robot.plane`, below both this
module and :mod:`assocvae.robot.arm`; its names are here too, as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .arm import Arm, IKReport
from .plane import (
    BAXTER_PLANE,
    PANDA_PLANE,
    WRITING_ORIGIN,
    WRITING_Q0,
    WRITING_SCALE,
    WritingPlane,
    letter_coordinates,
    writing_targets,
)

__all__ = [
    "WritingPlane",
    "BAXTER_PLANE",
    "PANDA_PLANE",
    "WRITING_Q0",
    "WRITING_ORIGIN",
    "WRITING_SCALE",
    "writing_targets",
    "letter_coordinates",
    "writing_orientation",
    "writing_ik",
]


def _plane_of(arm: Arm | None) -> WritingPlane:
    return BAXTER_PLANE if arm is None else arm.writing_plane


def writing_orientation(arm: Arm | None = None) -> np.ndarray:
    """Tip rotation ``(3, 3)`` at the seed ``arm.writing_plane.q0`` (Baxter right arm by default)."""
    if arm is None:
        arm = Arm.baxter_right()
    q0 = arm.writing_plane.q0_array
    if q0.size != arm.n_joints:
        raise ValueError(
            f"arm: its writing plane {arm.writing_plane.name!r} has a {q0.size}-joint seed, "
            f"the arm {arm.n_joints} joints"
        )
    return arm.fk(q0)[1]


def writing_ik(
    uv: ArrayLike, arm: Arm | None = None, **kwargs: Any
) -> tuple[np.ndarray, IKReport] | tuple[np.ndarray, list[IKReport]]:
    """IK of letters: ``uv (T, 2)`` or ``(N, T, 2)`` -> ``(q, report(s))``.

    Targets on the arm's writing plane, seeded from its ``q0``, orientation
    held at that of the seed; the keyword arguments go to :meth:`Arm.ik_paths`.
    """
    if arm is None:
        arm = Arm.baxter_right()
    plane = _plane_of(arm)
    targets = plane.targets(uv)
    R = writing_orientation(arm)
    if targets.ndim == 2:
        return arm.ik_path(targets, R, plane.q0_array, **kwargs)
    return arm.ik_paths(targets, R, plane.q0_array, **kwargs)
