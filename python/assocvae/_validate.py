"""Argument checking shared by every public function.

Each helper returns a C-contiguous array of the requested dtype (a copy only
where needed) or raises ``TypeError``/``ValueError`` with a message that names
the argument and the expected shape, before any C++ work is done.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import DTypeLike

__all__ = [
    "as_array",
    "check_int",
    "check_float",
    "check_choice",
]

_Shape = Sequence["int | None"]


def _fmt_shape(shape: _Shape) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + (",)" if len(shape) == 1 else ")")


def as_array(
    x: object,
    name: str,
    *,
    dtype: DTypeLike = np.float64,
    shape: _Shape | None = None,
    ndim: int | Sequence[int] | None = None,
    finite: bool = True,
    allow_empty: bool = False,
    min_value: float | None = None,
    max_value: float | None = None,
    max_abs: float | None = 1e100,
) -> np.ndarray:
    """Validate ``x`` and return it as a C-contiguous ``dtype`` array.

    ``shape`` entries of ``None`` match any size. Booleans, strings, objects and
    complex numbers are refused with ``TypeError``; wrong shapes, empty arrays
    (unless ``allow_empty``), NaN/Inf (when ``finite``) and values outside
    ``[min_value, max_value]`` with ``ValueError``. With ``finite``, real values
    of magnitude above ``max_abs`` (default 1e100, far beyond any quantity
    this package handles, where squares and sums start to overflow) are
    refused too.
    """
    if x is None:
        raise TypeError(f"{name}: expected an array, got None")
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name}: expected a numeric array, got {type(x).__name__}")
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as exc:  # ragged lists and the like
        raise ValueError(f"{name}: cannot be read as an array ({exc})") from None
    if arr.dtype == object:
        raise TypeError(f"{name}: expected a numeric array, got dtype object (ragged or mixed input?)")
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name}: expected a real numeric array, got dtype {arr.dtype}")
    want = np.dtype(dtype)
    if want.kind in "iu" and arr.dtype.kind == "f":
        if arr.size and not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: contains NaN or Inf")
        if arr.size and np.any(arr != np.round(arr)):
            raise TypeError(f"{name}: expected integers, got non-integral floats")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            raise ValueError(f"{name}: expected shape {_fmt_shape(shape)}, got {arr.shape}")
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            raise ValueError(f"{name}: expected {' or '.join(map(str, allowed))} dimensions, got shape {arr.shape}")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name}: is empty (shape {arr.shape})")
    # Floating-point data: one max and one min pass instead of isfinite and
    # abs temporaries (both as large as the data): max and min propagate NaN
    # and are infinite exactly when an entry is, and give max |x| too.
    hi = lo = None
    if finite and arr.dtype.kind == "f" and arr.size:
        hi, lo = arr.max(), arr.min()
        if not (math.isfinite(hi) and math.isfinite(lo)):
            raise ValueError(f"{name}: contains NaN or Inf")
    if want.kind == "f" and arr.dtype.kind == "f" and arr.dtype.itemsize > want.itemsize:
        with np.errstate(over="ignore", invalid="ignore"):
            top = float(np.finfo(cast("np.dtype[np.floating[Any]]", want)).max)  # a float dtype here
            big = arr.size and np.any(np.abs(arr[np.isfinite(arr)]) > top)
        if big:
            raise ValueError(f"{name}: values exceed the range of {want.name}")
    if hi is not None and lo is not None and max_abs is not None:
        peak = float(max(abs(hi), abs(lo)))
        if peak > max_abs:
            raise ValueError(f"{name}: values of magnitude above {max_abs:g} are refused, got {peak:g}")
    out = np.ascontiguousarray(arr, dtype=want)
    # A conversion (integers, other float widths) may have produced Inf.
    if finite and want.kind == "f" and out.size and out is not arr and not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: contains NaN or Inf")
    if arr.dtype != want or hi is None or lo is None:  # else the extremes above are out's
        hi = lo = None
        if out.size and (min_value is not None or max_value is not None):
            hi, lo = out.max(), out.min()
    if lo is not None and hi is not None:
        check_extremes(lo, hi, name, min_value=min_value, max_value=max_value, finite=False)
    return out


def check_extremes(
    lo: float,
    hi: float,
    name: str,
    *,
    min_value: float | None = None,
    max_value: float | None = None,
    finite: bool = True,
) -> None:
    """Raise ``ValueError`` as :func:`as_array` does for an array whose smallest and largest values are ``lo``, ``hi``.

    For callers that read the extremes elsewhere (the engine's one-image path reads them
    while it reads the data); ``finite`` refuses NaN (a NaN extreme) and Inf.
    """
    if finite and not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name}: contains NaN or Inf")
    if min_value is not None and lo < min_value:
        raise ValueError(f"{name}: values must be >= {min_value}, got min {lo}")
    if max_value is not None and hi > max_value:
        raise ValueError(f"{name}: values must be <= {max_value}, got max {hi}")


def check_int(x: object, name: str, *, min_value: int | None = None, max_value: int | None = None) -> int:
    """Return ``x`` as an int, refusing bools, floats and out-of-range values."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(x).__name__}")
    v = int(x)
    if min_value is not None and v < min_value:
        raise ValueError(f"{name}: must be >= {min_value}, got {v}")
    if max_value is not None and v > max_value:
        raise ValueError(f"{name}: must be <= {max_value}, got {v}")
    return v


def check_float(
    x: object,
    name: str,
    *,
    min_value: float | None = None,
    max_value: float | None = None,
    strict_min: bool = False,
) -> float:
    """Return ``x`` as a finite float within the given bounds."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    if min_value is not None and (v <= min_value if strict_min else v < min_value):
        raise ValueError(f"{name}: must be {'>' if strict_min else '>='} {min_value}, got {v}")
    if max_value is not None and v > max_value:
        raise ValueError(f"{name}: must be <= {max_value}, got {v}")
    return v


def check_choice(x: object, name: str, choices: Sequence[str]) -> str:
    """Return ``x`` if it is one of ``choices``."""
    if not isinstance(x, str) or x not in choices:
        raise ValueError(f"{name}: must be one of {', '.join(map(repr, choices))}, got {x!r}")
    return x
