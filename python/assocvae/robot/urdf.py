"""A small URDF reader: the serial chain between two links, as joint segments.

Only what kinematics and dynamics need is read: links (``<inertial>``) and
joints (``type``, ``<origin>``, ``<axis>``, ``<limit>``, ``<parent>``,
``<child>``). Geometry, materials and transmissions are ignored.

Mass properties of links that hang off the chain (sensor frames, visual
helper links, fingers on movable joints ...) are folded into the chain link
they are attached to, with any movable joint in between taken at its zero
position. Links before the first movable joint of the chain are fixed to the
base and play no part in the dynamics.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["URDFError", "Segment", "Chain", "read_chain", "rpy_to_matrix"]


class URDFError(ValueError):
    """The URDF cannot be read, or does not hold the requested serial chain."""


def rpy_to_matrix(rpy: Iterable[float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) -> rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass
class _Inertial:
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about the com


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float


@dataclass
class Segment:
    """One joint of the chain with the lumped mass properties of its child link."""

    name: str
    revolute: bool
    rotation: np.ndarray  #: (3, 3) joint origin rotation in the parent link frame
    translation: np.ndarray  #: (3,) joint origin in the parent link frame
    axis: np.ndarray  #: (3,) joint axis in the joint frame
    lower: float
    upper: float
    child: str
    mass: float
    com: np.ndarray  #: (3,) child link centre of mass (child frame)
    inertia: np.ndarray  #: (3, 3) about the com (child frame)


@dataclass
class Chain:
    """The serial chain from ``base_link`` to ``tip_link``."""

    robot_name: str
    base_link: str
    tip_link: str
    segments: list


def _floats(text: str | None, n: int, what: str, default: Sequence[float] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise URDFError(f"{what}: missing")
        return np.asarray(default, dtype=float)
    try:
        vals = [float(v) for v in text.split()]
    except ValueError:
        raise URDFError(f"{what}: cannot read numbers from {text!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise URDFError(f"{what}: expected {n} finite numbers, got {text!r}")
    return np.asarray(vals)


def _origin(elem: ET.Element | None, what: str) -> tuple[np.ndarray, np.ndarray]:
    o = elem.find("origin") if elem is not None else None
    if o is None:
        return np.eye(3), np.zeros(3)
    xyz = _floats(o.get("xyz"), 3, f"{what} origin xyz", default=(0, 0, 0))
    rpy = _floats(o.get("rpy"), 3, f"{what} origin rpy", default=(0, 0, 0))
    return rpy_to_matrix(rpy), xyz


def _attr_float(elem: ET.Element, key: str, what: str, default: float | None = None) -> float:
    text = elem.get(key)
    if text is None:
        if default is None:
            raise URDFError(f"{what}: attribute {key!r} missing")
        return default
    try:
        v = float(text)
    except ValueError:
        raise URDFError(f"{what}: {key}={text!r} is not a number") from None
    if math.isnan(v):
        raise URDFError(f"{what}: {key} is NaN")
    return v


def _parse(path: Path) -> tuple[str, dict[str, _Inertial], dict[str, _Joint], dict[str, str]]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"{path}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise URDFError(f"{path}: root element is <{root.tag}>, expected <robot>")
    links: dict[str, _Inertial] = {}
    for le in root.findall("link"):
        name = le.get("name")
        if not name:
            raise URDFError(f"{path}: a <link> has no name")
        if name in links:
            raise URDFError(f"{path}: link {name!r} defined twice")
        ine = _Inertial()
        ie = le.find("inertial")
        if ie is not None:
            R, xyz = _origin(ie, f"link {name!r} inertial")
            me = ie.find("mass")
            ine.mass = _attr_float(me, "value", f"link {name!r} mass") if me is not None else 0.0
            if ine.mass < 0:
                raise URDFError(f"link {name!r}: negative mass {ine.mass}")
            te = ie.find("inertia")
            inertia = np.zeros((3, 3))
            if te is not None:
                w = f"link {name!r} inertia"
                ixx, ixy, ixz = (_attr_float(te, k, w, 0.0) for k in ("ixx", "ixy", "ixz"))
                iyy, iyz, izz = (_attr_float(te, k, w, 0.0) for k in ("iyy", "iyz", "izz"))
                inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            ine.com = xyz
            ine.inertia = R @ inertia @ R.T
        links[name] = ine
    joints: dict[str, _Joint] = {}
    parent_of: dict[str, str] = {}  # child link -> joint name
    for je in root.findall("joint"):
        name = je.get("name")
        jtype = je.get("type")
        if not name or not jtype:
            raise URDFError(f"{path}: a <joint> lacks a name or type")
        pe, ce = je.find("parent"), je.find("child")
        if pe is None or ce is None or not pe.get("link") or not ce.get("link"):
            raise URDFError(f"joint {name!r}: needs <parent link=...> and <child link=...>")
        parent, child = pe.get("link", ""), ce.get("link", "")  # both checked non-empty above
        for lk in (parent, child):
            if lk not in links:
                raise URDFError(f"joint {name!r} refers to link {lk!r}, which is not defined")
        if child in parent_of:
            raise URDFError(
                f"link {child!r} is the child of two joints ({parent_of[child]!r} and {name!r}): "
                "not a tree, no serial chain"
            )
        R, xyz = _origin(je, f"joint {name!r}")
        ae = je.find("axis")
        axis = _floats(ae.get("xyz") if ae is not None else None, 3, f"joint {name!r} axis", default=(1, 0, 0))
        lower, upper = -math.inf, math.inf
        lim = je.find("limit")
        if jtype in ("revolute", "prismatic"):
            if lim is None:
                raise URDFError(f"joint {name!r}: a {jtype} joint needs a <limit>")
            lower = _attr_float(lim, "lower", f"joint {name!r} limit", 0.0)
            upper = _attr_float(lim, "upper", f"joint {name!r} limit", 0.0)
            if lower > upper:
                raise URDFError(f"joint {name!r}: lower limit {lower} > upper limit {upper}")
        joints[name] = _Joint(name, jtype, parent, child, R, xyz, axis, lower, upper)
        parent_of[child] = name
    return root.get("name", ""), links, joints, parent_of


def _lumped(link: str, exclude: set, links: dict[str, _Inertial], children: dict[str, list[_Joint]]) -> _Inertial:
    """Mass properties of `link` plus its subtree outside `exclude`, in `link`'s frame."""
    m = 0.0
    h = np.zeros(3)
    Io = np.zeros((3, 3))  # about the link origin

    def add(ine: _Inertial, R: np.ndarray, p: np.ndarray) -> None:
        nonlocal m, h, Io
        c = p + R @ ine.com
        m += ine.mass
        h += ine.mass * c
        Io += R @ ine.inertia @ R.T + ine.mass * (c @ c * np.eye(3) - np.outer(c, c))

    stack = [(link, np.eye(3), np.zeros(3))]
    while stack:
        lk, R, p = stack.pop()
        add(links[lk], R, p)
        for j in children.get(lk, ()):
            if j.child in exclude:
                continue
            stack.append((j.child, R @ j.rotation, p + R @ j.translation))
    com = h / m if m > 0 else np.zeros(3)
    Ic = Io - m * (com @ com * np.eye(3) - np.outer(com, com))
    return _Inertial(m, com, Ic)


