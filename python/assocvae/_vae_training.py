"""Training the associative VAE: the epochs loop, early stopping, checkpoints and resuming from them.

:meth:`assocvae.vae.AssociativeVAE.fit` checks its arguments and standardises
the data; the loop over the epochs (the engine's trainer, the progress bar,
the validation loss, early stopping) and the checkpoint files it writes and
resumes from are here. :class:`TrainingDiverged` is raised when a loss term
stops being finite.
"""

from __future__ import annotations

import math
import os
from typing import Any, Protocol

import numpy as np

from . import _core
from ._io import FileFormatError, load_bundle, refuse_malformed, save_bundle

__all__ = ["TrainingDiverged", "CHECKPOINT_KIND", "CHECKPOINT_VERSION"]


class _Trained(Protocol):
    """What training reads of an :class:`assocvae.vae.AssociativeVAE` (named so, this module does not import it)."""

    @property
    def _model(self) -> _core.vae.Model: ...

    @property
    def _config(self) -> dict[str, Any]: ...

    @property
    def _motion_mean(self) -> np.ndarray | None: ...

    @property
    def _motion_std(self) -> np.ndarray | None: ...

    def _train_options(self, batch_size: int | None = None) -> _core.vae.TrainOptions: ...


CHECKPOINT_KIND = "assocvae.vae-checkpoint"
CHECKPOINT_VERSION = 1
_TERMS = ("total", "recon_image", "kl_image", "recon_motion", "kl_motion", "assoc")


class TrainingDiverged(RuntimeError):
    """A loss term became NaN or Inf during :meth:`AssociativeVAE.fit`.

    ``epoch`` (1-based), ``term`` and ``history`` (the epochs completed so
    far) are attributes; the model keeps the weights of the last finite step.
    """

    def __init__(self, message: str, *, epoch: int, term: str, history: dict) -> None:
        super().__init__(message)
        self.epoch = epoch
        self.term = term
        self.history = history


def _digest_rows(x: np.ndarray | None) -> str | None:
    if x is None:
        return None
    import hashlib

    h = hashlib.sha256(repr((x.shape, x.dtype.str)).encode())
    h.update(np.ascontiguousarray(x).tobytes())
    return h.hexdigest()


def _run_identity(
    config: dict,
    xv: np.ndarray | None,
    xm: np.ndarray | None,
    val: tuple | None,
    batch_size: int,
    seed: int,
    early_stopping: int | None,
) -> dict:
    """What a checkpoint must match to be resumed: settings and fingerprints of the data."""
    return {
        "config": dict(config, image_hidden=list(config["image_hidden"]), motion_hidden=list(config["motion_hidden"])),
        "images": _digest_rows(xv),
        "motions": _digest_rows(xm),
        "validation": None if val is None else [_digest_rows(val[0]), _digest_rows(val[1])],
        "batch_size": batch_size,
        "seed": seed,
        "early_stopping": early_stopping,
    }


@refuse_malformed
def _read_checkpoint(path: str | os.PathLike) -> tuple[dict, dict]:
    arrays, header = load_bundle(path, kind=CHECKPOINT_KIND, versions=(CHECKPOINT_VERSION,))
    meta = header["meta"]
    for key in ("run", "step", "history", "since_best"):
        if key not in meta:
            raise FileFormatError(f"{path}: checkpoint without {key!r}")
    if "adam/m1" not in arrays or "adam/m2" not in arrays:
        raise FileFormatError(f"{path}: checkpoint without the Adam state")
    return arrays, meta


def save_checkpoint(
    model: _Trained,
    path: str | os.PathLike,
    trainer: _core.vae.Trainer,
    run: dict,
    history: dict,
    best: float,
    since_best: int,
    best_params: dict | None,
) -> None:
    """Write ``model``'s weights, the trainer's Adam state and the run's progress to ``path`` (atomically)."""
    arrays = {f"param/{k}": v for k, v in model._model.get_params().items()}
    st = trainer.adam_state()
    arrays["adam/m1"], arrays["adam/m2"] = st["m1"], st["m2"]
    if model._motion_mean is not None:
        arrays["motion_mean"], arrays["motion_std"] = model._motion_mean, model._motion_std
    if best_params is not None:
        arrays.update({f"best/{k}": v for k, v in best_params.items()})
    save_bundle(
        path,
        arrays,
        kind=CHECKPOINT_KIND,
        version=CHECKPOINT_VERSION,
        meta={
            "run": run,
            "step": int(st["step"]),
            "history": history,
            "best": best if math.isfinite(best) else None,
            "since_best": since_best,
        },
    )


