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
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from . import _core
from ._io import atomic_write
from ._settings import engine_settings
from ._validate import check_float, check_int
from .inference.image import TRACE_ITERATIONS, MotionFromImage, image_to_motion
from .inkmatch import DEFAULT_ITERATIONS as INK_MATCH_ITERATIONS
from .inkmatch import match_ink
from .skill import load_skill, save_skill, skill_meta

if TYPE_CHECKING:
    from contextlib import AbstractContextManager

    from .data import HandwritingSet
    from .experiments import ModelScore
    from .motion import BasisFeatures
    from .motions_gen import MotionPairs
    from .reader import LetterReader
    from .robot import Arm
    from .vae import AssociativeVAE

    _Timer = Callable[[str], AbstractContextManager[None]]  # a stage timer: timer(name) is a context

__all__ = [
    "RunConfig",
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

# The engine's defaults of the model, EM and completion settings the run exposes.
_ARCH, _TRAIN = _core.vae.Architecture(), _core.vae.TrainOptions()
_FIT, _CEM = _core.gmm.FitOptions(), _core.cem.Options()

#: The latent size of ``assocvae run`` and ``assocvae train``: 16, not the paper's 4 (the engine's and
#: ``AssociativeVAE``'s default, and the paper preset's): on real handwriting z = 16 is better on
#: every metric (benchmarks/quality_real.py; docs/design.md §8).
RUN_LATENT_DIM = 16

#: Classes drawn in Figures 4 and 6 when present (a mix of digits and letters).
FIGURE_CLASSES = "28aceglmorsz"
#: The report's name of the associative VAE's motions chosen by ink matching (assocvae.inkmatch).
INK_MATCHED = "associative VAE, ink-matched"
#: The row of the package's default inference: the ink-matched motion's pen path moved onto the ink.
INK_TRACED = "associative VAE, ink traced (default)"
#: The same tracer from a fixed start and direction rule, with no model.
NO_LEARNING = "ink traced, no learning"


@dataclass
class RunConfig:
    """Settings of the main job. Defaults: the paper's where this 2-core machine allows.

    The paper trains on >70,000 pairs for 1000 epochs; the defaults here
    (``per_class`` synthetic letters, ``epochs``) are sized so the whole job
    finishes in about ten minutes on two cores; pass larger values to get
    closer to the paper.
    """

    source: str = "synthetic"  # synthetic | unipen | uji
    path: str | None = None  # UJI file
    root: str | None = None  # UniPen copy
    categories: tuple = ("1a", "1b", "1c")
    classes: str | None = None  # keep only these labels
    per_class: int = 100  # synthetic samples per class
    max_per_class: int | None = None  # cap real samples per class (None: all)
    augment_per_class: int = 0  # sigma-lognormal augmentation of real data
    # associative VAE (docs/design.md §8); the engine's training defaults, but z = RUN_LATENT_DIM
    latent_dim: int = RUN_LATENT_DIM
    assoc_weight: float = _TRAIN.assoc_weight
    w_v: float = _TRAIN.w_v
    w_m: float = _TRAIN.w_m
    lr: float = _TRAIN.lr
    epochs: int = 300
    batch_size: int = _TRAIN.batch_size
    early_stopping: int | None = 30
    compare_without_assoc: bool = True
    # GMM baselines (docs/design.md §10)
    gmm: bool = True
    gmm_full_candidates: tuple = (2, 5, 10)
    gmm_diag_candidates: tuple = (10, 25, 50)
    pca_variance: float = 0.99
    gmm_max_iter: int = _FIT.max_iter
    # evaluation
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
    # trivial predictors beside the models: k-NN on the pixels (motion of the
    # nearest training letters) and the class-mean oracle
    trivial_baselines: bool = True
    nn_k: int = 1
    # unused since the coherence judge is assocvae.reader.LetterReader; kept so saved configs still load
    classifier_k: int = 5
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
        from .robot import ROBOTS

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
    from .data import build_samples

    cfg = config.validate()
    seed = int(cfg.seeds[0])
    samples, _ = build_samples(cfg.source, **_build_args(cfg, seed))
    if cfg.max_per_class is None:
        return samples
    return [samples[int(i)] for i in _cap_indices(np.array([s.label for s in samples]), cfg.max_per_class, seed)]


def _build_dataset(cfg: RunConfig, seed: int, saved: Path | None = None) -> HandwritingSet:
    """The run's handwriting set; with ``saved`` (a set an earlier run of the same data settings wrote), that one."""
    from .data import HandwritingSet, build_set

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


def _train_vae(
    cfg: RunConfig,
    lam: float,
    seed: int,
    X: np.ndarray,
    M: np.ndarray,
    tr: np.ndarray,
    va: np.ndarray,
    checkpoint: Path | None,
) -> tuple[AssociativeVAE, dict]:
    """Train one associative VAE of the main job; continue from ``checkpoint`` when it fits this run."""
    import warnings

    from .vae import AssociativeVAE

    def fresh() -> AssociativeVAE:
        return AssociativeVAE(
            latent_dim=cfg.latent_dim,
            assoc_weight=lam,
            w_v=cfg.w_v,
            w_m=cfg.w_m,
            lr=cfg.lr,
            threads=cfg.threads,
            seed=seed,
            motion_dim=M.shape[1],
        )

    kw: dict[str, Any] = dict(
        validation=(X[va], M[va]) if len(va) else None,
        epochs=cfg.epochs,
        batch_size=cfg.batch_size,
        seed=seed,
        early_stopping=cfg.early_stopping if len(va) else None,
        progress=cfg.progress,
    )
    if checkpoint is not None:
        checkpoint.parent.mkdir(parents=True, exist_ok=True)
        kw.update(checkpoint=checkpoint, checkpoint_every=10)
        if checkpoint.exists():
            vae = fresh()
            try:
                return vae, vae.fit(X[tr], M[tr], resume_from=checkpoint, **kw)
            except ValueError as exc:  # another run's checkpoint (settings or data changed): start over
                warnings.warn(f"{checkpoint}: not resumed ({exc}); training from the start", stacklevel=2)
    vae = fresh()
    return vae, vae.fit(X[tr], M[tr], **kw)


# --------------------------------------------------------------------------- the main job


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


def _environment() -> dict:
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
    }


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


