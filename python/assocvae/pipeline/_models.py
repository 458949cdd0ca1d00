"""Stage 3 of the main job, one seed: the letter reader and the learned models (the associative VAE,
ink matching, ink tracing), then the baselines (:mod:`assocvae.pipeline._baselines`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..inkmatch import match_ink
from ..skill import save_skill
from ._baselines import _fit_baselines
from ._stages import FittedModel, ModelsStage, _timer

if TYPE_CHECKING:
    from ..vae import AssociativeVAE
    from ._config import RunConfig
    from ._stages import MotionsStage, _Timer

__all__ = ["fit_models", "INK_MATCHED", "INK_TRACED", "NO_LEARNING"]

#: The report's name of the associative VAE's motions chosen by ink matching (assocvae.inkmatch).
INK_MATCHED = "associative VAE, ink-matched"
#: The row of the package's default inference: the ink-matched motion's pen path moved onto the ink.
INK_TRACED = "associative VAE, ink traced (default)"
#: The same tracer from a fixed start and direction rule, with no model.
NO_LEARNING = "ink traced, no learning"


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

    from ..vae import AssociativeVAE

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


def fit_models(
    config: RunConfig, out: Path, motions: MotionsStage, seed: int, *, timer: _Timer | None = None, save: bool = False
) -> ModelsStage:
    """Stage 3, one seed: the letter classifier, the associative VAE (and lambda = 0), the four GMM
    baselines, the nearest-neighbour baseline and the class-mean oracle on that seed's split.

    Checkpoints go to ``out/checkpoints`` when ``config.resume``; ``save`` writes the models to
    ``out/models`` (the main job saves the first seed's).
    """
    from .. import experiments, pen_paths
    from ..data import writer_split_indices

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
        from ..reader import LetterReader

        clf = LetterReader(seed=seed).fit(X[tr], L[tr], progress=cfg.progress)
        truth_renders = pen_paths.render_paths(pairs.path[te], threads=cfg.threads, plane=motions.arm.writing_plane)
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
                inked = _InkMatched(vae, cfg, motions)  # shared: the traced row starts from the same search
                if cfg.ink_match > 0:
                    models.append(
                        FittedModel(
                            INK_MATCHED,
                            lambda x, _labels, f=inked: f(x),
                            fit_s,
                            {"latent_dim": cfg.latent_dim, "assoc_weight": lam, "ink_match_iterations": cfg.ink_match},
                            model=vae,
                        )
                    )
                if cfg.trace > 0:
                    models.append(
                        FittedModel(
                            INK_TRACED,
                            lambda x, _labels, f=inked: _traced(f, x, cfg, motions),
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
        from ..inference import trace_without_model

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
    more, more_files = _fit_baselines(cfg, out, motions, X, M, L, tr, seed, stage, save)
    models += more
    files.update(more_files)
    return ModelsStage(seed, (tr, va, te), clf, judge, models, histories, vae_main, files)


class _InkMatched:
    """The ink-matched motions of a model for test images, computed once for the same array: the
    rows "ink-matched" and "ink traced (default)" are scored on one test array, and the second starts
    from the first's search (eq. 6 with ``ink_match=0``)."""

    def __init__(self, vae: AssociativeVAE, cfg: RunConfig, motions: MotionsStage) -> None:
        self.vae, self.cfg, self.motions = vae, cfg, motions
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self._last is not None and self._last[0] is x:
            return self._last[1]
        cfg, mo = self.cfg, self.motions
        if cfg.ink_match > 0:
            xm = match_ink(self.vae, x, mo.features, mo.arm, iterations=cfg.ink_match, threads=cfg.threads).motions
        else:
            xm = self.vae.image_to_motion(x)
        self._last = (x, xm)
        return xm


def _traced(prior: _InkMatched, x: np.ndarray, cfg: RunConfig, motions: MotionsStage) -> np.ndarray:
    """The default inference's motions for test images ``x``: ink-matched (or eq. 6), then traced."""
    from ..inference import follow_ink

    return follow_ink(x, prior(x), motions.features, motions.arm, iterations=cfg.trace, threads=cfg.threads).motions
