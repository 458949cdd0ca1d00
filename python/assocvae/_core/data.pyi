"""
Handwriting data engine: UniPen parsing, resampling, sigma-lognormal model
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
import typing_extensions
__all__: list[str] = ['PngRowReducer', 'fit_path', 'parse_unipen_files', 'parse_unipen_text', 'path_ink_cost', 'render', 'resample', 'sl_extract', 'sl_synthesize', 'sl_velocity', 'stroke_velocity']
class PngRowReducer:
    """
    The inflated pixel rows of a PNG picture, unfiltered, turned grey and averaged in factor x
    factor blocks as they arrive (data/png_rows.hpp); feed() releases the GIL.
    """
    def __init__(self, width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex, channels: typing.SupportsInt | typing.SupportsIndex, bit_depth: typing.SupportsInt | typing.SupportsIndex, factor: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def feed(self, data: typing_extensions.Buffer) -> None:
        """
        Take the next inflated bytes of the image data (any split).
        """
    def result(self) -> numpy.typing.NDArray[numpy.float32]:
        """
        The reduced grey picture (rows received so far) as (rows, out_width) float32.
        """
    @property
    def complete(self) -> bool:
        ...
    @property
    def rows_done(self) -> int:
        ...
def fit_path(images: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], masks: typing.Annotated[numpy.typing.ArrayLike, numpy.float32] | None = None, iterations: typing.SupportsInt | typing.SupportsIndex = 30, radius: typing.SupportsFloat | typing.SupportsIndex = 0.8, coverage: typing.SupportsFloat | typing.SupportsIndex = 1.0, smooth: typing.SupportsFloat | typing.SupportsIndex = 2.5, prior: typing.SupportsFloat | typing.SupportsIndex = 0.01, threshold: typing.SupportsFloat | typing.SupportsIndex = 0.15, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
    """
    Move start paths (N, T, 2) (pixels, equal arc-length steps) onto the ink of square images
    (N, side*side) float32 -> (N, T, 2); masks (1 = visible) or None (data/trace.hpp).
    """
def parse_unipen_files(paths: collections.abc.Sequence[str], include_root: str, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> dict:
    """
    Parse UniPen segment files (includes below include_root) on `threads` threads.
    Returns a dict: xy (P, 2) float64, stroke_point (S+1,), seg_stroke (N+1,) int64,
    file, line (N,) int32, rate (N,) float64, label/writer/kind lists of bytes.
    """
def parse_unipen_text(text: bytes, name: str, include_root: str) -> dict:
    """
    Parse one UniPen text given as bytes (see parse_unipen_files).
    """
def path_ink_cost(images: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], paths: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], masks: typing.Annotated[numpy.typing.ArrayLike, numpy.float32] | None = None, threshold: typing.SupportsFloat | typing.SupportsIndex = 0.15, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
    """
    Symmetric weighted Chamfer distance (pixels) between paths (N, T, 2) and the ink of square
    images (N, side*side) float32 -> (N,); masks (1 = visible) or None (data/trace.hpp).
    """
def render(xy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], stroke_point: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], item_stroke: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], size: typing.SupportsInt | typing.SupportsIndex = 28, canvas: typing.SupportsFloat | typing.SupportsIndex = 400.0, line_width: typing.SupportsFloat | typing.SupportsIndex = 12.0, supersample: typing.SupportsInt | typing.SupportsIndex = 3, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float32]:
    """
    Render items (strokes item_stroke[i]..item_stroke[i+1]-1, points stroke_point[k]..) as
    thick anti-aliased lines cropped to their bounding box -> (N, size*size) float32 in [0, 1].
    """
def resample(xy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], n_points: typing.SupportsInt | typing.SupportsIndex = 100, normalize: bool = True, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> numpy.typing.NDArray[numpy.float64]:
    """
    Resample polylines (xy (P, 2), offsets (N+1,)) to n points by arc length -> (N, n, 2);
    normalize centres on the mean and scales into [-1.5, 1.5] keeping aspect.
    """
def sl_extract(xy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], rates: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], target_snr_db: typing.SupportsFloat | typing.SupportsIndex = 20.0, max_components: typing.SupportsInt | typing.SupportsIndex = 16, max_iterations: typing.SupportsInt | typing.SupportsIndex = 60, smooth: typing.SupportsFloat | typing.SupportsIndex = 1.0, threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.int64], numpy.typing.NDArray[numpy.float64]]:
    """
    Fit sigma-lognormal components to strokes (xy (P, 2), offsets (N+1,), rates (N,) Hz)
    -> (params (M, 6), component offsets (N+1,), velocity SNR in dB (N,)).
    """
def sl_synthesize(params: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], n_times: typing.SupportsInt | typing.SupportsIndex = 200, threads: typing.SupportsInt | typing.SupportsIndex = 0, windows: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None) -> numpy.typing.NDArray[numpy.float64]:
    """
    Pen positions of sigma-lognormal strokes: params (M, 6) rows (D, t0, mu, sigma, theta_s, theta_e),
    item i = rows offsets[i]..offsets[i+1]-1 -> (N, n_times, 2) at equal times over each span
    (or over windows (N, 2) = (t_begin, t_end)).
    """
def sl_velocity(params: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Velocity (T, 2) of one sigma-lognormal stroke at times t (T,).
    """
def stroke_velocity(xy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], rate: typing.SupportsFloat | typing.SupportsIndex, smooth: typing.SupportsFloat | typing.SupportsIndex = 1.0) -> numpy.typing.NDArray[numpy.float64]:
    """
    Smoothed central-difference velocity (m, 2) of a stroke sampled at `rate` Hz.
    """
