"""
iLQR for the letter-writing problem (see assocvae.ilqr)
"""
from __future__ import annotations
import assocvae._core.robot
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Options', 'WritingArm', 'WritingCost', 'generate', 'solve_writing', 'stop_reasons', 'writing_step']
class Options:
    """
    iLQR settings (cpp/ilqr/ilqr.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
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
    accept_ratio: float
    alpha_decay: float
    cost_tol: float
    grad_tol: float
    line_search_steps: int
    max_iterations: int
    mu_factor: float
    mu_init: float
    mu_max: float
    mu_min: float
    @property
    def regularisation(self) -> str:
        """
        'state' (V_xx + mu I), 'control' (Q_uu + mu I) or 'both'.
        """
    @regularisation.setter
    def regularisation(self, arg1: str) -> None:
        ...
    step_decrease: float
    step_increase: float
class WritingCost:
    """
    Weights of the writing cost (cpp/ilqr/writing.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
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
    dt: float
    effort: float
    limit_margin: float
    limit_weight: float
    position_scale: float
    @property
    def weights(self) -> list[float]:
        """
        Diagonal of W on (x, y, z) of the base frame.
        """
    @weights.setter
    def weights(self, arg1: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
class WritingArm:
    """
    Compiled arm for the writing solvers (see assocvae.ilqr).
    """
    def __init__(self, names: collections.abc.Sequence[str], revolute: collections.abc.Sequence[bool], rotations: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], translations: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], axes: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], lower: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], upper: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], masses: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], coms: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], inertias: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], base_link: str, tip_link: str, tip_rotation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], tip_translation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        ...
    @property
    def nq(self) -> int:
        ...
def generate(arm: WritingArm, targets: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], orientation: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q_seed: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], ik_options: assocvae._core.robot.IkOptions, cost: WritingCost, solver: Options, basis: str = 'sigmoid', n_basis: typing.SupportsInt | typing.SupportsIndex = 20, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> dict:
    """
    IK + writing iLQR + basis-weight fit for B letters (ilqr::write_letters): targets (B, T, 3) -> dict of results (as solve_writing, plus q_init from IK, its errors and xm (B, n (n_basis + 1))).
    """
def solve_writing(arm: WritingArm, targets: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q_init: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], cost: WritingCost, solver: Options, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> dict:
    """
    Batched writing iLQR (ilqr::solve_writing_batch): targets (B, T, 3), q_init (B, T, n) -> dict of results.
    """
def stop_reasons() -> list[str]:
    """
    Descriptions of the solver's stop reasons, indexed by the 'reason' codes.
    """
def writing_step(arm: WritingArm, targets: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], t: typing.SupportsInt | typing.SupportsIndex, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], cost: WritingCost, numdiff: bool = False, h: typing.SupportsFloat | typing.SupportsIndex = 1e-06) -> dict:
    """
    Cost, next state and derivatives of one writing step (analytic or finite differences).
    """
