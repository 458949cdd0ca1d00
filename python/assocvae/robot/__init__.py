"""Robot arm model: URDF chains, kinematics, dynamics, inverse kinematics.

* :class:`Arm` -- a fixed-base serial chain of revolute joints read from a
  URDF (:meth:`Arm.from_urdf`), the Baxter right arm with the pen tip
  (:meth:`Arm.baxter_right`) or the Franka Panda of example-robot-data
  (:meth:`Arm.panda`), with batched forward kinematics, Jacobians, the
  joint-space inertia, inverse dynamics and their exact derivatives, all
  computed in C++ (float64).
* Path IK by damped least squares (:meth:`Arm.ik_path`), with an
  :class:`IKReport` naming unreachable points.
* Writing planes (:class:`WritingPlane`: :data:`BAXTER_PLANE`, the paper's,
  and :data:`PANDA_PLANE`) and their helpers (:func:`writing_targets`, ...).
* The arms known by name (:data:`ROBOTS`, :func:`arm_for`) and the record of
  the arm a file was made for (:func:`arm_record`, :func:`check_arm`).
"""

from __future__ import annotations

from .arm import (
    PANDA_TIP_OFFSET,
    Arm,
    IKReport,
    MissingRobotDataError,
    UnreachableTargetError,
    baxter_right_urdf,
    panda_urdf,
)
from .robots import (
    DEFAULT_ROBOT,
    ROBOTS,
    ArmMismatchError,
    arm_for,
    arm_record,
    check_arm,
    legacy_record,
    recorded_arm,
    robot_name_of,
)
from .urdf import Chain, Segment, URDFError, read_chain
from .writing import (
    BAXTER_PLANE,
    PANDA_PLANE,
    WRITING_ORIGIN,
    WRITING_Q0,
    WRITING_SCALE,
    WritingPlane,
    letter_coordinates,
    writing_ik,
    writing_orientation,
    writing_targets,
)

__all__ = [
    "Arm",
    "IKReport",
    "UnreachableTargetError",
    "MissingRobotDataError",
    "baxter_right_urdf",
    "panda_urdf",
    "PANDA_TIP_OFFSET",
    "ROBOTS",
    "DEFAULT_ROBOT",
    "ArmMismatchError",
    "arm_for",
    "arm_record",
    "check_arm",
    "legacy_record",
    "recorded_arm",
    "robot_name_of",
    "Chain",
    "Segment",
    "URDFError",
    "read_chain",
    "WritingPlane",
    "BAXTER_PLANE",
    "PANDA_PLANE",
    "WRITING_Q0",
    "WRITING_ORIGIN",
    "WRITING_SCALE",
    "letter_coordinates",
    "writing_targets",
    "writing_orientation",
    "writing_ik",
]
