"""A MuJoCo model (MJCF) of the writing arm, generated from the parsed URDF chain.

:func:`writing_scene_xml` turns an :class:`~assocvae.robot.Arm` (its
:class:`~assocvae.robot.urdf.Chain`) into MJCF text: one body per chain
segment (fixed segments are bodies without a joint), each placed by the
segment's joint origin and carrying the segment's lumped inertia, so the
kinematics and inertias are exactly those of :class:`~assocvae.robot.Arm`.
Geometry is primitives only (capsules between the link origins, a pen, a
sphere for the pen tip), no meshes; a box whose top is the writing plane (see
:class:`SceneSpec` for where) is the table.

Conventions that differ between the two (all are converted here):

* MuJoCo quaternions are ``(w, x, y, z)``; URDF and :class:`Arm` use
  roll-pitch-yaw / rotation matrices. Body frames are written as quaternions
  (full float precision).
* MuJoCo's ``fullinertia`` is ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the
  centre of mass in the body frame; URDF lists ``ixx ixy ixz iyy iyz izz``.
  MuJoCo diagonalises it into principal axes (``body_iquat``) itself.
* The MuJoCo world frame is the arm's ``base`` frame; gravity 9.81 m/s^2
  along -z as in :meth:`Arm.inverse_dynamics`.
* ``qfrc_bias`` is ``C(q, qd) qd + g(q)`` with the same sign as
  :meth:`Arm.inverse_dynamics` (``tau = M qdd + bias``). The URDF's joint
  damping (``<dynamics damping>``) is part of the MuJoCo model as passive
  joint damping (``qfrc_passive = -b qd``), which :class:`Arm` does not model:
  the executor adds ``b qd`` to its feed-forward torque.
* Joint armature is zero (the URDF declares none), so ``M`` matches
  :meth:`Arm.mass_matrix` exactly; actuators are plain torque motors (gear 1)
  clamped to the URDF's effort limits.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..robot.arm import Arm
from ..robot.plane import BAXTER_PLANE, WritingPlane

__all__ = ["SceneSpec", "JointLimits", "urdf_joint_limits", "writing_scene_xml", "rotation_to_quaternion"]

# Collision groups (contype / conaffinity): the table collides with the pen tip and the arm's links,
# nothing else collides with anything (no self-collision between the capsules, which overlap at joints).
_TABLE = (0, 3)
_PEN_TIP = (1, 0)
_LINK = (2, 0)
_VISUAL = (0, 0)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits read from the URDF ``<limit>`` and ``<dynamics>`` tags (NaN where absent)."""

    effort: np.ndarray  #: (n,) N m
    velocity: np.ndarray  #: (n,) rad/s
    damping: np.ndarray  #: (n,) N m s / rad (0 where not declared)


def urdf_joint_limits(arm: Arm) -> JointLimits:
    """Effort and velocity limits and joint damping of ``arm``'s joints, from its URDF file.

    :class:`Arm` keeps only position limits; this reads the rest from
    ``arm.source``. Without a readable source every entry is NaN (damping 0).
    """
    names = arm.joint_names
    n = len(names)
    effort = np.full(n, np.nan)
    velocity = np.full(n, np.nan)
    damping = np.zeros(n)
    src = arm.source
    if src is None or not Path(src).is_file():
        return JointLimits(effort, velocity, damping)
    root = ET.parse(src).getroot()
    index = {name: i for i, name in enumerate(names)}
    for je in root.findall("joint"):
        i = index.get(je.get("name", ""))
        if i is None:
            continue
        le = je.find("limit")
        if le is not None:
            for key, out in (("effort", effort), ("velocity", velocity)):
                text = le.get(key)
                if text is not None:
                    try:
                        out[i] = float(text)
                    except ValueError:
                        raise ValueError(f"{src}: joint {names[i]!r}: {key}={text!r} is not a number") from None
        de = je.find("dynamics")
        if de is not None and de.get("damping") is not None:
            try:
                damping[i] = float(de.get("damping", "0"))
            except ValueError:
                raise ValueError(f"{src}: joint {names[i]!r}: damping={de.get('damping')!r} is not a number") from None
    return JointLimits(effort, velocity, damping)


