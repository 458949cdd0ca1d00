"""
Serial-chain arm: forward kinematics, Jacobians, inverse dynamics, IK (float64).
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['ArmModel', 'DUAL_LANES', 'GRAVITY', 'IkOptions', 'rotation_log']
class IkOptions:
    """
    IK settings (cpp/robot/ik.hpp), in metres and radians: the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
    """
    def __init__(self, **kwargs) -> None:
        """
        Engine defaults, with the given fields set; validated.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad setting.
        """
    damping: float
    max_iterations: int
    max_step: float
    orientation_tolerance: float
    orientation_weight: float
    position_tolerance: float
class ArmModel:
    """
    Compiled serial-chain arm (see assocvae.robot.Arm).
    """
    def __init__(self, names: collections.abc.Sequence[str], revolute: collections.abc.Sequence[bool], rotations: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], translations: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], axes: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], lower: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], upper: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], masses: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], coms: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], inertias: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], base_link: str, tip_link: str, tip_rotation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], tip_translation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        """
        Build from the joints base -> tip (fixed joints folded into the bodies).
        """
    def body_inertial(self, i: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]]:
        """
        (mass, com (3,), inertia about com (3,3)) of moving body i, own frame.
        """
    def effort_terms(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        One pass: (position (N, 3), Jacobian (N, 6, n), M (N, n, n), M u (N, n), d(M u)/dq (N, n, n)).
        """
    def fk(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        q (N, n) -> (position (N, 3), rotation (N, 3, 3)).
        """
    def ik_paths(self, targets: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], orientation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None, q_seed: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: IkOptions = ..., threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.bool], numpy.typing.NDArray[numpy.int32], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        Path IK for N paths: targets (N, T, 3), orientation (3, 3) or None, q_seed (1 or N, n) -> (q (N, T, n), converged (N, T), iterations (N, T), position error (N, T) m, orientation error (N, T) rad).
        """
    def inverse_dynamics(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], gravity: bool = True, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        Recursive Newton-Euler: (N, n) each -> tau (N, n).
        """
    def inverse_dynamics_derivatives(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], gravity: bool = True, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        -> (tau (N, n), dtau/dq (N, n, n), dtau/dqd (N, n, n)).
        """
    def jacobian(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        q (N, n) -> geometric Jacobian (N, 6, n).
        """
    def mass_matrix(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        q (N, n) -> joint-space inertia M(q) (N, n, n).
        """
    def mass_times(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        (N, n) each -> M(q) u (N, n).
        """
    def mass_times_derivative(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (N, n) each -> (M(q) u (N, n), d(M(q) u)/dq (N, n, n)), analytic.
        """
    def mass_times_derivative_dual(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        Same as mass_times_derivative, by dual numbers through Newton-Euler (cross-check).
        """
    def position_jacobian_derivative(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        q (N, n) -> dJ (N, 3, n, n) with dJ[:, a, k, j] = d J_v[a, k] / d q_j.
        """
    @property
    def joint_names(self) -> list[str]:
        ...
    @property
    def lower(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def moving_mass(self) -> float:
        ...
    @property
    def nq(self) -> int:
        ...
    @property
    def upper(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
def rotation_log(R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
    """
    Rotation vector w with exp([w]x) = R.
    """
DUAL_LANES: int = 8
GRAVITY: float = 9.81
