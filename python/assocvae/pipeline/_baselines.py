"""Stage 3 of the main job, the baselines: the paper's four GMMs, k-NN on the pixels and the class-mean oracle."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._stages import FittedModel

if TYPE_CHECKING:
    from ._config import RunConfig
    from ._stages import MotionsStage, _Timer

__all__: list[str] = []


def _fit_baselines(
    cfg: RunConfig,
    out: Path,
    motions: MotionsStage,
    X: np.ndarray,
    M: np.ndarray,
    L: np.ndarray,
    tr: np.ndarray,
    seed: int,
    stage: _Timer,
    save: bool,
) -> tuple[list[FittedModel], dict[str, str]]:
    """The baselines of :func:`assocvae.pipeline.fit_models` in table order, and the files ``save`` wrote."""
    from ..baselines import ClassMeanOracle, NearestNeighbourBaseline, fit_paper_baselines

    models: list[FittedModel] = []
    files: dict[str, str] = {}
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
    return models, files
