"""The serial-chain arm: kinematics, dynamics and inverse kinematics.

:class:`Arm` wraps the compiled model (``assocvae._core.robot.ArmModel``).
Every method accepts one configuration ``q`` of shape ``(n,)`` or a batch
``(N, n)`` and returns results with the same leading shape; batches run in
C++ without the GIL, split over ``threads`` threads (0 = all cores).

Conventions (all in the base-link frame, SI units, float64):

* ``fk(q) -> (p, R)``: tip position ``(3,)`` and rotation ``(3, 3)``.
* ``jacobian(q)``: ``(6, n)`` geometric Jacobian, linear rows first,
  ``[pdot; omega] = J(q) qdot``.
* ``position_jacobian_derivative(q)``: ``(3, n, n)``, entry ``[a, k, j]`` is
  ``d J_v[a, k] / d q_j``.
* ``mass_matrix(q)``: ``(n, n)`` joint-space inertia ``M(q)``.
* ``inverse_dynamics(q, qd, qdd, gravity=True)``:
  ``tau = M(q) qdd + C(q, qd) qd + g(q)``, gravity ``9.81 m/s^2`` along ``-z``.
* ``mass_times(q, u) = M(q) u`` and ``mass_times_derivative(q, u)`` which also
  gives ``d(M(q) u)/dq`` ``(n, n)``, exact (forward-mode dual numbers).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._core import robot as _robot
from .._settings import engine_settings
from .._validate import as_array, check_float, check_int
from .plane import BAXTER_PLANE, PANDA_PLANE, WritingPlane
from .urdf import Chain, read_chain

__all__ = [
    "Arm",
    "IKReport",
    "UnreachableTargetError",
    "MissingRobotDataError",
    "baxter_right_urdf",
    "panda_urdf",
    "PANDA_TIP_OFFSET",
]

_IK = _robot.IkOptions()  # the engine's IK defaults (metres, radians)


def baxter_right_urdf() -> Path:
    """Path of the Baxter right-arm URDF shipped with the package (39 mm pen tip)."""
    return Path(str(resources.files("assocvae.robot") / "data" / "baxter_right_arm.urdf"))


@functools.lru_cache(maxsize=1)
def _baxter_chain() -> Chain:
    return read_chain(baxter_right_urdf(), "base", "right_gripper")


#: The Panda's pen tip in the ``panda_hand`` frame (m): 103.4 mm along the hand's z-axis, the
#: point between the fingertips (the URDF's ``panda_hand_tcp``) where the pen is held.
PANDA_TIP_OFFSET = (0.0, 0.0, 0.1034)

_PANDA_FILE = "example-robot-data/robots/panda_description/urdf/panda.urdf"
_PANDA_HINT = (
    "the Franka Panda's URDF comes with the package example-robot-data, which is not installed: "
    "pip install 'assocvae[panda]' (from a checkout: pip install '.[panda]', or just pip install example-robot-data)"
)


class MissingRobotDataError(ImportError):
    """An arm's URDF comes with an optional package that is not installed (the message says which extra)."""


def panda_urdf() -> Path:
    """Path of the Franka Panda URDF installed by the package ``example-robot-data`` (extra ``panda``).

    Found from the package's own install record (its files under the cmeel
    prefix, ``share/example-robot-data/robots/panda_description/urdf/panda.urdf``);
    failing that, by ``example_robot_data.getModelPath`` of the loaders'
    package. Raises :class:`MissingRobotDataError` naming the extra when
    neither has it.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        for f in dist.files or ():
            if str(f).replace(os.sep, "/").endswith(_PANDA_FILE):
                path = Path(str(dist.locate_file(f)))
                if path.is_file():
                    return path
    try:
        import example_robot_data  # the loaders' module (imports Pinocchio): only when the record is absent
    except ImportError:
        raise MissingRobotDataError(_PANDA_HINT) from None
    sub = "panda_description/urdf/panda.urdf"
    try:
        path = Path(example_robot_data.getModelPath(sub)) / sub
    except OSError:
        raise MissingRobotDataError(_PANDA_HINT) from None
    if not path.is_file():
        raise MissingRobotDataError(f"{_PANDA_HINT} (not found at {path})")
    return path


@functools.lru_cache(maxsize=1)
def _panda_chain() -> tuple[Chain, str]:
    path = panda_urdf()
    return read_chain(path, "panda_link0", "panda_hand"), str(path)


def _axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) by ``angles`` (N,) about the unit ``axis`` (3,) (Rodrigues)."""
    a = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _rebuild_arm(
    chain: Chain,
    tip_offset: ArrayLike | None,
    source: str | None,
    name: str | None = None,
    plane: dict | None = None,
) -> Arm:
    wp = WritingPlane.from_dict(plane) if plane is not None else None
    return Arm(chain, tip_offset, source=source, name=name, writing_plane=wp)


