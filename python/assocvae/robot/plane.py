"""Placing a letter on an arm's writing plane.

A letter is given in its own coordinates (u, v) in [-1.5, 1.5]. It is mapped
``(u, v) -> (-v, -u)``, scaled by :attr:`WritingPlane.scale` metres per unit
and placed at :attr:`WritingPlane.origin` in the arm's base frame, on the
horizontal plane ``z = origin[2]``; the pen keeps the orientation of the seed
configuration :attr:`WritingPlane.q0`. The plane belongs to the arm
(:attr:`assocvae.robot.Arm.writing_plane`):

* :data:`BAXTER_PLANE`, the paper's: 3 cm per unit at (0.844, -0.357, 0.257) m
  in Baxter's ``base`` frame, seed :data:`WRITING_Q0` (docs/design.md §5);
  :data:`WRITING_ORIGIN`, :data:`WRITING_SCALE` and :data:`WRITING_Q0` are its
  values under their old names;
* :data:`PANDA_PLANE`: 3 cm per unit at (0.55, 0, 0.15) m in the Panda's
  ``panda_link0`` frame, 55 cm in front of the base and 15 cm above it, the
  pen pointing straight down (docs/design.md §5).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, check_float

__all__ = [
    "WritingPlane",
    "BAXTER_PLANE",
    "PANDA_PLANE",
    "WRITING_Q0",
    "WRITING_ORIGIN",
    "WRITING_SCALE",
    "writing_targets",
    "letter_coordinates",
]


@dataclass(frozen=True)
class WritingPlane:
    """Where an arm writes: the letter origin (m, base frame), metres per letter unit, the IK seed.

    The plane is horizontal (``z = origin[2]``); letters are mapped
    ``(u, v) -> (-v, -u)`` onto it (a reflection: the plots view it from
    below so that letters read upright, docs/design.md §5).
    """

    name: str
    origin: tuple[float, float, float]
    scale: float
    q0: tuple[float, ...]  #: seed configuration whose tip orientation is held while writing

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name: expected a non-empty str, got {self.name!r}")
        o = as_array(self.origin, "origin", shape=(3,), max_abs=1e3)
        q = as_array(self.q0, "q0", ndim=1, max_abs=1e3)
        scale = check_float(self.scale, "scale", min_value=0.0, strict_min=True, max_value=1e3)
        object.__setattr__(self, "origin", tuple(float(v) for v in o))
        object.__setattr__(self, "q0", tuple(float(v) for v in q))
        object.__setattr__(self, "scale", scale)

    @property
    def origin_array(self) -> np.ndarray:
        """:attr:`origin` as an array ``(3,)``."""
        return np.array(self.origin)

    @property
    def q0_array(self) -> np.ndarray:
        """:attr:`q0` as an array ``(n,)``."""
        return np.array(self.q0)

    @property
    def z(self) -> float:
        """Height of the plane (m, base frame)."""
        return self.origin[2]

    def targets(self, uv: ArrayLike) -> np.ndarray:
        """Letter coordinates ``uv (..., T, 2)`` -> Cartesian targets ``(..., T, 3)`` (m, base frame)."""
        a = as_array(uv, "uv", ndim=(2, 3))
        if a.shape[-1] != 2:
            raise ValueError(f"uv: expected shape (T, 2) or (N, T, 2), got {a.shape}")
        ox, oy, oz = self.origin
        out = np.empty(a.shape[:-1] + (3,))
        out[..., 0] = -a[..., 1] * self.scale + ox
        out[..., 1] = -a[..., 0] * self.scale + oy
        out[..., 2] = oz
        return out

    def letter_coordinates(self, p: ArrayLike) -> np.ndarray:
        """Base-frame points ``(..., 3)`` (m) -> letter coordinates ``(..., 2)`` (inverse of :meth:`targets`)."""
        a = as_array(p, "p", ndim=(1, 2, 3))
        if a.shape[-1] != 3:
            raise ValueError(f"p: expected points of shape (3,), (T, 3) or (N, T, 3), got {a.shape}")
        ox, oy, _ = self.origin
        uv = np.empty(a.shape[:-1] + (2,))
        uv[..., 0] = -(a[..., 1] - oy) / self.scale
        uv[..., 1] = -(a[..., 0] - ox) / self.scale
        return uv

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (what model and pairs files record)."""
        return {"name": self.name, "origin": list(self.origin), "scale": self.scale, "q0": list(self.q0)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WritingPlane:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(str(d["name"]), tuple(d["origin"]), float(d["scale"]), tuple(d["q0"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"writing plane: cannot read {dict(d)!r} ({exc})") from None


#: Seed configuration (s0 s1 e0 e1 w0 w1 w2, rad) whose tip orientation is held (Baxter, the paper's).
WRITING_Q0 = np.array([0.00230, -0.77274, 0.95529, 1.53091, -0.91924, 0.55914, -0.09664])
#: Letter origin in Baxter's base frame (m).
WRITING_ORIGIN = np.array([0.844, -0.357, 0.257])
#: Metres per letter unit (Baxter).
WRITING_SCALE = 0.03

#: Baxter's right arm, the paper's setting (docs/design.md §5).
BAXTER_PLANE = WritingPlane("baxter", (0.844, -0.357, 0.257), 0.03, tuple(WRITING_Q0.tolist()))

#: The Franka Panda: 55 cm in front of ``panda_link0``, 15 cm above it, the pen (the hand's
#: TCP) pointing down. ``q0`` is the IK solution at the origin with the hand's x-axis along the
#: base's x-axis (joints 1, 3, 5 at 0), 0.69 rad or more inside every joint limit over the
#: letter square (docs/design.md §5).
PANDA_PLANE = WritingPlane("panda", (0.55, 0.0, 0.15), 0.03, (0.0, 0.26905, 0.0, -2.22097, 0.0, 2.49003, 0.78540))


def writing_targets(uv: ArrayLike, plane: WritingPlane | None = None) -> np.ndarray:
    """Letter coordinates ``uv (..., T, 2)`` -> Cartesian targets ``(..., T, 3)`` (m) on ``plane``
    (default Baxter's, :data:`BAXTER_PLANE`)."""
    return (plane if plane is not None else BAXTER_PLANE).targets(uv)


def letter_coordinates(p: ArrayLike, plane: WritingPlane | None = None) -> np.ndarray:
    """Base-frame points ``(..., 3)`` -> letter coordinates ``(..., 2)`` on ``plane`` (default Baxter's)."""
    return (plane if plane is not None else BAXTER_PLANE).letter_coordinates(p)
