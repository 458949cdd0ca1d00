"""The main job's settings: :class:`RunConfig` (its presets and checks), made of five small frozen
sections, and the engine's defaults it starts from.

One level of names on purpose: ``RunConfig(epochs=...)``, ``dataclasses.replace(cfg, ...)``,
``cfg.epochs`` and the saved ``results.json`` settings; :meth:`RunConfig.section` gives a stage
the settings of its section alone.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, fields
from typing import Any, TypeVar

from .. import _core
from .._settings import engine_settings
from .._validate import check_float, check_int
from ..inference.image import TRACE_ITERATIONS
from ..inkmatch import DEFAULT_ITERATIONS as INK_MATCH_ITERATIONS

__all__ = [
    "RunConfig",
    "RUN_LATENT_DIM",
    "DataSettings",
    "ModelSettings",
    "BaselineSettings",
    "EvaluationSettings",
    "RuntimeSettings",
    "SECTIONS",
]

# The engine's defaults of the model, EM and completion settings the run exposes.
_ARCH, _TRAIN = _core.vae.Architecture(), _core.vae.TrainOptions()
_FIT, _CEM = _core.gmm.FitOptions(), _core.cem.Options()

#: The latent size of ``assocvae run`` and ``assocvae train``: 16, not the paper's 4 (the engine's and
#: ``AssociativeVAE``'s default, and the paper preset's): on real handwriting z = 16 is better on
#: every metric (benchmarks/quality_real.py; docs/design.md §8).
RUN_LATENT_DIM = 16

_S = TypeVar("_S", "DataSettings", "ModelSettings", "BaselineSettings", "EvaluationSettings", "RuntimeSettings")


@dataclass(frozen=True)
class DataSettings:
    """Where the letters come from (stage 1, :func:`~assocvae.pipeline.prepare_data`)."""

    source: str = "synthetic"  # synthetic | unipen | uji
    path: str | None = None  # UJI file
    root: str | None = None  # UniPen copy
    categories: tuple = ("1a", "1b", "1c")
    classes: str | None = None  # keep only these labels
    per_class: int = 100  # synthetic samples per class
    max_per_class: int | None = None  # cap real samples per class (None: all)
    augment_per_class: int = 0  # sigma-lognormal augmentation of real data


@dataclass(frozen=True)
class ModelSettings:
    """The associative VAE and its training (stage 3; docs/design.md §8): the engine's training
    defaults, but z = :data:`RUN_LATENT_DIM`."""

    latent_dim: int = RUN_LATENT_DIM
    assoc_weight: float = _TRAIN.assoc_weight
    w_v: float = _TRAIN.w_v
    w_m: float = _TRAIN.w_m
    lr: float = _TRAIN.lr
    epochs: int = 300
    batch_size: int = _TRAIN.batch_size
    early_stopping: int | None = 30
    compare_without_assoc: bool = True


@dataclass(frozen=True)
class BaselineSettings:
    """The paper's GMM baselines (docs/design.md §10) and the trivial predictors beside the models:
    k-NN on the pixels (motion of the nearest training letters) and the class-mean oracle."""

    gmm: bool = True
    gmm_full_candidates: tuple = (2, 5, 10)
    gmm_diag_candidates: tuple = (10, 25, 50)
    pca_variance: float = 0.99
    gmm_max_iter: int = _FIT.max_iter
    trivial_baselines: bool = True
    nn_k: int = 1


@dataclass(frozen=True)
class EvaluationSettings:
    """The split, the seeds, the occluded images and the inference rows (stages 4-5)."""

    split: tuple = (0.8, 0.1, 0.1)
    seeds: tuple = (0,)
    cem_images: int = 40
    cem_iterations: int = _CEM.iterations
    cem_samples: int = _CEM.samples
    # ink matching (assocvae.inkmatch): a row "associative VAE, ink-matched" beside eq. (6), searched
    # for this many iterations (0: no such row)
    ink_match: int = INK_MATCH_ITERATIONS
    # ink tracing (assocvae.inference.follow): the rows "associative VAE, ink traced (default)" (from the
    # ink-matched motion, or eq. (6) without ink matching) and "ink traced, no learning", with this many
    # fitting iterations (0: no such rows)
    trace: int = TRACE_ITERATIONS
    # unused since the coherence judge is assocvae.reader.LetterReader; kept so saved configs still load
    classifier_k: int = 5


@dataclass(frozen=True)
class RuntimeSettings:
    """Threads, the arm, Ray, progress bars and resuming."""

    threads: int = 0
    # the arm that writes (assocvae.robot.ROBOTS): "baxter" (the paper's) or "panda" (the Franka Panda, extra "panda")
    robot: str = "baxter"
    # solve the arm motions as Ray tasks (assocvae.cluster): None = no Ray; "local" = a local instance
    # (ray_cpus CPUs, default all); "auto" or "HOST:PORT" = join a cluster. Same pairs either way.
    ray: str | None = None
    ray_cpus: int | None = None
    progress: bool = True
    # keep checkpoints under out/checkpoints and continue from them
    resume: bool = True


#: The sections of :class:`RunConfig`, in the order of its fields.
SECTIONS = (DataSettings, ModelSettings, BaselineSettings, EvaluationSettings, RuntimeSettings)


@dataclass(frozen=True)
class RunConfig(RuntimeSettings, EvaluationSettings, BaselineSettings, ModelSettings, DataSettings):
    """Settings of the main job: the fields of its five sections, one level of names.

    Defaults: the paper's where this 2-core machine allows. The paper trains on
    >70,000 pairs for 1000 epochs; the defaults here (``per_class`` synthetic
    letters, ``epochs``) are sized so the whole job finishes in about ten
    minutes on two cores; pass larger values to get closer to the paper.

    Each field is defined in one small frozen section (:class:`DataSettings`,
    :class:`ModelSettings`, :class:`BaselineSettings`,
    :class:`EvaluationSettings`, :class:`RuntimeSettings`); ``RunConfig(epochs=...)``,
    ``cfg.epochs``, ``dataclasses.replace(cfg, ...)`` and the saved
    ``results.json`` keep one level of names, and :meth:`section` gives a
    stage the settings of its section alone. Frozen: change a setting with
    ``dataclasses.replace``.
    """

    def section(self, kind: type[_S]) -> _S:
        """This run's settings of one section, e.g. ``cfg.section(ModelSettings)``."""
        if kind not in SECTIONS:
            raise TypeError(f"kind: expected one of {', '.join(s.__name__ for s in SECTIONS)}, got {kind!r}")
        return kind(**{f.name: getattr(self, f.name) for f in fields(kind)})

    @classmethod
    def quick(cls, **overrides: Any) -> RunConfig:
        """A smoke-test configuration that runs in about a minute."""
        base: dict[str, Any] = dict(
            per_class=8,
            classes="0123abcdeo",
            epochs=15,
            early_stopping=None,
            gmm_full_candidates=(1, 2),
            gmm_diag_candidates=(2, 4),
            gmm_max_iter=30,
            cem_images=6,
            cem_iterations=8,
            cem_samples=10,
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def paper(cls, root: str | None = None, **overrides: Any) -> RunConfig:
        """The paper's experiment on the shared UniPen copy (``assocvae run --preset paper``).

        Every single-stroke letter and digit, classes balanced by
        sigma-lognormal augmentation to ``augment_per_class`` samples,
        writer-independent 80/10/10 split, 1000 epochs with early stopping on
        the validation loss, z = 4, lambda = 8, weights [50, 1], batch 64, the
        four GMM baselines with BIC over candidates reaching the paper's 10
        full and 350 diagonal components, three seeds (Figure 5's whiskers). ``root`` defaults to
        ``$ASSOCVAE_SHARED_DATA/unipen`` or ``../shared/data/unipen``.
        """
        if root is None:
            shared = os.environ.get("ASSOCVAE_SHARED_DATA", os.path.join("..", "shared", "data"))
            root = os.path.join(shared, "unipen")
        base: dict[str, Any] = dict(
            source="unipen",
            root=str(root),
            max_per_class=None,
            augment_per_class=1200,
            latent_dim=4,
            assoc_weight=8.0,
            w_v=50.0,
            w_m=1.0,
            lr=1e-3,
            epochs=1000,
            batch_size=64,
            early_stopping=50,
            gmm_full_candidates=(5, 10),
            gmm_diag_candidates=(50, 150, 350),
            gmm_max_iter=100,
            split=(0.8, 0.1, 0.1),
            seeds=(0, 1, 2),
            cem_images=100,
        )
        base.update(overrides)
        return cls(**base)

    def gmm_settings(self) -> dict[str, Any]:
        """The keyword settings of :func:`assocvae.baselines.fit_paper_baselines` this run fits its GMMs with."""
        return dict(
            candidates_full=self.gmm_full_candidates,
            candidates_diag=self.gmm_diag_candidates,
            pca_variance=self.pca_variance,
            max_iter=self.gmm_max_iter,
        )

    def validate(self) -> RunConfig:
        """Check every setting (type and range); returns ``self``, raises ``ValueError`` naming the setting."""
        if self.source not in ("synthetic", "unipen", "uji"):
            raise ValueError(f"source: must be synthetic, unipen or uji, got {self.source!r}")
        if self.source == "uji" and not self.path:
            raise ValueError("source uji needs path (the ujipenchars2.txt file)")
        if self.source == "unipen" and not self.root:
            raise ValueError("source unipen needs root (the UniPen copy holding data/ and include/)")
        big = 10_000_000  # beyond any data set or run this package is meant for
        check_int(self.per_class, "per_class", min_value=1, max_value=big)
        if self.max_per_class is not None:
            check_int(self.max_per_class, "max_per_class", min_value=1)
        check_int(self.augment_per_class, "augment_per_class", min_value=0, max_value=big)
        # the model's settings are checked by the engine (one limit per setting)
        engine_settings(_core.vae.Architecture, latent_dim=self.latent_dim)
        engine_settings(
            _core.vae.TrainOptions,
            assoc_weight=self.assoc_weight,
            w_v=self.w_v,
            w_m=self.w_m,
            lr=self.lr,
            batch_size=self.batch_size,
        )
        check_float(self.pca_variance, "pca_variance", min_value=0.0, strict_min=True, max_value=1.0)
        check_int(self.epochs, "epochs", min_value=1, max_value=big)
        if self.early_stopping is not None:
            check_int(self.early_stopping, "early_stopping", min_value=1)
        check_int(self.gmm_max_iter, "gmm_max_iter", min_value=1)
        check_int(self.cem_images, "cem_images", min_value=0)
        check_int(self.ink_match, "ink_match", min_value=0, max_value=1000)
        check_int(self.trace, "trace", min_value=0, max_value=10000)
        check_int(self.cem_iterations, "cem_iterations", min_value=1)
        check_int(self.cem_samples, "cem_samples", min_value=2)
        check_int(self.threads, "threads", min_value=0)
        from ..robot import ROBOTS

        if not isinstance(self.robot, str) or self.robot not in ROBOTS:
            raise ValueError(f"robot: must be one of {', '.join(ROBOTS)}, got {self.robot!r}")
        if self.ray is not None and not isinstance(self.ray, str):
            raise ValueError(f"ray: expected None, 'local', 'auto' or HOST:PORT, got {self.ray!r}")
        if self.ray_cpus is not None:
            check_int(self.ray_cpus, "ray_cpus", min_value=1)
        check_int(self.nn_k, "nn_k", min_value=1)
        check_int(self.classifier_k, "classifier_k", min_value=1)
        if not self.seeds:
            raise ValueError("seeds: at least one seed")
        for s in self.seeds:
            check_int(s, "seeds[]", min_value=0)
        return self


def _config_dict(cfg: RunConfig) -> dict:
    d = asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
