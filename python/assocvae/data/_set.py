"""HandwritingSet: the (stroke, image) pairs the model learns from."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._io import load_bundle, refuse_malformed, save_bundle
from .._validate import as_array, check_int
from ._render import render
from ._sample import Sample, preprocess

__all__ = ["HandwritingSet", "Item", "writer_split_indices"]

_KIND = "handwriting-set"
_VERSION = 1


@dataclass(frozen=True)
class Item:
    """One pair: stroke ``(100, 2)``, image ``(784,)``, label, writer."""

    stroke: np.ndarray
    image: np.ndarray
    label: str
    writer: str


def _check_fractions(fractions: ArrayLike) -> np.ndarray:
    f = as_array(fractions, "fractions", shape=(None,), min_value=0.0)
    if len(f) not in (2, 3) or not np.isclose(f.sum(), 1.0) or np.any(f <= 0):
        raise ValueError(f"fractions: expected 2 or 3 positive values summing to 1, got {tuple(f)}")
    return f


def writer_split_indices(writers: ArrayLike, fractions: ArrayLike = (0.8, 0.1, 0.1), *, seed: int = 0) -> tuple:
    """Writer-independent split of sample indices: each writer's samples all go to one part.

    Writers are shuffled with ``seed`` and assigned in turn to the first part
    until it holds its fraction of the samples, then the next. Every part
    gets at least one writer when there are enough writers. Returns one
    sorted index array per fraction.
    """
    f = _check_fractions(fractions)
    seed = check_int(seed, "seed", min_value=0)
    w_all = np.asarray(writers)
    if w_all.ndim != 1 or len(w_all) == 0:
        raise ValueError(f"writers: expected a non-empty 1-D array, got shape {w_all.shape}")
    names, counts = np.unique(w_all, return_counts=True)
    if len(names) < len(f):
        raise ValueError(f"split_by_writer: {len(names)} writers cannot fill {len(f)} parts")
    order = np.random.default_rng(seed).permutation(len(names))
    bounds = np.cumsum(f)[:-1] * len(w_all)
    part_of = np.zeros(len(names), dtype=int)
    acc = 0
    part = 0
    for rank, w in enumerate(order):
        remaining_writers = len(order) - rank
        parts_left = len(f) - part - 1
        if part < len(bounds) and (acc >= bounds[part] or remaining_writers <= parts_left) and rank > 0:
            part += 1
        part_of[w] = part
        acc += counts[w]
    idx_writer = np.searchsorted(names, w_all)
    return tuple(np.flatnonzero(part_of[idx_writer] == k) for k in range(len(f)))


class HandwritingSet:
    """Strokes ``(N, T, 2)`` float64, images ``(N, P)`` float32, labels and writers ``(N,)`` str.

    ``meta`` is a JSON-able dict (``source``, ``settings``, ...). Strokes are
    normalised letter coordinates in ``[-1.5, 1.5]`` (y up), images are
    ``size x size`` thumbnails flattened row-major (ink = 1).
    """

    def __init__(
        self, strokes: ArrayLike, images: ArrayLike, labels: ArrayLike, writers: ArrayLike, meta: dict | None = None
    ) -> None:
        self.strokes = as_array(strokes, "strokes", ndim=3, allow_empty=True)
        if self.strokes.shape[-1] != 2:
            raise ValueError(f"strokes: expected shape (N, T, 2), got {self.strokes.shape}")
        self.images = as_array(
            images, "images", dtype=np.float32, ndim=2, allow_empty=True, min_value=0.0, max_value=1.0
        )
        self.labels = np.asarray(labels, dtype=str)
        self.writers = np.asarray(writers, dtype=str)
        n = len(self.strokes)
        for name, a in (("images", self.images), ("labels", self.labels), ("writers", self.writers)):
            if len(a) != n or (name != "images" and a.ndim != 1):
                raise ValueError(f"{name}: expected {n} entries (one per stroke), got shape {a.shape}")
        self.meta: dict[str, Any] = dict(meta or {})

    # -- construction ---------------------------------------------------------
    @classmethod
    def from_samples(
        cls,
        samples: Sequence[Sample],
        *,
        n_points: int = 100,
        size: int = 28,
        meta: dict | None = None,
        threads: int = 0,
        progress: bool = True,
    ) -> HandwritingSet:
        """Preprocess (resample to ``n_points``, normalise) and render ``samples``."""
        from tqdm.auto import tqdm

        samples = list(samples)
        strokes = preprocess(samples, n_points, threads=threads)
        images = np.zeros((len(samples), size * size), dtype=np.float32)
        chunk = 10_000
        quiet = not progress or len(samples) <= chunk  # no bar for a single chunk
        for b in tqdm(range(0, len(samples), chunk), desc="render", unit="chunk", disable=quiet):
            images[b : b + chunk] = render(strokes[b : b + chunk], size, threads=threads)
        m = {"n_points": n_points, "size": size}
        m.update(meta or {})
        return cls(strokes, images, [s.label for s in samples], [s.writer for s in samples], m)

    # -- container protocol ---------------------------------------------------
    def __len__(self) -> int:
        return len(self.strokes)

    def __repr__(self) -> str:
        return (
            f"HandwritingSet(n={len(self)}, classes={len(self.classes)}, writers={len(np.unique(self.writers))}, "
            f"source={self.meta.get('source', '?')!r})"
        )

    def __getitem__(self, index: int | np.integer | slice | ArrayLike) -> Item | HandwritingSet:
        """An int gives an :class:`Item`; a slice, index array or boolean mask a subset."""
        if isinstance(index, (int, np.integer)) and not isinstance(index, bool):
            i = int(index)
            if not -len(self) <= i < len(self):
                raise IndexError(f"index {i} out of range for {len(self)} samples")
            return Item(self.strokes[i], self.images[i], str(self.labels[i]), str(self.writers[i]))
        if isinstance(index, slice):
            return self.subset(np.arange(len(self))[index])
        return self.subset(index)

    def subset(self, indices: ArrayLike) -> HandwritingSet:
        """A new set with the samples at ``indices`` (int array or boolean mask)."""
        try:
            idx = np.asarray(indices)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"indices: cannot be read as an array ({exc})") from None
        if idx.dtype == bool:
            if idx.shape != (len(self),):
                raise ValueError(f"indices: boolean mask must have shape ({len(self)},), got {idx.shape}")
            idx = np.flatnonzero(idx)
        else:
            idx = as_array(idx, "indices", dtype=np.int64, ndim=1, allow_empty=True)
            if idx.size and (idx.min() < -len(self) or idx.max() >= len(self)):
                raise IndexError(f"indices out of range for {len(self)} samples")
        return HandwritingSet(self.strokes[idx], self.images[idx], self.labels[idx], self.writers[idx], dict(self.meta))

    @property
    def classes(self) -> list[str]:
        """Sorted distinct labels."""
        return sorted(set(self.labels.tolist()))

    def class_counts(self) -> dict[str, int]:
        """Number of samples per label."""
        u, c = np.unique(self.labels, return_counts=True)
        return {str(a): int(b) for a, b in zip(u, c)}

    # -- splits -----------------------------------------------------------------
    def split_by_writer(self, fractions: ArrayLike = (0.8, 0.1, 0.1), *, seed: int = 0) -> tuple:
        """Writer-independent splits: each writer's samples all go to one part.

        See :func:`writer_split_indices` for how writers are assigned.
        """
        return tuple(self.subset(idx) for idx in writer_split_indices(self.writers, fractions, seed=seed))

    def split_random(self, fractions: ArrayLike = (0.8, 0.1, 0.1), *, seed: int = 0) -> tuple:
        """Random splits of the samples (not writer-independent)."""
        f = _check_fractions(fractions)
        seed = check_int(seed, "seed", min_value=0)
        perm = np.random.default_rng(seed).permutation(len(self))
        cuts = np.round(np.cumsum(f)[:-1] * len(self)).astype(int)
        return tuple(self.subset(np.sort(p)) for p in np.split(perm, cuts))

    # -- files ------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, compress: bool = True) -> Path:
        """Write the set atomically as a versioned, checksummed ``.npz``."""
        return save_bundle(
            path,
            {"strokes": self.strokes, "images": self.images, "labels": self.labels, "writers": self.writers},
            kind=_KIND,
            version=_VERSION,
            meta=self.meta,
            compress=compress,
        )

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> HandwritingSet:
        """Read a set written by :meth:`save`."""
        arrays, header = load_bundle(path, kind=_KIND, versions=(_VERSION,))
        missing = {"strokes", "images", "labels", "writers"} - set(arrays)
        if missing:
            raise ValueError(f"{path}: missing arrays {sorted(missing)}")
        return cls(arrays["strokes"], arrays["images"], arrays["labels"], arrays["writers"], header.get("meta"))
