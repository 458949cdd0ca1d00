"""The main job end to end, and motion from any image.

:func:`run_main_job` is what ``assocvae run`` does: handwriting (built-in
synthetic letters, UniPen or UJI) -> 28x28 images -> iLQR arm motions ->
basis features -> the associative VAE (and the same without association) and
the paper's four GMM baselines -> evaluation on a writer-independent test
split -> a report folder (``report.md`` with the Figure 5 table, figures as
PNG, the trained models, the data sets).

:func:`image_to_motion` derives the joint motion from images (arrays or
files; optionally occluded, completed first by the cross-entropy method) with
a trained model.

The stages live in modules of their own, named for what they hold:
``_config`` (:class:`RunConfig`), ``_stages`` (the stage records and the
timer), ``_data`` (stage 1), ``_motions`` (2), ``_models`` and ``_baselines``
(3), ``_evaluation`` (4), ``_occluded`` (5, CEM), ``_report`` (6 and
``report.md``) and ``_run`` (:func:`run_main_job`); every name is here too.
"""

from __future__ import annotations

from ..inference.image import MotionFromImage, image_to_motion
from ..skill import load_skill, save_skill, skill_meta
from ._config import RUN_LATENT_DIM as RUN_LATENT_DIM
from ._config import (
    SECTIONS,
    BaselineSettings,
    DataSettings,
    EvaluationSettings,
    ModelSettings,
    RunConfig,
    RuntimeSettings,
)
from ._data import FIGURE_CLASSES as FIGURE_CLASSES
from ._data import _build_dataset as _build_dataset
from ._data import dataset_samples, prepare_data
from ._evaluation import evaluate_models
from ._models import INK_MATCHED as INK_MATCHED
from ._models import INK_TRACED as INK_TRACED
from ._models import NO_LEARNING as NO_LEARNING
from ._models import fit_models
from ._motions import generate_pairs
from ._occluded import complete_occluded
from ._report import make_figures
from ._run import run_main_job
from ._stages import CemStage, DataStage, EvaluationStage, FittedModel, ModelsStage, MotionsStage, RunResult

__all__ = [
    "RunConfig",
    "DataSettings",
    "ModelSettings",
    "BaselineSettings",
    "EvaluationSettings",
    "RuntimeSettings",
    "SECTIONS",
    "RunResult",
    "run_main_job",
    "prepare_data",
    "dataset_samples",
    "generate_pairs",
    "fit_models",
    "evaluate_models",
    "complete_occluded",
    "make_figures",
    "DataStage",
    "MotionsStage",
    "FittedModel",
    "ModelsStage",
    "EvaluationStage",
    "CemStage",
    "MotionFromImage",
    "image_to_motion",
    "load_skill",
    "save_skill",
    "skill_meta",
]
