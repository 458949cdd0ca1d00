"""Letter images from the outside world: photos, scans, drawings.

:func:`preprocess_image` turns a picture of one handwritten letter into the
28x28 representation the models were trained on: grayscale, ink = 1, the
background flattened, thresholded (Otsu), specks removed, cropped to the ink,
the stroke redrawn at the width of the training renderer (so a felt pen and a
fine pen give the same input), centred in a square and reduced to 28x28.
"""

from __future__ import annotations

import functools
import io
import os
import queue
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import BinaryIO, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array, check_choice, check_int

try:  # Intel's ISA-L inflates about twice as fast as zlib; the output is the same
    from isal import isal_zlib as _inflate
except ImportError:  # pragma: no cover - platforms without its wheel
    import zlib as _inflate  # type: ignore[no-redef]
_InflateError = cast("type[Exception]", _inflate.error)  # zlib.error, or ISA-L's

__all__ = [
    "load_image",
    "decode_image",
    "image_size",
    "MAX_PIXELS",
    "WORK_SIDE",
    "preprocess_image",
    "load_letter_images",
    "training_stroke_width",
]

_WORK = 112  # working resolution of the longer ink side before the final reduction
#: Pictures are reduced to at most this many pixels on their longer side before the ink is looked
#: for: a letter photographed at 12 or 50 megapixels holds no more of its shape than at this size,
#: and the background estimate's cost grows with the area times the kernel's side.
WORK_SIDE = 1024
#: Larger pictures are refused (a file that size is not one letter, or a decompression bomb).
MAX_PIXELS = 50_000_000


