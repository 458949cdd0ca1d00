"""Stage 1 of the main job: the handwriting set (built, capped per class, reused when it fits) and its letters."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._stages import DataStage, _timer

if TYPE_CHECKING:
    from ..data import HandwritingSet
    from ._config import RunConfig
    from ._stages import _Timer

__all__ = ["prepare_data", "dataset_samples"]

#: Classes drawn in Figures 4 and 6 when present (a mix of digits and letters).
FIGURE_CLASSES = "28aceglmorsz"


def _cap_indices(labels: np.ndarray, cap: int, seed: int) -> np.ndarray:
    """The rows kept when every class is capped at ``cap`` letters (a seeded random subset), in order."""
    labels = np.asarray(labels, dtype=str)
    rng = np.random.default_rng(seed)
    keep = []
    for c in sorted(set(labels.tolist())):
        idx = np.flatnonzero(labels == c)
        if len(idx) > cap:
            idx = np.sort(rng.choice(idx, cap, replace=False))
        keep.append(idx)
    return np.sort(np.concatenate(keep))


def _cap_per_class(hs: HandwritingSet, cap: int | None, seed: int) -> HandwritingSet:
    if cap is None:
        return hs
    return hs.subset(_cap_indices(hs.labels, cap, seed))


def _build_args(cfg: RunConfig, seed: int) -> dict:
    return {
        "path": cfg.path,
        "root": cfg.root,
        "categories": cfg.categories,
        "per_class": cfg.per_class,
        "augment_per_class": cfg.augment_per_class,
        "classes": cfg.classes,
        "seed": seed,
        "threads": cfg.threads,
        "progress": cfg.progress,
    }


def dataset_samples(config: RunConfig) -> list:
    """The raw letters (:class:`assocvae.data.Sample`) of the handwriting set :func:`prepare_data` builds, row for row.

    What augmentation of a set's own letters needs: their strokes with their timing.
    """
    from ..data import build_samples

    cfg = config.validate()
    seed = int(cfg.seeds[0])
    samples, _ = build_samples(cfg.source, **_build_args(cfg, seed))
    if cfg.max_per_class is None:
        return samples
    return [samples[int(i)] for i in _cap_indices(np.array([s.label for s in samples]), cfg.max_per_class, seed)]


def _build_dataset(cfg: RunConfig, seed: int, saved: Path | None = None) -> HandwritingSet:
    """The run's handwriting set; with ``saved`` (a set an earlier run of the same data settings wrote), that one."""
    from ..data import HandwritingSet, build_set

    key = {
        "filter": 2,  # 2: single strokes that move the pen (dots left out)
        "source": cfg.source,
        "path": cfg.path,
        "root": cfg.root,
        "categories": list(cfg.categories),
        "classes": cfg.classes,
        "per_class": cfg.per_class,
        "max_per_class": cfg.max_per_class,
        "augment_per_class": cfg.augment_per_class,
        "seed": seed,
    }
    if saved is not None and saved.exists():
        try:
            hs = HandwritingSet.load(saved)
        except (ValueError, KeyError, OSError):
            hs = None
        if hs is not None and hs.meta.get("run_data") == key:
            return hs
    hs = build_set(cfg.source, **_build_args(cfg, seed))
    hs = _cap_per_class(hs, cfg.max_per_class, seed)
    hs.meta["run_data"] = key
    return hs


def _figure_indices(
    labels: np.ndarray, n_per_class: int = 1, classes: str = FIGURE_CLASSES, limit: int = 8
) -> np.ndarray:
    picks = []
    for c in classes:
        idx = np.flatnonzero(labels == c)[:n_per_class]
        picks.extend(idx.tolist())
        if len(picks) >= limit:
            break
    if len(picks) < min(limit, len(labels)):
        rest = [i for i in range(len(labels)) if i not in set(picks)]
        picks.extend(rest[: min(limit, len(labels)) - len(picks)])
    return np.array(picks[:limit], dtype=int)


def prepare_data(config: RunConfig, out: Path, *, timer: _Timer | None = None) -> DataStage:
    """Stage 1: the handwriting set (reused from ``out/handwriting.npz`` when it fits), a sample grid."""
    from .. import plots

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    with stage("handwriting data"):
        hs = _build_dataset(cfg, int(cfg.seeds[0]), out / "handwriting.npz" if cfg.resume else None)
        files = {"handwriting set": str(hs.save(out / "handwriting.npz"))}
        fig = plots.image_grid(hs.images[_figure_indices(hs.labels, 3, limit=30)], ncols=10)
        files["sample images"] = str(plots.save_figure(fig, out / "figures" / "samples.png"))
    return DataStage(hs, files)
