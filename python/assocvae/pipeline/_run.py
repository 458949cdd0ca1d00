"""The main job end to end (``assocvae run``): the stages in order and the report folder."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write
from ._config import RunConfig, _config_dict
from ._data import prepare_data
from ._evaluation import evaluate_models
from ._models import fit_models
from ._motions import generate_pairs
from ._occluded import complete_occluded
from ._report import _environment, _write_report, make_figures
from ._stages import EvaluationStage, RunResult, _Stages

__all__ = ["run_main_job"]


def run_main_job(config: RunConfig | None = None, out: str | os.PathLike = "report") -> RunResult:
    """Run the whole pipeline and write the report folder ``out`` (see the module docstring).

    The stages, each a function of its own that a notebook or a user can run or replace:
    :func:`prepare_data`, :func:`generate_pairs`, then per seed :func:`fit_models` and
    :func:`evaluate_models`, :func:`complete_occluded`, :func:`make_figures`, and the report.
    """
    from .. import experiments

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