def _jpeg_size(buf: bytes) -> tuple[int, int] | None:
    i = 2
    while i + 9 < len(buf):
        if buf[i] != 0xFF:
            return None
        marker = buf[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        length = int.from_bytes(buf[i + 2 : i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(buf[i + 7 : i + 9], "big"), int.from_bytes(buf[i + 5 : i + 7], "big")
        i += 2 + length
    return None


def image_size(head: bytes) -> tuple[int, int] | None:
    """(width, height) from the first bytes of a PNG or JPEG file; None for other formats."""
    if head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) >= 24:
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    if head[:2] == b"\xff\xd8":
        return _jpeg_size(head)
    return None


def _refuse_over_max(name: str, w: int, h: int) -> None:
    if w * h > MAX_PIXELS:
        raise ValueError(
            f"{name}: {w} x {h} pixels ({w * h / 1e6:.0f} megapixels) is larger than the "
            f"{MAX_PIXELS / 1e6:.0f} megapixels accepted; reduce the picture first"
        )


def _to_work_side(arr: np.ndarray) -> np.ndarray:
    """A picture reduced (area averaging) to :data:`WORK_SIDE` on its longer side, if larger."""
    f = WORK_SIDE / max(arr.shape[:2])
    if f >= 1.0:
        return arr
    dsize = (max(8, round(arr.shape[1] * f)), max(8, round(arr.shape[0] * f)))
    return cv2.resize(np.ascontiguousarray(arr), dsize, interpolation=cv2.INTER_AREA)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> samples a pixel (palettes: OpenCV)
_PNG_GROUP = 1 << 20  # compressed bytes inflated at a time


def _png_header(head: bytes) -> tuple[int, int, int, int] | None:
    """(width, height, channels, bit depth) of a PNG the fast path reads -- not interlaced, 8 or 16
    bits a sample, grey / grey + alpha / RGB / RGBA -- from its first 33 bytes; None otherwise."""
    if len(head) < 33 or head[:8] != _PNG_SIGNATURE or head[8:16] != b"\x00\x00\x00\x0dIHDR":
        return None
    w, h = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    depth, colour, compression, filtering, interlace = head[24:29]
    if depth not in (8, 16) or colour not in _PNG_CHANNELS or (compression, filtering, interlace) != (0, 0, 0):
        return None
    if min(w, h) < 1 or w * h > MAX_PIXELS:
        return None
    return w, h, _PNG_CHANNELS[colour], depth


def _png_reduced(stream: BinaryIO, factor: int) -> np.ndarray | None:
    """A large PNG read from ``stream`` straight to grey reduced by ``factor`` (block means), or None
    where the fast path does not apply or the file does not decode (OpenCV then decodes it, or says
    why it cannot).

    The file is read in pieces of at most a megabyte (every chunk's CRC checked) and its zlib stream
    inflated (ISA-L where installed) on this thread, while a second thread unfilters, greys and
    averages the rows in the engine (``_core.data.PngRowReducer``): the two halves of the work
    overlap, and neither the file nor the full-size picture is ever held in memory. On a
    50-megapixel colour photo this is twice as fast as decoding it whole (benchmarks/bench_photo.py)."""
    info = _png_header(stream.read(33))
    if info is None:
        return None
    w, h, channels, depth = info
    stream.seek(8)
    from ._core import data as _data

    reducer = _data.PngRowReducer(w, h, channels, depth, factor)
    pieces: queue.Queue[bytes | None] = queue.Queue(maxsize=8)
    failed: list[BaseException] = []

    def rows() -> None:
        while (piece := pieces.get()) is not None:
            if not failed:
                try:
                    reducer.feed(piece)
                except Exception as exc:  # noqa: BLE001 - keep draining, or the inflating side would block
                    failed.append(exc)

    worker = threading.Thread(target=rows, name="assocvae-png-rows", daemon=True)
    worker.start()
    inflater = _inflate.decompressobj()
    ok = False
    try:
        group = bytearray()
        while not failed:
            head = stream.read(8)
            if len(head) < 8:
                break  # no IEND
            n, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if kind == b"tRNS" or n > 0x7FFFFFFF:
                break  # a colour key (OpenCV's affair), or not a chunk
            crc = _inflate.crc32(kind)
            while n > 0:  # the chunk's data, in pieces of at most _PNG_GROUP bytes
                body = stream.read(min(n, _PNG_GROUP))
                if not body:
                    break
                n -= len(body)
                crc = _inflate.crc32(body, crc)
                if kind == b"IDAT":
                    group += body
                    if len(group) >= _PNG_GROUP:
                        pieces.put(inflater.decompress(group))
                        group = bytearray()
            if n > 0 or stream.read(4) != crc.to_bytes(4, "big"):
                break  # truncated or corrupt
            if kind == b"IEND":
                pieces.put(inflater.decompress(group))
                ok = inflater.eof
                break
    except _InflateError:
        ok = False
    finally:
        pieces.put(None)
        worker.join()
    if not ok or failed or not reducer.complete:
        return None
    return reducer.result()


def _reduced_png_factor(head: bytes) -> int:
    """The block size the fast path reduces a PNG by (>= 2), or 0 where it would not be used."""
    info = _png_header(head)
    if info is None:
        return 0
    factor = max(info[0], info[1]) // WORK_SIDE
    return factor if factor >= 2 else 0


def _decode(buf: np.ndarray, name: str) -> np.ndarray:
    """Decode file bytes, refusing pictures over :data:`MAX_PIXELS`; large JPEGs are decoded reduced
    (by 2, 4 or 8, to no less than :data:`WORK_SIDE` on the longer side), which is several times faster."""
    if buf.size == 0:
        raise ValueError(f"{name}: empty (no bytes)")
    size = image_size(buf[:65536].tobytes())
    flags = cv2.IMREAD_UNCHANGED
    if size is not None:
        w, h = size
        _refuse_over_max(name, w, h)
        factor = _reduced_png_factor(buf[:33].tobytes())
        if factor:
            reduced = _png_reduced(io.BytesIO(buf.data), factor)
            if reduced is not None:
                return reduced
        if buf[:2].tobytes() == b"\xff\xd8":
            for factor, mode in (
                (8, cv2.IMREAD_REDUCED_COLOR_8),
                (4, cv2.IMREAD_REDUCED_COLOR_4),
                (2, cv2.IMREAD_REDUCED_COLOR_2),
            ):
                if max(w, h) // factor >= WORK_SIDE:
                    flags = mode
                    break
    raw = cv2.imdecode(buf, flags)
    if raw is None or raw.size == 0:
        raise ValueError(f"{name}: not a readable image (corrupt or unsupported format)")
    _refuse_over_max(name, raw.shape[1], raw.shape[0])  # formats whose header is not read above
    return _gray(raw)


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read a PNG/JPEG/... file as a float32 grayscale array in [0, 1] (alpha composited on white).

    Pictures over :data:`MAX_PIXELS` are refused with a ValueError; large JPEGs are decoded at a
    half, quarter or eighth of their size, no smaller than :data:`WORK_SIDE` on the longer side.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    with open(path, "rb", buffering=_PNG_GROUP) as f:
        head = f.read(33)
        size = image_size(head)
        if size is not None and head[:8] == _PNG_SIGNATURE:
            _refuse_over_max(str(path), *size)
        factor = _reduced_png_factor(head)
        if factor:  # a large PNG: streamed from the file, never held whole
            f.seek(0)
            reduced = _png_reduced(f, factor)
            if reduced is not None:
                return reduced
    return _decode(np.fromfile(str(path), dtype=np.uint8), str(path))


def decode_image(data: bytes | bytearray | memoryview, name: str = "image") -> np.ndarray:
    """Decode the bytes of a PNG/JPEG/... file like :func:`load_image` reads the file."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"{name}: expected the bytes of an image file, got {type(data).__name__}")
    return _decode(np.frombuffer(data, dtype=np.uint8), name)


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
    # the paper's brightness, estimated on a copy reduced to at most 256 pixels a side (the estimate
    # is smooth: a dilation by an eighth of the picture, then a blur), then brought back to size
    f = min(1.0, 256.0 / max(g.shape))
    small = (
        g
        if f >= 1.0
        else cv2.resize(g, (max(8, round(g.shape[1] * f)), max(8, round(g.shape[0] * f))), interpolation=cv2.INTER_AREA)
    )
    k = max(3, (min(small.shape) // 8) | 1)
    background = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    background = cv2.GaussianBlur(background, (0, 0), k / 3.0)
    if f < 1.0:
        # the dilation of the full picture is never below the picture: keep that where the copy lost it
        background = np.maximum(cv2.resize(background, (g.shape[1], g.shape[0]), interpolation=cv2.INTER_LINEAR), g)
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
    if arr.ndim in (2, 3):
        _refuse_over_max("image", arr.shape[1], arr.shape[0])
    if (  # reduced before the conversion to float, which costs as much as the rest on a large photo
        arr.ndim in (2, 3)
        and (arr.ndim == 2 or arr.shape[2] in (3, 4))
        and arr.dtype in (np.uint8, np.uint16, np.float32, np.float64)
        and min(arr.shape[:2]) >= 8
    ):
        arr = _to_work_side(arr.astype(np.float32) if arr.dtype == np.float64 else arr)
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
    arr = _to_work_side(arr)  # the arrays of other dtypes, cast above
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
