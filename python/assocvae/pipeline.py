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
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from ._io import atomic_write, refuse_malformed
from ._settings import engine_settings
from ._validate import as_array, check_float, check_int

__all__ = [
    "RunConfig",
    "RunResult",
    "run_main_job",
    "MotionFromImage",
    "image_to_motion",
    "load_skill",
    "save_skill",
]

# The engine's defaults of the model, EM and completion settings the run exposes.
_ARCH, _TRAIN = _core.vae.Architecture(), _core.vae.TrainOptions()
_FIT, _CEM = _core.gmm.FitOptions(), _core.cem.Options()

#: Classes drawn in Figures 4 and 6 when present (a mix of digits and letters).
FIGURE_CLASSES = "28aceglmorsz"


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
    # associative VAE (DESIGN.md §8)
    latent_dim: int = _ARCH.latent_dim
    assoc_weight: float = _TRAIN.assoc_weight
    w_v: float = _TRAIN.w_v
    w_m: float = _TRAIN.w_m
    lr: float = _TRAIN.lr
    epochs: int = 300
    batch_size: int = _TRAIN.batch_size
    early_stopping: int | None = 30
    compare_without_assoc: bool = True
    # GMM baselines (DESIGN.md §10)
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
    # trivial predictors beside the models: k-NN on the pixels (motion of the
    # nearest training letters) and the class-mean oracle
    trivial_baselines: bool = True
    nn_k: int = 1
    # the letter classifier that judges coherence (k-NN on PCA codes)
    classifier_k: int = 5
    threads: int = 0
    progress: bool = True
    # keep checkpoints under out/checkpoints and continue from them
    resume: bool = True

    @classmethod
    def quick(cls, **overrides) -> RunConfig:
        """A smoke-test configuration that runs in about a minute."""
        base = dict(per_class=8, classes="0123abcdeo", epochs=15, early_stopping=None,
                    gmm_full_candidates=(1, 2), gmm_diag_candidates=(2, 4), gmm_max_iter=30,
                    cem_images=6, cem_iterations=8, cem_samples=10)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def paper(cls, root: str | None = None, **overrides) -> RunConfig:
        """The paper's experiment on the shared UniPen copy (``assocvae run --preset paper``).

        Every single-stroke letter and digit, classes balanced by
        sigma-lognormal augmentation to ``augment_per_class`` samples,
        writer-independent 80/10/10 split, 1000 epochs with early stopping on
        the validation loss, z = 4, lambda = 8, weights [50, 1], batch 64, the
        four GMM baselines with BIC over candidates reaching the paper's 10
        full and 350 diagonal components. ``root`` defaults to
        ``$ASSOCVAE_SHARED_DATA/unipen`` or ``../shared/data/unipen``.
        """
        if root is None:
            shared = os.environ.get("ASSOCVAE_SHARED_DATA", os.path.join("..", "shared", "data"))
            root = os.path.join(shared, "unipen")
        base = dict(source="unipen", root=str(root), max_per_class=None, augment_per_class=1200,
                    latent_dim=4, assoc_weight=8.0, w_v=50.0, w_m=1.0, lr=1e-3, epochs=1000, batch_size=64,
                    early_stopping=50, gmm_full_candidates=(5, 10), gmm_diag_candidates=(50, 150, 350),
                    gmm_max_iter=100, split=(0.8, 0.1, 0.1), seeds=(0,), cem_images=100)
        base.update(overrides)
        return cls(**base)

    def validate(self) -> RunConfig:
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
        engine_settings(_core.vae.TrainOptions, assoc_weight=self.assoc_weight, w_v=self.w_v, w_m=self.w_m,
                        lr=self.lr, batch_size=self.batch_size)
        check_float(self.pca_variance, "pca_variance", min_value=0.0, strict_min=True, max_value=1.0)
        check_int(self.epochs, "epochs", min_value=1, max_value=big)
        if self.early_stopping is not None:
            check_int(self.early_stopping, "early_stopping", min_value=1)
        check_int(self.gmm_max_iter, "gmm_max_iter", min_value=1)
        check_int(self.cem_images, "cem_images", min_value=0)
        check_int(self.cem_iterations, "cem_iterations", min_value=1)
        check_int(self.cem_samples, "cem_samples", min_value=2)
        check_int(self.threads, "threads", min_value=0)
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


