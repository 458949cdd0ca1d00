"""Executing a planned joint motion on the MuJoCo arm: feed-forward torques + joint PD, ink from contact.

The plan is a joint trajectory ``q (T, n)`` sampled every ``dt`` seconds (the
package's motions: ``T = 100`` steps of 10 ms). :func:`reference_trajectory`
interpolates it at the simulation rate (1 kHz) by a clamped cubic spline
through every sample, starting at rest (as the iLQR motions do), so
``q``, ``qd`` and ``qdd`` are continuous. The controller applies at every
step

    tau = ID(q_r, qd_r, qdd_r) + b qd_r + M(q_r) (w^2 (q_r - q) + 2 z w (qd_r - qd))

with ``ID`` the Newton-Euler inverse dynamics of :class:`~assocvae.robot.Arm`
(:meth:`~assocvae.robot.Arm.inverse_dynamics`: the continuous-time version of
the iLQR's torques ``M(q) u + C qd + g``), ``b`` the URDF's joint damping and
the PD gains scaled by the joint-space inertia of the reference, so that each
joint's error decays like a critically damped (``z = 1``) second-order
system of natural frequency ``w`` whatever its inertia. The torques are
clamped to the URDF's effort limits by the motors (as a real arm's drives
would); :class:`Execution` reports the commanded peaks against the limits.

Before the motion the arm holds the first sample for ``settle`` seconds, so
the pen, pressed ``SceneSpec.press_depth`` into the paper, comes to rest.
While the pen-tip sphere touches the table (is within ``SceneSpec.ink_gap``
of it, measured by ``mj_geomDistance``: MuJoCo's soft contact lets a pen that
rests on the paper hover there by microns from one step to the next) the
nearest point of the paper is inked.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, check_float
from ..robot.arm import Arm
from ..robot.plane import BAXTER_PLANE, WritingPlane
from . import _mujoco
from .model import JointLimits, SceneSpec, urdf_joint_limits, writing_scene_xml

__all__ = [
    "Controller",
    "Execution",
    "WritingSimulator",
    "reference_trajectory",
    "ink_strokes",
    "render_ink",
]


def _spline_slopes(y: np.ndarray, h: float) -> np.ndarray:
    """Slopes ``(T, n)`` of the C2 cubic spline through ``y (T, n)`` (spacing ``h``).

    Clamped at the start (zero slope: the arm starts at rest, as the iLQR
    motions do), natural at the end (zero second derivative: a plan may end
    moving, and forcing it to stop within one sample would ask for a torque
    spike the plan never asked for).
    """
    T = y.shape[0]
    s = np.zeros_like(y)
    m = T - 1  # unknowns s_1 .. s_{T-1}
    A = np.zeros((m, m))
    rhs = np.zeros((m,) + y.shape[1:])
    for r in range(m - 1):  # interior knot i = r + 1: s_{i-1} + 4 s_i + s_{i+1} = 3 (y_{i+1} - y_{i-1}) / h
        i = r + 1
        A[r, r] = 4.0
        if r > 0:
            A[r, r - 1] = 1.0
        A[r, r + 1] = 1.0
        rhs[r] = 3.0 * (y[i + 1] - y[i - 1]) / h
    # natural end: s_{T-2} + 2 s_{T-1} = 3 (y_{T-1} - y_{T-2}) / h
    A[m - 1, m - 1] = 2.0
    if m > 1:
        A[m - 1, m - 2] = 1.0
    rhs[m - 1] = 3.0 * (y[-1] - y[-2]) / h
    s[1:] = np.linalg.solve(A, rhs)
    return s


def reference_trajectory(
    q: ArrayLike, dt: float, rate: float = 1000.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint plan ``q (T, n)`` every ``dt`` s -> ``(t, q, qd, qdd)`` at ``rate`` Hz.

    A cubic spline: it passes through every sample, is twice continuously
    differentiable, starts at rest and ends with zero acceleration. ``t`` runs from 0
    to ``(T - 1) dt`` inclusive.
    """
    qp = as_array(q, "q", ndim=2)
    if qp.shape[0] < 2:
        raise ValueError(f"q: a plan needs at least 2 samples, got shape {qp.shape}")
    dt = check_float(dt, "dt", min_value=0.0, strict_min=True)
    rate = check_float(rate, "rate", min_value=1.0)
    T = qp.shape[0]
    s = _spline_slopes(qp, dt)
    duration = (T - 1) * dt
    n_steps = int(round(duration * rate))
    t = np.arange(n_steps + 1) / rate
    i = np.minimum((t / dt).astype(int), T - 2)
    u = (t - i * dt) / dt
    u = u[:, None]
    y0, y1, s0, s1 = qp[i], qp[i + 1], s[i] * dt, s[i + 1] * dt
    u2, u3 = u * u, u * u * u
    pos = (2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * s0 + (-2 * u3 + 3 * u2) * y1 + (u3 - u2) * s1
    vel = ((6 * u2 - 6 * u) * y0 + (3 * u2 - 4 * u + 1) * s0 + (-6 * u2 + 6 * u) * y1 + (3 * u2 - 2 * u) * s1) / dt
    acc = ((12 * u - 6) * y0 + (6 * u - 4) * s0 + (-12 * u + 6) * y1 + (6 * u - 2) * s1) / (dt * dt)
    return t, pos, vel, acc


@dataclass(frozen=True)
class Controller:
    """Joint PD feedback around the feed-forward torque (see the module docstring).

    ``frequency``: natural frequency of the error dynamics (Hz); ``damping_ratio``;
    ``settle``: seconds holding the first sample before the motion starts;
    ``rate``: control and simulation rate (Hz, the MuJoCo time step is ``1 / rate``).
    ``feedforward=False`` leaves out the inverse-dynamics term (PD and gravity only).
    """

    frequency: float = 20.0
    damping_ratio: float = 1.0
    settle: float = 0.2
    rate: float = 1000.0
    feedforward: bool = True

    def __post_init__(self) -> None:
        check_float(self.frequency, "frequency", min_value=0.0)
        check_float(self.damping_ratio, "damping_ratio", min_value=0.0)
        check_float(self.settle, "settle", min_value=0.0, max_value=60.0)
        check_float(self.rate, "rate", min_value=50.0, max_value=100_000.0)
        if self.frequency * 2 * math.pi / self.rate > 0.5:
            raise ValueError(f"frequency: {self.frequency} Hz is too high for a {self.rate} Hz control loop")


@dataclass
class Execution:
    """What happened when the arm executed a plan (all arrays over the simulation steps).

    ``t (K,)`` s from the motion's start (negative: the settling phase),
    ``q_ref``/``q``/``qd_ref``/``qd (K, n)``, ``tau (K, n)`` the commanded torques
    (before the motors' clamp), ``tau_ff`` their feed-forward part,
    ``pen_ref``/``pen (K, 3)`` the tool point of the reference and of the
    arm (base frame, m), ``touching (K,)`` whether the pen tip touched the
    table, ``ink (K, 3)`` the contact point (NaN while not touching),
    ``force (K,)`` the normal contact force (N), ``link_contact (K,)``
    whether any arm link touched the table. ``plan_q``/``plan_path`` are
    the plan's samples and their FK. ``wall_s``: seconds the simulation took.
    """

    t: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    pen_ref: np.ndarray
    pen: np.ndarray
    touching: np.ndarray
    ink: np.ndarray
    force: np.ndarray
    link_contact: np.ndarray
    plan_q: np.ndarray
    plan_path: np.ndarray
    dt: float
    limits: JointLimits
    joint_names: list
    wall_s: float
    spec: SceneSpec = field(default_factory=SceneSpec)
    controller: Controller = field(default_factory=Controller)

    @property
    def motion(self) -> np.ndarray:
        """Mask of the steps of the motion itself (``t >= 0``), settling excluded."""
        return self.t >= -1e-12

    @property
    def simulated_seconds(self) -> float:
        """Simulated time (settling included)."""
        return float(self.t[-1] - self.t[0])

    def joint_error(self) -> np.ndarray:
        """``q - q_ref (K_motion, n)`` over the motion (rad)."""
        m = self.motion
        return self.q[m] - self.q_ref[m]

    def pen_error_mm(self, plane: bool = False) -> np.ndarray:
        """Distance (mm) of the executed tool point from the reference's over the motion.

        ``plane=True``: in the writing plane only (x, y), the ink's error; the
        height is held by the table, ``press_depth`` above the plan.
        """
        m = self.motion
        d = self.pen[m] - self.pen_ref[m]
        if plane:
            d = d[:, :2]
        return 1000.0 * np.linalg.norm(d, axis=1)

    def ink_points(self) -> np.ndarray:
        """Inked contact points ``(k, 3)`` during the motion (m, base frame), in time order."""
        m = self.motion & self.touching
        return self.ink[m]

    def metrics(self) -> dict:
        """Tracking errors, torques against the limits, contact and speed, as plain numbers."""
        je = self.joint_error()
        pe, pp = self.pen_error_mm(), self.pen_error_mm(plane=True)
        m = self.motion
        eff = self.limits.effort
        peak = np.abs(self.tau[m]).max(axis=0)
        peak_ff = np.abs(self.tau_ff[m]).max(axis=0)
        clamp = np.isfinite(eff)[None] & (np.abs(self.tau[m]) > eff[None])
        vel = np.abs(self.qd[m]).max(axis=0)
        touch = self.touching[m]
        # longest run without contact during the motion (s)
        gaps, run = [0], 0
        for on in touch:
            run = 0 if on else run + 1
            gaps.append(run)
        return {
            "joint_error_rms_rad": np.sqrt((je**2).mean(axis=0)).tolist(),
            "joint_error_max_rad": np.abs(je).max(axis=0).tolist(),
            "pen_error_mean_mm": float(pe.mean()),
            "pen_error_max_mm": float(pe.max()),
            "pen_error_plane_mean_mm": float(pp.mean()),
            "pen_error_plane_max_mm": float(pp.max()),
            "peak_torque_nm": peak.tolist(),
            "peak_feedforward_torque_nm": peak_ff.tolist(),
            "effort_limit_nm": eff.tolist(),
            "peak_torque_over_limit": (peak / eff).tolist(),
            "clamped_steps": int(clamp.any(axis=1).sum()),
            "peak_velocity_rad_s": vel.tolist(),
            "velocity_limit_rad_s": self.limits.velocity.tolist(),
            "contact_fraction": float(touch.mean()) if touch.size else 0.0,
            "longest_gap_s": float(max(gaps)) / self.controller.rate,
            "mean_pen_force_n": float(self.force[m][touch].mean()) if touch.any() else 0.0,
            "link_table_contact_steps": int(self.link_contact.sum()),
            "simulated_s": self.simulated_seconds,
            "wall_s": self.wall_s,
            "real_time_factor": self.simulated_seconds / max(self.wall_s, 1e-9),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write the arrays and settings as a ``.npz`` bundle (kind ``simulation``), atomically."""
        from .._io import save_bundle

        arrays = {
            k: getattr(self, k)
            for k in (
                "t",
                "q_ref",
                "qd_ref",
                "q",
                "qd",
                "tau",
                "tau_ff",
                "pen_ref",
                "pen",
                "touching",
                "ink",
                "force",
                "link_contact",
                "plan_q",
                "plan_path",
            )
        }
        meta = {
            "dt": self.dt,
            "joint_names": list(self.joint_names),
            "spec": asdict(self.spec),
            "controller": asdict(self.controller),
            "metrics": self.metrics(),
        }
        return save_bundle(path, arrays, kind="simulation", version=1, meta=meta)


class WritingSimulator:
    """The arm of :func:`~assocvae.sim.model.writing_scene_xml` in MuJoCo, executing joint plans.

    ``arm`` defaults to Baxter's right arm with the pen; ``spec`` places the
    table (:class:`~assocvae.sim.model.SceneSpec`), ``controller`` sets the
    gains (:class:`Controller`). The MuJoCo time step is ``1 / controller.rate``.
    """

    def __init__(self, arm: Arm | None = None, spec: SceneSpec | None = None, controller: Controller | None = None):
        mj = _mujoco.require()
        self.arm = arm if arm is not None else Arm.baxter_right()
        self.controller = controller if controller is not None else Controller()
        spec = spec if spec is not None else SceneSpec.for_arm(self.arm)
        if spec.letter_plane != self.arm.writing_plane:
            raise ValueError(
                f"spec: its letter plane {spec.letter_plane.name!r} is not the arm's writing plane "
                f"{self.arm.writing_plane.name!r} (use SceneSpec.for_arm(arm, ...))"
            )
        if abs(spec.timestep - 1.0 / self.controller.rate) > 1e-12:
            from dataclasses import replace

            spec = replace(spec, timestep=1.0 / self.controller.rate)
        self.spec = spec
        self.limits = urdf_joint_limits(self.arm)
        self.xml = writing_scene_xml(self.arm, spec)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self._mj = mj
        n = self.arm.n_joints
        if self.model.nv != n or self.model.nu != n:
            raise RuntimeError(f"the MuJoCo model has {self.model.nv} dofs and {self.model.nu} motors, expected {n}")
        self.site = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_SITE, "pen_tip")
        self.tip_geom = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, "pen_tip")
        self.table_geom = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, "table")
        self.damping = self.limits.damping if spec.damping else np.zeros(n)

    # ------------------------------------------------------------------ checks against Arm
    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """MuJoCo's joint-space inertia ``(n, n)`` at ``q``."""
        mj, m, d = self._mj, self.model, self.data
        d.qpos[:] = as_array(q, "q", shape=(self.arm.n_joints,))
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, M)
        return M

    def tool_pose(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's pen-tip site ``(p (3,), R (3, 3))`` at ``q``."""
        mj, m, d = self._mj, self.model, self.data
        d.qpos[:] = as_array(q, "q", shape=(self.arm.n_joints,))
        mj.mj_kinematics(m, d)
        return d.site_xpos[self.site].copy(), d.site_xmat[self.site].reshape(3, 3).copy()

    def free_acceleration(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """MuJoCo's joint acceleration ``(n,)`` under joint torques ``tau``, without the joint damping.

        What :class:`Arm`'s dynamics predict is ``M(q)^-1 (tau - ID(q, qd, 0))``;
        contacts and joint limits act if the state touches them.
        """
        mj, m, d = self._mj, self.model, self.data
        n = self.arm.n_joints
        q = as_array(q, "q", shape=(n,))
        qd = as_array(qd, "qd", shape=(n,))
        M = self.mass_matrix(q)
        d.qvel[:] = qd
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = as_array(tau, "tau", shape=(n,))
        mj.mj_forward(m, d)
        acc = d.qacc.copy() + np.linalg.solve(M, self.damping * qd)  # the URDF damping taken out again
        d.qfrc_applied[:] = 0.0
        return acc

    # ------------------------------------------------------------------ execution
    def execute(self, q_plan: ArrayLike, dt: float = 0.01) -> Execution:
        """Execute the joint plan ``q_plan (T, n)`` (samples every ``dt`` s); see the module docstring."""
        mj, m, d = self._mj, self.model, self.data
        arm, ctl = self.arm, self.controller
        n = arm.n_joints
        qp = as_array(q_plan, "q_plan", ndim=2)
        if qp.shape[1] != n:
            raise ValueError(f"q_plan: expected shape (T, {n}) for {n} joints, got {qp.shape}")
        if not np.all(arm.within_limits(qp, tol=1e-6)):
            bad = np.flatnonzero(~arm.within_limits(qp, tol=1e-6))
            raise ValueError(f"q_plan: samples {bad[:5].tolist()} lie outside the joint limits")
        t_m, qr, qdr, qddr = reference_trajectory(qp, dt, ctl.rate)
        n_settle = int(round(ctl.settle * ctl.rate))
        t = np.concatenate([(np.arange(-n_settle, 0)) / ctl.rate, t_m])
        q_ref = np.concatenate([np.repeat(qr[:1], n_settle, axis=0), qr])
        qd_ref = np.concatenate([np.zeros((n_settle, n)), qdr])
        qdd_ref = np.concatenate([np.zeros((n_settle, n)), qddr])
        K = t.size
        if ctl.feedforward:
            tau_ff = np.asarray(arm.inverse_dynamics(q_ref, qd_ref, qdd_ref)) + self.damping * qd_ref
        else:
            tau_ff = np.asarray(arm.gravity_torque(q_ref))
        M_ref = np.asarray(arm.mass_matrix(q_ref))
        w = 2.0 * math.pi * ctl.frequency
        kp, kd = w * w, 2.0 * ctl.damping_ratio * w
        pen_ref = np.asarray(arm.position(q_ref))

        mj.mj_resetData(m, d)
        d.qpos[:] = q_ref[0]
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        q = np.empty((K, n))
        qd = np.empty((K, n))
        tau = np.empty((K, n))
        pen = np.empty((K, 3))
        touching = np.zeros(K, dtype=bool)
        ink = np.full((K, 3), np.nan)
        force = np.zeros(K)
        link_contact = np.zeros(K, dtype=bool)
        f6 = np.zeros(6)
        fromto = np.zeros(6)
        tip, table = self.tip_geom, self.table_geom
        ink_gap = self.spec.ink_gap
        start = time.perf_counter()
        for k in range(K):
            # mj_step1: kinematics and contacts of the state at t[k]; record, command, then mj_step2 integrates
            mj.mj_step1(m, d)
            q[k] = d.qpos
            qd[k] = d.qvel
            pen[k] = d.site_xpos[self.site]
            gap = mj.mj_geomDistance(m, d, tip, table, 0.01, fromto)
            if gap <= ink_gap:
                touching[k] = True
                ink[k] = fromto[3:]  # the nearest point of the paper
            for c in range(d.ncon):
                con = d.contact[c]
                g1, g2 = int(con.geom1), int(con.geom2)
                if table not in (g1, g2):
                    continue
                if tip in (g1, g2):
                    mj.mj_contactForce(m, d, c, f6)
                    force[k] += f6[0]
                else:
                    link_contact[k] = True
            tau[k] = tau_ff[k] + M_ref[k] @ (kp * (q_ref[k] - q[k]) + kd * (qd_ref[k] - qd[k]))
            d.ctrl[:] = tau[k]
            mj.mj_step2(m, d)
        wall = time.perf_counter() - start
        return Execution(
            t=t,
            q_ref=q_ref,
            qd_ref=qd_ref,
            q=q,
            qd=qd,
            tau=tau,
            tau_ff=tau_ff,
            pen_ref=pen_ref,
            pen=pen,
            touching=touching,
            ink=ink,
            force=force,
            link_contact=link_contact,
            plan_q=qp.copy(),
            plan_path=np.asarray(arm.position(qp)),
            dt=float(dt),
            limits=self.limits,
            joint_names=arm.joint_names,
            wall_s=wall,
            spec=self.spec,
            controller=ctl,
        )


# ---------------------------------------------------------------------- ink -> image
def _letter_coords(p: np.ndarray, plane: WritingPlane | None = None) -> np.ndarray:
    """Base-frame points (..., 3) -> letter coordinates (..., 2) on ``plane`` (default Baxter's;
    the inverse of ``writing_targets``)."""
    return (plane if plane is not None else BAXTER_PLANE).letter_coordinates(np.asarray(p, dtype=float))


def ink_strokes(execution: Execution, min_points: int = 2) -> list:
    """The ink as strokes: runs of consecutive touching steps during the motion, each ``(k, 3)`` (m)."""
    m = execution.motion & execution.touching
    idx = np.flatnonzero(m)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    runs = np.split(idx, breaks)
    return [execution.ink[r] for r in runs if r.size >= min_points]


def _resample(stroke: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(stroke, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(stroke[:1], n, axis=0)
    grid = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(grid, s, stroke[:, j]) for j in range(stroke.shape[1])], axis=1)


def render_ink(strokes: list, n_points: int = 100, plane: WritingPlane | None = None) -> np.ndarray:
    """Ink strokes (list of ``(k, 3)`` in metres) -> a 28x28 image (784,) with the training renderer.

    As the training images are made (docs/design.md §2-§3): in letter
    coordinates, resampled to ``n_points`` points equally spaced in arc
    length (shared among the strokes by their length), centred on their mean
    and scaled into [-1.5, 1.5], drawn by :func:`assocvae.data.render` (each
    stroke its own polyline: no line across a pen lift). No ink: a blank image.
    """
    from ..data import render

    strokes = [np.asarray(s, dtype=float) for s in strokes if len(s) >= 2]
    if not strokes:
        return np.zeros(784, dtype=np.float32)
    uv = [_letter_coords(s, plane) for s in strokes]
    lengths = np.array([np.linalg.norm(np.diff(s, axis=0), axis=1).sum() for s in uv])
    total = lengths.sum()
    share = lengths / total if total > 0 else np.full(len(uv), 1.0 / len(uv))
    counts = np.maximum(2, np.round(share * n_points).astype(int))
    pts = [_resample(s, int(c)) for s, c in zip(uv, counts)]
    allp = np.concatenate(pts)
    centre = allp.mean(axis=0)
    r = np.abs(allp - centre).max()
    scale = 1.5 / r if r > 0 else 1.0
    return np.asarray(render([[(p - centre) * scale for p in pts]]), dtype=np.float32).reshape(-1)
