"""What each stage of the main job hands to the next (the stage records), the run's result and the stage timer."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from contextlib import AbstractContextManager

    from ..data import HandwritingSet
    from ..experiments import ModelScore
    from ..motion import BasisFeatures
    from ..motions_gen import MotionPairs
    from ..reader import LetterReader
    from ..robot import Arm
    from ..vae import AssociativeVAE

    _Timer = Callable[[str], AbstractContextManager[None]]  # a stage timer: timer(name) is a context

__all__ = ["RunResult", "DataStage", "MotionsStage", "FittedModel", "ModelsStage", "EvaluationStage", "CemStage"]


@dataclass
class RunResult:
    """What :func:`run_main_job` produced (paths inside ``out``) and measured."""

    out: Path
    report: Path
    scores: list  # per seed: list of experiments.ModelScore
    stage_seconds: dict
    files: dict = field(default_factory=dict)
    cem: dict = field(default_factory=dict)
    motion_quality: dict = field(default_factory=dict)
    # per model, the per-test-sample metrics of the first seed (experiments.score_predictions(per_sample=))
    per_sample: dict = field(default_factory=dict)


class _Stages:
    def __init__(self, progress: bool) -> None:
        self.seconds: dict[str, float] = {}
        self.progress = progress

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        if self.progress:
            print(f"[assocvae run] {name} ...", flush=True)
        t0 = time.perf_counter()
        yield
        dt = time.perf_counter() - t0
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        if self.progress:
            print(f"[assocvae run] {name}: {dt:.1f} s", flush=True)


@dataclass
class DataStage:
    """The run's handwriting: the (stroke, image) set and the files written."""

    handwriting: HandwritingSet
    files: dict = field(default_factory=dict)


@dataclass
class MotionsStage:
    """The image/motion pairs, what turns x_m back into pen paths, and the solves' quality."""

    pairs: MotionPairs
    features: BasisFeatures
    arm: Arm
    quality: dict
    files: dict = field(default_factory=dict)


@dataclass
class FittedModel:
    """One model of a seed: ``predict(images, labels) -> x_m`` and what the table says of it."""

    name: str
    predict: Callable
    seconds_fit: float
    settings: dict = field(default_factory=dict)
    oracle: bool = False
    model: Any = None


@dataclass
class ModelsStage:
    """Everything fitted for one seed on its writer-independent split."""

    seed: int
    split: tuple  # (train, validation, test) indices into the pairs
    classifier: LetterReader  # the coherence judge
    judge: dict
    models: list[FittedModel]  # in table order
    histories: dict = field(default_factory=dict)
    vae: AssociativeVAE | None = None  # the associative VAE (lambda = config.assoc_weight)
    files: dict = field(default_factory=dict)

    def model(self, name: str) -> FittedModel:
        """The fitted model of that table row name."""
        for m in self.models:
            if m.name == name:
                return m
        raise KeyError(f"no model {name!r}; have {[m.name for m in self.models]}")


@dataclass
class EvaluationStage:
    """Scores of one seed's models on its test split."""

    seed: int
    scores: list[ModelScore]  # the models' order
    per_sample: dict = field(default_factory=dict)  # name -> per-sample metrics (when asked)
    reconstruction: dict = field(default_factory=dict)


@dataclass
class CemStage:
    """CEM completion of occluded test images (Figure 6)."""

    summary: dict
    selection: np.ndarray  # test indices
    occluded: np.ndarray
    results: list  # cem.CompletionResult per image
    completed: np.ndarray  # x_m of the completions
    shape_mm: np.ndarray  # per image, of the completed motion


def _timer(timer: _Timer | None) -> _Timer:
    return timer if timer is not None else _Stages(False)