class _Stages:
    def __init__(self, progress: bool):
        self.seconds: dict[str, float] = {}
        self.progress = progress

    @contextmanager
    def __call__(self, name: str):
        if self.progress:
            print(f"[assocvae run] {name} ...", flush=True)
        t0 = time.perf_counter()
        yield
        dt = time.perf_counter() - t0
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        if self.progress:
            print(f"[assocvae run] {name}: {dt:.1f} s", flush=True)


def _cap_per_class(hs, cap: int | None, seed: int):
    if cap is None:
        return hs
    rng = np.random.default_rng(seed)
    keep = []
    for c in hs.classes:
        idx = np.flatnonzero(hs.labels == c)
        if len(idx) > cap:
            idx = np.sort(rng.choice(idx, cap, replace=False))
        keep.append(idx)
    return hs.subset(np.sort(np.concatenate(keep)))


def _build_dataset(cfg: RunConfig, seed: int, saved: Path | None = None):
    """The run's handwriting set; with ``saved`` (a set an earlier run of the same data settings wrote), that one."""
    from .cli.data import build_set
    from .data import HandwritingSet

    key = {"source": cfg.source, "path": cfg.path, "root": cfg.root, "categories": list(cfg.categories),
           "classes": cfg.classes, "per_class": cfg.per_class, "max_per_class": cfg.max_per_class,
           "augment_per_class": cfg.augment_per_class, "seed": seed}
    if saved is not None and saved.exists():
        try:
            hs = HandwritingSet.load(saved)
        except (ValueError, KeyError, OSError):
            hs = None
        if hs is not None and hs.meta.get("run_data") == key:
            return hs
    hs = build_set(cfg.source, path=cfg.path, root=cfg.root, categories=cfg.categories,
                   per_class=cfg.per_class, augment_per_class=cfg.augment_per_class,
                   classes=cfg.classes, seed=seed, threads=cfg.threads, progress=cfg.progress)
    hs = _cap_per_class(hs, cfg.max_per_class, seed)
    hs.meta["run_data"] = key
    return hs


def _train_vae(cfg: RunConfig, lam: float, seed: int, X, M, tr, va, checkpoint: Path | None):
    """Train one associative VAE of the main job; continue from ``checkpoint`` when it fits this run."""
    import warnings

    from .vae import AssociativeVAE

    def fresh():
        return AssociativeVAE(latent_dim=cfg.latent_dim, assoc_weight=lam, w_v=cfg.w_v, w_m=cfg.w_m,
                              lr=cfg.lr, threads=cfg.threads, seed=seed, motion_dim=M.shape[1])

    kw = dict(validation=(X[va], M[va]) if len(va) else None, epochs=cfg.epochs, batch_size=cfg.batch_size,
              seed=seed, early_stopping=cfg.early_stopping if len(va) else None, progress=cfg.progress)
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


def save_skill(model, path, *, basis: dict, arm: str = "baxter_right", extra: dict | None = None) -> Path:
    """Save a trained model together with what turns its motions into joint trajectories."""
    model.save(path, meta={"basis": dict(basis), "arm": arm, **(extra or {})})
    return Path(path)


@refuse_malformed
def load_skill(path):
    """Load a model saved by :func:`save_skill` -> ``(model, features, arm)``."""
    from .motion import BasisFeatures
    from .robot import Arm
    from .vae import AssociativeVAE

    model = AssociativeVAE.load(path)
    meta = dict(getattr(model, "meta", {}) or {})
    basis = meta.get("basis", {"kind": "sigmoid", "n_basis": 20, "n_steps": 100})
    arm_name = meta.get("arm", "baxter_right")
    if arm_name != "baxter_right":
        raise ValueError(f"{path}: unknown arm {arm_name!r} (this version knows baxter_right)")
    n_joints = 7
    if model.config["motion_dim"] != n_joints * (int(basis["n_basis"]) + 1):
        raise ValueError(f"{path}: motion dimension {model.config['motion_dim']} does not fit "
                         f"{n_joints} joints x {basis['n_basis']} + 1 basis weights")
    return model, BasisFeatures.from_config(basis), Arm.baxter_right()


