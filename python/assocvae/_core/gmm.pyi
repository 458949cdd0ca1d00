"""
Gaussian mixtures by EM (full/diag), PCA and Gaussian mixture regression, float64.
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['FitOptions', 'build_info', 'fit', 'fit_from', 'gmr_conditional', 'gmr_predict', 'kmeans', 'kmeans_labels', 'kmeanspp_seeds', 'log_prob', 'pca_fit', 'pca_inverse', 'pca_transform', 'sample', 'score_samples']
class FitOptions:
    """
    EM settings (cpp/gmm/gmm.hpp): the engine's defaults, read/write fields, validate() raises ValueError naming the first bad setting.
    """
    kmeans_refine: bool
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
    def init_params(self) -> str:
        """
        'kmeans', 'k-means++', 'random' or 'random_from_data'.
        """
    @init_params.setter
    def init_params(self, arg1: str) -> None:
        ...
    kmeans_iter: int
    kmeans_tol: float
    max_iter: int
    n_init: int
    reg_covar: float
    seed: int
    threads: int
    tol: float
def build_info() -> dict:
    """
    How the GEMM-bound kernels were built: compile-time SIMD, whether the run-time AVX2 kernel is used, and abt_kernel: the diagonal E-step GEMM kernel chosen at run time ('avx512', 'avx2' or 'eigen').
    """
def fit(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], n_components: typing.SupportsInt | typing.SupportsIndex, covariance_type: str, options: FitOptions, progress: typing.Any = None) -> dict:
    """
    EM from options.n_init starts made by options.init_params; returns a dict of the fitted parameters and diagnostics.
    """
def fit_from(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, options: FitOptions, progress: typing.Any = None) -> dict:
    """
    EM started from the given parameters (options: max_iter, tol, reg_covar, threads).
    """
def gmr_conditional(weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, in_dims: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], out_dims: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex]) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
    """
    (mu_out (K, O), regression A_k (K, O, I), conditional covariances S_k (K, O, O)).
    """
def gmr_predict(weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, in_dims: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], out_dims: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], X_in: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], return_gating: bool, return_components: bool, threads: typing.SupportsInt | typing.SupportsIndex) -> tuple[numpy.typing.NDArray[numpy.float64], typing.Any, typing.Any]:
    """
    GMR: (mean prediction (N, O), log gating (N, K) or None, component means (N, K, O) or None).
    """
def kmeans(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], n_clusters: typing.SupportsInt | typing.SupportsIndex, max_iter: typing.SupportsInt | typing.SupportsIndex, tol: typing.SupportsFloat | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, centres: typing.Any = None, refine: bool = True) -> dict:
    """
    Lloyd's k-means from greedy k-means++ seeds, with split-and-merge rounds when refine (or Lloyd alone from `centres`): a dict of labels, centres, inertia, n_iter, converged, relocated, moves.
    """
def kmeans_labels(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], n_components: typing.SupportsInt | typing.SupportsIndex, kmeans_iter: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, tol: typing.SupportsFloat | typing.SupportsIndex = 0.0001, refine: bool = True) -> numpy.typing.NDArray[numpy.int32]:
    """
    Greedy k-means++ seeding plus at most kmeans_iter Lloyd iterations (stopping on convergence): hard labels.
    """
def kmeanspp_seeds(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], n_clusters: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, n_trials: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.int64]:
    """
    Greedy k-means++ seeding: the row indices of the K seeds (n_trials <= 0: 2 + log K candidates per step).
    """
def log_prob(weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], normalize: bool, threads: typing.SupportsInt | typing.SupportsIndex) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], int]:
    """
    (log w_k N(x_i; k) or log-responsibilities (N, K), log p(x_i) (N,), repaired count).
    """
def pca_fit(X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], variance: typing.SupportsFloat | typing.SupportsIndex, n_components: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex) -> dict:
    """
    PCA keeping `variance` of the total (or n_components > 0 directions).
    """
def pca_inverse(mean: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], components: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], Z: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    ...
def pca_transform(mean: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], components: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    ...
def sample(weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, n_samples: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.int32]]:
    """
    Draw samples and their component labels.
    """
def score_samples(weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], means: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariances: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], covariance_type: str, X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], threads: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    """
    log p(x_i) (N,), in row blocks (memory O(K) per row block).
    """
