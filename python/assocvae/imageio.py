"""Letter images from the outside world: photos, scans, drawings.

:func:`preprocess_image` turns a picture of one handwritten letter into the
28x28 representation the models were trained on: grayscale, ink = 1, the
background flattened, thresholded (Otsu), specks removed, cropped to the ink,
the stroke redrawn at the width of the training renderer (so a felt pen and a
fine pen give the same input), centred in a square and reduced to 28x28.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array, check_choice, check_int

__all__ = ["load_image", "decode_image", "preprocess_image", "load_letter_images", "training_stroke_width"]

_WORK = 112  # working resolution of the longer ink side before the final reduction


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read a PNG/JPEG/... file as a float32 grayscale array in [0, 1] (alpha composited on white)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.size == 0:
        raise ValueError(f"{path}: not a readable image (corrupt or unsupported format)")
    return _gray(raw)


def decode_image(data: bytes | bytearray | memoryview, name: str = "image") -> np.ndarray:
    """Decode the bytes of a PNG/JPEG/... file like :func:`load_image` reads the file."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"{name}: expected the bytes of an image file, got {type(data).__name__}")
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size == 0:
        raise ValueError(f"{name}: empty (no bytes)")
    raw = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if raw is None or raw.size == 0:
        raise ValueError(f"{name}: not a readable image (corrupt or unsupported format)")
    return _gray(raw)


def _gray(raw: np.ndarray) -> np.ndarray:
    """A decoded image (8 or 16 bit, gray, BGR or BGRA) -> float32 gray in [0, 1], alpha on white."""
    img: np.ndarray = raw.astype(np.float32)
    img /= 65535.0 if raw.dtype == np.uint16 else 255.0
    if img.ndim == 3 and img.shape[2] == 4:
        alpha = img[:, :, 3:4]
        img = img[:, :, :3] * alpha + (1.0 - alpha)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(img, dtype=np.float32)


@functools.lru_cache(maxsize=4)
def training_stroke_width(size: int = 28) -> float:
    """Stroke width in pixels of the training renderer at ``size``, measured on a rendered circle."""
    from .data import render

    t = np.linspace(0.0, 2.0 * np.pi, 100)
    circle = np.stack([1.5 * np.cos(t), 1.5 * np.sin(t)], axis=1)
    img = np.asarray(render(circle[None], size=size), dtype=np.float64).reshape(size, size)
    ink = float(img.sum())
    w = ink / (np.pi * size)
    for _ in range(5):  # the centre line of the ring has diameter size - w
        w = ink / (np.pi * max(size - w, 1.0))
    return float(w)


