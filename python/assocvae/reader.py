"""A reader of written letters: names the character in a 28x28 image (the coherence judge).

Used to score whether a derived motion writes the letter it was asked to:
the motion's pen path is rendered with the training renderer and read. The
reader is trained on the training writers' images only and scored on real
images of unseen writers (its first ceiling) and on the true pen paths
rendered (its second).

Features: histograms of oriented gradients (HOG) of the image blurred by
``blur`` pixels, on cells of 4 and of 7 pixels (blocks of 2 x 2 cells,
L2-Hys normalised: 1,620 values), beside the image itself reduced to 14 x 14
(196 values). Classifier: a one-hidden-layer network (``hidden`` ReLU units,
softmax output, weight decay), trained with Adam on minibatches for
``epochs`` epochs, each epoch on the training images shifted by up to a
pixel and scaled by up to 10 % at random (new writers write differently).
All in numpy (float32), a few seconds to a minute on 2 cores.

The 28x28 image of a letter is cropped to its ink and scaled to the box,
so it shows neither the letter's size nor its place on the line, and some
characters are the same shape (:data:`GLYPH_GROUPS`): the reader names a
*glyph* -- the lower-case letter or the digit, or one group name for the
characters no image can tell apart. :meth:`LetterReader.glyph` maps true
labels the same way, so ``reader.predict(x) == reader.glyph(labels)`` is
the test of a read.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ._estimator import Estimator, check_input, not_fitted
from ._validate import as_array, check_float, check_int

__all__ = ["LetterReader", "GLYPH_GROUPS", "glyph", "hog_features"]

#: Characters a 28x28 image cropped to its ink cannot tell apart, read as one glyph (the first
#: character names the group); every other letter is read case-folded. Chosen from the confusions of
#: a case-folded reader (``groups=()``) on unseen UniPen writers: ``benchmarks/quality_trace.py``
#: fits one and writes its most frequent confusions beside the table.
GLYPH_GROUPS: tuple[str, ...] = ("0o", "1li", "9gq", "2z", "5s", "uv")

_SIDE = 28
_KIND = "letter-reader"
_ARRAYS = ("classes_", "mean_", "scale_", "w1_", "b1_", "w2_", "b2_")


def glyph(labels: ArrayLike, groups: tuple[str, ...] = GLYPH_GROUPS) -> np.ndarray:
    """True labels -> the glyph a reader can name: case-folded, the ``groups`` merged."""
    a = np.asarray(labels)
    if a.ndim != 1 or a.dtype.kind not in "UO" or a.size == 0:
        raise ValueError(f"labels: expected a non-empty 1-D array of characters, got shape {a.shape} dtype {a.dtype}")
    lab = np.char.lower(a.astype(str))
    out = lab.copy()
    for g in groups:
        for ch in g:
            out[lab == ch.lower()] = g[0]
    return out


def _check_groups(groups: object) -> tuple[str, ...]:
    if not isinstance(groups, (tuple, list)) or not all(isinstance(g, str) and len(g) >= 2 for g in groups):
        raise ValueError(f"groups: expected a sequence of strings of 2 or more characters, got {groups!r}")
    return tuple(groups)


def _blur(x: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return x
    return np.stack([cv2.GaussianBlur(a, (0, 0), sigma) for a in x])


def _hog(b: np.ndarray, cell: int, bins: int = 9) -> np.ndarray:
    n = len(b)
    gx = np.zeros_like(b)
    gy = np.zeros_like(b)
    gx[:, :, 1:-1] = b[:, :, 2:] - b[:, :, :-2]
    gy[:, 1:-1, :] = b[:, 2:, :] - b[:, :-2, :]
    mag = np.hypot(gx, gy)
    ang = np.mod(np.arctan2(gy, gx), np.pi) * (bins / np.pi)
    lo = np.floor(ang).astype(np.int64)
    f = ang - lo
    lo %= bins
    hi = (lo + 1) % bins
    c = _SIDE // cell
    ci = np.minimum(np.arange(_SIDE) // cell, c - 1)
    cell_of = (ci[:, None] * c + ci[None, :]).ravel()  # (784,) cell index of each pixel
    flat = np.zeros((n, c * c * bins))
    base = (np.arange(n)[:, None] * 0 + cell_of[None, :]) * bins
    for wgt, bb in ((mag * (1 - f), lo), (mag * f, hi)):
        idx = (base + bb.reshape(n, -1)).ravel() + np.repeat(np.arange(n) * c * c * bins, _SIDE * _SIDE)
        flat.ravel()[:] += np.bincount(idx, weights=wgt.ravel(), minlength=flat.size)
    h = flat.reshape(n, c, c, bins)
    blocks = np.concatenate([h[:, :-1, :-1], h[:, 1:, :-1], h[:, :-1, 1:], h[:, 1:, 1:]], axis=3)
    blocks /= np.sqrt((blocks**2).sum(3, keepdims=True) + 1e-6)
    np.minimum(blocks, 0.2, out=blocks)
    blocks /= np.sqrt((blocks**2).sum(3, keepdims=True) + 1e-6)
    return blocks.reshape(n, -1)


def hog_features(images: ArrayLike, *, blur: float = 0.8) -> np.ndarray:
    """Images (N, 784) -> the reader's features (N, 1816) float32 (module doc)."""
    blur = check_float(blur, "blur", min_value=0.0, max_value=10.0)
    x = as_array(images, "images", dtype=np.float32, ndim=(2, 3))
    x = x.reshape(x.shape[0], -1)
    if x.shape[1] != _SIDE * _SIDE:
        raise ValueError(f"images: expected 28x28 images ((N, 784) or (N, 28, 28)), got {np.shape(images)}")
    b = _blur(x.reshape(-1, _SIDE, _SIDE), blur)
    small = b.reshape(-1, 14, 2, 14, 2).mean(axis=(2, 4)).reshape(len(b), -1)
    return np.hstack([_hog(b, 4), _hog(b, 7), small]).astype(np.float32)


