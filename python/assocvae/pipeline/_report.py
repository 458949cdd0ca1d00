"""Stage 6 of the main job and its report: Figures 4-6 as PNG, ``report.md``, the machine it ran on."""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import atomic_write
from ._config import _config_dict
from ._data import _figure_indices
from ._stages import _timer

if TYPE_CHECKING:
    from ..data import HandwritingSet
    from ..motions_gen import MotionPairs
    from ._config import RunConfig
    from ._stages import CemStage, EvaluationStage, ModelsStage, MotionsStage, _Timer

__all__ = ["make_figures"]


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
    from .. import experiments, pen_paths, plots

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    pairs, features, arm = motions.pairs, motions.features, motions.arm
    files: dict[str, str] = {}
    (out / "figures").mkdir(parents=True, exist_ok=True)
    with stage("figures"):
        te = fitted.split[2]
        pick = te[_figure_indices(pairs.labels[te])]
        lab = np.asarray(pairs.labels).astype(str)[pick]
        shown = [m for m in fitted.models if not m.oracle and m.name != "VAE without association (lambda=0)"]
        paths = {m.name: pen_paths.motion_paths(m.predict(pairs.images[pick], lab), features, arm) for m in shown}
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
                pen_paths.motion_paths(cem.completed[:k], features, arm),
                iterations=its,
                notes=[f"{pairs.labels[cem.selection[i]]}: shape {cem.shape_mm[i]:.1f} mm" for i in range(k)],
            )
            files["figure 6"] = str(plots.save_figure(fig, out / "figures" / "fig6_occluded_images.png"))
    return files


def _environment() -> dict:
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
    }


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
