"""Stroke -> thumbnail rendering (the image modality x_v).

As in the paper's setup: the stroke, in letter coordinates spanning
``[-1.5, 1.5]`` (y up), is drawn as a thick anti-aliased line (width 12 px on
a 400x400 canvas covering that box), the image is cropped to the bounding
box of the ink, padded to a square (aspect kept, character centred) and
reduced to ``size x size``; ink = 1, paper = 0, float32.

Two backends draw the same geometry:

- ``"engine"`` (default): the C++ rasteriser of ``cpp/data/render.hpp``
  (exact pen-disc coverage, 3x3 sub-samples per output pixel, all cores);
- ``"opencv"``: ``cv2.polylines`` with ``LINE_AA`` on the full-resolution
  crop, then ``cv2.resize(INTER_AREA)`` -- the reference implementation of
  the original pipeline, several times slower.

On UniPen digits the two differ by 0.009 per pixel on average (at most 0.2);
OpenCV's anti-aliased thick lines come out slightly wider than the nominal
width, the engine's are exact (see ``tests/test_data_render.py``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validate import as_array, check_choice, check_float, check_int

__all__ = ["render", "CANVAS", "LINE_WIDTH", "BOX"]

CANVAS = 400
LINE_WIDTH = 12
BOX = 1.5
_SHIFT = 4  # sub-pixel bits for cv2.polylines


def _render_cv(pts: list, size: int, ppu: float, width: int, out: np.ndarray) -> None:
    allp = pts[0] if len(pts) == 1 else np.concatenate(pts)
    lo = allp.min(axis=0)
    hi = allp.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1])) * ppu + width  # crop side in canvas px
    side = max(int(np.ceil(span - 1e-9)), 1)
    centre = (lo + hi) / 2.0
    canvas = np.zeros((side, side), dtype=np.uint8)
    scale = 1 << _SHIFT
    for p in pts:
        u = (p[:, 0] - centre[0]) * ppu + side / 2.0
        v = -(p[:, 1] - centre[1]) * ppu + side / 2.0
        # OpenCV pixel centres are at integer coordinates.
        q = np.round((np.stack([u, v], axis=1) - 0.5) * scale).astype(np.int32)
        if len(q) == 1:
            cv2.circle(canvas, (int(q[0, 0]), int(q[0, 1])), int(width * scale / 2), 255, -1, cv2.LINE_AA, _SHIFT)
        else:
            cv2.polylines(canvas, [q], False, 255, width, cv2.LINE_AA, _SHIFT)
    small = cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA)
    np.multiply(small, 1.0 / 255.0, out=out, casting="unsafe")


def _items(strokes: ArrayLike | Sequence[Any]) -> tuple[list, bool, np.ndarray | None]:
    """-> (list of lists of (n, 2) arrays, single?, regular batch array or None)."""
    if isinstance(strokes, np.ndarray) or not isinstance(strokes, (list, tuple)):
        arr = as_array(strokes, "strokes", ndim=(2, 3))
        if arr.shape[-1] != 2:
            raise ValueError(f"strokes: expected shape (n, 2) or (N, n, 2), got {arr.shape}")
        single = arr.ndim == 2
        if single:
            arr = arr[None]
        if arr.shape[1] == 0:
            raise ValueError(f"strokes: strokes have no points (shape {arr.shape})")
        return [[a] for a in arr], single, arr
    items = []
    for i, it in enumerate(strokes):
        if isinstance(it, (list, tuple)):
            if not it:
                raise ValueError(f"strokes[{i}]: empty list of strokes")
            items.append([as_array(p, f"strokes[{i}][{k}]", shape=(None, 2)) for k, p in enumerate(it)])
        else:
            items.append([as_array(it, f"strokes[{i}]", shape=(None, 2))])
    return items, False, None


def render(
    strokes: ArrayLike | Sequence[Any],
    size: int = 28,
    *,
    line_width: float = LINE_WIDTH,
    canvas: int = CANVAS,
    backend: str = "engine",
    supersample: int = 3,
    threads: int = 0,
    flat: bool = True,
) -> np.ndarray:
    """Render strokes to ``size x size`` float32 thumbnails in [0, 1] (ink = 1).

    ``strokes``: one stroke ``(n, 2)``, a batch ``(N, n, 2)``, or a list whose
    items are ``(n, 2)`` arrays or lists of them (multi-stroke characters), in
    letter coordinates (``[-1.5, 1.5]``, y up). Returns ``(N, size*size)``
    (``flat``) or ``(N, size, size)``; a single ``(n, 2)`` stroke gives one
    row/image without the batch axis. ``line_width`` is in pixels of a
    ``canvas``-pixel square spanning ``[-1.5, 1.5]``. ``backend`` is
    ``"engine"`` (C++, ``supersample`` x ``supersample`` sub-samples per
    pixel) or ``"opencv"``; ``threads`` 0 uses every core.
    """
    size = check_int(size, "size", min_value=2, max_value=4096)
    canvas = check_int(canvas, "canvas", min_value=8, max_value=100_000)
    line_width = check_float(line_width, "line_width", min_value=0.0, strict_min=True)
    backend = check_choice(backend, "backend", ("engine", "opencv"))
    supersample = check_int(supersample, "supersample", min_value=1, max_value=32)
    threads = check_int(threads, "threads", min_value=0)
    items, single, regular = _items(strokes)
    n = len(items)
    if backend == "engine":
        if regular is not None:
            npts = regular.shape[1]
            xy = regular.reshape(-1, 2)
            sp = np.arange(0, n * npts + 1, npts, dtype=np.int64)
            it = np.arange(n + 1, dtype=np.int64)
        else:
            flat_strokes = [p for parts in items for p in parts]
            xy = np.concatenate(flat_strokes) if flat_strokes else np.zeros((0, 2))
            sp = np.zeros(len(flat_strokes) + 1, dtype=np.int64)
            np.cumsum([len(p) for p in flat_strokes], out=sp[1:])
            it = np.zeros(n + 1, dtype=np.int64)
            np.cumsum([len(parts) for parts in items], out=it[1:])
        out = _core.data.render(xy, sp, it, size, float(canvas), line_width, supersample, threads)
        out = out.reshape(n, size, size)
    else:
        out = np.zeros((n, size, size), dtype=np.float32)
        ppu = canvas / (2.0 * BOX)
        width = max(int(round(line_width)), 1)
        nthreads = threads or (os.cpu_count() or 1)
        nthreads = max(1, min(nthreads, n // 64 + 1))

        def work(b: tuple[int, int]) -> None:
            for i in range(b[0], b[1]):
                _render_cv(items[i], size, ppu, width, out[i])

        bounds = np.linspace(0, n, nthreads + 1).astype(int)
        if nthreads == 1:
            work((0, n))
        else:
            with ThreadPoolExecutor(nthreads) as ex:
                list(ex.map(work, zip(bounds[:-1], bounds[1:])))
    if flat:
        out = out.reshape(n, size * size)
    return out[0] if single else out
