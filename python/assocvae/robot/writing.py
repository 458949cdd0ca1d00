"""Placing a letter on Baxter's writing plane (the paper's setting).

A letter is given in its own coordinates (u, v) in [-1.5, 1.5]. It is mapped
``(u, v) -> (-v, -u)``, scaled by 3 cm and placed at (0.844, -0.357, 0.257) m
in the ``base`` frame, on the horizontal plane z = 0.257 m; the pen keeps the
orientation of the seed configuration :data:`WRITING_Q0`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array

if TYPE_CHECKING:
    from .arm import Arm, IKReport

__all__ = [
    "WRITING_Q0",
    "WRITING_ORIGIN",
    "WRITING_SCALE",
    "writing_targets",
    "writing_orientation",
    "writing_ik",
]

#: Seed configuration (s0 s1 e0 e1 w0 w1 w2, rad) whose tip orientation is held.
WRITING_Q0 = np.array([0.00230, -0.77274, 0.95529, 1.53091, -0.91924, 0.55914, -0.09664])
#: Letter origin in the base frame (m).
WRITING_ORIGIN = np.array([0.844, -0.357, 0.257])
#: Metres per letter unit.
WRITING_SCALE = 0.03


def writing_targets(uv: ArrayLike) -> np.ndarray:
    """Letter coordinates ``uv (..., T, 2)`` -> Cartesian targets ``(..., T, 3)`` (m)."""
    a = as_array(uv, "uv", ndim=(2, 3))
    if a.shape[-1] != 2:
        raise ValueError(f"uv: expected shape (T, 2) or (N, T, 2), got {a.shape}")
    out = np.empty(a.shape[:-1] + (3,))
    out[..., 0] = -a[..., 1] * WRITING_SCALE + WRITING_ORIGIN[0]
    out[..., 1] = -a[..., 0] * WRITING_SCALE + WRITING_ORIGIN[1]
    out[..., 2] = WRITING_ORIGIN[2]
    return out


def writing_orientation(arm: Arm | None = None) -> np.ndarray:
    """Tip rotation ``(3, 3)`` of :data:`WRITING_Q0` (Baxter right arm by default)."""
    if arm is None:
        from .arm import Arm

        arm = Arm.baxter_right()
    return arm.fk(WRITING_Q0)[1]


def writing_ik(
    uv: ArrayLike, arm: Arm | None = None, **kwargs: Any
) -> tuple[np.ndarray, IKReport] | tuple[np.ndarray, list[IKReport]]:
    """IK of letters: ``uv (T, 2)`` or ``(N, T, 2)`` -> ``(q, report(s))``.

    Seeded from :data:`WRITING_Q0`, orientation held at that of the seed; the
    keyword arguments go to :meth:`Arm.ik_paths`.
    """
    if arm is None:
        from .arm import Arm

        arm = Arm.baxter_right()
    targets = writing_targets(uv)
    R = writing_orientation(arm)
    if targets.ndim == 2:
        return arm.ik_path(targets, R, WRITING_Q0, **kwargs)
    return arm.ik_paths(targets, R, WRITING_Q0, **kwargs)
