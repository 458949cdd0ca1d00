"""UniPen 1.0 isolated characters (train_r01_v07 layout).

The layout is ``<root>/data/<category>/<contributor>/.../*.dat`` (segment
files) and ``<root>/include/...`` (the pen data they ``.INCLUDE``). The text
is parsed by the C++ engine on all cores (``_core.data.parse_unipen_files``,
see ``cpp/data/unipen.hpp`` for the format rules); Python finds the files and
builds the samples.

Writers are ``<contributor>/<.WRITER_ID>``. Y points up in UniPen (pad
coordinates); every contributor of the shared copy was checked to be upright
as written, so no flip is applied.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from .. import _core
from .._validate import check_int
from ._sample import Sample

__all__ = ["load_unipen", "parse_unipen", "UNIPEN_CATEGORIES"]

UNIPEN_CATEGORIES = ("1a", "1b", "1c")


def _decode(b: bytes) -> str:
    try:
        return b.decode("utf-8")
    except UnicodeDecodeError:
        return b.decode("latin-1")


def _decode_all(items: list) -> list:
    """Decode a list of bytes at once (UTF-8, else latin-1 item by item)."""
    if not items:
        return []
    joined = b"\x00".join(items)
    try:
        out = joined.decode("utf-8").split("\x00")
    except UnicodeDecodeError:
        out = []
    if len(out) != len(items):  # undecodable, or a label holding a NUL byte itself
        return [_decode(b) for b in items]
    return out


def _to_samples(d: dict, names: Sequence[str], contributors: Sequence[str], splits: Sequence[str]) -> list:
    xy = d["xy"]
    sp = d["stroke_point"].tolist()
    strokes_all = [xy[a:b] for a, b in zip(sp[:-1], sp[1:])]
    files = d["file"].tolist()
    lines = d["line"].tolist()
    rates = d["rate"].tolist()
    ss = d["seg_stroke"].tolist()
    labels = _decode_all(d["label"])
    writers = _decode_all(d["writer"])
    nan = float("nan")
    out = []
    for i, (lab, wr) in enumerate(zip(labels, writers)):
        f = files[i]
        out.append(
            Sample(
                lab,
                f"{contributors[f]}/{wr or Path(names[f]).stem}",
                tuple(strokes_all[ss[i] : ss[i + 1]]),
                "unipen",
                splits[f],
                rates[i] if rates[i] > 0 else nan,
                f"{names[f]}:{lines[i]}",
            )
        )
    return out


def parse_unipen(text: str | bytes, name: str = "<text>", include_root: str | os.PathLike = "") -> list:
    """Parse one UniPen text (includes resolved below ``include_root``) into samples."""
    if isinstance(text, str):
        text = text.encode("utf-8")
    if not isinstance(text, bytes):
        raise TypeError(f"text: expected str or bytes, got {type(text).__name__}")
    d = _core.data.parse_unipen_text(text, str(name), str(include_root))
    return _to_samples(d, [str(name)], ["unipen"], [""])


def load_unipen(
    root: str | os.PathLike,
    categories: Sequence[str] = UNIPEN_CATEGORIES,
    *,
    threads: int = 0,
) -> list[Sample]:
    """Load every labelled ``.SEGMENT`` of the given categories of a UniPen copy.

    ``root`` holds ``data/`` and ``include/``. Files are read in sorted order,
    so the result is the same for any ``threads`` (0: all cores). Malformed
    files raise ``ValueError`` naming the file and line.
    """
    if not isinstance(root, (str, os.PathLike)):
        raise TypeError(f"root: expected a folder path, got {type(root).__name__}")
    threads = check_int(threads, "threads", min_value=0)
    if isinstance(categories, str):
        categories = (categories,)
    root = Path(root)
    if not (root / "data").is_dir():
        raise FileNotFoundError(f"{root}: not a UniPen copy (no data/ folder)")
    names, contributors, splits = [], [], []
    for cat in categories:
        if not isinstance(cat, str) or not cat or "/" in cat:
            raise ValueError(f"categories: bad category {cat!r}")
        folder = root / "data" / cat
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such UniPen category")
        for dirpath, dirnames, filenames in os.walk(folder):
            dirnames.sort()
            rel = Path(dirpath).relative_to(folder)
            contributor = rel.parts[0] if rel.parts else "unipen"
            for fn in sorted(filenames):
                names.append(os.path.join(dirpath, fn))
                contributors.append(contributor)
                splits.append(cat)
    d = _core.data.parse_unipen_files(names, str(root / "include"), threads)
    return _to_samples(d, names, contributors, splits)