class UnreachableTargetError(ValueError):
    """Raised by the IK with ``raise_on_failure=True`` when targets are not reached."""

    def __init__(self, report: IKReport) -> None:
        super().__init__(report.summary())
        self.report = report


@dataclass
class IKReport:
    """Per-point outcome of a path IK.

    Attributes are arrays over the path points: ``converged`` (bool),
    ``iterations`` (int), ``position_error_mm`` and ``orientation_error_deg``
    (the residual at the returned configuration).
    """

    converged: np.ndarray
    iterations: np.ndarray
    position_error_mm: np.ndarray
    orientation_error_deg: np.ndarray

    @property
    def ok(self) -> bool:
        """Whether every point was reached within tolerance."""
        return bool(np.all(self.converged))

    @property
    def failed(self) -> np.ndarray:
        """Indices of the points that were not reached."""
        return np.flatnonzero(~self.converged)

    @property
    def max_position_error_mm(self) -> float:
        """Largest position residual along the path (mm)."""
        return float(np.max(self.position_error_mm))

    def summary(self, limit: int = 5) -> str:
        """One line: all reached, or which points missed and by how far."""
        n = self.converged.size
        if self.ok:
            return f"all {n} targets reached (max position error {self.max_position_error_mm:.2e} mm)"
        bad = self.failed
        parts = [
            f"point {i} misses by {self.position_error_mm[i]:.3g} mm / {self.orientation_error_deg[i]:.3g} deg"
            for i in bad[:limit]
        ]
        more = f", ... ({bad.size - limit} more)" if bad.size > limit else ""
        return f"{bad.size} of {n} targets unreachable: " + "; ".join(parts) + more

    def __str__(self) -> str:
        return self.summary()