def prepare_data(config: RunConfig, out: Path, *, timer: _Timer | None = None) -> DataStage:
    """Stage 1: the handwriting set (reused from ``out/handwriting.npz`` when it fits), a sample grid."""
    from . import plots

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    with stage("handwriting data"):
        hs = _build_dataset(cfg, int(cfg.seeds[0]), out / "handwriting.npz" if cfg.resume else None)
        files = {"handwriting set": str(hs.save(out / "handwriting.npz"))}
        fig = plots.image_grid(hs.images[_figure_indices(hs.labels, 3, limit=30)], ncols=10)
        files["sample images"] = str(plots.save_figure(fig, out / "figures" / "samples.png"))
    return DataStage(hs, files)


def generate_pairs(config: RunConfig, out: Path, data: DataStage, *, timer: _Timer | None = None) -> MotionsStage:
    """Stage 2: the arm motion of every letter (IK + iLQR + basis features), resumable in ``out/pairs.npz``."""
    from .motion import BasisFeatures
    from .motions_gen import generate_motions
    from .robot import arm_for

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    arm = arm_for(cfg.robot)
    with stage("arm motions (IK + iLQR + basis features)"):
        if cfg.ray is not None:
            from .cluster import generate_motions_ray

            pairs = generate_motions_ray(
                data.handwriting,
                ray=cfg.ray,
                ray_cpus=cfg.ray_cpus,
                arm=arm,
                out=out / "pairs.npz",
                progress=cfg.progress,
            )
        else:
            pairs = generate_motions(
                data.handwriting, arm=arm, out=out / "pairs.npz", threads=cfg.threads, progress=cfg.progress
            )
    rep = pairs.report
    quality = {
        "pairs": len(pairs),
        "failed": int(len(pairs.failed_index)),
        "mean_tracking_error_mm": float(np.mean(rep["mean_error_mm"])) if len(pairs) else float("nan"),
        "max_tracking_error_mm": float(np.max(rep["max_error_mm"])) if len(pairs) else float("nan"),
        "converged_fraction": float(np.mean(rep["converged"])) if len(pairs) else float("nan"),
    }
    if len(pairs) < 10:
        raise ValueError(f"only {len(pairs)} motion pairs could be generated; need at least 10")
    return MotionsStage(
        pairs, BasisFeatures.from_config(pairs.meta["basis"]), arm, quality, {"motion pairs": str(out / "pairs.npz")}
    )