@dataclass
class MotionFromImage:
    """Motions derived from images: basis weights, joint trajectories, pen paths.

    ``images`` are the 28x28 inputs actually used (after preprocessing and, with
    a mask, CEM completion).
    """

    images: np.ndarray  # (N, 784)
    xm: np.ndarray  # (N, 147)
    q: np.ndarray  # (N, T, 7) joint angles [rad]
    path: np.ndarray  # (N, T, 3) pen tip [m] in the base frame
    completions: list | None = None

    def save(self, folder, names: Sequence[str] | None = None, *, plot: bool = True) -> list[Path]:
        """Write ``<name>_joints.csv``, ``<name>_joints.npy``, ``<name>_path.csv`` (and a plot) per image."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = list(names) if names is not None else [f"image{i:03d}" for i in range(len(self.xm))]
        if len(names) != len(self.xm):
            raise ValueError(f"names: {len(names)} names for {len(self.xm)} motions")
        written: list[Path] = []
        T = self.q.shape[1]
        t = np.linspace(0.0, 1.0, T)
        for i, name in enumerate(names):
            header = "phase," + ",".join(f"q{j}" for j in range(self.q.shape[2]))
            joints = np.column_stack([t, self.q[i]])

            def write_csv(f, arr=joints, head=header):
                np.savetxt(f, arr, delimiter=",", header=head, comments="", fmt="%.9g")

            written.append(atomic_write(folder / f"{name}_joints.csv", write_csv))
            written.append(atomic_write(folder / f"{name}_joints.npy", lambda f, a=self.q[i]: np.save(f, a)))
            written.append(atomic_write(
                folder / f"{name}_path.csv",
                lambda f, a=self.path[i]: np.savetxt(f, a, delimiter=",", header="x,y,z", comments="", fmt="%.9g")))
            if plot:
                from . import plots

                fig = plots.motion_from_images_figure(self.images[i:i + 1], {"associative VAE": self.path[i:i + 1]},
                                                      titles=[name])
                written.append(plots.save_figure(fig, folder / f"{name}_motion.png"))
        return written


def image_to_motion(
    images,
    model,
    *,
    features=None,
    arm=None,
    masks=None,
    preprocess: bool | None = None,
    n_samples: int = 0,
    cem_iterations: int = 20,
    cem_samples: int = 20,
    seed: int = 0,
    threads: int = 0,
) -> MotionFromImage:
    """Derive the arm motion from letter images with a trained model (eq. 6).

    ``images``: file paths (PNG/JPEG photos or scans: thresholded, cropped to
    the ink, reduced to 28x28 like the training images), or arrays
    (N, 784) / (N, 28, 28) already in the training representation, or raw
    pictures (H, W) with ``preprocess=True``. ``model``: an
    :class:`~assocvae.vae.AssociativeVAE` or the path of a model saved by
    ``assocvae run`` / :func:`save_skill`. ``masks`` (same shape as the
    images, 1 = visible): complete the hidden pixels by the cross-entropy
    method (eq. 8) before deriving the motion.
    """
    from .imageio import load_letter_images, preprocess_image
    from .motion import BasisFeatures
    from .robot import Arm

    if isinstance(model, (str, os.PathLike)):
        model, f0, a0 = load_skill(model)
        features = features or f0
        arm = arm or a0
    features = features or BasisFeatures()
    arm = arm or Arm.baxter_right()
    if isinstance(images, (str, os.PathLike)) or (
        isinstance(images, (list, tuple)) and images and isinstance(images[0], (str, os.PathLike))
    ):
        x = load_letter_images(images)
    else:
        if images is None or isinstance(images, bytes):
            raise TypeError(f"images: expected an array or image paths, got {type(images).__name__}")
        try:
            arr = np.asarray(images)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"images: cannot be read as an array ({exc})") from None
        if arr.dtype.kind not in "iuf":
            raise TypeError(f"images: expected a real numeric array or image paths, got dtype {arr.dtype}")
        if preprocess or (preprocess is None and arr.ndim >= 2 and arr.shape[-1] not in (784, 28)):
            arr = arr[None] if arr.ndim == 2 else arr
            x = np.stack([preprocess_image(a) for a in arr])
        else:
            x = as_array(arr.reshape(-1, 784) if arr.ndim == 3 else arr, "images", dtype=np.float32,
                         shape=(None, 784), min_value=0.0, max_value=1.0)
    completions = None
    if masks is not None:
        from .cem import complete_batch

        m = as_array(masks, "masks", dtype=np.float32, ndim=(1, 2, 3))
        m = m.reshape(1, -1) if m.ndim == 1 else m.reshape(m.shape[0], -1)
        if m.shape != x.shape:
            raise ValueError(f"masks: expected shape {x.shape} (one mask per image), got {m.shape}")
        completions = complete_batch(model, x, m, iterations=cem_iterations, samples=cem_samples,
                                     seed=seed, threads=threads)
        xm = np.stack([c.motion for c in completions])
        x = np.stack([c.recovered for c in completions]).reshape(len(x), -1)
    else:
        xm = model.image_to_motion(x, n_samples=n_samples, seed=seed)
    from .experiments import motion_paths

    q = features.evaluate(xm, threads=threads)
    path = motion_paths(xm, features, arm, threads=threads)
    return MotionFromImage(images=x, xm=xm, q=q, path=path, completions=completions)


# --------------------------------------------------------------------------- the main job


def _figure_indices(labels, n_per_class: int = 1, classes: str = FIGURE_CLASSES, limit: int = 8):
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
    return {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "platform": platform.platform()}


def run_main_job(config: RunConfig | None = None, out: str | os.PathLike = "report") -> RunResult:
    """Run the whole pipeline and write the report folder ``out`` (see the module docstring)."""
    from . import experiments, plots
    from .baselines import ClassMeanOracle, NearestNeighbourBaseline, fit_paper_baselines
    from .cem import complete_batch, occlude
    from .data import writer_split_indices
    from .motion import BasisFeatures
    from .motions_gen import generate_motions
    from .robot import Arm

    cfg = (config or RunConfig()).validate()
    out = Path(out)
    (out / "models").mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    stage = _Stages(cfg.progress)
    files: dict[str, str] = {}
    seed0 = int(cfg.seeds[0])

    with stage("handwriting data"):
        hs = _build_dataset(cfg, seed0, out / "handwriting.npz" if cfg.resume else None)
        files["handwriting set"] = str(hs.save(out / "handwriting.npz"))
        fig = plots.image_grid(hs.images[_figure_indices(hs.labels, 3, limit=30)], ncols=10)
        files["sample images"] = str(plots.save_figure(fig, out / "figures" / "samples.png"))

    arm = Arm.baxter_right()
    with stage("arm motions (IK + iLQR + basis features)"):
        pairs = generate_motions(hs, arm=arm, out=out / "pairs.npz", threads=cfg.threads,
                                 progress=cfg.progress)
        files["motion pairs"] = str(out / "pairs.npz")
    features = BasisFeatures.from_config(pairs.meta["basis"])
    rep = pairs.report
    motion_quality = {
        "pairs": len(pairs),
        "failed": int(len(pairs.failed_index)),
        "mean_tracking_error_mm": float(np.mean(rep["mean_error_mm"])) if len(pairs) else float("nan"),
        "max_tracking_error_mm": float(np.max(rep["max_error_mm"])) if len(pairs) else float("nan"),
        "converged_fraction": float(np.mean(rep["converged"])) if len(pairs) else float("nan"),
    }
    if len(pairs) < 10:
        raise ValueError(f"only {len(pairs)} motion pairs could be generated; need at least 10")

    scores_by_seed: list[list] = []
    judge: dict[int, dict] = {}
    trivial_preds: dict = {}
    histories: dict[str, dict] = {}
    recon: dict[str, dict] = {}
    vae_main = None
    split_test = None
    for seed in cfg.seeds:
        seed = int(seed)
        tr, va, te = writer_split_indices(pairs.writers, cfg.split, seed=seed)
        if len(te) == 0 or len(tr) == 0:
            raise ValueError("the writer-independent split left an empty part (too few writers)")
        X, M = pairs.images, pairs.xm
        L = np.asarray(pairs.labels).astype(str)
        seed_scores = []
        with stage(f"letter classifier (seed {seed})"):
            clf = experiments.LetterClassifier(cfg.classifier_k).fit(X[tr], L[tr])
            truth_renders = experiments.render_paths(pairs.path[te], threads=cfg.threads)
            said = clf.predict(X[te])
            judge[seed] = {
                "k": cfg.classifier_k, "embedding": clf.embedding, "blur": clf.blur,
                "accuracy_test_images": float(np.mean(said == L[te])),
                "accuracy_test_images_casefold": float(np.mean(np.char.lower(said) == np.char.lower(L[te]))),
                "accuracy_ilqr_paths": clf.score(truth_renders, L[te]),
                "iou_ilqr_paths": float(experiments.ink_iou(truth_renders, X[te]).mean()),
            }
        metric_kw = dict(images=X[te], labels=L[te], classifier=clf)
        variants = [("associative VAE", cfg.assoc_weight)]
        if cfg.compare_without_assoc and cfg.assoc_weight > 0:
            variants.append(("VAE without association (lambda=0)", 0.0))
        for name, lam in variants:
            with stage(f"train {name} (seed {seed})"):
                t0 = time.perf_counter()
                tag = "vae" if lam > 0 else "vae_no_assoc"
                vae, hist = _train_vae(cfg, lam, seed, X, M, tr, va,
                                       out / "checkpoints" / f"{tag}_seed{seed}.npz" if cfg.resume else None)
                fit_s = time.perf_counter() - t0
                pred = vae.image_to_motion(X[te])
                if seed == seed0:
                    recon[name] = {
                        "image_mae": float(np.abs(vae.reconstruct(X[te], "image") - X[te]).mean()),
                        "motion_basis_error": float(experiments.basis_error(vae.reconstruct(M[te], "motion"),
                                                                            M[te]).mean()),
                        "motion_to_image_mae": float(np.abs(vae.motion_to_image(M[te]) - X[te]).mean()),
                    }
                seed_scores.append(experiments.score_predictions(
                    name, pred, M[te], pairs.path[te], features, arm, seconds_fit=fit_s, **metric_kw,
                    settings={"latent_dim": cfg.latent_dim, "assoc_weight": lam, "epochs_run": hist["epochs"]}))
                if seed == seed0:
                    histories[name] = hist
                    files[f"model: {name}"] = str(save_skill(vae, out / "models" / f"{tag}.npz",
                                                             basis=pairs.meta["basis"]))
                    if lam == cfg.assoc_weight:
                        vae_main = vae
                        split_test = te
        if cfg.gmm:
            with stage(f"GMM baselines (seed {seed})"):
                t0 = time.perf_counter()
                baselines = fit_paper_baselines(
                    X[tr], M[tr], candidates_full=cfg.gmm_full_candidates,
                    candidates_diag=cfg.gmm_diag_candidates, pca_variance=cfg.pca_variance,
                    max_iter=cfg.gmm_max_iter, seed=seed, threads=cfg.threads, progress=cfg.progress,
                    cache_dir=out / "checkpoints" / "gmm" if cfg.resume else None)
                fit_s = (time.perf_counter() - t0) / max(len(baselines), 1)
                for vname, bl in baselines.items():
                    pred = bl.predict(X[te])
                    seed_scores.append(experiments.score_predictions(
                        f"GMM {vname}", pred, M[te], pairs.path[te], features, arm, seconds_fit=fit_s,
                        **metric_kw, settings={k: v for k, v in bl.settings.items() if k != "warnings"}))
                    if seed == seed0:
                        files[f"model: GMM {vname}"] = str(bl.save(out / "models" / f"gmm_{vname.replace('+', '_')}.npz"))
                if seed == seed0:
                    gmm_preds = {f"GMM {k}": b.predict for k, b in baselines.items()}
        if cfg.trivial_baselines:
            with stage(f"nearest-neighbour and class-mean baselines (seed {seed})"):
                t0 = time.perf_counter()
                nn = NearestNeighbourBaseline(cfg.nn_k).fit(X[tr], M[tr])
                nn_s = time.perf_counter() - t0
                seed_scores.append(experiments.score_predictions(
                    nn.name, nn.predict(X[te]), M[te], pairs.path[te], features, arm, seconds_fit=nn_s,
                    settings=nn.settings(), **metric_kw))
                t0 = time.perf_counter()
                cm = ClassMeanOracle().fit(M[tr], L[tr])
                cm_s = time.perf_counter() - t0
                seed_scores.append(experiments.score_predictions(
                    cm.name, cm.predict(L[te]), M[te], pairs.path[te], features, arm, seconds_fit=cm_s,
                    oracle=True, **metric_kw))
                if seed == seed0:
                    trivial_preds = {"nearest neighbour": nn.predict}
                    files["model: nearest neighbour"] = str(nn.save(out / "models" / "nearest_neighbour.npz"))
                    files["model: class mean"] = str(cm.save(out / "models" / "class_mean.npz"))
        scores_by_seed.append(seed_scores)

    table = experiments.figure5_table(scores_by_seed)

    with stage("figures"):
        te = split_test
        pick = te[_figure_indices(pairs.labels[te])]
        paths = {"associative VAE": experiments.motion_paths(vae_main.image_to_motion(pairs.images[pick]),
                                                            features, arm)}
        if cfg.gmm:
            for k, fn in gmm_preds.items():
                paths[k] = experiments.motion_paths(fn(pairs.images[pick]), features, arm)
        for k, fn in trivial_preds.items():
            paths[k] = experiments.motion_paths(fn(pairs.images[pick]), features, arm)
        paths["ground truth (iLQR)"] = pairs.path[pick]
        shape_of = {k: experiments.shape_error_mm(v, pairs.path[pick]) for k, v in paths.items()
                    if k != "ground truth (iLQR)"}
        fig = plots.motion_from_images_figure(pairs.images[pick], paths, titles=list(pairs.labels[pick]),
                                              panel_notes={k: [f"shape {e:.1f} mm" for e in v]
                                                           for k, v in shape_of.items()})
        files["figure 4"] = str(plots.save_figure(fig, out / "figures" / "fig4_motion_from_images.png"))
        errs = {s.name: [seed[i].basis_error for seed in scores_by_seed] for i, s in enumerate(scores_by_seed[0])}
        fig = plots.model_comparison_figure(errs)
        files["figure 5"] = str(plots.save_figure(fig, out / "figures" / "fig5_model_comparison.png"))
        hist = histories.get("associative VAE", {})
        if hist:
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(5, 3))
            for part in ("train", "validation"):
                if hist.get(part) and len(hist[part]["total"]):
                    ax.plot(hist[part]["total"], label=part)
            ax.set_xlabel("epoch")
            ax.set_ylabel("loss")
            ax.set_yscale("log")
            ax.legend()
            files["training curve"] = str(plots.save_figure(fig, out / "figures" / "training_loss.png"))
        zi, _ = vae_main.encode(pairs.images[te], "image")
        zm, _ = vae_main.encode(pairs.xm[te], "motion")
        fig = plots.latent_scatter_figure({"image": zi, "motion": zm}, pairs.labels[te])
        files["latent codes"] = str(plots.save_figure(fig, out / "figures" / "latent_codes.png"))

    cem_summary: dict = {}
    if cfg.cem_images > 0:
        with stage("occluded images (CEM completion)"):
            rng = np.random.default_rng(seed0)
            sel = te[rng.permutation(len(te))[: cfg.cem_images]]
            occ, masks, _ = occlude(pairs.images[sel], rng=rng)
            res = complete_batch(vae_main, occ, masks, iterations=cfg.cem_iterations,
                                 samples=cfg.cem_samples, seed=seed0, threads=cfg.threads)
            full = vae_main.image_to_motion(pairs.images[sel])
            direct = vae_main.image_to_motion(occ)
            completed = np.stack([r.motion for r in res])
            truth = pairs.xm[sel]
            e = {k: experiments.basis_error(v, truth) for k, v in
                 (("full image", full), ("occluded, encoded directly", direct), ("CEM completion", completed))}
            kinds = (("full image", full), ("occluded, encoded directly", direct), ("CEM completion", completed))
            c = {k: experiments.cartesian_error_mm(v, pairs.path[sel], features, arm) for k, v in kinds}
            sh = {k: experiments.shape_error_mm(experiments.motion_paths(v, features, arm), pairs.path[sel])
                  for k, v in kinds}
            hidden = masks < 0.5
            rec = np.stack([r.recovered for r in res]).reshape(len(sel), -1)
            pix = np.abs(rec - pairs.images[sel])[hidden].mean()
            pix_occ = np.abs(occ - pairs.images[sel])[hidden].mean()
            gap = e["occluded, encoded directly"].mean() - e["full image"].mean()
            removed = (e["occluded, encoded directly"].mean() - e["CEM completion"].mean()) / gap if gap > 0 else float("nan")
            cem_summary = {
                "images": int(len(sel)),
                "basis_error": {k: float(v.mean()) for k, v in e.items()},
                "cartesian_mm": {k: float(v.mean()) for k, v in c.items()},
                "shape_mm": {k: float(v.mean()) for k, v in sh.items()},
                "gap_removed_fraction": float(removed),
                "hidden_pixel_mae_recovered": float(pix),
                "hidden_pixel_mae_occluded": float(pix_occ),
            }
            its = [i for i in (3, 8, 13, 18) if i <= cfg.cem_iterations] or [cfg.cem_iterations]
            k = min(6, len(sel))
            snaps = np.stack([[r.iteration_images[i - 1].reshape(-1) for i in its] for r in res[:k]])
            fig = plots.occlusion_figure(occ[:k], snaps, experiments.motion_paths(completed[:k], features, arm),
                                         iterations=its, notes=[f"{pairs.labels[sel[i]]}: shape "
                                                                f"{sh['CEM completion'][i]:.1f} mm"
                                                                for i in range(k)])
            files["figure 6"] = str(plots.save_figure(fig, out / "figures" / "fig6_occluded_images.png"))

    report = _write_report(out, cfg, hs, pairs, motion_quality, table, cem_summary, stage.seconds, files, recon,
                           judge)
    summary = {"config": _config_dict(cfg), "stage_seconds": stage.seconds, "motion_quality": motion_quality,
               "reconstruction": recon, "classifier": {str(k): v for k, v in judge.items()},
               "scores": [[s.to_dict() for s in seed] for seed in scores_by_seed], "cem": cem_summary,
               "environment": _environment(), "files": files}
    atomic_write(out / "results.json", lambda f: f.write(json.dumps(summary, indent=2, default=str).encode()))
    return RunResult(out=out, report=report, scores=scores_by_seed, stage_seconds=stage.seconds, files=files,
                     cem=cem_summary, motion_quality=motion_quality)


def _config_dict(cfg: RunConfig) -> dict:
    d = asdict(cfg)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _write_report(out, cfg, hs, pairs, motion_quality, table, cem, seconds, files, recon, judge) -> Path:
    lines = ["# assocvae run report", ""]
    lines += [f"Source: **{cfg.source}**, {len(hs)} handwriting samples in {len(hs.classes)} classes, "
              f"{len(np.unique(hs.writers))} writers; {motion_quality['pairs']} motion pairs generated, "
              f"{motion_quality['failed']} failed.", ""]
    lines += ["## Image -> motion on the writer-independent test split (Figure 5)", "",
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
              "", table, ""]
    if judge:
        j = judge[int(cfg.seeds[0])]
        lines += [f"Letter classifier (coherence judge): {j['k']}-nearest neighbours on {j['embedding']} codes "
                  f"of the training writers' images blurred by {j['blur']:g} px; accuracy on the real test images "
                  f"{100 * j['accuracy_test_images']:.1f} % (the ceiling; case-folded "
                  f"{100 * j['accuracy_test_images_casefold']:.1f} %), on the rendered pen paths of the "
                  f"true (iLQR) motions {100 * j['accuracy_ilqr_paths']:.1f} %; image IoU of those renders "
                  f"with the input images {j['iou_ilqr_paths']:.3f} (seed {cfg.seeds[0]}).", ""]
    lines += ["![Figure 5](figures/fig5_model_comparison.png)", ""]
    if recon:
        lines += ["## Reconstruction within and across modalities (test split, seed " + str(cfg.seeds[0]) + ")", "",
                  "| model | image -> image, mean abs pixel error | motion -> motion, basis-space error | "
                  "motion -> image, mean abs pixel error |", "| --- | --- | --- | --- |"]
        lines += [f"| {k} | {v['image_mae']:.4f} | {v['motion_basis_error']:.3f} | {v['motion_to_image_mae']:.4f} |"
                  for k, v in recon.items()]
        lines += [""]
    lines += ["## Motion data", "",
              f"- iLQR tracking error: mean {motion_quality['mean_tracking_error_mm']:.3f} mm, "
              f"max {motion_quality['max_tracking_error_mm']:.3f} mm; "
              f"{100 * motion_quality['converged_fraction']:.1f} % of the solves met a convergence test within "
              "the iteration cap (25, the paper's setting; the others stop at the cap)", ""]
    if cem:
        lines += ["## Occluded images (Figure 6)", "",
                  f"{cem['images']} test images with one random quarter hidden, CEM "
                  f"{cfg.cem_iterations} iterations x {cfg.cem_samples} samples.", "",
                  "| input | basis-space error | Cartesian error [mm] | shape error [mm] |",
                  "| --- | --- | --- | --- |"]
        for k in cem["basis_error"]:
            lines.append(f"| {k} | {cem['basis_error'][k]:.3f} | {cem['cartesian_mm'][k]:.3f} | "
                         f"{cem['shape_mm'][k]:.2f} |")
        lines += ["", f"CEM removes {100 * cem['gap_removed_fraction']:.1f} % of the gap between the occluded and "
                  f"the full image. Hidden-quarter pixel error (mean absolute): "
                  f"{cem['hidden_pixel_mae_recovered']:.4f} recovered vs {cem['hidden_pixel_mae_occluded']:.4f} "
                  "occluded.", "", "![Figure 6](figures/fig6_occluded_images.png)", ""]
    lines += ["## Figures", "", "![Figure 4](figures/fig4_motion_from_images.png)", "",
              "![latent codes](figures/latent_codes.png)", ""]
    lines += ["## Time per stage", "", "| stage | seconds |", "| --- | --- |"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    lines += [f"| total | {sum(seconds.values()):.1f} |", ""]
    lines += ["## Settings", "", "```json", json.dumps(_config_dict(cfg), indent=2), "```", ""]
    lines += ["## Files", ""] + [f"- {k}: `{os.path.relpath(v, out)}`" for k, v in files.items()] + [""]
    env = _environment()
    lines += [f"Machine: {env['cpus']} CPUs, {env['platform']}, Python {env['python']}.", ""]
    text = "\n".join(lines)
    return atomic_write(out / "report.md", lambda f: f.write(text.encode("utf-8")))