def _offset(tip_offset: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
    if tip_offset is None:
        return np.eye(3), np.zeros(3)
    a = as_array(tip_offset, "tip_offset", ndim=(1, 2))
    if a.shape == (3,):
        return np.eye(3), a.copy()
    if a.shape == (4, 4):
        R = a[:3, :3]
        if (
            not np.allclose(a[3], [0, 0, 0, 1])
            or not np.allclose(R @ R.T, np.eye(3), atol=1e-6)
            or np.linalg.det(R) <= 0
        ):
            raise ValueError("tip_offset: a (4, 4) offset must be a rigid transform (rotation + translation)")
        return R.copy(), a[:3, 3].copy()
    raise ValueError(f"tip_offset: expected shape (3,) or (4, 4), got {a.shape}")


class Arm:
    """A fixed-base serial chain of revolute joints (see the module docstring).

    ``name``: what files record the arm as (default the URDF's robot name);
    ``writing_plane``: where it writes letters (default the paper's, Baxter's
    :data:`~assocvae.robot.BAXTER_PLANE`). :meth:`baxter_right` and
    :meth:`panda` set both.
    """

    def __init__(
        self,
        chain: Chain,
        tip_offset: ArrayLike | None = None,
        *,
        source: str | None = None,
        name: str | None = None,
        writing_plane: WritingPlane | None = None,
    ) -> None:
        if not isinstance(chain, Chain):
            raise TypeError(f"chain: expected a robot.urdf.Chain, got {type(chain).__name__}")
        if name is not None and (not isinstance(name, str) or not name):
            raise TypeError(f"name: expected a non-empty str, got {name!r}")
        if writing_plane is not None and not isinstance(writing_plane, WritingPlane):
            raise TypeError(f"writing_plane: expected a robot.WritingPlane, got {type(writing_plane).__name__}")
        tR, tp = _offset(tip_offset)
        segs = chain.segments
        self._model = _robot.ArmModel(
            [s.name for s in segs],
            [bool(s.revolute) for s in segs],
            np.array([s.rotation for s in segs], dtype=float),
            np.array([s.translation for s in segs], dtype=float),
            np.array([s.axis for s in segs], dtype=float),
            np.array([s.lower for s in segs], dtype=float),
            np.array([s.upper for s in segs], dtype=float),
            np.array([s.mass for s in segs], dtype=float),
            np.array([s.com for s in segs], dtype=float),
            np.array([s.inertia for s in segs], dtype=float),
            chain.base_link,
            chain.tip_link,
            tR,
            tp,
        )
        self.chain = chain
        self.tip_rotation = tR
        self.tip_translation = tp
        self.source = source
        self.name: str = name or chain.robot_name or "arm"
        self.writing_plane: WritingPlane = writing_plane if writing_plane is not None else BAXTER_PLANE
        self._n = self._model.nq
        self._lower = np.asarray(self._model.lower)
        self._upper = np.asarray(self._model.upper)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        base_link: str,
        tip_link: str,
        tip_offset: ArrayLike | None = None,
        *,
        name: str | None = None,
        writing_plane: WritingPlane | None = None,
    ) -> Arm:
        """Arm from the chain ``base_link`` -> ``tip_link`` of a URDF file.

        ``tip_offset``: ``None``, a translation ``(3,)`` or a rigid transform
        ``(4, 4)`` of the tool point in the ``tip_link`` frame.
        """
        if not isinstance(base_link, str) or not isinstance(tip_link, str):
            raise TypeError("base_link and tip_link must be link names (str)")
        return cls(
            read_chain(path, base_link, tip_link), tip_offset, source=str(path), name=name, writing_plane=writing_plane
        )

    @classmethod
    def baxter_right(cls, tip_offset: ArrayLike | None = None) -> Arm:
        """The Baxter right arm as in the paper: ``base`` -> ``right_gripper``, 39 mm pen tip;
        name ``"baxter"``, writing plane :data:`~assocvae.robot.BAXTER_PLANE`."""
        return cls(
            _baxter_chain(), tip_offset, source=str(baxter_right_urdf()), name="baxter", writing_plane=BAXTER_PLANE
        )

    @classmethod
    def panda(cls, tip_offset: ArrayLike | None = PANDA_TIP_OFFSET) -> Arm:
        """The Franka Panda of ``example-robot-data`` (the optional extra ``panda``).

        The chain ``panda_link0`` -> ``panda_hand`` (7 revolute joints; the
        fingers, on prismatic joints, are lumped into the hand at their zero
        opening), the pen tip :data:`PANDA_TIP_OFFSET` = 103.4 mm along the
        hand's z-axis (the URDF's ``panda_hand_tcp``); name ``"panda"``,
        writing plane :data:`~assocvae.robot.PANDA_PLANE`. Raises
        :class:`MissingRobotDataError` when ``example-robot-data`` is not
        installed.
        """
        chain, source = _panda_chain()
        return cls(chain, tip_offset, source=source, name="panda", writing_plane=PANDA_PLANE)

    def __reduce__(
        self,
    ) -> tuple[Callable[..., Arm], tuple[Chain, np.ndarray, str | None, str, dict]]:
        # Rebuilt from the chain (plain arrays), e.g. for multiprocessing.
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.tip_rotation, self.tip_translation
        return (_rebuild_arm, (self.chain, T, self.source, self.name, self.writing_plane.to_dict()))

    def fingerprint(self) -> str:
        """A short hash of what the solvers use: every segment's kinematics, limits and
        inertia, the base and tip links and the tool offset -- not the file it came from,
        so caches built on the arm (motion pairs) survive moving or reinstalling the package."""
        h = hashlib.sha256()
        h.update(f"{self.chain.base_link}|{self.chain.tip_link}".encode())
        for s in self.chain.segments:
            h.update(f"|{s.name}|{bool(s.revolute)}|".encode())
            for v in (s.rotation, s.translation, s.axis, s.lower, s.upper, s.mass, s.com, s.inertia):
                h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes())
        for v in (self.tip_rotation, self.tip_translation):
            h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes())
        return h.hexdigest()[:16]

    # ------------------------------------------------------------------ properties
    @property
    def model(self) -> _robot.ArmModel:
        """The compiled ``ArmModel`` (for the C++ solvers built on the arm)."""
        return self._model

    @property
    def n_joints(self) -> int:
        """Number of (revolute) joints n."""
        return self._n

    @property
    def joint_names(self) -> list:
        """Joint names from base to tip."""
        return list(self._model.joint_names)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad; -inf for continuous joints)."""
        return self._lower.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad; +inf for continuous joints)."""
        return self._upper.copy()

    @property
    def base_link(self) -> str:
        """Name of the base link (the frame everything is expressed in)."""
        return self.chain.base_link

    @property
    def tip_link(self) -> str:
        """Name of the tip link (before ``tip_offset``)."""
        return self.chain.tip_link

    @property
    def moving_mass(self) -> float:
        """Total mass of the moving bodies (kg)."""
        return float(self._model.moving_mass)

    def __repr__(self) -> str:
        return (
            f"Arm({self.name!r}: {self.base_link!r} -> {self.tip_link!r}, {self._n} joints, {self.moving_mass:.3f} kg)"
        )

    # ------------------------------------------------------------------ helpers
    def _arr(self, x: ArrayLike, name: str) -> np.ndarray:
        # Fast path for float64 arrays (finiteness is checked in C++, which
        # raises ValueError naming the argument); anything else goes through
        # the full validation.
        if type(x) is np.ndarray and x.dtype == np.float64 and x.size and x.ndim in (1, 2):
            if np.max(np.abs(x)) <= 1e100:  # also false for NaN: then as_array names the problem
                return x
        return as_array(x, name, ndim=(1, 2))

    def _q(self, q: ArrayLike, name: str = "q") -> tuple[np.ndarray, bool]:
        a = self._arr(q, name)
        if a.shape[-1] != self._n:
            raise ValueError(f"{name}: expected shape ({self._n},) or (N, {self._n}), got {a.shape}")
        return a.reshape(-1, self._n), a.ndim == 1

    def _like(self, q: np.ndarray, x: ArrayLike, name: str) -> np.ndarray:
        a = self._arr(x, name)
        if a.shape[-1] != self._n or a.size != q.size:
            raise ValueError(f"{name}: expected the shape of q {q.shape}, got {a.shape}")
        return a.reshape(-1, self._n)

    @staticmethod
    def _threads(threads: object) -> int:
        if type(threads) is int and threads >= 0:
            return threads
        return check_int(threads, "threads", min_value=0)

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: ArrayLike, threads: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose: ``(p (..., 3), R (..., 3, 3))`` for ``q (..., n)``."""
        qb, single = self._q(q)
        p, R = self._model.fk(qb, self._threads(threads))
        return (p[0], R[0]) if single else (p, R)

    def position(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Tip position ``(..., 3)``."""
        return self.fk(q, threads)[0]

    def link_positions(self, q: ArrayLike) -> np.ndarray:
        """Origins of every link frame of the chain and the tool point: ``(..., S + 2, 3)``.

        Row 0 is the base origin, rows 1..S the origins of the child frames of
        the chain's ``S`` segments (fixed ones included) from base to tip, row
        ``S + 1`` the tool point (``tip_offset`` applied), which equals
        :meth:`position`. Joined in order they draw the arm as a stick figure.
        Computed in numpy, batched over the leading axis (for drawing; the
        solvers use the compiled kinematics).
        """
        qb, single = self._q(q)
        n = qb.shape[0]
        R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        p = np.zeros((n, 3))
        out = [p]
        j = 0
        for seg in self.chain.segments:
            p = p + R @ np.asarray(seg.translation, dtype=float)
            R = R @ np.asarray(seg.rotation, dtype=float)
            if seg.revolute:
                R = R @ _axis_rotations(np.asarray(seg.axis, dtype=float), qb[:, j])
                j += 1
            out.append(p)
        out.append(p + R @ self.tip_translation)
        pts = np.stack(out, axis=1)
        return pts[0] if single else pts

    def jacobian(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Geometric Jacobian ``(..., 6, n)``: linear rows, then angular (base frame)."""
        qb, single = self._q(q)
        J = self._model.jacobian(qb, self._threads(threads))
        return J[0] if single else J

    def position_jacobian(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Position Jacobian ``dp/dq`` ``(..., 3, n)``."""
        return self.jacobian(q, threads)[..., :3, :]

    def position_jacobian_derivative(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """``dJ[..., a, k, j] = d J_v[a, k] / d q_j`` ``(..., 3, n, n)`` (exact)."""
        qb, single = self._q(q)
        D = self._model.position_jacobian_derivative(qb, self._threads(threads))
        return D[0] if single else D

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Joint-space inertia ``M(q)`` ``(..., n, n)``."""
        qb, single = self._q(q)
        M = self._model.mass_matrix(qb, self._threads(threads))
        return M[0] if single else M

    def _dynamics_args(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity: bool, threads: int
    ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, bool, int], bool]:
        """Checked ``(q, qd, qdd, gravity, threads)`` for the inverse-dynamics calls, and ``single``."""
        qb, single = self._q(q)
        if not isinstance(gravity, (bool, np.bool_)):
            raise TypeError(f"gravity: expected a bool, got {type(gravity).__name__}")
        args = (qb, self._like(qb, qd, "qd"), self._like(qb, qdd, "qdd"), bool(gravity), self._threads(threads))
        return args, single

    def inverse_dynamics(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity: bool = True, threads: int = 0
    ) -> np.ndarray:
        """``tau = M(q) qdd + C(q, qd) qd + g(q)`` ``(..., n)`` (Newton-Euler)."""
        args, single = self._dynamics_args(q, qd, qdd, gravity, threads)
        tau = self._model.inverse_dynamics(*args)
        return tau[0] if single else tau

    def inverse_dynamics_derivatives(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity: bool = True, threads: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau, dtau/dq, dtau/dqd)``; ``dtau/dqdd`` is ``M(q)``. Exact (dual numbers)."""
        args, single = self._dynamics_args(q, qd, qdd, gravity, threads)
        out = self._model.inverse_dynamics_derivatives(*args)
        return tuple(o[0] for o in out) if single else out

    def gravity_torque(self, q: ArrayLike, threads: int = 0) -> np.ndarray:
        """Static holding torque ``g(q)`` ``(..., n)``."""
        qb, single = self._q(q)
        z = np.zeros_like(qb)
        tau = self._model.inverse_dynamics(qb, z, z, True, self._threads(threads))
        return tau[0] if single else tau

    def mass_times(self, q: ArrayLike, u: ArrayLike, threads: int = 0) -> np.ndarray:
        """``M(q) u`` ``(..., n)`` in one O(n) pass (no gravity, no velocity)."""
        qb, single = self._q(q)
        out = self._model.mass_times(qb, self._like(qb, u, "u"), self._threads(threads))
        return out[0] if single else out

    def mass_times_derivative(self, q: ArrayLike, u: ArrayLike, threads: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(M(q) u (..., n), d(M(q) u)/dq (..., n, n))``, exact (analytic, O(n^2)).

        ``d(M(q) u)/dq`` equals ``d RNEA(q, 0, u)/dq`` with gravity off; it is
        what the torque-effort cost ``||M(q) u||^2`` needs.
        """
        qb, single = self._q(q)
        Mu, D = self._model.mass_times_derivative(qb, self._like(qb, u, "u"), self._threads(threads))
        return (Mu[0], D[0]) if single else (Mu, D)

    def effort_terms(self, q: ArrayLike, u: ArrayLike, threads: int = 0) -> tuple[np.ndarray, ...]:
        """Tip position, Jacobian, ``M(q)``, ``M(q) u`` and ``d(M(q) u)/dq`` in one pass.

        Returns ``(p (..., 3), J (..., 6, n), M (..., n, n), Mu (..., n),
        dMu (..., n, n))``: the terms of a tracking + torque-effort cost.
        """
        qb, single = self._q(q)
        out = self._model.effort_terms(qb, self._like(qb, u, "u"), self._threads(threads))
        return tuple(o[0] for o in out) if single else out

    # ------------------------------------------------------------------ limits
    def within_limits(self, q: ArrayLike, tol: float = 0.0) -> bool | np.ndarray:
        """Whether each configuration lies within the joint limits (+- ``tol``)."""
        qb, single = self._q(q)
        tol = check_float(tol, "tol", min_value=0.0)
        ok = np.all((qb >= self._lower - tol) & (qb <= self._upper + tol), axis=1)
        return bool(ok[0]) if single else ok

    def clip(self, q: ArrayLike) -> np.ndarray:
        """``q`` clipped into the joint limits."""
        qb, single = self._q(q)
        out = np.clip(qb, self._lower, self._upper)
        return out[0] if single else out

    def random_configurations(self, n: int, seed: int = 0, margin: float = 0.0) -> np.ndarray:
        """``n`` configurations uniform within the limits shrunk by ``margin`` (rad)
        (continuous joints: uniform in [-pi, pi])."""
        n = check_int(n, "n", min_value=1, max_value=100_000_000)
        seed = check_int(seed, "seed", min_value=0)
        margin = check_float(margin, "margin", min_value=0.0)
        lo = np.where(np.isfinite(self._lower), self._lower + margin, -math.pi)
        hi = np.where(np.isfinite(self._upper), self._upper - margin, math.pi)
        if np.any(lo > hi):
            raise ValueError("margin: larger than half a joint range")
        return np.random.default_rng(seed).uniform(lo, hi, size=(n, self._n))

    # ------------------------------------------------------------------ inverse kinematics
    def _ik_options(
        self,
        max_iterations: int,
        position_tolerance_mm: float,
        orientation_tolerance_deg: float,
        orientation_weight: float,
        damping: float,
        max_step: float,
    ) -> _robot.IkOptions:
        # The engine's IkOptions hold metres and radians; the tolerances here
        # are given in mm and degrees (converted, so their names carry the unit).
        tol_mm = check_float(position_tolerance_mm, "position_tolerance_mm", min_value=0.0, strict_min=True)
        tol_deg = check_float(orientation_tolerance_deg, "orientation_tolerance_deg", min_value=0.0, strict_min=True)
        return engine_settings(
            _core.robot.IkOptions,
            max_iterations=max_iterations,
            position_tolerance=tol_mm * 1e-3,
            orientation_tolerance=math.radians(tol_deg),
            orientation_weight=orientation_weight,
            damping=damping,
            max_step=max_step,
        )

    def _orientation(self, orientation: ArrayLike | None) -> np.ndarray | None:
        if orientation is None:
            return None
        R = as_array(orientation, "orientation", shape=(3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
            raise ValueError("orientation: expected a rotation matrix (orthonormal, det +1)")
        return R

    def ik_paths(
        self,
        targets: ArrayLike,
        orientation: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        *,
        max_iterations: int = _IK.max_iterations,
        position_tolerance_mm: float = 1e-4,
        orientation_tolerance_deg: float = 1e-4,
        orientation_weight: float = _IK.orientation_weight,
        damping: float = _IK.damping,
        max_step: float = _IK.max_step,
        threads: int = 0,
        progress: bool = True,
        chunk: int = 256,
    ) -> tuple[np.ndarray, list[IKReport]]:
        """Path IK for many paths: ``targets (N, T, 3)`` -> ``(q (N, T, n), [IKReport] * N)``.

        Each path starts from ``q_seed`` (``(n,)`` or ``(N, n)``; default the
        middle of the joint ranges) and every point is seeded with the
        solution of the previous one. ``orientation (3, 3)`` holds the tip
        orientation along the path (``None``: position only).
        """
        P = as_array(targets, "targets", ndim=3)
        if P.shape[2] != 3:
            raise ValueError(f"targets: expected shape (N, T, 3), got {P.shape}")
        N = P.shape[0]
        R = self._orientation(orientation)
        if q_seed is None:
            seed = np.clip(
                0.5 * (np.nan_to_num(self._lower, neginf=0.0) + np.nan_to_num(self._upper, posinf=0.0)),
                self._lower,
                self._upper,
            )[None]
        else:
            seed = as_array(q_seed, "q_seed", ndim=(1, 2))
            if seed.shape[-1] != self._n or (seed.ndim == 2 and seed.shape[0] not in (1, N)):
                raise ValueError(
                    f"q_seed: expected shape ({self._n},), (1, {self._n}) or ({N}, {self._n}), got {seed.shape}"
                )
            seed = seed.reshape(-1, self._n)
        opts = self._ik_options(
            max_iterations,
            position_tolerance_mm,
            orientation_tolerance_deg,
            orientation_weight,
            damping,
            max_step,
        )
        threads = self._threads(threads)
        chunk = check_int(chunk, "chunk", min_value=1)
        qs = np.empty((N, P.shape[1], self._n))
        conv = np.empty(P.shape[:2], dtype=bool)
        its = np.empty(P.shape[:2], dtype=np.int32)
        perr = np.empty(P.shape[:2])
        rerr = np.empty(P.shape[:2])
        bar = None
        if progress and N > chunk:
            from tqdm.auto import tqdm

            bar = tqdm(total=N, desc="IK", unit="path")
        for b in range(0, N, chunk):
            e = min(N, b + chunk)
            s = seed if seed.shape[0] == 1 else seed[b:e]
            out = self._model.ik_paths(P[b:e], R, s, opts, threads)
            qs[b:e], conv[b:e], its[b:e], perr[b:e], rerr[b:e] = out
            if bar is not None:
                bar.update(e - b)
        if bar is not None:
            bar.close()
        reports = [IKReport(conv[i], its[i], perr[i] * 1e3, np.degrees(rerr[i])) for i in range(N)]
        return qs, reports

    def ik_path(
        self,
        targets: ArrayLike,
        orientation: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        *,
        raise_on_failure: bool = False,
        **kwargs: Any,
    ) -> tuple[np.ndarray, IKReport]:
        """Path IK along ``targets (T, 3)`` -> ``(q (T, n), IKReport)``.

        See :meth:`ik_paths` for the options. ``raise_on_failure=True`` raises
        :class:`UnreachableTargetError` (a ``ValueError`` naming the points
        and their distance in mm) instead of returning a failed report.
        """
        P = as_array(targets, "targets", ndim=2)
        if P.shape[1] != 3:
            raise ValueError(f"targets: expected shape (T, 3), got {P.shape}")
        if q_seed is not None:
            q_seed = as_array(q_seed, "q_seed", shape=(self._n,))
        kwargs.setdefault("progress", False)
        q, reports = self.ik_paths(P[None], orientation, q_seed, **kwargs)
        if raise_on_failure and not reports[0].ok:
            raise UnreachableTargetError(reports[0])
        return q[0], reports[0]

    def ik(
        self,
        target: ArrayLike,
        orientation: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        *,
        raise_on_failure: bool = False,
        **kwargs: Any,
    ) -> tuple[np.ndarray, IKReport]:
        """Single-target IK: ``target (3,)`` -> ``(q (n,), IKReport)`` (one point)."""
        p = as_array(target, "target", shape=(3,))
        q, rep = self.ik_path(p[None], orientation, q_seed, raise_on_failure=raise_on_failure, **kwargs)
        return q[0], rep