def fit_models(
    config: RunConfig, out: Path, motions: MotionsStage, seed: int, *, timer: _Timer | None = None, save: bool = False
) -> ModelsStage:
    """Stage 3, one seed: the letter classifier, the associative VAE (and lambda = 0), the four GMM
    baselines, the nearest-neighbour baseline and the class-mean oracle on that seed's split.

    Checkpoints go to ``out/checkpoints`` when ``config.resume``; ``save`` writes the models to
    ``out/models`` (the main job saves the first seed's).
    """
    from . import experiments
    from .baselines import ClassMeanOracle, NearestNeighbourBaseline, fit_paper_baselines
    from .data import writer_split_indices

    cfg, out, stage, seed = config.validate(), Path(out), _timer(timer), int(seed)
    pairs = motions.pairs
    tr, va, te = writer_split_indices(pairs.writers, cfg.split, seed=seed)
    if len(te) == 0 or len(tr) == 0:
        raise ValueError("the writer-independent split left an empty part (too few writers)")
    X, M = pairs.images, pairs.xm
    L = np.asarray(pairs.labels).astype(str)
    files: dict[str, str] = {}
    if save:
        (out / "models").mkdir(parents=True, exist_ok=True)
    with stage(f"letter reader (seed {seed})"):
        from .reader import LetterReader

        clf = LetterReader(seed=seed).fit(X[tr], L[tr], progress=cfg.progress)
        truth_renders = experiments.render_paths(pairs.path[te], threads=cfg.threads, plane=motions.arm.writing_plane)
        judge = {
            "reader": repr(clf),
            "glyph_groups": list(clf.groups),
            "accuracy_test_images": clf.score(X[te], L[te]),
            "accuracy_ilqr_paths": clf.score(truth_renders, L[te]),
            "iou_ilqr_paths": float(experiments.ink_iou(truth_renders, X[te]).mean()),
        }
    models: list[FittedModel] = []
    histories: dict[str, dict] = {}
    vae_main = None
    variants = [("associative VAE", cfg.assoc_weight)]
    if cfg.compare_without_assoc and cfg.assoc_weight > 0:
        variants.append(("VAE without association (lambda=0)", 0.0))
    for name, lam in variants:
        with stage(f"train {name} (seed {seed})"):
            t0 = time.perf_counter()
            tag = "vae" if lam > 0 else "vae_no_assoc"
            vae, hist = _train_vae(
                cfg, lam, seed, X, M, tr, va, out / "checkpoints" / f"{tag}_seed{seed}.npz" if cfg.resume else None
            )
            fit_s = time.perf_counter() - t0
            models.append(
                FittedModel(
                    name,
                    lambda x, _labels, m=vae: m.image_to_motion(x),
                    fit_s,
                    {"latent_dim": cfg.latent_dim, "assoc_weight": lam, "epochs_run": hist["epochs"]},
                    model=vae,
                )
            )
            histories[name] = hist
            if save:
                files[f"model: {name}"] = str(
                    save_skill(vae, out / "models" / f"{tag}.npz", basis=pairs.meta["basis"], arm=motions.arm)
                )
            if lam == cfg.assoc_weight:
                vae_main = vae
                if cfg.ink_match > 0:
                    models.append(
                        FittedModel(
                            INK_MATCHED,
                            lambda x, _labels, m=vae: (
                                match_ink(
                                    m, x, motions.features, motions.arm, iterations=cfg.ink_match, threads=cfg.threads
                                ).motions
                            ),
                            fit_s,
                            {"latent_dim": cfg.latent_dim, "assoc_weight": lam, "ink_match_iterations": cfg.ink_match},
                            model=vae,
                        )
                    )
                if cfg.trace > 0:
                    models.append(
                        FittedModel(
                            INK_TRACED,
                            lambda x, _labels, m=vae: _traced(m, x, cfg, motions),
                            fit_s,
                            {
                                "latent_dim": cfg.latent_dim,
                                "assoc_weight": lam,
                                "ink_match_iterations": cfg.ink_match,
                                "trace_iterations": cfg.trace,
                            },
                            model=vae,
                        )
                    )
    if cfg.trace > 0:
        from .inference import trace_without_model

        models.append(
            FittedModel(
                NO_LEARNING,
                lambda x, _labels: (
                    trace_without_model(
                        x, motions.features, motions.arm, iterations=cfg.trace, threads=cfg.threads
                    ).motions
                ),
                0.0,
                {"trace_iterations": cfg.trace},
            )
        )
    if cfg.gmm:
        with stage(f"GMM baselines (seed {seed})"):
            t0 = time.perf_counter()
            baselines = fit_paper_baselines(
                X[tr],
                M[tr],
                **cfg.gmm_settings(),
                seed=seed,
                threads=cfg.threads,
                progress=cfg.progress,
                cache_dir=out / "checkpoints" / "gmm" if cfg.resume else None,
            )
            fit_s = (time.perf_counter() - t0) / max(len(baselines), 1)
            for vname, bl in baselines.items():
                models.append(
                    FittedModel(
                        f"GMM {vname}",
                        lambda x, _labels, b=bl: b.predict(x),
                        fit_s,
                        {k: v for k, v in bl.settings.items() if k != "warnings"},
                        model=bl,
                    )
                )
                if save:
                    files[f"model: GMM {vname}"] = str(
                        bl.save(out / "models" / f"gmm_{vname.replace('+', '_')}.npz", arm=motions.arm)
                    )
    if cfg.trivial_baselines:
        with stage(f"nearest-neighbour and class-mean baselines (seed {seed})"):
            t0 = time.perf_counter()
            nn = NearestNeighbourBaseline(cfg.nn_k).fit(X[tr], M[tr])
            models.append(
                FittedModel(
                    nn.name, lambda x, _labels, b=nn: b.predict(x), time.perf_counter() - t0, nn.settings(), model=nn
                )
            )
            t0 = time.perf_counter()
            cm = ClassMeanOracle().fit(M[tr], L[tr])
            models.append(
                FittedModel(
                    cm.name, lambda _x, labels, b=cm: b.predict(labels), time.perf_counter() - t0, oracle=True, model=cm
                )
            )
            if save:
                files["model: nearest neighbour"] = str(
                    nn.save(out / "models" / "nearest_neighbour.npz", arm=motions.arm)
                )
                files["model: class mean"] = str(cm.save(out / "models" / "class_mean.npz", arm=motions.arm))
    return ModelsStage(seed, (tr, va, te), clf, judge, models, histories, vae_main, files)


