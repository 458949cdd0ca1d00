"""Stage 5 of the main job: occluded test images completed by the cross-entropy method (Figure 6)."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from ..inkmatch import match_ink
from ._stages import CemStage, _timer

if TYPE_CHECKING:
    from ._config import RunConfig
    from ._stages import ModelsStage, MotionsStage, _Timer

__all__ = ["complete_occluded"]


def complete_occluded(
    config: RunConfig, motions: MotionsStage, fitted: ModelsStage, *, timer: _Timer | None = None
) -> CemStage | None:
    """Stage 5: ``config.cem_images`` test images with a random quarter hidden, completed by CEM with the
    associative VAE, scored against the full and the occluded image (Figure 6); None when
    ``cem_images`` is 0."""
    from .. import experiments, pen_paths
    from ..cem import complete_batch, occlude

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
                from ..inference import follow_ink

                traced = follow_ink(
                    occ, inked.motions, features, arm, masks=masks, iterations=cfg.trace, threads=cfg.threads
                )
                kinds += (("CEM completion, ink traced", traced.motions),)
        e = {k: experiments.basis_error(v, truth) for k, v in kinds}
        c = {k: experiments.cartesian_error_mm(v, pairs.path[sel], features, arm) for k, v in kinds}
        sh = {
            k: experiments.shape_error_mm(pen_paths.motion_paths(v, features, arm), pairs.path[sel]) for k, v in kinds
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