def _jitter(x: np.ndarray, rng: np.random.Generator, shift: float = 1.0, scale: float = 0.1) -> np.ndarray:
    out = np.empty_like(x)
    for i, a in enumerate(x.reshape(-1, _SIDE, _SIDE)):
        s = 1.0 + rng.uniform(-scale, scale, 2)
        t = rng.uniform(-shift, shift, 2)
        c = _SIDE / 2
        m = np.array([[s[0], 0, c - s[0] * c + t[0]], [0, s[1], c - s[1] * c + t[1]]], np.float32)
        out[i] = cv2.warpAffine(a, m, (_SIDE, _SIDE), flags=cv2.INTER_LINEAR).ravel()
    return out


class LetterReader(Estimator):
    """Names the glyph (:func:`glyph`) in 28x28 letter images; train with :meth:`fit` (module doc).

    ``hidden`` units, ``epochs``, minibatch ``batch``, Adam step ``lr``,
    weight decay ``decay``, ``blur`` of the features, ``jitter`` (False: train
    on the images as they are), ``groups`` of characters read as one glyph
    (``()``: case-folding only), ``seed``. The fit is deterministic for a seed.

    A classifier in scikit-learn's conventions: the arguments are stored as
    given and checked by :meth:`fit` (``get_params`` / ``set_params``,
    ``clone``), ``fit(images, labels)``, ``predict``, ``score`` (the share
    read right), ``classes_`` the glyphs seen in training.
    """

    _estimator_type = "classifier"
    _fitted_attr = "classes_"
    _tag_overrides = {"input_three_d_array": True}

    def __init__(
        self,
        *,
        hidden: int = 512,
        epochs: int = 30,
        batch: int = 128,
        lr: float = 1e-3,
        decay: float = 1e-4,
        blur: float = 0.8,
        jitter: bool = True,
        groups: tuple[str, ...] = GLYPH_GROUPS,
        seed: int = 0,
    ) -> None:
        self.hidden = hidden
        self.epochs = epochs
        self.batch = batch
        self.lr = lr
        self.decay = decay
        self.blur = blur
        self.jitter = jitter
        self.groups = groups
        self.seed = seed

    def _settings(self) -> dict:
        """The constructor's arguments checked (ValueError / TypeError naming the argument), as plain values."""
        return dict(
            hidden=check_int(self.hidden, "hidden", min_value=1, max_value=100000),
            epochs=check_int(self.epochs, "epochs", min_value=1, max_value=100000),
            batch=check_int(self.batch, "batch", min_value=1),
            lr=check_float(self.lr, "lr", min_value=0.0, strict_min=True, max_value=1.0),
            decay=check_float(self.decay, "decay", min_value=0.0, max_value=1.0),
            blur=check_float(self.blur, "blur", min_value=0.0, max_value=10.0),
            jitter=bool(self.jitter),
            groups=_check_groups(self.groups),
            seed=check_int(self.seed, "seed", min_value=0),
        )

    def glyph(self, labels: ArrayLike) -> np.ndarray:
        """True labels -> the glyphs this reader names (:func:`glyph` with its ``groups``)."""
        return glyph(labels, _check_groups(self.groups))

    def _features(self, x: np.ndarray) -> np.ndarray:
        f = hog_features(x, blur=self._blur)
        return (f - self.mean_) / self.scale_

    def _forward(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = np.maximum(f @ self.w1_ + self.b1_, 0.0)
        return h, h @ self.w2_ + self.b2_

    def fit(self, images: ArrayLike, labels: ArrayLike, *, progress: bool = False) -> LetterReader:
        """Learn from images (N, 784) in [0, 1] and their labels (N,) (any case); returns ``self``."""
        cfg = self._settings()
        check_input(images, "images")
        x = as_array(images, "images", dtype=np.float32, ndim=(2, 3), min_value=0.0, max_value=1.0)
        x = x.reshape(x.shape[0], -1)
        g = glyph(labels, cfg["groups"])
        if g.shape != (x.shape[0],):
            raise ValueError(f"labels: expected shape ({x.shape[0]},), got {g.shape}")
        if x.shape[0] < 2:
            raise ValueError(f"images: need at least 2 training images, got {x.shape[0]}")
        self.classes_, y = np.unique(g, return_inverse=True)
        rng = np.random.default_rng(cfg["seed"])
        f0 = hog_features(x, blur=cfg["blur"])
        self.mean_ = f0.mean(axis=0)
        self.scale_ = f0.std(axis=0) + 1e-3
        self.n_features_in_ = x.shape[1]
        d, k, hdim = f0.shape[1], len(self.classes_), cfg["hidden"]
        self.w1_ = (rng.standard_normal((d, hdim)) * np.sqrt(2.0 / d)).astype(np.float32)
        self.b1_ = np.zeros(hdim, np.float32)
        self.w2_ = (rng.standard_normal((hdim, k)) * np.sqrt(1.0 / hdim)).astype(np.float32)
        self.b2_ = np.zeros(k, np.float32)
        params = [self.w1_, self.b1_, self.w2_, self.b2_]
        m = [np.zeros_like(p) for p in params]
        v = [np.zeros_like(p) for p in params]
        step = 0
        from tqdm.auto import tqdm

        for _ in tqdm(range(cfg["epochs"]), desc="reader", unit="epoch", disable=not progress):
            f = (hog_features(_jitter(x, rng), blur=cfg["blur"]) if cfg["jitter"] else f0) - self.mean_
            f /= self.scale_
            order = rng.permutation(len(f))
            for s in range(0, len(f), cfg["batch"]):
                idx = order[s : s + cfg["batch"]]
                fb, yb = f[idx], y[idx]
                h, z = self._forward(fb)
                z -= z.max(axis=1, keepdims=True)
                p = np.exp(z)
                p /= p.sum(axis=1, keepdims=True)
                p[np.arange(len(idx)), yb] -= 1.0
                p /= len(idx)
                gw2 = h.T @ p + cfg["decay"] * self.w2_
                gb2 = p.sum(axis=0)
                dh = (p @ self.w2_.T) * (h > 0)
                gw1 = fb.T @ dh + cfg["decay"] * self.w1_
                gb1 = dh.sum(axis=0)
                step += 1
                for i, gr in enumerate((gw1, gb1, gw2, gb2)):
                    m[i] *= 0.9
                    m[i] += 0.1 * gr
                    v[i] *= 0.999
                    v[i] += 0.001 * gr * gr
                    params[i] -= (
                        (cfg["lr"] * np.sqrt(1 - 0.999**step) / (1 - 0.9**step)) * m[i] / (np.sqrt(v[i]) + 1e-8)
                    )
        self._blur = cfg["blur"]
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "classes_"):
            raise not_fitted("this reader is not fitted yet: call fit(images, labels) first")

    def predict_proba(self, images: ArrayLike) -> np.ndarray:
        """Probabilities (N, ``len(classes_)``) of each glyph."""
        self._check_fitted()
        x = as_array(images, "images", dtype=np.float32, ndim=(2, 3), min_value=0.0, max_value=1.0)
        z = self._forward(self._features(x.reshape(x.shape[0], -1)))[1]
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, images: ArrayLike) -> np.ndarray:
        """The glyph read in each image (N,) (see :func:`glyph`)."""
        self._check_fitted()
        return self.classes_[self.predict_proba(images).argmax(axis=1)]

    def score(self, images: ArrayLike, labels: ArrayLike) -> float:
        """Share of ``images`` read as the glyph of their ``labels``."""
        return float(np.mean(self.predict(images) == self.glyph(labels)))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted reader to an ``.npz`` file (atomically)."""
        self._check_fitted()
        from ._io import save_bundle

        arrays = {k: getattr(self, k) for k in _ARRAYS}
        arrays["classes_"] = arrays["classes_"].astype("U8")
        cfg = self._settings()
        cfg["groups"] = list(cfg["groups"])
        return save_bundle(path, arrays, kind=_KIND, version=1, meta={"settings": cfg})

    @classmethod
    def load(cls, path: str | os.PathLike) -> LetterReader:
        """Read a reader written by :meth:`save`."""
        from ._io import FileFormatError, load_bundle

        arrays, header = load_bundle(path, kind=_KIND, versions=(1,))
        try:
            settings = dict(header["meta"]["settings"])
            settings["groups"] = tuple(settings.get("groups", GLYPH_GROUPS))
            r = cls(**settings)
            r._blur = r._settings()["blur"]
            for k in _ARRAYS:
                setattr(r, k, arrays[k])
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: not a complete reader ({type(exc).__name__}: {exc})") from None
        r.n_features_in_ = _SIDE * _SIDE
        return r