def _traced(vae: AssociativeVAE, x: np.ndarray, cfg: RunConfig, motions: MotionsStage) -> np.ndarray:
    """The default inference's motions for test images ``x``: ink-matched (or eq. 6), then traced."""
    from .inference import follow_ink

    if cfg.ink_match > 0:
        prior = match_ink(vae, x, motions.features, motions.arm, iterations=cfg.ink_match, threads=cfg.threads).motions
    else:
        prior = vae.image_to_motion(x)
    return follow_ink(x, prior, motions.features, motions.arm, iterations=cfg.trace, threads=cfg.threads).motions


def evaluate_models(
    config: RunConfig,
    motions: MotionsStage,
    fitted: ModelsStage,
    *,
    timer: _Timer | None = None,
    per_sample: bool = False,
    reconstruction: bool = False,
) -> EvaluationStage:
    """Stage 4, one seed: every metric of every model on the seed's test split (Figure 5's rows);
    ``per_sample`` keeps the per-sample values, ``reconstruction`` the VAEs' within- and
    cross-modality reconstruction errors."""
    from . import experiments

    config.validate()
    stage = _timer(timer)
    pairs, features, arm = motions.pairs, motions.features, motions.arm
    te = fitted.split[2]
    X, M = pairs.images[te], pairs.xm[te]
    L = np.asarray(pairs.labels).astype(str)[te]
    scores: list = []
    samples: dict[str, dict] = {}
    recon: dict = {}
    with stage(f"evaluation (seed {fitted.seed})"):
        for m in fitted.models:
            store = samples.setdefault(m.name, {}) if per_sample else None
            scores.append(
                experiments.score_predictions(
                    m.name,
                    m.predict(X, L),
                    M,
                    pairs.path[te],
                    features,
                    arm,
                    seconds_fit=m.seconds_fit,
                    images=X,
                    labels=L,
                    classifier=fitted.classifier,
                    oracle=m.oracle,
                    per_sample=store,
                    settings=m.settings,
                )
            )
            if reconstruction and m.name in fitted.histories:
                vae = m.model
                recon[m.name] = {
                    "image_mae": float(np.abs(vae.reconstruct(X, "image") - X).mean()),
                    "motion_basis_error": float(experiments.basis_error(vae.reconstruct(M, "motion"), M).mean()),
                    "motion_to_image_mae": float(np.abs(vae.motion_to_image(M) - X).mean()),
                }
    return EvaluationStage(fitted.seed, scores, samples, recon)


