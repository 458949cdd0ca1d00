"""
Cross-entropy method over R^d and latent-space completion of occluded inputs (eq. 8).
"""
from __future__ import annotations
import assocvae._core.vae
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['CompletionOptions', 'Options', 'complete_callback', 'complete_vae', 'item_seed', 'minimize']
class Options:
    """
    Cross-entropy settings (cpp/cem/cem.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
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
    cost_tolerance: float
    @property
    def covariance(self) -> str:
        """
        'diagonal' or 'full'.
        """
    @covariance.setter
    def covariance(self, arg1: str) -> None:
        ...
    @property
    def elite(self) -> int:
        """
        k of the elite refit (0: samples // 4, at least 2).
        """
    @elite.setter
    def elite(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def elite_count(self) -> int:
        """
        The k the refit uses.
        """
    iterations: int
    patience: int
    samples: int
    seed: int
    smoothing: float
    std_tolerance: float
    temperature: float
    variance_floor: float
    @property
    def weighting(self) -> str:
        """
        'elite' (top-k refit) or 'exponential'.
        """
    @weighting.setter
    def weighting(self, arg1: str) -> None:
        ...
class CompletionOptions:
    """
    Completion settings (cpp/cem/completion.hpp): the search's Options in `cem` plus the objective's; validate() checks both.
    """
    cem: Options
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
    @property
    def distance(self) -> str:
        """
        'euclidean', 'squared' or 'mean_squared'.
        """
    @distance.setter
    def distance(self, arg1: str) -> None:
        ...
    eta: float
    initial_std: float
    @property
    def snapshot(self) -> str:
        """
        'mean' or 'best'.
        """
    @snapshot.setter
    def snapshot(self, arg1: str) -> None:
        ...
def complete_callback(decode: collections.abc.Callable, output_dim: typing.SupportsInt | typing.SupportsIndex, starts: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], images: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], masks: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], options: CompletionOptions) -> list:
    """
    Complete each row of images (N, n) under masks (N, n) from starts (N, d) with a Python
    decoder decode((S, d) float32) -> (S, n). Returns a list of dicts.
    """
def complete_vae(model: assocvae._core.vae.Model, starts: typing.Any, images: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], masks: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], options: CompletionOptions, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> list:
    """
    Complete each row of images (N, image_dim) under masks (N, image_dim) with the VAE's image
    decoder, starting from starts (N, d) or, when None, the encoder means of the images; runs
    in C++ with the GIL released, images in parallel on `threads` threads (0 = all).
    """
def item_seed(seed: typing.SupportsInt | typing.SupportsIndex, index: typing.SupportsInt | typing.SupportsIndex) -> int:
    """
    Seed used for item `index` of a batch run with `seed`.
    """
def minimize(cost: collections.abc.Callable, mean0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], spread: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: Options) -> dict:
    """
    Minimise cost((S, d) array) -> (S,) costs from N(mean0, diag(spread^2)) (spread 1-D) or
    N(mean0, spread) (spread (d, d)); options: the optimiser's Options. Returns a dict.
    """
