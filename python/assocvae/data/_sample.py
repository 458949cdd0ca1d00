"""The sample type shared by every source, and stroke preprocessing."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validate import as_array, check_int

__all__ = ["Sample", "single_stroke", "preprocess", "resample", "normalize"]


@dataclass(eq=False)
class Sample:
    """One handwritten character.

    ``strokes`` is a tuple of ``(n_k, 2)`` float64 arrays of pen-down points
    in the source's units with **y pointing up** (loaders flip sources whose
    y grows downwards). ``source`` is ``"uji"``, ``"unipen"`` or
    ``"synthetic"``; ``split`` is the source's own train/test tag
    (``"trn"``/``"tst"`` for UJI, the category ``"1a"``/``"1b"``/``"1c"``
    for UniPen, ``""`` otherwise); ``rate`` the sampling rate in points per
    second (``nan`` if unknown); ``origin`` names the file and line;
    ``extra`` holds source-specific data (e.g. the sigma-lognormal parameters
    of synthetic and augmented samples). Samples compare by identity.
    """

    label: str
    writer: str
    strokes: tuple
    source: str
    split: str = ""
    rate: float = float("nan")
    origin: str = ""
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def num_strokes(self) -> int:
        """Number of pen-down strokes."""
        return len(self.strokes)

    @property
    def num_points(self) -> int:
        """Total number of points over all strokes."""
        return int(sum(len(s) for s in self.strokes))


def single_stroke(samples: Sequence[Sample]) -> list[Sample]:
    """Keep the samples written with exactly one pen-down stroke (as in the paper) that moves the pen.

    A stroke whose points all coincide draws no letter (a pen path of size zero, so no
    shape or size to learn or score): 44 of the shared UniPen copy's 66,495 single
    strokes are such dots, most of them the dot of an ``i`` or ``j`` labelled alone.
    They are left out too.
    """
    return [s for s in samples if len(s.strokes) == 1 and _moves(s.strokes[0])]


def _moves(stroke: np.ndarray) -> bool:
    """Whether a stroke's points do not all coincide."""
    pts = np.asarray(stroke)
    return len(pts) >= 2 and bool(np.any(pts != pts[0]))


def _check_n_points(n_points: object) -> int:
    return check_int(n_points, "n_points", min_value=2, max_value=100_000)


def resample(
    strokes: np.ndarray | Sequence[ArrayLike], n_points: int = 100, *, normalize: bool = True, threads: int = 0
) -> np.ndarray:
    """Resample polylines to ``n_points`` points equally spaced in arc length.

    ``strokes`` is one ``(m, 2)`` array or a sequence of them; returns
    ``(n_points, 2)`` or ``(N, n_points, 2)`` float64. With ``normalize`` the
    result is centred on its mean and scaled into ``[-1.5, 1.5]`` keeping the
    aspect (see :func:`normalize`).
    """
    n_points = _check_n_points(n_points)
    threads = check_int(threads, "threads", min_value=0)
    if strokes is None or isinstance(strokes, (str, bytes)) or not hasattr(strokes, "__iter__"):
        raise TypeError(f"strokes: expected an (m, 2) array or a sequence of them, got {type(strokes).__name__}")
    single = isinstance(strokes, np.ndarray) and strokes.ndim == 2
    seq = [strokes] if single else list(strokes)
    if not seq:
        return np.zeros((0, n_points, 2))
    arrs = [
        s
        if isinstance(s, np.ndarray) and s.ndim == 2 and s.shape[1] == 2 and s.dtype.kind == "f" and len(s)
        else as_array(s, f"strokes[{i}]", shape=(None, 2))
        for i, s in enumerate(seq)
    ]
    offsets = np.zeros(len(arrs) + 1, dtype=np.int64)
    np.cumsum([len(a) for a in arrs], out=offsets[1:])
    xy = np.concatenate(arrs).astype(np.float64, copy=False)
    if not np.all(np.isfinite(xy)):
        bad = int(np.searchsorted(offsets, np.flatnonzero(~np.isfinite(xy).all(axis=1))[0], side="right") - 1)
        raise ValueError(f"strokes[{bad}]: contains NaN or Inf")
    if xy.size and np.max(np.abs(xy)) > 1e100:
        bad = int(np.searchsorted(offsets, np.flatnonzero(np.abs(xy).max(axis=1) > 1e100)[0], side="right") - 1)
        raise ValueError(f"strokes[{bad}]: values of magnitude above 1e+100 are refused")
    out = _core.data.resample(xy, offsets, n_points, bool(normalize), threads)
    return out[0] if single else out


def normalize(points: ArrayLike) -> np.ndarray:
    """Centre ``(n, 2)`` or ``(N, n, 2)`` points on their mean and scale into [-1.5, 1.5].

    The scale is ``1.5 / max |p - mean|`` over both axes, so the aspect ratio
    is kept and the longer side touches the box.
    """
    p = as_array(points, "points", ndim=(2, 3))
    if p.shape[-1] != 2:
        raise ValueError(f"points: expected shape (n, 2) or (N, n, 2), got {p.shape}")
    centred = p - p.mean(axis=-2, keepdims=True)
    r = np.abs(centred).max(axis=(-2, -1), keepdims=True)
    return np.where(r > 0, centred * (1.5 / np.where(r > 0, r, 1.0)), centred)


def preprocess(samples: Sequence[Sample], n_points: int = 100, *, threads: int = 0) -> np.ndarray:
    """Strokes of each sample -> ``(N, n_points, 2)`` normalised, arc-length resampled.

    A multi-stroke sample is resampled along its strokes joined in writing
    order (the pen-up jump included); the paper's data are single strokes.
    """
    n_points = _check_n_points(n_points)
    polys = []
    for i, s in enumerate(samples):
        if not isinstance(s, Sample):
            raise TypeError(f"samples[{i}]: expected a Sample, got {type(s).__name__}")
        polys.append(s.strokes[0] if len(s.strokes) == 1 else np.concatenate(s.strokes))
    return resample(polys, n_points, normalize=True, threads=threads).reshape(len(polys), n_points, 2)
