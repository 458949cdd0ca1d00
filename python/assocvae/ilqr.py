"""iLQR for the letter-writing motions (docs/design.md §6), C++ core.

The arm follows the letter's Cartesian targets ``r_t`` (``T = 100`` points)
with state ``x = (q, qd)``, control ``u = qdd``, semi-implicit Euler steps of
``dt = 0.01`` s from rest at the first IK solution, and the cost

    sum_t ||s W (p(q_t) - r_t)||^2 + R ||M(q_t) u_t||^2  (+ joint-limit guard)

with ``W = diag(10, 10, 50)`` (z, the out-of-plane axis, weighted most),
``R = 0.01`` and ``M(q)`` the joint-space inertia, so the second term is the
torque effort of the motion. Gradients are exact (including ``d(M(q)u)/dq``),
Hessians Gauss-Newton.

Units. ``s`` (:attr:`WritingCost.position_scale`) says in which unit the
tracking residual is measured. In metres (``s = 1``) the paper's weights let
the torque term win: the solved letters miss their targets by several
millimetres (about 4.5 mm on average, 11 mm at worst on a test letter). The
default measures it in millimetres (``s = 1000``), which keeps the tracking
error of UniPen letters at hundredths of a millimetre on average and a
fraction of a millimetre at worst, while the torque effort still falls to a
fraction of that of the IK initialisation. Letter units (``s = 1 / 0.03``,
:data:`LETTER_UNITS`) or centimetres (``s = 100``) trade more tracking for
torque; letter units break the 3 mm worst-case bound on some letters.
The measurements are in the user guide's robot page (``docs/guide/robot.md``).

* :func:`solve_writing` -- iLQR from given joint paths (e.g. IK).
* :func:`write_letters` -- letter coordinates ``(N, 100, 2)`` -> IK -> iLQR.
* :func:`writing_step` -- cost, next state and derivatives of one step, with
  a finite-difference mode (the oracle of the tests).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, overload

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._settings import engine_of, engine_settings, freeze
from ._validate import as_array, check_choice, check_float, check_int

if TYPE_CHECKING:
    from .robot import Arm

__all__ = [
    "WritingCost",
    "SolverOptions",
    "WritingSolution",
    "STOP_REASONS",
    "LETTER_UNITS",
    "solve_writing",
    "write_letters",
    "writing_step",
]

_ilqr = _core.ilqr

#: Descriptions of the solver's stop reasons, indexed by ``WritingSolution.reason``.
STOP_REASONS = tuple(_ilqr.stop_reasons())

#: Residual units per metre when positions are measured in letter units (1 / 0.03 m).
LETTER_UNITS = 1.0 / 0.03


_COST = _ilqr.WritingCost()
_OPTIONS = _ilqr.Options()


@dataclass(frozen=True)
class WritingCost:
    """Weights of the writing cost (defaults and checks: ``cpp/ilqr/writing.hpp``).

    ``weights``: diagonal of W on (x, y, z) of the base frame; ``effort``: R;
    ``position_scale``: residual units per metre (see the module docstring);
    ``dt``: time step (s); ``limit_weight``/``limit_margin``: quadratic guard
    that is zero while every joint stays ``limit_margin`` rad inside its
    limits (``limit_weight = 0`` switches it off).
    """

    weights: tuple = tuple(_COST.weights)
    effort: float = _COST.effort
    position_scale: float = _COST.position_scale
    dt: float = _COST.dt
    limit_weight: float = _COST.limit_weight
    limit_margin: float = _COST.limit_margin

    def __post_init__(self) -> None:
        freeze(self, _ilqr.WritingCost)

    def to_dict(self) -> dict:
        """Plain dict (for file headers)."""
        d = dataclasses.asdict(self)
        d["weights"] = list(self.weights)
        return d


@dataclass(frozen=True)
class SolverOptions:
    """iLQR settings (defaults, checks and the algorithm: ``cpp/ilqr/ilqr.hpp``).

    ``max_iterations`` defaults to the paper's 25; ``regularisation`` is
    ``"state"`` (``V_xx + mu I``), ``"control"`` (``Q_uu + mu I``) or
    ``"both"``; ``mu`` rises after steps accepted only with
    ``alpha <= step_increase`` and falls after ``alpha >= step_decrease``.
    """

    max_iterations: int = _OPTIONS.max_iterations
    cost_tol: float = _OPTIONS.cost_tol
    grad_tol: float = _OPTIONS.grad_tol
    accept_ratio: float = _OPTIONS.accept_ratio
    line_search_steps: int = _OPTIONS.line_search_steps
    alpha_decay: float = _OPTIONS.alpha_decay
    mu_init: float = _OPTIONS.mu_init
    mu_min: float = _OPTIONS.mu_min
    mu_max: float = _OPTIONS.mu_max
    mu_factor: float = _OPTIONS.mu_factor
    step_increase: float = _OPTIONS.step_increase
    step_decrease: float = _OPTIONS.step_decrease
    regularisation: str = _OPTIONS.regularisation

    def __post_init__(self) -> None:
        freeze(self, _ilqr.Options)

    def to_dict(self) -> dict:
        """Plain dict (for file headers)."""
        return dataclasses.asdict(self)


@dataclass
class WritingSolution:
    """Optimised motions of N letters and the per-sample solver report.

    Arrays: ``q``/``qd`` (N, T, n), ``u`` (N, T-1, n), ``path`` (N, T, 3)
    tip positions FK(q_t), ``q_init`` (N, T, n) the initial joint paths,
    ``targets`` (N, T, 3); per sample: ``iterations``, ``reason`` (index into
    :data:`STOP_REASONS`, -1 where the solve failed), ``converged``,
    ``within_limits``, ``ok``, ``cost``, ``initial_cost``, ``tracking_cost``,
    ``effort_cost``, ``limit_cost``, ``mean_error_mm``, ``max_error_mm``, and
    ``errors`` (message per sample, empty when ok). ``xm`` holds basis
    weights when the solution came from the generator.
    """

    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    path: np.ndarray
    q_init: np.ndarray
    targets: np.ndarray
    iterations: np.ndarray
    reason: np.ndarray
    converged: np.ndarray
    within_limits: np.ndarray
    ok: np.ndarray
    cost: np.ndarray
    initial_cost: np.ndarray
    tracking_cost: np.ndarray
    effort_cost: np.ndarray
    limit_cost: np.ndarray
    mean_error_mm: np.ndarray
    max_error_mm: np.ndarray
    errors: list
    extra: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def failed(self) -> np.ndarray:
        """Indices of the samples whose solve failed."""
        return np.flatnonzero(~self.ok)

    def summary(self) -> str:
        """One-paragraph report: errors, iterations, costs."""
        ok = self.ok
        if not ok.any():
            return f"{len(self)} letters, all failed"
        return (
            f"{len(self)} letters, {int((~ok).sum())} failed; tracking error mean "
            f"{self.mean_error_mm[ok].mean():.3f} mm (worst letter {self.mean_error_mm[ok].max():.3f}), "
            f"max {self.max_error_mm[ok].max():.3f} mm; iterations mean {self.iterations[ok].mean():.1f}, "
            f"converged {int(self.converged[ok].sum())}; cost {self.initial_cost[ok].mean():.4g} -> "
            f"{self.cost[ok].mean():.4g} (mean); within limits {int(self.within_limits[ok].sum())}/{int(ok.sum())}"
        )

    @classmethod
    def _from_engine(cls, out: dict, targets: np.ndarray) -> WritingSolution:
        names = [f.name for f in dataclasses.fields(cls) if f.name not in ("targets", "extra", "errors")]
        kw = {k: np.asarray(out[k]) for k in names}
        extra = {k: np.asarray(v) for k, v in out.items() if k not in names and k != "errors"}
        return cls(targets=targets, errors=list(out["errors"]), extra=extra, **kw)


_HANDLES: dict = {}


def _arm_handle(arm: Arm | None) -> tuple[Arm, _ilqr.WritingArm]:
    """The compiled writing arm for an :class:`assocvae.robot.Arm` (cached)."""
    from .robot import Arm

    if arm is None:
        arm = Arm.baxter_right()
    if not isinstance(arm, Arm):
        raise TypeError(f"arm: expected an assocvae.robot.Arm, got {type(arm).__name__}")
    key = id(arm)
    hit = _HANDLES.get(key)
    if hit is not None and hit[0] is arm:
        return arm, hit[1]
    segs = arm.chain.segments
    h = _ilqr.WritingArm(
        [s.name for s in segs],
        [bool(s.revolute) for s in segs],
        np.array([s.rotation for s in segs], dtype=float).reshape(-1, 3, 3),
        np.array([s.translation for s in segs], dtype=float).reshape(-1, 3),
        np.array([s.axis for s in segs], dtype=float).reshape(-1, 3),
        np.array([s.lower for s in segs], dtype=float),
        np.array([s.upper for s in segs], dtype=float),
        np.array([s.mass for s in segs], dtype=float),
        np.array([s.com for s in segs], dtype=float).reshape(-1, 3),
        np.array([s.inertia for s in segs], dtype=float).reshape(-1, 3, 3),
        arm.chain.base_link,
        arm.chain.tip_link,
        np.asarray(arm.tip_rotation, dtype=float),
        np.asarray(arm.tip_translation, dtype=float),
    )
    if len(_HANDLES) > 16:
        _HANDLES.clear()
    _HANDLES[key] = (arm, h)
    return arm, h


def _settings(cost: WritingCost | None, options: SolverOptions | None) -> tuple[WritingCost, SolverOptions]:
    if cost is None:
        cost = WritingCost()
    if options is None:
        options = SolverOptions()
    if not isinstance(cost, WritingCost):
        raise TypeError(f"cost: expected a WritingCost, got {type(cost).__name__}")
    if not isinstance(options, SolverOptions):
        raise TypeError(f"options: expected SolverOptions, got {type(options).__name__}")
    return cost, options


@overload
def _engine(cost: WritingCost, options: SolverOptions) -> tuple[_ilqr.WritingCost, _ilqr.Options]: ...
@overload
def _engine(cost: WritingCost, options: None) -> tuple[_ilqr.WritingCost, None]: ...
def _engine(cost: WritingCost, options: SolverOptions | None) -> tuple[_ilqr.WritingCost, _ilqr.Options | None]:
    """The engine's structs for the settings (the solver's only when given)."""
    return (engine_of(cost, _ilqr.WritingCost), None if options is None else engine_of(options, _ilqr.Options))


def _ik_options(max_iterations: int) -> _core.robot.IkOptions:
    try:
        return engine_settings(_core.robot.IkOptions, max_iterations=max_iterations)
    except (TypeError, ValueError) as exc:  # the argument's name here is ik_max_iterations
        raise type(exc)(f"ik_{exc}") from None


def _threads(threads: object) -> int:
    return check_int(threads, "threads", min_value=0)


def solve_writing(
    arm: Arm | None,
    targets: ArrayLike,
    q_init: ArrayLike,
    *,
    cost: WritingCost | None = None,
    options: SolverOptions | None = None,
    threads: int = 0,
) -> WritingSolution:
    """Optimise writing motions from initial joint paths.

    ``targets``: ``(T, 3)`` or ``(N, T, 3)`` Cartesian points (m, base frame);
    ``q_init``: ``(T, n)`` or ``(N, T, n)`` joint paths (e.g. IK along the
    targets) -- the initial controls are their finite differences, the
    initial state ``(q_init[0], 0)``. ``arm``: an :class:`assocvae.robot.Arm`
    (``None``: Baxter's right arm). Samples run in parallel on ``threads``
    (0: all cores). Returns a :class:`WritingSolution` (always batched).
    """
    arm, h = _arm_handle(arm)
    cost, options = _settings(cost, options)
    P = as_array(targets, "targets", ndim=(2, 3))
    if P.shape[-1] != 3:
        raise ValueError(f"targets: expected shape (T, 3) or (N, T, 3), got {P.shape}")
    Q = as_array(q_init, "q_init", ndim=(2, 3))
    if P.ndim == 2:
        P = P[None]
    if Q.ndim == 2:
        Q = Q[None]
    n = arm.n_joints
    if Q.shape != (P.shape[0], P.shape[1], n):
        raise ValueError(f"q_init: expected shape ({P.shape[0]}, {P.shape[1]}, {n}) to match targets, got {Q.shape}")
    if P.shape[1] < 2:
        raise ValueError(f"targets: need at least 2 points per letter, got {P.shape[1]}")
    out = _ilqr.solve_writing(h, P, Q, *_engine(cost, options), _threads(threads))
    return WritingSolution._from_engine(out, P)


def write_letters(
    uv: ArrayLike,
    arm: Arm | None = None,
    *,
    cost: WritingCost | None = None,
    options: SolverOptions | None = None,
    basis: str = "sigmoid",
    n_basis: int = 20,
    threads: int = 0,
    ik_max_iterations: int = _core.robot.IkOptions().max_iterations,
) -> WritingSolution:
    """Letters ``uv`` ``(T, 2)`` or ``(N, T, 2)`` in [-1.5, 1.5] -> IK -> iLQR -> basis weights.

    Targets on the arm's writing plane (``arm.writing_plane``, Baxter's the
    paper's: :data:`assocvae.robot.BAXTER_PLANE`), IK seeded from the plane's
    ``q0`` holding its tip orientation; all in one C++ pass over the samples
    (GIL released). The solution's ``extra`` holds ``xm`` (N, n (n_basis + 1))
    and the IK report (``ik_converged``, ``ik_max_error_mm``, ``ik_worst_point``).
    """
    from .robot import writing_orientation

    arm, h = _arm_handle(arm)
    cost, options = _settings(cost, options)
    a = as_array(uv, "uv", ndim=(2, 3))
    if a.shape[-1] != 2:
        raise ValueError(f"uv: expected shape (T, 2) or (N, T, 2), got {a.shape}")
    if a.ndim == 2:
        a = a[None]
    if a.shape[1] < 2:
        raise ValueError(f"uv: need at least 2 points per letter, got {a.shape[1]}")
    check_choice(basis, "basis", ("sigmoid", "gaussian"))
    check_int(n_basis, "n_basis", min_value=1)
    ik = _ik_options(ik_max_iterations)
    plane = arm.writing_plane
    q0 = plane.q0_array
    if arm.n_joints != q0.size:
        raise ValueError(
            f"arm: the writing plane {plane.name!r} needs a {q0.size}-joint arm, got {arm.n_joints} joints"
        )
    P = plane.targets(a)
    R = writing_orientation(arm)
    out = _ilqr.generate(h, P, R, q0, ik, *_engine(cost, options), basis, n_basis, _threads(threads))
    return WritingSolution._from_engine(out, P)


def writing_step(
    arm: Arm | None,
    targets: ArrayLike,
    t: int,
    x: ArrayLike,
    u: ArrayLike,
    *,
    cost: WritingCost | None = None,
    numdiff: bool = False,
    h: float = 1e-6,
) -> dict:
    """Cost, next state and derivatives of step ``t`` of the writing problem.

    ``targets (T, 3)``, ``x (2n,)``, ``u (n,)``. Returns a dict with ``cost``,
    ``x_next``, ``fx``, ``fu``, ``lx``, ``lu``, ``lxx``, ``luu``, ``lux``,
    ``terminal_cost`` and ``terminal_lx`` (terminal cost at ``x``). With
    ``numdiff=True`` the first derivatives are central differences of step
    ``h`` and the Hessians differences of the analytic gradients.
    """
    arm, hd = _arm_handle(arm)
    cost, _ = _settings(cost, None)
    n = arm.n_joints
    P = as_array(targets, "targets", ndim=2)
    if P.shape[1] != 3 or P.shape[0] < 2:
        raise ValueError(f"targets: expected shape (T, 3) with T >= 2, got {P.shape}")
    t = check_int(t, "t", min_value=0, max_value=P.shape[0] - 2)
    x = as_array(x, "x", shape=(2 * n,))
    u = as_array(u, "u", shape=(n,))
    check_float(h, "h", min_value=0.0, strict_min=True)
    out = _ilqr.writing_step(hd, P, t, x, u, _engine(cost, None)[0], bool(numdiff), float(h))
    return {k: (np.asarray(v) if not isinstance(v, float) else v) for k, v in out.items()}
