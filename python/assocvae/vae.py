"""The associative variational auto-encoder (paper eqs. 4-6).

Two VAEs, one per modality -- letter images ``x_v`` (28x28 = 784 values in
[0, 1]) and motion features ``x_m`` (147 basis weights) -- whose latent
Gaussians ``q(z|x_v)`` and ``q(z|x_m)`` are tied by the symmetric KL
divergence of eq. (5). The minimised loss per pair is::

    w_v [BCE(x_v, dec_v(z_v)) + c_v KL(q_v || N(0, I))]
  + w_m [1/2 ||x_m - dec_m(z_m)||^2 + c_m KL(q_m || N(0, I))]
  + lambda [KL(q_v || q_m) + KL(q_m || q_v)]

averaged over the minibatch, with ``c_v = kl_weight_v`` and ``c_m =
kl_weight_m`` (1 in the paper's eq. 4). The authors' code sums the motion
reconstruction and the association term over the minibatch instead of
averaging them; :meth:`AssociativeVAE.authors_scaling` gives the weights that
reproduce that loss exactly.

with ``z = mu + sigma * eps`` (one draw per pair and step), ``x_m``
standardised per dimension (the statistics are kept in the model, so every
method takes and returns motions in their original units). The engine is C++
(float32, hand-written backward pass, Adam, threads); this module validates
inputs, standardises motions, runs epochs with a progress bar, and saves or
loads models.

Defaults follow the authors' setup: image 784-500-500-4, motion 147-200-200-4,
ReLU hidden units, Xavier-uniform weights, zero biases, ``w_v = 50``,
``w_m = 1``, ``lambda = 8``, Adam with batch 64. The learning rate defaults to
1e-3 (the authors' code); the paper's text says 1e-4 -- pass ``lr=1e-4`` for
that.

Image -> motion (eq. 6): ``image_to_motion`` decodes the latent mean of
``q(z|x_v)`` with the motion decoder (``n_samples=0``) or averages the decoded
motions of ``n_samples`` draws from ``q(z|x_v)``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._estimator import FROM_MODEL, Estimator, ModelDefault, RegressorScore, _FromModel, not_fitted
from ._io import FileFormatError, load_bundle, refuse_malformed, save_bundle
from ._settings import engine_settings
from ._sync import ModelLock
from ._vae_training import _TERMS, TrainingDiverged, _read_checkpoint, _run_identity, save_checkpoint, train_epochs
from ._vae_training import CHECKPOINT_KIND as CHECKPOINT_KIND
from ._vae_training import CHECKPOINT_VERSION as CHECKPOINT_VERSION
from ._validate import as_array, check_choice, check_extremes, check_float, check_int

__all__ = ["AssociativeVAE", "ModelLock", "TrainingDiverged", "MODALITIES", "FILE_KIND", "FILE_VERSION"]

MODALITIES = ("image", "motion")
FILE_KIND = "assocvae.vae"
FILE_VERSION = 1
_core_vae = _core.vae
# The engine's settings (cpp/vae/model.hpp, cpp/vae/trainer.hpp): the defaults below are
# read from them, and their validate() is the one place the settings are checked.
_ARCH = _core_vae.Architecture()
_TRAIN = _core_vae.TrainOptions()
# fit's defaults of epochs and batch_size: the constructor's defaults, replaced by the model's values
_EPOCHS = ModelDefault(100)
_BATCH = ModelDefault(_TRAIN.batch_size)


class AssociativeVAE(RegressorScore, Estimator):
    """Associative VAE over images and motions (see the module docstring).

    scikit-learn's conventions: ``get_params`` / ``set_params`` (a changed
    architecture or ``seed`` builds new, untrained networks), ``clone``, and a
    multi-output regressor from images to motion features: ``fit(X, y)`` with
    X the images and y the motions, :meth:`predict` the eq. (6) decoding of
    the latent mean (:meth:`image_to_motion`; the package's full inference,
    with ink tracing, is :func:`assocvae.inference.image_to_motion`, which
    needs the arm and the motion basis), :meth:`score` the R^2 of the motion
    features. Unlike scikit-learn's estimators, the arguments are also checked
    (and the networks built) by the constructor, so an untrained model can
    encode and decode. Pickling carries the bytes of :meth:`save`'s file.

    Parameters
    ----------
    image_dim, motion_dim, latent_dim : int
        Widths of x_v, x_m and z.
    image_hidden, motion_hidden : sequence of int
        Hidden widths of each encoder; the decoder uses them in reverse.
    w_v, w_m, assoc_weight : float
        Weights of the image VAE loss, the motion VAE loss and L_assoc (lambda).
    kl_weight_v, kl_weight_m : float
        Weights of the prior KL terms inside the image and the motion loss
        (default 1, the paper's formula; see :meth:`authors_scaling`).
    assoc : "symmetric" or "forward"
        L_assoc = KL(q_v||q_m) + KL(q_m||q_v) (eq. 5), or KL(q_v||q_m) alone.
    lr : float
        Adam learning rate (default 1e-3; the paper states 1e-4).
    threads : int
        Engine threads (0: all hardware threads).
    seed : int
        Seed of the weight initialisation.
    logvar_limit : float
        Soft bound L of the encoders' log-variances, log sigma^2 = L tanh(r / L)
        of the raw network output r (0: unbounded, as in the paper). The
        default 10 keeps the exponentials of the KL terms finite: with the
        paper's weights (w_v = 50, lambda = 8) unbounded log-variances can
        overflow float32 during training.
    epochs, batch_size : int
        Defaults of :meth:`fit`'s ``epochs`` and ``batch_size``.
    progress : bool
        Default of :meth:`fit`'s ``progress`` (a tqdm bar per fit).

    """

    _estimator_type = "regressor"
    _tag_overrides = {"target_multi_output": True, "target_single_output": False}

    def __init__(
        self,
        image_dim: int = _ARCH.image_dim,
        motion_dim: int = _ARCH.motion_dim,
        latent_dim: int = _ARCH.latent_dim,
        image_hidden: Sequence[int] = tuple(_ARCH.image_hidden),
        motion_hidden: Sequence[int] = tuple(_ARCH.motion_hidden),
        w_v: float = _TRAIN.w_v,
        w_m: float = _TRAIN.w_m,
        assoc_weight: float = _TRAIN.assoc_weight,
        assoc: str = _TRAIN.assoc,
        lr: float = _TRAIN.lr,
        threads: int = _TRAIN.threads,
        seed: int = 0,
        logvar_limit: float = _ARCH.logvar_limit,
        kl_weight_v: float = _TRAIN.kl_weight_v,
        kl_weight_m: float = _TRAIN.kl_weight_m,
        *,
        epochs: int = 100,
        batch_size: int = _TRAIN.batch_size,
        progress: bool = True,
    ) -> None:
        self.image_dim = image_dim
        self.motion_dim = motion_dim
        self.latent_dim = latent_dim
        self.image_hidden = image_hidden
        self.motion_hidden = motion_hidden
        self.w_v = w_v
        self.w_m = w_m
        self.assoc_weight = assoc_weight
        self.assoc = assoc
        self.lr = lr
        self.threads = threads
        self.seed = seed
        self.logvar_limit = logvar_limit
        self.kl_weight_v = kl_weight_v
        self.kl_weight_m = kl_weight_m
        self.epochs = epochs
        self.batch_size = batch_size
        self.progress = progress
        self._config: dict[str, Any] = self._checked_config()
        self._model = _core_vae.Model(self._arch(), self._config["seed"])
        self._motion_mean: np.ndarray | None = None
        self._motion_std: np.ndarray | None = None
        #: readers (inference, completion) share the model, fit holds it alone (ModelLock)
        self.lock = ModelLock()
        #: Free-form JSON metadata saved with the model (e.g. the motion basis settings).
        self.meta: dict = {}

    _ARCH_KEYS = ("image_dim", "motion_dim", "latent_dim", "image_hidden", "motion_hidden", "logvar_limit")

    def _checked_config(self) -> dict[str, Any]:
        """The constructor's model settings checked by the engine (ValueError / TypeError naming the setting)."""
        arch = engine_settings(_core_vae.Architecture, **{k: getattr(self, k) for k in self._ARCH_KEYS})
        train = engine_settings(
            _core_vae.TrainOptions,
            w_v=self.w_v,
            w_m=self.w_m,
            assoc_weight=self.assoc_weight,
            assoc=self.assoc,
            lr=self.lr,
            threads=self.threads,
            kl_weight_v=self.kl_weight_v,
            kl_weight_m=self.kl_weight_m,
        )
        return {
            "image_dim": arch.image_dim,
            "motion_dim": arch.motion_dim,
            "latent_dim": arch.latent_dim,
            "image_hidden": arch.image_hidden,
            "motion_hidden": arch.motion_hidden,
            "w_v": train.w_v,
            "w_m": train.w_m,
            "assoc_weight": train.assoc_weight,
            "assoc": train.assoc,
            "lr": train.lr,
            "threads": train.threads,
            "seed": check_int(self.seed, "seed", min_value=0, max_value=2**63 - 1),
            "logvar_limit": arch.logvar_limit,
            "kl_weight_v": train.kl_weight_v,
            "kl_weight_m": train.kl_weight_m,
        }

    def _arch(self) -> _core.vae.Architecture:
        c = self._config
        return engine_settings(_core_vae.Architecture, **{k: c[k] for k in self._ARCH_KEYS})

    def _sync(self) -> None:
        """Take up the constructor's arguments as they are now (after ``set_params`` or an assignment).

        Loss weights, learning rate and threads apply to the next fit; a
        changed architecture or ``seed`` builds new, untrained networks (and
        forgets the motion statistics and the fit).
        """
        new = self._checked_config()
        rebuild = any(new[k] != self._config[k] for k in (*self._ARCH_KEYS, "seed"))
        if rebuild:
            with self.lock.training():
                self._config = new
                self._model = _core_vae.Model(self._arch(), new["seed"])
                self._motion_mean = self._motion_std = None
                for k in ("history_", "n_features_in_"):
                    self.__dict__.pop(k, None)
        else:
            self._config = new

    def _params_changed(self) -> None:
        self._sync()

    def __sklearn_is_fitted__(self) -> bool:
        """Trained by :meth:`fit` or read by :meth:`load` (an untrained model still encodes and decodes)."""
        return hasattr(self, "n_features_in_") or hasattr(self, "history_")

    # ------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        """The attributes, with the networks as the bytes of :meth:`save`'s checksummed file (no engine object)."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_model", "lock")}
        with tempfile.TemporaryDirectory(prefix="assocvae-pickle-") as tmp:
            path = Path(tmp) / "model.npz"
            self._write(path)
            state["_model_file"] = path.read_bytes()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild from :meth:`__getstate__`: the file's bytes go through :meth:`load` (checksums included)."""
        state = dict(state)
        blob = state.pop("_model_file")
        with tempfile.TemporaryDirectory(prefix="assocvae-pickle-") as tmp:
            path = Path(tmp) / "model.npz"
            path.write_bytes(blob)
            loaded = type(self).load(path)
        self.__dict__.update(loaded.__dict__)
        self.__dict__.update(state)
        self._model, self.lock = loaded._model, loaded.lock

    @staticmethod
    def authors_scaling(
        batch_size: int = _TRAIN.batch_size,
        *,
        w_v: float = _TRAIN.w_v,
        w_m: float = _TRAIN.w_m,
        assoc_weight: float = _TRAIN.assoc_weight,
    ) -> dict:
        """Constructor weights that reproduce the loss of the authors' code for minibatches of ``batch_size``.

        Their code averages the image terms and the motion prior KL over the
        minibatch but sums the motion reconstruction ``1/2 ||x_m - x_m'||^2``
        and the symmetric KL of the association over it. Divided by the batch
        size that is this module's loss with ``w_m -> B w_m``,
        ``kl_weight_m -> 1 / B`` and ``lambda -> B lambda`` (``w_v`` unchanged).
        """
        B = check_int(batch_size, "batch_size", min_value=1)
        return {
            "w_v": check_float(w_v, "w_v", min_value=0.0),
            "w_m": B * check_float(w_m, "w_m", min_value=0.0),
            "kl_weight_v": 1.0,
            "kl_weight_m": 1.0 / B,
            "assoc_weight": B * check_float(assoc_weight, "assoc_weight", min_value=0.0),
        }

    # ------------------------------------------------------------ properties
    @property
    def config(self) -> dict:
        """Architecture, loss weights and optimiser settings (a copy)."""
        return {k: (list(v) if isinstance(v, list) else v) for k, v in self._config.items()}

    @property
    def core(self) -> _core.vae.Model:
        """The engine's ``assocvae._core.vae.Model`` (for other engines, e.g. completion)."""
        return self._model

    @property
    def motion_mean(self) -> np.ndarray | None:
        """Per-dimension mean used to standardise motions (None before fitting motions)."""
        return None if self._motion_mean is None else self._motion_mean.copy()

    @property
    def motion_std(self) -> np.ndarray | None:
        """Per-dimension standard deviation used to standardise motions."""
        return None if self._motion_std is None else self._motion_std.copy()

    # ------------------------------------------------------------ checks
    def _train_options(self, batch_size: int | None = None) -> _core.vae.TrainOptions:
        """The engine's TrainOptions of this model (and ``batch_size``, when given)."""
        c = self._config
        extra = {} if batch_size is None else {"batch_size": batch_size}
        return engine_settings(
            _core_vae.TrainOptions,
            w_v=c["w_v"],
            w_m=c["w_m"],
            assoc_weight=c["assoc_weight"],
            assoc=c["assoc"],
            lr=c["lr"],
            threads=c["threads"],
            kl_weight_v=c["kl_weight_v"],
            kl_weight_m=c["kl_weight_m"],
            **extra,
        )

    def _dim(self, modality: str) -> int:
        return self._config["image_dim" if modality == "image" else "motion_dim"]

    def _images(self, x: ArrayLike, name: str) -> np.ndarray:
        return as_array(
            x, name, dtype=np.float32, shape=(None, self._config["image_dim"]), min_value=0.0, max_value=1.0
        )

    def _motions_raw(self, x: ArrayLike, name: str) -> np.ndarray:
        return as_array(x, name, dtype=np.float64, shape=(None, self._config["motion_dim"]))

    def _standardise(self, xm: np.ndarray) -> np.ndarray:
        if self._motion_mean is None:
            return np.ascontiguousarray(xm, dtype=np.float32)
        z = (xm - self._motion_mean) / self._motion_std
        if not np.all(np.abs(z) < 1e30):
            raise ValueError("motions: standardised values overflow float32 (check motion_std)")
        return np.ascontiguousarray(z, dtype=np.float32)

    def _unstandardise(self, y: np.ndarray) -> np.ndarray:
        if self._motion_mean is None or self._motion_std is None:  # set together
            return y.astype(np.float64)
        out = np.multiply(y, self._motion_std, dtype=np.float64)
        out += self._motion_mean
        return out

    def _data(self, x: ArrayLike, modality: str, name: str) -> np.ndarray:
        """Validated float32 engine input (motions standardised)."""
        if modality == "image":
            return self._images(x, name)
        return self._standardise(self._motions_raw(x, name))

    def _latents(self, z: ArrayLike, name: str = "z") -> np.ndarray:
        return as_array(z, name, dtype=np.float32, shape=(None, self._config["latent_dim"]))

    # ------------------------------------------------------------ training
    def fit(
        self,
        images: ArrayLike | None = None,
        motions: ArrayLike | None = None,
        validation: tuple[ArrayLike | None, ArrayLike | None] | None = None,
        epochs: int = _EPOCHS,
        batch_size: int = _BATCH,
        seed: int = 0,
        early_stopping: int | None = None,
        progress: bool | _FromModel = FROM_MODEL,
        motion_mean: ArrayLike | None = None,
        motion_std: ArrayLike | None = None,
        checkpoint: str | os.PathLike | None = None,
        checkpoint_every: int = 1,
        resume_from: str | os.PathLike | None = None,
    ) -> dict:
        """Train with Adam on pairs (or on one modality alone).

        Parameters
        ----------
        images : (N, image_dim) array in [0, 1], or None
        motions : (N, motion_dim) array, or None
            Paired rows; with one of them None a plain VAE of the other is
            trained (only its networks change).
        validation : tuple or None
            Held-out pairs ``(images, motions)`` (same modalities as the
            training data) whose loss is reported after each epoch.
        epochs, batch_size, seed : int
            Epoch count, minibatch size (the last batch of an epoch may be
            smaller), seed of the shuffling and the reparameterisation noise.
            ``epochs`` and ``batch_size`` default to the constructor's (100
            and 64 unless set there).
        early_stopping : int or None
            Patience: stop after this many epochs without improvement of the
            validation total (the training total without validation) and
            restore the best weights.
        progress : bool
            Show a tqdm progress bar (one tick per epoch); default the
            constructor's ``progress`` (True unless set there).
        motion_mean, motion_std : (motion_dim,) arrays or None
            Standardisation of motions. By default the first fit on motions
            computes them from ``motions`` (std floor 1e-8 -> 1); later fits
            keep the model's.
        checkpoint : path or None
            Write a training checkpoint here (atomically) every
            ``checkpoint_every`` epochs and after the last one: weights, Adam
            moments and step count, motion statistics, the history and the
            early-stopping state. The shuffling and noise of epoch ``e`` come
            from ``seed`` and ``e`` alone, so nothing else is needed.
        resume_from : path or None
            Continue the run saved in this checkpoint (written by a fit with
            the same model configuration, data, validation data, batch size,
            seed and early stopping, else ``ValueError``) up to ``epochs``;
            with the same thread count the result equals the uninterrupted
            run's bit for bit.

        Returns
        -------
        dict
            ``{"train": {term: [per epoch]}, "validation": {term: [...]} or None,
            "epochs": int, "best_epoch": int, "stopped_early": bool}``; terms
            are total, recon_image, kl_image, recon_motion, kl_motion, assoc
            (per-pair means; total is the weighted sum).

        Each call starts a fresh Adam state. Raises :class:`TrainingDiverged`
        when a loss term becomes NaN/Inf (weights stay at the last finite step).

        As a scikit-learn regressor, ``fit(X, y)`` is ``fit(images, motions)``;
        it returns the history (also kept as ``history_``), not ``self``
        (scikit-learn's tools do not use what ``fit`` returns). The
        constructor's arguments, as they are now (``set_params``), are
        checked first.
        """
        self._sync()
        if epochs is _EPOCHS:
            epochs = self.epochs
        if batch_size is _BATCH:
            batch_size = self.batch_size
        if progress is FROM_MODEL:
            progress = self.progress
        epochs = check_int(epochs, "epochs", min_value=1, max_value=10_000_000)
        batch_size = self._train_options(check_int(batch_size, "batch_size")).batch_size
        seed = check_int(seed, "seed", min_value=0, max_value=2**62)
        if early_stopping is not None:
            early_stopping = check_int(early_stopping, "early_stopping", min_value=1)
        checkpoint_every = check_int(checkpoint_every, "checkpoint_every", min_value=1)
        for arg, nm in ((checkpoint, "checkpoint"), (resume_from, "resume_from")):
            if arg is not None and not isinstance(arg, (str, os.PathLike)):
                raise TypeError(f"{nm}: expected a path or None, got {type(arg).__name__}")
        resume = _read_checkpoint(resume_from) if resume_from is not None else None
        if images is None and motions is None:
            raise ValueError("fit: images and motions are both None; give at least one modality")
        xv = self._images(images, "images") if images is not None else None
        xm_raw = self._motions_raw(motions, "motions") if motions is not None else None
        if xv is not None and xm_raw is not None and len(xv) != len(xm_raw):
            raise ValueError(
                f"fit: images and motions must have the same number of rows, got {len(xv)} and {len(xm_raw)}"
            )
        mean = std = None
        if (motion_mean is None) != (motion_std is None):
            raise ValueError("fit: give both motion_mean and motion_std, or neither")
        D_m = self._config["motion_dim"]
        if motion_mean is not None:
            mean = as_array(motion_mean, "motion_mean", shape=(D_m,))
            std = as_array(motion_std, "motion_std", shape=(D_m,))
            if np.any(std <= 0):
                raise ValueError("motion_std: values must be > 0")
        elif xm_raw is not None and self._motion_mean is None:
            mean = xm_raw.mean(axis=0)
            std = xm_raw.std(axis=0)
            std = np.where(std > 1e-8, std, 1.0)
        val = None
        if validation is not None:
            if not isinstance(validation, (tuple, list)) or len(validation) != 2:
                raise TypeError("validation: expected a tuple (images, motions) or None")
            vi, vm = validation
            if (vi is None) != (xv is None) or (vm is None) != (xm_raw is None):
                raise ValueError("validation: must hold the same modalities as the training data")
            vv = self._images(vi, "validation images") if vi is not None else None
            vmr = self._motions_raw(vm, "validation motions") if vm is not None else None
            if vv is not None and vmr is not None and len(vv) != len(vmr):
                raise ValueError("validation: images and motions have different row counts")
            val = (vv, vmr)

        with self.lock.training():
            if resume is not None and "motion_mean" in resume[0]:  # the statistics of the interrupted run
                mean, std = resume[0]["motion_mean"], resume[0]["motion_std"]
            if mean is not None and std is not None:  # set together
                self._motion_mean, self._motion_std = mean.astype(np.float64), std.astype(np.float64)
            xm = self._standardise(xm_raw) if xm_raw is not None else None
            val_std = None
            if val is not None:
                val_std = (val[0], self._standardise(val[1]) if val[1] is not None else None)
            ck = {
                "path": checkpoint,
                "every": checkpoint_every,
                "resume": resume,
                "run": _run_identity(self._config, xv, xm, val_std, batch_size, seed, early_stopping),
            }
            history = train_epochs(self, xv, xm, val_std, epochs, batch_size, seed, early_stopping, bool(progress), ck)
        self.history_ = history
        if xv is not None:
            self.n_features_in_ = int(xv.shape[1])
        return history

    def _save_checkpoint(
        self,
        path: str | os.PathLike,
        trainer: _core.vae.Trainer,
        run: dict,
        history: dict,
        best: float,
        since_best: int,
        best_params: dict | None,
    ) -> None:
        save_checkpoint(self, path, trainer, run, history, best, since_best, best_params)

    def evaluate(self, images: ArrayLike | None = None, motions: ArrayLike | None = None, seed: int = 0) -> dict:
        """Mean loss terms on pairs (or one modality) without training (one seeded draw per row)."""
        seed = check_int(seed, "seed", min_value=0)
        if images is None and motions is None:
            raise ValueError("evaluate: images and motions are both None")
        xv = self._images(images, "images") if images is not None else None
        xm = self._data(motions, "motion", "motions") if motions is not None else None
        if xv is not None and xm is not None and len(xv) != len(xm):
            raise ValueError("evaluate: images and motions must have the same number of rows")
        opts = self._train_options()
        with self.lock.reading():
            trainer = _core_vae.Trainer(self._model, opts)
            out = trainer.evaluate(xv, xm, seed)
        return {t: float(out[t]) for t in _TERMS}

    # ------------------------------------------------------------ inference
    def encode(self, x: ArrayLike, modality: str) -> tuple[np.ndarray, np.ndarray]:
        """q(z|x): ``(mean, log_var)``, each (N, latent_dim), for x (N, D) of ``modality``."""
        modality = check_choice(modality, "modality", MODALITIES)
        data = self._data(x, modality, "x")
        with self.lock.reading():
            return self._model.encode(modality, data, self._config["threads"])

    def decode(self, z: ArrayLike, modality: str) -> np.ndarray:
        """Decoder output for latents z (N, latent_dim): image probabilities (N, image_dim) in
        (0, 1), or motions (N, motion_dim) in original units (the Gaussian mean)."""
        modality = check_choice(modality, "modality", MODALITIES)
        zz = self._latents(z)
        with self.lock.reading():
            y = self._model.decode(modality, zz, self._config["threads"])
        return y if modality == "image" else self._unstandardise(y)

    def _latent_draws(self, mean: np.ndarray, log_var: np.ndarray, n_samples: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        eps = rng.standard_normal((n_samples,) + mean.shape).astype(np.float32)
        z = mean[None] + np.exp(0.5 * log_var)[None] * eps
        return z.reshape(-1, mean.shape[1])

    def _cross(self, x: ArrayLike, src: str, dst: str, n_samples: int, seed: int) -> np.ndarray:
        n_samples = check_int(n_samples, "n_samples", min_value=0, max_value=100000)
        seed = check_int(seed, "seed", min_value=0)
        name = "x" if src == dst else ("images" if src == "image" else "motions")
        th = self._config["threads"]
        if n_samples == 0 and src == "image":
            return self._cross_images(x, dst, name, th)
        data = self._data(x, src, name)
        with self.lock.reading():
            mean, log_var = self._model.encode(src, data, th)
            if n_samples == 0:
                y = self._model.decode(dst, mean, th)
                return y if dst == "image" else self._unstandardise(y)
            z = self._latent_draws(mean, log_var, n_samples, seed)
            y = self._model.decode(dst, z, th)
        y = y if dst == "image" else self._unstandardise(y)
        return y.reshape(n_samples, len(data), -1).mean(axis=0)

    def _cross_images(self, x: ArrayLike, dst: str, name: str, threads: int) -> np.ndarray:
        """The latent mean's decoding of images (eq. (6) and image reconstruction) in one engine call.

        One image costs tens of microseconds, so the engine also reads the images'
        extremes for the range check (the checks of :meth:`_images`) and restores the
        motion units, instead of separate numpy passes: 61-64 us an image against 77-83 us
        through :meth:`_images`, ``cross`` and :meth:`_unstandardise` (AMD EPYC, one
        thread, load below 1; an ad hoc timing loop of 3,000 calls).
        """
        data = as_array(x, name, dtype=np.float32, shape=(None, self._config["image_dim"]), finite=False)
        units = dst == "motion" and self._motion_mean is not None
        with self.lock.reading():
            y, lo, hi = self._model.cross(
                "image",
                dst,
                data,
                threads,
                False,
                self._motion_std if units else None,
                self._motion_mean if units else None,
            )
        check_extremes(lo, hi, name, min_value=0.0, max_value=1.0)
        return y.astype(np.float64) if dst == "motion" and not units else y

    def image_to_motion(self, images: ArrayLike, n_samples: int = 0, seed: int = 0) -> np.ndarray:
        """Eq. (6): motions (N, motion_dim, original units) for images (N, image_dim).

        ``n_samples=0`` decodes the latent mean of q(z|x_v); otherwise the
        decoded motions of ``n_samples`` draws z ~ q(z|x_v) are averaged.
        """
        return self._cross(images, "image", "motion", n_samples, seed)

    def predict(self, X: ArrayLike) -> np.ndarray:
        """scikit-learn's ``predict``: :meth:`image_to_motion` of the images ``X`` (N, image_dim), latent mean.

        Refused (:class:`~assocvae._estimator.NotFittedError`, a RuntimeError)
        before :meth:`fit` or :meth:`load`; :meth:`image_to_motion` itself
        also runs an untrained model.
        """
        if not self.__sklearn_is_fitted__():
            raise not_fitted("this AssociativeVAE is not fitted yet: call fit(images, motions) first")
        return self.image_to_motion(X)

    def score(self, X: ArrayLike, y: ArrayLike, sample_weight: None = None) -> float:
        """R^2 of :meth:`predict` against the motions ``y`` (N, motion_dim), averaged over the features.

        scikit-learn's regressor score (``r2_score``, ``multioutput="uniform_average"``): 1 is
        perfect, 0 is the mean motion's score; in the motions' original units.
        """
        return super().score(X, y, sample_weight)

    def motion_to_image(self, motions: ArrayLike, n_samples: int = 0, seed: int = 0) -> np.ndarray:
        """Image probabilities (N, image_dim) for motions (N, motion_dim), as :meth:`image_to_motion`."""
        return self._cross(motions, "motion", "image", n_samples, seed)

    def reconstruct(self, x: ArrayLike, modality: str, n_samples: int = 0, seed: int = 0) -> np.ndarray:
        """Encode and decode within one modality (latent mean, or the average over draws)."""
        modality = check_choice(modality, "modality", MODALITIES)
        return self._cross(x, modality, modality, n_samples, seed)

    def sample(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Draw z ~ N(0, I) and decode it: ``(images (n, image_dim), motions (n, motion_dim))``."""
        n = check_int(n, "n", min_value=1, max_value=10_000_000)
        seed = check_int(seed, "seed", min_value=0)
        z = np.random.default_rng(seed).standard_normal((n, self._config["latent_dim"])).astype(np.float32)
        th = self._config["threads"]
        with self.lock.reading():
            img = self._model.decode("image", z, th)
            mot = self._model.decode("motion", z, th)
        return img, self._unstandardise(mot)

    def elbo(self, x: ArrayLike, modality: str, n_samples: int = 1, seed: int = 0) -> np.ndarray:
        """Evidence lower bound of log p(x) per row (N,), averaged over ``n_samples`` draws.

        Images: Bernoulli likelihood of the pixel values. Motions: unit-variance
        Gaussian in standardised units, converted to the density of the
        original units (minus sum(log std)).
        """
        modality = check_choice(modality, "modality", MODALITIES)
        n_samples = check_int(n_samples, "n_samples", min_value=1, max_value=100000)
        seed = check_int(seed, "seed", min_value=0)
        data = self._data(x, modality, "x")
        with self.lock.reading():
            out = self._model.elbo(modality, data, n_samples, seed, self._config["threads"])
        out = out.astype(np.float64)
        if modality == "motion" and self._motion_std is not None:
            out -= float(np.sum(np.log(self._motion_std)))
        return out

    # ------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike, *, meta: dict | None = None) -> None:
        """Write the model (weights, motion statistics, configuration) to one ``.npz`` file, atomically.

        ``meta`` (JSON-serialisable, default :attr:`meta`) is stored with it and restored by :meth:`load`.
        """
        if meta is not None:
            if not isinstance(meta, dict):
                raise TypeError(f"meta: expected a dict, got {type(meta).__name__}")
            self.meta = dict(meta)
        self._write(path)

    def _write(self, path: str | os.PathLike) -> None:
        with self.lock.reading():
            arrays = {f"param/{k}": v for k, v in self._model.get_params().items()}
        if self._motion_mean is not None:
            arrays["motion_mean"] = self._motion_mean
            arrays["motion_std"] = self._motion_std
        save_bundle(path, arrays, kind=FILE_KIND, version=FILE_VERSION, meta={"config": self.config, "user": self.meta})

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> AssociativeVAE:
        """Read a model written by :meth:`save`; refuses truncated, corrupted or mismatched files."""
        arrays, header = load_bundle(path, kind=FILE_KIND, versions=(FILE_VERSION,))
        cfg = header.get("meta", {}).get("config")
        if not isinstance(cfg, dict):
            raise FileFormatError(f"{path}: no model configuration in the header")
        stored = sum(int(a.size) for k, a in arrays.items() if k.startswith("param/"))
        try:  # refuse before allocating: a small file cannot describe a huge network
            implied = sum(
                int(d) * int(h[0])
                for d, h in ((cfg["image_dim"], cfg["image_hidden"]), (cfg["motion_dim"], cfg["motion_hidden"]))
                if len(h)
            )
        except (KeyError, TypeError, ValueError, IndexError, OverflowError):
            implied = 0  # malformed: the constructor below names the problem
        if implied > stored:
            raise FileFormatError(
                f"{path}: the configuration implies more weights ({implied}) than the file holds ({stored})"
            )
        try:
            model = cls(**cfg)
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: invalid model configuration ({exc})") from None
        params = {k[len("param/") :]: v for k, v in arrays.items() if k.startswith("param/")}
        expected = model._model.param_shapes()
        if set(params) != set(expected):
            missing = sorted(set(expected) - set(params))
            extra = sorted(set(params) - set(expected))
            raise FileFormatError(
                f"{path}: weight arrays do not match the configuration (missing {missing[:3]}, unexpected {extra[:3]})"
            )
        for k, shape in expected.items():
            if tuple(params[k].shape) != tuple(shape) or params[k].dtype != np.float32:
                raise FileFormatError(
                    f"{path}: array {k!r} has shape {params[k].shape} "
                    f"{params[k].dtype}, expected {tuple(shape)} float32"
                )
        try:
            model._model.set_params(params)
        except ValueError as exc:
            raise FileFormatError(f"{path}: {exc}") from None
        if ("motion_mean" in arrays) != ("motion_std" in arrays):
            raise FileFormatError(f"{path}: motion statistics incomplete")
        if "motion_mean" in arrays:
            D = model._config["motion_dim"]
            mm, ms = arrays["motion_mean"], arrays["motion_std"]
            if mm.shape != (D,) or ms.shape != (D,) or not np.all(np.isfinite(mm)) or not np.all(ms > 0):
                raise FileFormatError(f"{path}: motion statistics have the wrong shape or values")
            model._motion_mean, model._motion_std = mm.astype(np.float64), ms.astype(np.float64)
        user = header.get("meta", {}).get("user", {})
        model.meta = dict(user) if isinstance(user, dict) else {}
        model.n_features_in_ = model._config["image_dim"]  # trained weights: fitted
        return model