def train_epochs(
    model: _Trained,
    xv: np.ndarray | None,
    xm: np.ndarray | None,
    val: tuple | None,
    epochs: int,
    batch_size: int,
    seed: int,
    early_stopping: int | None,
    progress: bool,
    ck: dict | None = None,
) -> dict:
    """Train ``model`` (data already checked and standardised) epoch by epoch; returns the history."""
    c = model._config
    trainer = _core.vae.Trainer(model._model, model._train_options(batch_size))
    history: dict[str, Any] = {
        "train": {t: [] for t in _TERMS},
        "validation": {t: [] for t in _TERMS} if val is not None else None,
        "epochs": 0,
        "best_epoch": 0,
        "stopped_early": False,
    }
    best = math.inf
    best_params = None
    since_best = 0
    start = 1
    ck = ck or {"path": None, "every": 1, "resume": None, "run": None}
    if ck["resume"] is not None:
        arrays, meta = ck["resume"]
        if meta.get("run") != ck["run"]:
            diff = sorted(
                k for k in set(meta.get("run", {})) | set(ck["run"]) if meta.get("run", {}).get(k) != ck["run"].get(k)
            )
            raise ValueError(
                f"resume_from: the checkpoint belongs to another run (differs in {diff}); "
                "resume with the same model settings, data, batch size, seed and early stopping"
            )
        done = int(meta["history"]["epochs"])
        if done > epochs:
            raise ValueError(f"resume_from: the checkpoint is at epoch {done}, beyond epochs={epochs}")
        model._model.set_params({k[6:]: v for k, v in arrays.items() if k.startswith("param/")})
        trainer.set_adam_state(arrays["adam/m1"], arrays["adam/m2"], int(meta["step"]))
        history = meta["history"]
        best = math.inf if meta.get("best") is None else float(meta["best"])
        since_best = int(meta["since_best"])
        if any(k.startswith("best/") for k in arrays):
            best_params = {k[5:]: v for k, v in arrays.items() if k.startswith("best/")}
        start = done + 1
        if history.get("stopped_early"):
            start = epochs + 1
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=epochs, initial=start - 1, desc="fit", unit="epoch", leave=True)
    try:
        for epoch in range(start, epochs + 1):
            res = trainer.train_epoch(xv, xm, seed * 1_000_003 + epoch)
            if not res["finite"]:
                raise TrainingDiverged(
                    f"training diverged in epoch {epoch} (step {res['bad_step'] + 1}): the loss term "
                    f"'{res['bad_term']}' is not finite; the weights are those of the last finite step "
                    f"(try a smaller lr, currently {c['lr']:g})",
                    epoch=epoch,
                    term=res["bad_term"],
                    history=history,
                )
            for t in _TERMS:
                history["train"][t].append(float(res[t]))
            monitor = res["total"]
            if val is not None:
                v = trainer.evaluate(val[0], val[1], seed=12345)
                for t in _TERMS:
                    history["validation"][t].append(float(v[t]))
                monitor = v["total"]
            history["epochs"] = epoch
            if monitor < best:
                best, since_best = monitor, 0
                history["best_epoch"] = epoch
                if early_stopping is not None:
                    best_params = model._model.get_params()
            else:
                since_best += 1
            if bar is not None:
                post = {"loss": f"{res['total']:.4g}"}
                if val is not None:
                    post["val"] = f"{monitor:.4g}"
                bar.set_postfix(post, refresh=False)
                bar.update(1)
            if early_stopping is not None and since_best >= early_stopping:
                history["stopped_early"] = True
            if ck["path"] is not None and (epoch % ck["every"] == 0 or epoch == epochs or history["stopped_early"]):
                save_checkpoint(model, ck["path"], trainer, ck["run"], history, best, since_best, best_params)
            if history["stopped_early"]:
                break
    finally:
        if bar is not None:
            bar.close()
    if early_stopping is not None and best_params is not None:
        model._model.set_params(best_params)
    return history
