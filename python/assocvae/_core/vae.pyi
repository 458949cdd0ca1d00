"""
Associative VAE engine: float32 networks, training with Adam, inference.
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Architecture', 'MAX_LATENT_DIM', 'MAX_THREADS', 'MAX_WIDTH', 'Model', 'TrainOptions', 'Trainer', 'best_isa', 'gemm', 'isa_supported']
class Architecture:
    """
    Layer widths and the log-variance bound (cpp/vae/model.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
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
    image_dim: int
    image_hidden: list[int]
    latent_dim: int
    logvar_limit: float
    motion_dim: int
    motion_hidden: list[int]
class Model:
    """
    Associative VAE parameters and inference (float32).
    
    Model(architecture=Architecture(), seed=0) or Model(seed=0, **fields of Architecture):
    Xavier-uniform weights, zero biases. Encoders map x to [mean | log-variance] (log-variance = L tanh(r / L)
    of the raw output r, L = logvar_limit; 0: unbounded); decoders map z to image logits /
    motion mean (standardised units). Inference methods are const and
    thread-safe.
    """
    @typing.overload
    def __init__(self, architecture: Architecture = ..., seed: typing.SupportsInt | typing.SupportsIndex = 0) -> None:
        ...
    @typing.overload
    def __init__(self, seed: typing.SupportsInt | typing.SupportsIndex = 0, **kwargs) -> None:
        """
        Model(seed=0, **architecture fields).
        """
    def cross(self, src: str, dst: str, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], threads: typing.SupportsInt | typing.SupportsIndex = 0, logits: bool = False, scale: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None, shift: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None) -> tuple[typing.Any, float, float]:
        """
        decode(dst, mean of q(z|x)) for x (N, D_src) of modality src in one call, the numbers of encode then decode: (y, x_min, x_max), y (N, D_dst) float32, or float64 y * scale + shift (per column) when both are given; x_min / x_max are the input's extremes, read in the same pass (NaN when x holds a NaN), for the caller's range checks.
        """
    def decode(self, modality: str, z: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], threads: typing.SupportsInt | typing.SupportsIndex = 0, logits: bool = False) -> numpy.typing.NDArray[numpy.float32]:
        """
        Decoder output (N, D) for latents z (N, latent_dim): image probabilities (or logits), or the standardised motion mean.
        """
    def elbo(self, modality: str, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], n_samples: typing.SupportsInt | typing.SupportsIndex = 1, seed: typing.SupportsInt | typing.SupportsIndex = 0, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float32]:
        """
        ELBO per row (N,), averaged over n_samples draws.
        """
    def encode(self, modality: str, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.float32]]:
        """
        q(z|x): (mean, log_var), each (N, latent_dim), for x of shape (N, D).
        """
    def get_params(self) -> dict:
        """
        Copies of every weight/bias block as a dict name -> float32 array.
        """
    def initialize(self, seed: typing.SupportsInt | typing.SupportsIndex) -> None:
        """
        Re-draw all weights (Xavier-uniform) and zero the biases.
        """
    def param_shapes(self) -> dict:
        """
        Name -> shape of every weight/bias block, in storage order.
        """
    def set_params(self, params: dict) -> None:
        """
        Replace every weight/bias block from a dict name -> array.
        """
    @property
    def architecture(self) -> Architecture:
        ...
    @property
    def image_dim(self) -> int:
        ...
    @property
    def image_hidden(self) -> list[int]:
        ...
    @property
    def isa(self) -> str:
        """
        GEMM kernel family used by this model ('avx512', 'avx2', 'generic'; set 'auto' for the best).
        """
    @isa.setter
    def isa(self, arg1: str) -> None:
        ...
    @property
    def latent_dim(self) -> int:
        ...
    @property
    def logvar_limit(self) -> float:
        ...
    @property
    def motion_dim(self) -> int:
        ...
    @property
    def motion_hidden(self) -> list[int]:
        ...
    @property
    def num_params(self) -> int:
        ...
class TrainOptions:
    """
    Loss weights, Adam settings, batch size, threads (cpp/vae/trainer.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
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
    @property
    def assoc(self) -> str:
        """
        'symmetric' (eq. 5) or 'forward'.
        """
    @assoc.setter
    def assoc(self, arg1: str) -> None:
        ...
    assoc_weight: float
    batch_size: int
    beta1: float
    beta2: float
    eps: float
    kl_weight_m: float
    kl_weight_v: float
    lr: float
    threads: int
    w_m: float
    w_v: float
class Trainer:
    """
    Adam training of a Model (keeps the model alive). train_epoch / evaluate take
    image rows (N, image_dim) and/or motion rows (N, motion_dim) (either may be
    None: a plain VAE of the other) and release the GIL.
    """
    def __init__(self, model: Model, options: TrainOptions) -> None:
        ...
    def adam_state(self) -> dict:
        """
        Copies of the Adam moments (m1, m2: float32, one per parameter) and the step count.
        """
    def evaluate(self, images: typing.Any, motions: typing.Any, seed: typing.SupportsInt | typing.SupportsIndex = 0) -> dict:
        """
        Mean losses without updating (one seeded draw per row).
        """
    def loss_and_grad(self, images: typing.Any, motions: typing.Any, eps_image: typing.Any, eps_motion: typing.Any) -> tuple[dict, numpy.typing.NDArray[numpy.float32]]:
        """
        Losses and flat gradient (storage order of Model.param_shapes) for one batch with given noise.
        """
    def set_adam_state(self, m1: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], m2: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], step: typing.SupportsInt | typing.SupportsIndex) -> None:
        """
        Restore a state from adam_state().
        """
    def set_lr(self, lr: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def train_epoch(self, images: typing.Any, motions: typing.Any, seed: typing.SupportsInt | typing.SupportsIndex) -> dict:
        """
        One shuffled epoch; returns mean losses, steps, and whether every loss was finite.
        """
    @property
    def step_count(self) -> int:
        ...
    @property
    def threads(self) -> int:
        ...
def best_isa() -> str:
    """
    The fastest GEMM kernel family this CPU supports ('avx512', 'avx2' or 'generic').
    """
def gemm(a: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], b: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], isa: str = 'auto', repeat: typing.SupportsInt | typing.SupportsIndex = 1, trans_b: bool = False, trans_a: bool = False) -> numpy.typing.NDArray[numpy.float32]:
    """
    C = op(A) op(B) (A^T with trans_a, B^T with trans_b) with the engine's single-thread GEMM, repeat times (for benchmarks and tests).
    """
def isa_supported(isa: str) -> bool:
    """
    Whether this CPU can run the given kernel family.
    """
MAX_LATENT_DIM: int = 4096
MAX_THREADS: int = 1024
MAX_WIDTH: int = 65536