def _ink_map(gray: np.ndarray, ink: str) -> np.ndarray:
    """Ink strength in [0, 1] with the background flattened (uneven light, grey paper)."""
    if ink == "auto":
        ink = "dark" if float(np.median(gray)) >= 0.5 else "light"
    g = gray if ink == "dark" else 1.0 - gray
    k = max(3, (min(g.shape) // 8) | 1)
    background = cv2.dilate(g, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    background = cv2.GaussianBlur(background, (0, 0), k / 3.0)
    strength = np.clip(background - g, 0.0, None)
    top = float(np.percentile(strength, 99.9))
    if top <= 1e-3:
        raise ValueError("image: no ink found (blank or uniform image)")
    return np.clip(strength / top, 0.0, 1.0).astype(np.float32)


def _largest_components(mask: np.ndarray, keep_fraction: float = 0.08) -> np.ndarray:
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        raise ValueError("image: no ink found after thresholding")
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = 1 + np.flatnonzero(areas >= keep_fraction * areas.max())
    return np.isin(lab, keep)


def _skeleton(mask: np.ndarray) -> np.ndarray:
    """Morphological skeleton (union of erosion residues); enough to redraw the stroke."""
    img: np.ndarray = mask.astype(np.uint8)
    el = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    skel: np.ndarray = np.zeros_like(img)
    while img.any():
        eroded = cv2.erode(img, el)
        skel |= img - cv2.dilate(eroded, el)
        img = eroded
    return skel.astype(bool)


def preprocess_image(
    image: ArrayLike, *, size: int = 28, ink: str = "auto", stroke_width: float | None = None
) -> np.ndarray:
    """Turn a picture of one letter into a flat ``size*size`` float32 image with ink = 1.

    ``image``: 2-D grayscale or H x W x 3 (BGR) array, uint8 or float in [0, 1].
    ``ink``: "dark" (pen on paper), "light" (chalk on board) or "auto" (decided from the median).
    ``stroke_width``: width in output pixels to redraw the stroke at (default: the training renderer's).
    """
    size = check_int(size, "size", min_value=8, max_value=512)
    check_choice(ink, "ink", ("auto", "dark", "light"))
    if image is None or isinstance(image, (str, bytes)):
        raise TypeError(f"image: expected an array, got {type(image).__name__} (use load_image for files)")
    try:
        arr = np.asarray(image)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"image: cannot be read as an array ({exc})") from None
    if arr.dtype == np.uint8:
        arr = arr.astype(np.float32) / 255.0
    arr = as_array(arr, "image", dtype=np.float32, ndim=(2, 3))
    if arr.ndim == 3:
        if arr.shape[2] not in (3, 4):
            raise ValueError(f"image: expected H x W, H x W x 3 or H x W x 4, got shape {arr.shape}")
        arr = cv2.cvtColor(np.ascontiguousarray(arr[:, :, :3]), cv2.COLOR_BGR2GRAY)
    if min(arr.shape) < 8:
        raise ValueError(f"image: too small ({arr.shape}); need at least 8 x 8 pixels")
    if arr.min() < 0.0 or arr.max() > 1.0:
        raise ValueError("image: float images must lie in [0, 1]")
    strength = _ink_map(arr, ink)
    level, _ = cv2.threshold((strength * 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    mask = _largest_components(strength * 255 > max(level, 40))
    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    crop = mask[y0:y1, x0:x1].astype(np.uint8)
    scale = _WORK / max(crop.shape)
    work = (
        cv2.resize(
            crop * 255,
            (max(1, round(crop.shape[1] * scale)), max(1, round(crop.shape[0] * scale))),
            interpolation=cv2.INTER_AREA,
        )
        > 127
    )
    width = training_stroke_width(size) if stroke_width is None else float(stroke_width)
    radius_work = max(0.5, 0.5 * width * _WORK / size)
    pad = int(np.ceil(radius_work)) + 2
    skel = _skeleton(np.pad(work, pad))
    dist = cv2.distanceTransform((~skel).astype(np.uint8), cv2.DIST_L2, 5)
    # anti-aliased redraw: coverage falls off linearly over one working pixel at the rim
    redrawn = np.clip(radius_work + 0.5 - dist, 0.0, 1.0).astype(np.float32)
    ys, xs = np.nonzero(redrawn > 0)
    redrawn = redrawn[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]
    h, w = redrawn.shape
    side = max(h, w)
    square = np.zeros((side, side), np.float32)
    square[(side - h) // 2 : (side - h) // 2 + h, (side - w) // 2 : (side - w) // 2 + w] = redrawn
    out = cv2.resize(square, (size, size), interpolation=cv2.INTER_AREA)
    peak = float(out.max())
    if peak > 0:
        out = np.clip(out / peak, 0.0, 1.0)
    return out.reshape(-1).astype(np.float32)


def load_letter_images(
    paths: str | os.PathLike | Iterable[str | os.PathLike], *, size: int = 28, ink: str = "auto"
) -> np.ndarray:
    """Read and preprocess several image files -> (N, size*size) float32."""
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    if not paths:
        raise ValueError("paths: no image files given")
    return np.stack([preprocess_image(load_image(p), size=size, ink=ink) for p in paths])