def complete_occluded(
    config: RunConfig, motions: MotionsStage, fitted: ModelsStage, *, timer: _Timer | None = None
) -> CemStage | None:
    """Stage 5: ``config.cem_images`` test images with a random quarter hidden, completed by CEM with the
    associative VAE, scored against the full and the occluded image (Figure 6); None when
    ``cem_images`` is 0."""
    from . import experiments
    from .cem import complete_batch, occlude

    cfg, stage = config.validate(), _timer(timer)
    if cfg.cem_images <= 0:
        return None
    pairs, features, arm, vae = motions.pairs, motions.features, motions.arm, fitted.vae
    assert vae is not None  # fit_models always fits it
    te = fitted.split[2]
    with stage("occluded images (CEM completion)"):
        rng = np.random.default_rng(fitted.seed)
        sel = te[rng.permutation(len(te))[: cfg.cem_images]]
        occ, masks, _ = occlude(pairs.images[sel], rng=rng)
        res = complete_batch(
            vae,
            occ,
            masks,
            iterations=cfg.cem_iterations,
            samples=cfg.cem_samples,
            seed=fitted.seed,
            threads=cfg.threads,
        )
        full = vae.image_to_motion(pairs.images[sel])
        direct = vae.image_to_motion(occ)
        completed = np.stack([cast(np.ndarray, r.motion) for r in res])  # the VAE decodes motions
        truth = pairs.xm[sel]
        kinds: tuple[tuple[str, np.ndarray], ...] = (
            ("full image", full),
            ("occluded, encoded directly", direct),
            ("CEM completion", completed),
        )
        if cfg.ink_match > 0:  # then the motion whose ink matches the visible pixels, from z*
            start = np.stack([r.latent for r in res])
            inked = match_ink(
                vae, occ, features, arm, masks=masks, start=start, iterations=cfg.ink_match, threads=cfg.threads
            )
            kinds += (("CEM completion, ink-matched", inked.motions),)
            if cfg.trace > 0:  # the visible ink followed, the hidden part from the model
                from .inference import follow_ink

                traced = follow_ink(
                    occ, inked.motions, features, arm, masks=masks, iterations=cfg.trace, threads=cfg.threads
                )
                kinds += (("CEM completion, ink traced", traced.motions),)
        e = {k: experiments.basis_error(v, truth) for k, v in kinds}
        c = {k: experiments.cartesian_error_mm(v, pairs.path[sel], features, arm) for k, v in kinds}
        sh = {
            k: experiments.shape_error_mm(experiments.motion_paths(v, features, arm), pairs.path[sel]) for k, v in kinds
        }
        hidden = masks < 0.5
        rec = np.stack([r.recovered for r in res]).reshape(len(sel), -1)
        pix = np.abs(rec - pairs.images[sel])[hidden].mean()
        pix_occ = np.abs(occ - pairs.images[sel])[hidden].mean()
        gap = e["occluded, encoded directly"].mean() - e["full image"].mean()
        removed = (
            (e["occluded, encoded directly"].mean() - e["CEM completion"].mean()) / gap if gap > 0 else float("nan")
        )
        summary = {
            "images": int(len(sel)),
            "basis_error": {k: float(v.mean()) for k, v in e.items()},
            "cartesian_mm": {k: float(v.mean()) for k, v in c.items()},
            "shape_mm": {k: float(v.mean()) for k, v in sh.items()},
            "gap_removed_fraction": float(removed),
            "hidden_pixel_mae_recovered": float(pix),
            "hidden_pixel_mae_occluded": float(pix_occ),
        }
    return CemStage(summary, sel, occ, res, completed, sh["CEM completion"])


