"""Robot arm model: URDF chains, kinematics, dynamics, inverse kinematics.

* :class:`Arm` -- a fixed-base serial chain of revolute joints read from a
  URDF (:meth:`Arm.from_urdf`), or the Baxter right arm with the pen tip
  (:meth:`Arm.baxter_right`), with batched forward kinematics, Jacobians,
  the joint-space inertia, inverse dynamics and their exact derivatives, all
  computed in C++ (float64).
* Path IK by damped least squares (:meth:`Arm.ik_path`), with an
  :class:`IKReport` naming unreachable points.
* Writing-plane helpers of the paper (:func:`writing_targets`,
  :data:`WRITING_Q0`, ...).
"""

from __future__ import annotations

from .arm import Arm, IKReport, UnreachableTargetError, baxter_right_urdf
from .urdf import Chain, Segment, URDFError, read_chain
from .writing import (
    WRITING_ORIGIN,
    WRITING_Q0,
    WRITING_SCALE,
    writing_ik,
    writing_orientation,
    writing_targets,
)

__all__ = [
    "Arm",
    "IKReport",
    "UnreachableTargetError",
    "baxter_right_urdf",
    "Chain",
    "Segment",
    "URDFError",
    "read_chain",
    "WRITING_Q0",
    "WRITING_ORIGIN",
    "WRITING_SCALE",
    "writing_targets",
    "writing_orientation",
    "writing_ik",
]