def read_chain(path: str | os.PathLike, base_link: str, tip_link: str) -> Chain:
    """Read the serial chain from ``base_link`` to ``tip_link`` of the URDF at ``path``.

    Revolute and fixed joints are accepted; a continuous joint is a revolute
    joint without limits. Prismatic, floating and planar joints in the chain
    raise :class:`URDFError`, as do missing links, a link with two parents and
    a tip that is not below the base.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF file not found: {path}")
    name, links, joints, parent_of = _parse(path)
    for what, lk in (("base_link", base_link), ("tip_link", tip_link)):
        if lk not in links:
            raise URDFError(f"{what}: link {lk!r} not found in {path.name} (robot {name!r})")
    if base_link == tip_link:
        raise URDFError("base_link and tip_link are the same link: the chain has no joint")
    path_joints = []
    lk = tip_link
    while lk != base_link:
        jn = parent_of.get(lk)
        if jn is None:
            raise URDFError(
                f"tip_link {tip_link!r} is not below base_link {base_link!r} in {path.name}: "
                "no serial chain between them"
            )
        path_joints.append(joints[jn])
        lk = joints[jn].parent
        if len(path_joints) > len(joints):
            raise URDFError(f"{path.name}: the joint graph has a cycle")
    path_joints.reverse()
    chain_links = {base_link} | {j.child for j in path_joints}
    children: dict[str, list] = {}
    for j in joints.values():
        children.setdefault(j.parent, []).append(j)
    segments = []
    for j in path_joints:
        if j.type in ("revolute", "continuous"):
            revolute = True
        elif j.type == "fixed":
            revolute = False
        elif j.type == "prismatic":
            raise URDFError(f"joint {j.name!r} is prismatic: only revolute, continuous and fixed joints are supported")
        else:
            raise URDFError(
                f"joint {j.name!r} has type {j.type!r}: only revolute, continuous and fixed joints are supported"
            )
        ine = _lumped(j.child, chain_links, links, children)
        lower, upper = (j.lower, j.upper) if j.type == "revolute" else (-math.inf, math.inf)
        if revolute and not np.linalg.norm(j.axis) > 0:
            raise URDFError(f"joint {j.name!r}: zero axis")
        segments.append(
            Segment(
                j.name,
                revolute,
                j.rotation,
                j.translation,
                j.axis,
                lower,
                upper,
                j.child,
                ine.mass,
                ine.com,
                ine.inertia,
            )
        )
    if not any(s.revolute for s in segments):
        raise URDFError(f"the chain {base_link!r} -> {tip_link!r} has no revolute or continuous joint")
    return Chain(name, base_link, tip_link, segments)