def make_figures(
    config: RunConfig,
    out: Path,
    motions: MotionsStage,
    fitted: ModelsStage,
    evaluations: Sequence[EvaluationStage],
    cem: CemStage | None = None,
    *,
    timer: _Timer | None = None,
) -> dict:
    """Stage 6: Figures 4, 5 and 6, the training curve and the latent codes as PNG under
    ``out/figures``; returns their paths by name."""
    from . import experiments, plots

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    pairs, features, arm = motions.pairs, motions.features, motions.arm
    files: dict[str, str] = {}
    (out / "figures").mkdir(parents=True, exist_ok=True)
    with stage("figures"):
        te = fitted.split[2]
        pick = te[_figure_indices(pairs.labels[te])]
        lab = np.asarray(pairs.labels).astype(str)[pick]
        shown = [m for m in fitted.models if not m.oracle and m.name != "VAE without association (lambda=0)"]
        paths = {m.name: experiments.motion_paths(m.predict(pairs.images[pick], lab), features, arm) for m in shown}
        shape_of = {k: experiments.shape_error_mm(v, pairs.path[pick]) for k, v in paths.items()}
        paths["ground truth (iLQR)"] = pairs.path[pick]
        fig = plots.motion_from_images_figure(
            pairs.images[pick],
            paths,
            titles=list(pairs.labels[pick]),
            panel_notes={k: [f"shape {e:.1f} mm" for e in v] for k, v in shape_of.items()},
        )
        files["figure 4"] = str(plots.save_figure(fig, out / "figures" / "fig4_motion_from_images.png"))
        first = evaluations[0]
        errs = {s.name: [ev.scores[i].basis_error for ev in evaluations] for i, s in enumerate(first.scores)}
        spread = {k: v["basis_error"] for k, v in first.per_sample.items()} or None
        fig = plots.model_comparison_figure(errs, per_sample=spread)
        files["figure 5"] = str(plots.save_figure(fig, out / "figures" / "fig5_model_comparison.png"))
        hist = fitted.histories.get("associative VAE", {})
        if hist:
            fig = plots.training_curve_figure(hist)
            files["training curve"] = str(plots.save_figure(fig, out / "figures" / "training_loss.png"))
        assert fitted.vae is not None  # fit_models always fits it
        zi, _ = fitted.vae.encode(pairs.images[te], "image")
        zm, _ = fitted.vae.encode(pairs.xm[te], "motion")
        fig = plots.latent_scatter_figure(
            {"image": zi, "motion": zm}, pairs.labels[te], dims="pca" if zi.shape[1] > 2 else (0, 1)
        )
        files["latent codes"] = str(plots.save_figure(fig, out / "figures" / "latent_codes.png"))
        if cem is not None:
            its = [i for i in (3, 8, 13, 18) if i <= cfg.cem_iterations] or [cfg.cem_iterations]
            k = min(6, len(cem.selection))
            snaps = np.stack([[r.iteration_images[i - 1].reshape(-1) for i in its] for r in cem.results[:k]])
            fig = plots.occlusion_figure(
                cem.occluded[:k],
                snaps,
                experiments.motion_paths(cem.completed[:k], features, arm),
                iterations=its,
                notes=[f"{pairs.labels[cem.selection[i]]}: shape {cem.shape_mm[i]:.1f} mm" for i in range(k)],
            )
            files["figure 6"] = str(plots.save_figure(fig, out / "figures" / "fig6_occluded_images.png"))
    return files


