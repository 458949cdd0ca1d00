"""Atomic, versioned, checksummed files.

Every file the package writes goes through :func:`atomic_write`: the content
is written to a temporary file in the same folder, flushed and fsync'ed, then
renamed over the target, so an interruption leaves either the old file or the
new one, never half of one.

Array bundles (:func:`save_bundle`/:func:`load_bundle`) are ``.npz`` files
holding named arrays plus a JSON header (``__header__``) with the kind of file,
its format version, free-form metadata and a SHA-256 over every array, checked
on load. They are read with ``allow_pickle=False``: nothing is ever unpickled.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, TypeVar

import numpy as np

__all__ = ["atomic_write", "save_bundle", "load_bundle", "FileFormatError"]

_HEADER_KEY = "__header__"

if TYPE_CHECKING:  # typing.ParamSpec is Python 3.10+; annotations are not evaluated at run time
    from typing import ParamSpec

    _P = ParamSpec("_P")
_R = TypeVar("_R")


class FileFormatError(ValueError):
    """A file is truncated, corrupted, of another kind or of an unsupported version."""


def refuse_malformed(load: Callable[_P, _R]) -> Callable[_P, _R]:
    """Decorate a file loader: malformed content found while rebuilding an object
    (a missing header entry, an array of the wrong rank ...) becomes a
    :class:`FileFormatError` naming the file, instead of a KeyError/IndexError.
    The path is the loader's last positional argument (or ``path=``)."""

    @functools.wraps(load)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        try:
            return load(*args, **kwargs)
        except (KeyError, IndexError, AttributeError, OverflowError, ZeroDivisionError) as exc:
            path = kwargs.get("path", args[-1] if args else "?")
            raise FileFormatError(f"{path}: malformed file content ({type(exc).__name__}: {exc})") from None

    return wrapper


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(f)`` on a temporary binary file, then move it onto ``path``."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return path


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype.str).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_bundle(
    path: str | os.PathLike,
    arrays: Mapping[str, np.ndarray],
    *,
    kind: str,
    version: int,
    meta: Mapping[str, Any] | None = None,
    compress: bool = False,
) -> Path:
    """Write named arrays and a JSON header atomically to an ``.npz`` file."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in arrays.items():
        if k == _HEADER_KEY:
            raise ValueError(f"array name {k!r} is reserved")
        if v.dtype == object:
            raise TypeError(f"array {k!r} has dtype object; only plain arrays can be saved")
    header = {
        "kind": kind,
        "version": int(version),
        "meta": dict(meta or {}),
        "sha256": _digest(arrays),
    }
    payload: dict[str, Any] = dict(arrays)  # Any: numpy types savez(**kwds) as ArrayLike next to allow_pickle: bool
    payload[_HEADER_KEY] = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)

    def write(f: IO[bytes]) -> None:
        (np.savez_compressed if compress else np.savez)(f, **payload)

    return atomic_write(path, write)


# A member may inflate at most this many times its compressed size once the
# whole archive declares more than _BOMB_FLOOR bytes (deflate tops out near
# 1032:1; real arrays of letters and motions compress far less).
_MAX_RATIO = 1000
_BOMB_FLOOR = 256 << 20


def _physical_memory() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not available: no limit from it
        return 1 << 62


def check_archive_sizes(data: bytes, name: str | os.PathLike) -> None:
    """Refuse an ``.npz`` whose members declare more uncompressed bytes than is
    plausible (a zip bomb) before anything is inflated: more than half of this
    machine's memory, or, beyond 256 MiB, more than 1000 times the file's size.
    Raises :class:`FileFormatError` naming the file. (zipfile stops reading a
    member at its declared size, so the declared sizes bound what a load can
    allocate.)"""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            declared = sum(max(int(i.file_size), 0) for i in zf.infolist())
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, OverflowError) as exc:
        raise FileFormatError(f"{name}: unreadable or truncated ({type(exc).__name__}: {exc})") from None
    limit = _physical_memory() // 2
    if declared > limit or (declared > _BOMB_FLOOR and declared > _MAX_RATIO * max(len(data), 1)):
        raise FileFormatError(
            f"{name}: its arrays would inflate to {declared / 2**20:.0f} MiB from a "
            f"{len(data) / 2**20:.1f} MiB file (refused: a zip bomb or a corrupted directory)"
        )


def load_bundle(
    path: str | os.PathLike, *, kind: str, versions: tuple[int, ...]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a bundle written by :func:`save_bundle`, checking kind, version and checksum.

    Returns ``(arrays, header)``; raises :class:`FileFormatError` naming the
    file and the problem, or ``FileNotFoundError``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        data = path.read_bytes()
        check_archive_sizes(data, path)
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            if _HEADER_KEY not in z.files:
                raise FileFormatError(f"{path}: not an assocvae {kind} file (no header)")
            header = json.loads(bytes(z[_HEADER_KEY]).decode("utf-8"))
            arrays = {k: z[k] for k in z.files if k != _HEADER_KEY}
    except FileFormatError:
        raise
    except (
        zipfile.BadZipFile,
        zlib.error,
        EOFError,
        OSError,
        ValueError,
        KeyError,
        UnicodeDecodeError,
        NotImplementedError,
        OverflowError,
        MemoryError,
        RuntimeError,
    ) as exc:
        raise FileFormatError(f"{path}: unreadable or truncated ({type(exc).__name__}: {exc})") from None
    if not isinstance(header, dict) or header.get("kind") != kind:
        got = header.get("kind") if isinstance(header, dict) else None
        raise FileFormatError(f"{path}: expected an assocvae {kind!r} file, got {got!r}")
    if header.get("version") not in versions:
        raise FileFormatError(
            f"{path}: format version {header.get('version')!r} is not supported "
            f"(this assocvae reads {', '.join(map(str, versions))})"
        )
    if header.get("sha256") != _digest(arrays):
        raise FileFormatError(f"{path}: checksum mismatch, the file is corrupted")
    if not isinstance(header.setdefault("meta", {}), dict):
        raise FileFormatError(f"{path}: the header's meta is not a mapping")
    return arrays, header
