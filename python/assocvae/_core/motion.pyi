"""
Basis-function approximation of joint trajectories (sigmoid / Gaussian bases).
"""
from __future__ import annotations
import numpy
import numpy.typing
import typing
__all__: list[str] = ['BasisFeatures']
class BasisFeatures:
    def __init__(self, kind: str, n_basis: typing.SupportsInt | typing.SupportsIndex, n_steps: typing.SupportsInt | typing.SupportsIndex, rcond: typing.SupportsFloat | typing.SupportsIndex = 1e-10) -> None:
        ...
    def evaluate(self, w: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        weights (N, J * (K + 1)) -> q (N, T, J).
        """
    def fit(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
        """
        q (N, T, J) -> weights (N, J * (K + 1)).
        """
    @property
    def design(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def n_basis(self) -> int:
        ...
    @property
    def n_steps(self) -> int:
        ...
    @property
    def n_weights(self) -> int:
        ...
    @property
    def pinv(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def rank(self) -> int:
        ...