def run_main_job(config: RunConfig | None = None, out: str | os.PathLike = "report") -> RunResult:
    """Run the whole pipeline and write the report folder ``out`` (see the module docstring).

    The stages, each a function of its own that a notebook or a user can run or replace:
    :func:`prepare_data`, :func:`generate_pairs`, then per seed :func:`fit_models` and
    :func:`evaluate_models`, :func:`complete_occluded`, :func:`make_figures`, and the report.
    """
    from . import experiments

    cfg = (config or RunConfig()).validate()
    out = Path(out)
    (out / "models").mkdir(parents=True, exist_ok=True)
    stage = _Stages(cfg.progress)
    seed0 = int(cfg.seeds[0])

    data = prepare_data(cfg, out, timer=stage)
    motions = generate_pairs(cfg, out, data, timer=stage)
    files = {**data.files, **motions.files}
    evaluations: list[EvaluationStage] = []
    judge: dict[int, dict] = {}
    first = None
    for seed in cfg.seeds:
        fitted = fit_models(cfg, out, motions, int(seed), timer=stage, save=int(seed) == seed0)
        judge[int(seed)] = fitted.judge
        files.update(fitted.files)
        evaluations.append(
            evaluate_models(
                cfg, motions, fitted, timer=stage, per_sample=int(seed) == seed0, reconstruction=int(seed) == seed0
            )
        )
        if first is None:
            first = fitted
    assert first is not None  # config.validate() refuses an empty seeds
    scores_by_seed = [ev.scores for ev in evaluations]
    table = experiments.figure5_table(scores_by_seed)
    cem = complete_occluded(cfg, motions, first, timer=stage)
    files.update(make_figures(cfg, out, motions, first, evaluations, cem, timer=stage))
    cem_summary = cem.summary if cem is not None else {}
    recon = evaluations[0].reconstruction
    per_sample = evaluations[0].per_sample

    arrays: dict[str, Any] = {
        f"{name}/{k}": np.asarray(v) for name, d in per_sample.items() for k, v in d.items() if v is not None
    }
    atomic_write(out / "per_sample.npz", lambda f: np.savez(f, **arrays))
    files["per-sample metrics"] = str(out / "per_sample.npz")
    report = _write_report(
        out,
        cfg,
        data.handwriting,
        motions.pairs,
        motions.quality,
        table,
        cem_summary,
        stage.seconds,
        files,
        recon,
        judge,
    )
    summary = {
        "config": _config_dict(cfg),
        "stage_seconds": stage.seconds,
        "motion_quality": motions.quality,
        "reconstruction": recon,
        "classifier": {str(k): v for k, v in judge.items()},
        "scores": [[s.to_dict() for s in seed] for seed in scores_by_seed],
        "cem": cem_summary,
        "environment": _environment(),
        "files": files,
    }
    atomic_write(out / "results.json", lambda f: f.write(json.dumps(summary, indent=2, default=str).encode()))
    return RunResult(
        out=out,
        report=report,
        scores=scores_by_seed,
        stage_seconds=stage.seconds,
        files=files,
        cem=cem_summary,
        motion_quality=motions.quality,
        per_sample=per_sample,
    )


