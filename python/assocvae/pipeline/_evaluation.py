"""Stage 4 of the main job, one seed: every metric of every model on the test split (Figure 5's rows)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._stages import EvaluationStage, _timer

if TYPE_CHECKING:
    from ._config import RunConfig
    from ._stages import ModelsStage, MotionsStage, _Timer

__all__ = ["evaluate_models"]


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
    from .. import experiments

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
