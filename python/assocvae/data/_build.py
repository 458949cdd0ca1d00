"""Building a handwriting set from a source (synthetic letters, UJI, UniPen)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, TypedDict

if TYPE_CHECKING:
    from typing_extensions import Unpack  # in typing from Python 3.11; annotations only

    from ._sample import Sample
    from ._set import HandwritingSet

__all__ = ["build_set", "build_samples", "timed"]

#: The sampling rate taken for letters without time stamps (UJI; the synthetic letters' time-ordered points).
ASSUMED_RATE = 100.0


def timed(samples: Iterable[Sample], rate: float = ASSUMED_RATE) -> list[Sample]:
    """``samples`` with the sampling rate ``rate`` where they have none (points taken as equally spaced in time).

    The sigma-lognormal fit of :func:`assocvae.data.augment` needs a rate; UJI and the
    synthetic letters have none.
    """
    import math

    from .._validate import check_float
    from ._sample import Sample

    rate = check_float(rate, "rate", min_value=0.0, strict_min=True)
    return [
        s
        if math.isfinite(s.rate) and s.rate > 0
        else Sample(s.label, s.writer, s.strokes, s.source, s.split, rate, s.origin)
        for s in samples
    ]


class SetOptions(TypedDict, total=False):
    """The keyword arguments of :func:`build_set` (and :func:`build_samples`); defaults and meanings there."""

    path: str | os.PathLike | None
    root: str | os.PathLike | None
    categories: Iterable[str]
    per_class: int
    augment_per_class: int
    classes: Iterable[str] | None
    seed: int
    threads: int
    progress: bool


def build_samples(source: str, **options: Unpack[SetOptions]) -> tuple[list[Sample], dict[str, Any]]:
    """The letters of :func:`build_set` (raw :class:`~assocvae.data.Sample` strokes, in its row order) and its settings.

    Arguments as for :func:`build_set` (its defaults; another name is a ``TypeError``); what
    augmentation of a set's own letters needs (their timing).
    """
    import inspect

    from .._validate import check_choice, check_int
    from ._lognormal import augment
    from ._sample import single_stroke
    from ._synthetic import SYNTHETIC_CLASSES, generate_synthetic
    from ._uji import load_uji
    from ._unipen import load_unipen

    bound = inspect.signature(build_set).bind(source, **options)
    bound.apply_defaults()
    a = bound.arguments
    path, root, categories, classes, progress = a["path"], a["root"], a["categories"], a["classes"], a["progress"]
    per_class, augment_per_class, seed, threads = a["per_class"], a["augment_per_class"], a["seed"], a["threads"]

    check_choice(source, "source", ("synthetic", "uji", "unipen"))
    per_class = check_int(per_class, "per_class", min_value=1, max_value=10_000_000)
    augment_per_class = check_int(augment_per_class, "augment_per_class", min_value=0, max_value=10_000_000)
    seed = check_int(seed, "seed", min_value=0)
    threads = check_int(threads, "threads", min_value=0)

    settings: dict[str, Any] = {"seed": seed, "n_points": 100, "size": 28}
    if source == "synthetic":
        if augment_per_class:
            raise ValueError("augment_per_class: applies to real data (uji, unipen), not synthetic")
        samples = generate_synthetic(per_class, classes=classes, seed=seed, threads=threads)
        settings.update(per_class=per_class, classes="".join(classes or SYNTHETIC_CLASSES))
    elif source in ("uji", "unipen"):
        if source == "uji":
            if not path:
                raise ValueError("path: source uji needs the UJI file (ujipenchars2.txt)")
            samples = load_uji(path)
            settings["path"] = str(path)
        else:
            if not root:
                raise ValueError("root: source unipen needs the UniPen copy (the folder holding data/ and include/)")
            samples = load_unipen(root, tuple(categories), threads=threads)
            settings.update(root=str(root), categories=list(categories))
        n_all = len(samples)
        samples = single_stroke(samples)
        if classes:
            keep = set(classes)
            samples = [s for s in samples if s.label in keep]
        settings.update(loaded=n_all, single_stroke=len(samples))
        if not samples:
            raise ValueError(f"no single-stroke samples left from {source}")
        if augment_per_class:
            if source == "uji":
                # UJI has no time stamps; points are taken as equally spaced in time at 100 Hz.
                samples = timed(samples)
            samples = augment(samples, augment_per_class, seed=seed, threads=threads, progress=progress)
            settings["augment_per_class"] = augment_per_class
    else:
        raise ValueError(f"source: must be synthetic, uji or unipen, got {source!r}")
    return samples, settings


def build_set(
    source: str,
    *,
    path: str | os.PathLike | None = None,
    root: str | os.PathLike | None = None,
    categories: Iterable[str] = ("1a", "1b", "1c"),
    per_class: int = 1000,
    augment_per_class: int = 0,
    classes: Iterable[str] | None = None,
    seed: int = 0,
    threads: int = 0,
    progress: bool = True,
) -> HandwritingSet:
    """A :class:`~assocvae.data.HandwritingSet` from a source (``assocvae data prepare``, the pipeline).

    ``source``: ``"synthetic"`` (``per_class`` letters per class of the built-in
    templates), ``"uji"`` (the file ``path``) or ``"unipen"`` (the copy ``root``,
    ``categories``). Real data keeps its single-stroke letters (``classes``: only
    those labels) and, with ``augment_per_class``, is balanced to that many
    letters per class by sigma-lognormal augmentation. Raises ``ValueError``
    naming the argument that is missing or wrong. Row ``i`` is letter ``i`` of
    :func:`build_samples` with the same arguments.
    """
    from ._set import HandwritingSet

    samples, settings = build_samples(
        source,
        path=path,
        root=root,
        categories=categories,
        per_class=per_class,
        augment_per_class=augment_per_class,
        classes=classes,
        seed=seed,
        threads=threads,
        progress=progress,
    )
    return HandwritingSet.from_samples(
        samples, meta={"source": source, "settings": settings}, threads=threads, progress=progress
    )