def _config_dict(cfg: RunConfig) -> dict:
    d = asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _write_report(
    out: Path,
    cfg: RunConfig,
    hs: HandwritingSet,
    pairs: MotionPairs,
    motion_quality: dict,
    table: str,
    cem: dict,
    seconds: dict[str, float],
    files: dict,
    recon: dict,
    judge: dict,
) -> Path:
    lines = ["# assocvae run report", ""]
    lines += [
        f"Arm: **{cfg.robot}**. Source: **{cfg.source}**, {len(hs)} handwriting samples in {len(hs.classes)} classes, "
        f"{len(np.unique(hs.writers))} writers; {motion_quality['pairs']} motion pairs generated, "
        f"{motion_quality['failed']} failed.",
        "",
    ]
    lines += [
        "## Image -> motion on the writer-independent test split (Figure 5)",
        "",
        "Basis-space error: Euclidean distance between predicted and true basis weights x_m "
        "(original units). Cartesian error: mean distance between the pen paths of the predicted and "
        "the true motion (basis functions -> joint trajectory -> forward kinematics), in mm. "
        "Shape error: symmetric mean nearest-point (Chamfer) distance between the two pen paths in the "
        "writing plane, in mm (blind to writing direction and start point). Image IoU: the predicted "
        "pen path drawn with the training renderer against the input image (ink above 0.5). "
        "Coherence: share of predicted pen paths that the letter classifier assigns to the true "
        "class. Size ratio: predicted over true letter size (RMS radius of the pen path). "
        "The class-mean row is an oracle: it is given the true label. "
        f"Mean ± std over {'seeds ' + str(list(cfg.seeds)) if len(cfg.seeds) > 1 else 'test samples'}.",
        "",
        table,
        "",
    ]
    if judge:
        j = judge[int(cfg.seeds[0])]
        lines += [
            f"Letter reader (coherence judge, `assocvae.reader`): {j.get('reader', '?')}, trained on the "
            f"training writers' images; it names glyphs (case-folded, and "
            f"{', '.join('/'.join(g) for g in j.get('glyph_groups', []))} read as one). Its two ceilings: "
            f"{100 * j['accuracy_test_images']:.1f} % of the real test images and "
            f"{100 * j['accuracy_ilqr_paths']:.1f} % of the true (iLQR) motions' pen paths rendered; image IoU "
            f"of those renders with the input images {j['iou_ilqr_paths']:.3f} (seed {cfg.seeds[0]}).",
            "",
        ]
    n_seeds = len(cfg.seeds)
    lines += [
        "![Figure 5](figures/fig5_model_comparison.png)",
        "",
        f"Figure 5, top: the mean basis-space error over the test samples, averaged over "
        f"{n_seeds} seed{'s' if n_seeds > 1 else ''}"
        + (", whiskers the standard deviation over seeds" if n_seeds > 1 else " (no whiskers: one seed)")
        + f"; bottom: its spread over the test samples of seed {cfg.seeds[0]} (box: quartiles, whiskers: "
        "1.5 interquartile ranges, dot: mean); "
        "`per_sample.npz` holds every per-sample metric.",
        "",
    ]
    if recon:
        lines += [
            "## Reconstruction within and across modalities (test split, seed " + str(cfg.seeds[0]) + ")",
            "",
            "| model | image -> image, mean abs pixel error | motion -> motion, basis-space error | "
            "motion -> image, mean abs pixel error |",
            "| --- | --- | --- | --- |",
        ]
        lines += [
            f"| {k} | {v['image_mae']:.4f} | {v['motion_basis_error']:.3f} | {v['motion_to_image_mae']:.4f} |"
            for k, v in recon.items()
        ]
        lines += [""]
    lines += [
        "## Motion data",
        "",
        f"- iLQR tracking error: mean {motion_quality['mean_tracking_error_mm']:.3f} mm, "
        f"max {motion_quality['max_tracking_error_mm']:.3f} mm; "
        f"{100 * motion_quality['converged_fraction']:.1f} % of the solves met a convergence test within "
        "the iteration cap (25, the paper's setting; the others stop at the cap)",
        "",
    ]
    if cem:
        lines += [
            "## Occluded images (Figure 6)",
            "",
            f"{cem['images']} test images with one random quarter hidden, CEM "
            f"{cfg.cem_iterations} iterations x {cfg.cem_samples} samples.",
            "",
            "| input | basis-space error | Cartesian error [mm] | shape error [mm] |",
            "| --- | --- | --- | --- |",
        ]
        for k in cem["basis_error"]:
            lines.append(
                f"| {k} | {cem['basis_error'][k]:.3f} | {cem['cartesian_mm'][k]:.3f} | {cem['shape_mm'][k]:.2f} |"
            )
        lines += [
            "",
            f"CEM removes {100 * cem['gap_removed_fraction']:.1f} % of the gap between the occluded and "
            f"the full image. Hidden-quarter pixel error (mean absolute): "
            f"{cem['hidden_pixel_mae_recovered']:.4f} recovered vs {cem['hidden_pixel_mae_occluded']:.4f} "
            "occluded.",
            "",
            "![Figure 6](figures/fig6_occluded_images.png)",
            "",
        ]
    lines += [
        "## Figures",
        "",
        "![Figure 4](figures/fig4_motion_from_images.png)",
        "",
        "![latent codes](figures/latent_codes.png)",
        "",
    ]
    lines += ["## Time per stage", "", "| stage | seconds |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    lines += [f"| total | {sum(seconds.values()):.1f} |", ""]
    lines += ["## Settings", "", "```json", json.dumps(_config_dict(cfg), indent=2), "```", ""]
    lines += ["## Files", ""] + [f"- {k}: `{os.path.relpath(v, out)}`" for k, v in files.items()] + [""]
    env = _environment()
    lines += [f"Machine: {env['cpus']} CPUs, {env['platform']}, Python {env['python']}.", ""]
    text = "\n".join(lines)
    return atomic_write(out / "report.md", lambda f: f.write(text.encode("utf-8")))
