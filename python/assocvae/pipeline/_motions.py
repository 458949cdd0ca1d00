"""Stage 2 of the main job: the arm motion of every letter (locally or on Ray), resumable."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._stages import DataStage, MotionsStage, _timer

if TYPE_CHECKING:
    from ._config import RunConfig
    from ._stages import _Timer

__all__ = ["generate_pairs"]


def generate_pairs(config: RunConfig, out: Path, data: DataStage, *, timer: _Timer | None = None) -> MotionsStage:
    """Stage 2: the arm motion of every letter (IK + iLQR + basis features), resumable in ``out/pairs.npz``."""
    from ..motion import BasisFeatures
    from ..motions_gen import generate_motions
    from ..robot import arm_for

    cfg, out, stage = config.validate(), Path(out), _timer(timer)
    arm = arm_for(cfg.robot)
    with stage("arm motions (IK + iLQR + basis features)"):
        if cfg.ray is not None:
            from ..cluster import generate_motions_ray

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