@dataclass(frozen=True)
class SceneSpec:
    """Where the table and pen are, and how the pen touches the paper.

    The table's top lies at ``plane_z - tip_radius + press_depth``: with the
    tool point on the writing plane the pen-tip sphere (radius
    ``tip_radius``, centred on the tool point) reaches ``press_depth`` into
    the table, so a pen that follows the plan presses on the paper (a real
    pen is pressed, too; with the top exactly at the plane, every tracking
    error upwards would lift the pen). ``friction``: sliding friction
    between pen and paper. ``table_size``: half extents (x, y) of the table
    top around ``table_centre``. ``ink_gap``: the pen inks while its tip is
    within this distance of the paper (MuJoCo's soft contact lets a pen that
    rests on the paper hover there by microns from one step to the next).
    ``letter_plane``: the arm's writing plane, which maps ink back to letter
    coordinates. The defaults are Baxter's plane; :meth:`for_arm` places
    the table under another arm's (``plane_z``, ``table_centre`` and
    ``letter_plane`` from ``arm.writing_plane``).
    """

    plane_z: float = BAXTER_PLANE.origin[2]
    table_centre: tuple = (BAXTER_PLANE.origin[0], BAXTER_PLANE.origin[1])
    table_size: tuple = (0.15, 0.15)
    table_thickness: float = 0.02
    tip_radius: float = 0.001
    press_depth: float = 0.0001
    friction: float = 0.1
    ink_gap: float = 0.00005
    pen_length: float = 0.039
    timestep: float = 0.001
    damping: bool = True  #: include the URDF's joint damping
    torque_limits: bool = True  #: clamp the motors to the URDF's effort limits
    letter_plane: WritingPlane = BAXTER_PLANE

    @classmethod
    def for_arm(cls, arm: Arm, **overrides: Any) -> SceneSpec:
        """The scene with the table's top on ``arm``'s writing plane, centred on its letter origin."""
        plane = arm.writing_plane
        base: dict[str, Any] = dict(
            plane_z=plane.origin[2], table_centre=(plane.origin[0], plane.origin[1]), letter_plane=plane
        )
        base.update(overrides)
        return cls(**base)

    @property
    def table_top(self) -> float:
        """Height (m, base frame) of the table's top surface."""
        return self.plane_z - self.tip_radius + self.press_depth


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion ``(w, x, y, z)`` (MuJoCo's order), w >= 0."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _f(v: Any) -> str:
    """Numbers as MJCF text at full double precision."""
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _link_radius(depth: int, n_moving: int) -> float:
    """Capsule radius of the link after ``depth`` revolute joints: from 6 cm at the shoulder to 3 cm."""
    return 0.06 - 0.03 * min(depth, n_moving) / max(n_moving, 1)


def writing_scene_xml(arm: Arm | None = None, spec: SceneSpec | None = None) -> str:
    """MJCF text of ``arm`` (default: Baxter's right arm with the pen) over the writing table.

    Names: joints as in the URDF (``arm.joint_names``), one motor per joint
    named after it, the site ``pen_tip`` at the tool point (``arm.fk``'s
    frame), the geoms ``pen_tip`` (the inking sphere) and ``table``, the
    cameras ``side``, ``front`` and ``top``.
    """
    arm = arm if arm is not None else Arm.baxter_right()
    spec = spec if spec is not None else SceneSpec.for_arm(arm)
    limits = urdf_joint_limits(arm)
    segs = arm.chain.segments
    n_moving = sum(1 for s in segs if s.revolute)

    root = ET.Element("mujoco", model=f"{arm.chain.robot_name or 'arm'}_writing")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=_f(spec.timestep), integrator="Euler", gravity="0 0 -9.81")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="640", offheight="480")
    ET.SubElement(visual, "quality", shadowsize="2048")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1=".9 .9 .9",
        rgb2=".8 .8 .8",
        width="64",
        height="64",
    )
    ET.SubElement(asset, "material", name="paper", texture="grid", texrepeat="8 8", reflectance="0")
    ET.SubElement(
        asset, "texture", name="sky", type="skybox", builtin="gradient", rgb1=".7 .8 .9", rgb2=".2 .25 .3", width="32",
        height="32",
    )  # fmt: skip
    world = ET.SubElement(root, "worldbody")
    cx, cy = spec.table_centre
    ET.SubElement(world, "light", pos=_f([cx - 0.3, cy, spec.plane_z + 1.5]), dir="0.2 0 -1", diffuse=".8 .8 .8")
    ET.SubElement(world, "light", pos="0 0 2.5", dir="0 0 -1", diffuse=".4 .4 .4", castshadow="false")
    # Cameras on the letter: "side" from the robot's right, "front" from in front of the robot, "top" from above.
    ET.SubElement(
        world, "camera", name="side", mode="targetbody", target="table_body", pos=_f([cx + 0.08, cy - 0.3, 0.5])
    )
    ET.SubElement(world, "camera", name="front", mode="targetbody", target="table_body", pos=_f([cx + 0.55, cy, 0.75]))
    ET.SubElement(world, "camera", name="top", pos=_f([cx, cy, spec.plane_z + 0.35]), quat="0.7071068 0 0 0.7071068")
    hx, hy = spec.table_size
    table = ET.SubElement(
        world, "body", name="table_body", pos=_f([cx, cy, spec.table_top - 0.5 * spec.table_thickness])
    )
    ET.SubElement(
        table,
        "geom",
        name="table",
        type="box",
        size=_f([hx, hy, 0.5 * spec.table_thickness]),
        material="paper",
        contype=str(_TABLE[0]),
        conaffinity=str(_TABLE[1]),
        friction=_f([spec.friction, 0.005, 0.0001]),
    )
    if arm.name == "baxter":  # Baxter's torso and pedestal, drawn only
        ET.SubElement(world, "geom", name="floor", type="plane", size="2 2 0.1", pos="0 0 -0.9", rgba=".5 .5 .5 1",
                      contype="0", conaffinity="0")  # fmt: skip
        ET.SubElement(world, "geom", name="torso", type="box", size="0.12 0.12 0.25", pos="-0.06 0 0.2",
                      rgba=".6 .1 .1 1", contype="0", conaffinity="0")  # fmt: skip
        ET.SubElement(world, "geom", name="pedestal", type="cylinder", size="0.12 0.45", pos="0 0 -0.45",
                      rgba=".3 .3 .3 1", contype="0", conaffinity="0")  # fmt: skip
    else:  # another arm stands on the floor beside the table (drawn only)
        ET.SubElement(world, "geom", name="floor", type="plane", size="2 2 0.1", pos="0 0 -0.001", rgba=".5 .5 .5 1",
                      contype="0", conaffinity="0")  # fmt: skip

    parent = world
    depth = 0
    for k, seg in enumerate(segs):
        body = ET.SubElement(
            parent,
            "body",
            name=seg.child,
            pos=_f(seg.translation),
            quat=_f(rotation_to_quaternion(seg.rotation)),
        )
        if seg.mass > 0:
            inertia = np.asarray(seg.inertia, dtype=float)
            ET.SubElement(
                body,
                "inertial",
                pos=_f(seg.com),
                mass=_f(seg.mass),
                fullinertia=_f([inertia[i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]),
            )
        if seg.revolute:
            j = depth
            attrs = {"name": seg.name, "type": "hinge", "axis": _f(seg.axis)}
            if math.isfinite(arm.lower[j]) and math.isfinite(arm.upper[j]):
                attrs["range"] = _f([arm.lower[j], arm.upper[j]])
            if spec.damping and limits.damping[j] > 0:
                attrs["damping"] = _f(limits.damping[j])
            ET.SubElement(body, "joint", **attrs)
            depth += 1
        # The link drawn as a capsule from this frame's origin to the next joint's origin.
        # (not the last segment's: it is the pen, drawn below)
        nxt = segs[k + 1].translation if k + 2 < len(segs) else None
        if depth > 0 and nxt is not None and np.linalg.norm(nxt) > 1e-6:
            r = _link_radius(depth, n_moving)
            collide = depth < n_moving - 1  # the wrist and hand hang 3 cm over the paper: drawn, not colliding
            ct, ca = _LINK if collide else _VISUAL
            ET.SubElement(
                body,
                "geom",
                type="capsule",
                fromto=_f([0.0, 0.0, 0.0, *np.asarray(nxt, dtype=float)]),
                size=_f(r if collide else min(r, 0.012)),
                rgba=".75 .1 .1 1" if depth % 2 else ".25 .25 .25 1",
                contype=str(ct),
                conaffinity=str(ca),
            )
        parent = body

    # The tool: the pen along the tool frame's z-axis, the inking sphere on the tool point.
    tp = np.asarray(arm.tip_translation, dtype=float)
    tR = np.asarray(arm.tip_rotation, dtype=float)
    z = tR[:, 2]
    back = tp - z * spec.pen_length
    ET.SubElement(parent, "site", name="pen_tip", pos=_f(tp), quat=_f(rotation_to_quaternion(tR)), size="0.002")
    ET.SubElement(
        parent,
        "geom",
        name="pen",
        type="capsule",
        fromto=_f([*back, *(tp - z * 2.5 * spec.tip_radius)]),
        size="0.003",
        rgba=".1 .3 .9 1",
        contype=str(_VISUAL[0]),
        conaffinity=str(_VISUAL[1]),
    )
    ET.SubElement(
        parent,
        "geom",
        name="pen_tip",
        type="sphere",
        pos=_f(tp),
        size=_f(spec.tip_radius),
        rgba="0 0 0 1",
        contype=str(_PEN_TIP[0]),
        conaffinity=str(_PEN_TIP[1]),
        condim="3" if spec.friction > 0 else "1",  # friction 0: a frictionless normal contact
        friction=_f([spec.friction, 0.005, 0.0001]),
    )

    act = ET.SubElement(root, "actuator")
    for j, name in enumerate(arm.joint_names):
        attrs = {"name": name, "joint": name, "gear": "1"}
        e = limits.effort[j]
        if spec.torque_limits and math.isfinite(e) and e > 0:
            attrs["ctrlrange"] = _f([-e, e])
        ET.SubElement(act, "motor", **attrs)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
