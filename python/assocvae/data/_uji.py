"""UJI Pen Characters v2 (UCI dataset 177, CC BY 4.0).

Text format: ``//`` comment lines, then per character::

    WORD <char> <trn|tst>_<site>_W<nn>-<rep>
    NUMSTROKES n
    POINTS k # x1 y1 x2 y2 ...      (n lines)

Coordinates are integers (100 units per mm) with y growing downwards; the
loader flips y so that samples point up like every other source.
"""

from __future__ import annotations

import os
import re
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ._sample import Sample

__all__ = ["load_uji", "parse_uji", "download_uji", "UJI_URL"]

UJI_URL = "https://archive.ics.uci.edu/ml/machine-learning-databases/uji-penchars/version2/ujipenchars2.txt"

_ID = re.compile(r"^(trn|tst)_(.+)_(W\d+)-(\d+)$")


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def parse_uji(text: str, name: str = "<text>") -> list[Sample]:
    """Parse UJI Pen Characters v2 text; ``name`` is used in error messages."""
    if not isinstance(text, str):
        raise TypeError(f"text: expected str, got {type(text).__name__}")
    lines = text.splitlines()
    samples: list[Sample] = []
    i = 0
    n = len(lines)

    def err(lineno: int, what: str) -> ValueError:
        return ValueError(f"{name}:{lineno}: {what}")

    def next_content(j: int) -> int:
        while j < n and (not lines[j].strip() or lines[j].lstrip().startswith("//")):
            j += 1
        return j

    i = next_content(0)
    while i < n:
        parts = lines[i].split()
        if len(parts) != 3 or parts[0] != "WORD":
            raise err(i + 1, f"expected 'WORD <char> <id>', got {lines[i].strip()[:60]!r}")
        label, ident = parts[1], parts[2]
        m = _ID.match(ident)
        if not m:
            raise err(i + 1, f"bad sample id {ident!r} (expected trn|tst_<site>_W<nn>-<rep>)")
        split, site, writer, _rep = m.groups()
        word_line = i + 1
        i = next_content(i + 1)
        if i >= n:
            raise err(word_line, "truncated: NUMSTROKES missing")
        parts = lines[i].split()
        if len(parts) != 2 or parts[0] != "NUMSTROKES" or not parts[1].isdigit():
            raise err(i + 1, f"expected 'NUMSTROKES <n>', got {lines[i].strip()[:60]!r}")
        nstrokes = int(parts[1])
        if nstrokes < 1:
            raise err(i + 1, "empty strokes: NUMSTROKES must be >= 1")
        strokes = []
        for _ in range(nstrokes):
            i = next_content(i + 1)
            if i >= n:
                raise err(n, f"truncated: expected {nstrokes} POINTS lines for {ident}")
            head, sep, tail = lines[i].partition("#")
            hp = head.split()
            if not sep or len(hp) != 2 or hp[0] != "POINTS" or not hp[1].isdigit():
                raise err(i + 1, f"expected 'POINTS <k> # x y ...', got {lines[i].strip()[:60]!r}")
            k = int(hp[1])
            if k < 1:
                raise err(i + 1, "empty strokes: POINTS must be >= 1")
            try:
                vals = np.array(tail.split(), dtype=np.float64)
            except ValueError:
                raise err(i + 1, "non-numeric coordinate") from None
            if vals.size != 2 * k:
                raise err(i + 1, f"wrong point count: POINTS {k} needs {2 * k} values, got {vals.size}")
            pts = vals.reshape(k, 2).copy()
            pts[:, 1] *= -1.0  # y grows downwards in UJI
            strokes.append(pts)
        samples.append(
            Sample(
                label=label,
                writer=f"{site}_{writer}",
                strokes=tuple(strokes),
                source="uji",
                split=split,
                origin=f"{name}:{word_line}",
            )
        )
        i = next_content(i + 1)
    return samples


def load_uji(path: str | os.PathLike) -> list[Sample]:
    """Read ``ujipenchars2.txt`` (UTF-8, falling back to latin-1) into samples.

    Labels keep non-ASCII characters (``ñ``, ...); ``writer`` is
    ``<site>_W<nn>`` and ``split`` the file's ``trn``/``tst`` tag. Malformed
    input raises ``ValueError`` naming the file and line.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a file path, got {type(path).__name__}")
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file (download it with download_uji)")
    return parse_uji(_decode(p.read_bytes()), str(p))


def download_uji(
    dest: str | os.PathLike,
    *,
    url: str = UJI_URL,
    timeout: float = 60.0,
    opener: Callable | None = None,
) -> Path:
    """Download ``ujipenchars2.txt`` from UCI to ``dest`` (a file or folder), atomically.

    ``opener(url, timeout=...)`` defaults to :func:`urllib.request.urlopen`.
    Raises ``ConnectionError`` with a clear message when offline, and
    ``ValueError`` if the payload is not UJI text.
    """
    if not isinstance(dest, (str, os.PathLike)):
        raise TypeError(f"dest: expected a path, got {type(dest).__name__}")
    dest = Path(dest)
    if dest.is_dir():
        dest = dest / "ujipenchars2.txt"
    opener = opener or urllib.request.urlopen
    try:
        with opener(url, timeout=timeout) as resp:
            data = resp.read()
    except (urllib.error.URLError, OSError, TimeoutError) as exc:
        raise ConnectionError(
            f"could not download UJI Pen Characters from {url} ({exc}); are you offline? "
            f"Download the file by hand and pass its path instead."
        ) from None
    text = _decode(data)
    parse_uji(text, url)  # refuse anything that is not UJI text
    atomic_write(dest, lambda f: f.write(data))
    return dest
