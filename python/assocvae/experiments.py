"""Evaluation of image -> motion models (the paper's Figure 5 metrics and more).

Per test sample:

- **basis-space error**: the Euclidean distance between predicted and true
  basis weights x_m (147 values, original units), as in the paper;
- **Cartesian error**: predicted weights -> joint trajectory (basis
  functions) -> forward kinematics -> pen path, compared point by point with
  the pen path of the true motion, averaged over the time steps, in mm;
- **shape error**: the symmetric mean nearest-point (Chamfer) distance in mm
  between the predicted and the true pen path in the writing plane. It does
  not depend on the direction the letter is written in or where it starts,
  which the image cannot show;
- **image agreement**: the predicted pen path rendered with the training
  renderer (:func:`render_paths`) against the input image, as the IoU of the
  ink (pixels above 0.5);
- **coherence**: whether the letter reader (:class:`assocvae.reader.LetterReader`,
  trained on the training writers' images only) reads the rendered pen path
  as the true glyph (case-folded, the groups of
  :data:`assocvae.reader.GLYPH_GROUPS` merged: the 28x28 image of a letter
  cropped to its ink shows neither its case nor its size); its rates on the
  real test images and on the true pen paths rendered are the ceilings. (With
  a :class:`LetterClassifier` the labels are compared as they are, and
  case-folded.)
- **DTW**: the dynamic-time-warping distance in mm between the predicted and
  the true pen path resampled by arc length (:func:`dtw_mm`): unlike the
  shape error it sees where the pen starts and the order it writes in;
- **size ratio**: the predicted letter's size (RMS distance of its pen path
  from its centroid in the writing plane) over the true letter's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array, check_float, check_int
from .data import resample
from .pen_paths import _paths_arg, _weights, motion_paths, render_paths

if TYPE_CHECKING:
    from .motion import BasisFeatures
    from .reader import LetterReader
    from .robot import Arm

__all__ = [
    "basis_error",
    "motion_paths",
    "cartesian_error_mm",
    "writing_plane_mm",
    "shape_error_mm",
    "letter_size_mm",
    "dtw_mm",
    "render_paths",
    "ink_iou",
    "blur_images",
    "LetterClassifier",
    "ModelScore",
    "score_predictions",
    "figure5_table",
]


def basis_error(pred_xm: ArrayLike, true_xm: ArrayLike) -> np.ndarray:
    """Per-sample Euclidean distance ``||pred - true||`` in basis-weight space -> (N,)."""
    p = as_array(pred_xm, "pred_xm", ndim=2)
    t = as_array(true_xm, "true_xm", ndim=2)
    if p.shape != t.shape:
        raise ValueError(f"pred_xm: shape {p.shape} does not match true_xm {t.shape}")
    return np.linalg.norm(p - t, axis=1)


def cartesian_error_mm(
    pred_xm: ArrayLike, true_paths: ArrayLike, features: BasisFeatures, arm: Arm, *, threads: int = 0
) -> np.ndarray:
    """Per-sample mean distance (mm) between the pen paths of ``pred_xm`` and ``true_paths`` (N, T, 3)."""
    return _paths_and_error(pred_xm, true_paths, features, arm, threads)[2]


def _paths_and_error(
    pred_xm: ArrayLike, true_paths: ArrayLike, features: BasisFeatures, arm: Arm, threads: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(predicted pen paths, true pen paths, per-sample mean point distance in mm)."""
    truth = as_array(true_paths, "true_paths", ndim=3)
    paths = motion_paths(_weights(pred_xm, "pred_xm", features, arm), features, arm, threads=threads)
    if paths.shape != truth.shape:
        raise ValueError(f"true_paths: expected shape {paths.shape}, got {truth.shape}")
    return paths, truth, 1000.0 * np.linalg.norm(paths - truth, axis=2).mean(axis=1)


def writing_plane_mm(paths: ArrayLike) -> np.ndarray:
    """Pen paths (N, T, 3) in metres (base frame) -> (N, T, 2) in mm in the horizontal writing plane."""
    return 1000.0 * _paths_arg(paths, "paths")[..., :2]


def _plane_pair(pred_paths: ArrayLike, true_paths: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Predicted and true paths checked against each other, both in mm in the writing plane."""
    p = _paths_arg(pred_paths, "pred_paths")
    t = _paths_arg(true_paths, "true_paths")
    if p.shape[0] != t.shape[0] or p.shape[2] != t.shape[2]:
        raise ValueError(
            f"pred_paths {p.shape} and true_paths {t.shape}: need the same number of paths in the same units"
        )
    if p.shape[2] == 3:
        p, t = writing_plane_mm(p), writing_plane_mm(t)
    return p, t


def shape_error_mm(pred_paths: ArrayLike, true_paths: ArrayLike, *, chunk: int = 256) -> np.ndarray:
    """Per-sample symmetric Chamfer distance (mm) between pen paths in the writing plane.

    ``0.5 * (mean_i min_j |p_i - t_j| + mean_j min_i |t_j - p_i|)`` over the
    points of the predicted path ``p`` and the true path ``t`` (both (N, T, 3)
    in metres, or (N, T, 2) in mm already in the plane). Zero for a path
    against itself or against itself reversed; a straight stroke shifted
    sideways by ``d`` scores ``d``.
    """
    p, t = _plane_pair(pred_paths, true_paths)
    out = np.empty(p.shape[0])
    for s in range(0, p.shape[0], chunk):
        a, b = p[s : s + chunk], t[s : s + chunk]
        d = np.sqrt(((a[:, :, None, :] - b[:, None, :, :]) ** 2).sum(-1))  # (n, Tp, Tt)
        out[s : s + chunk] = 0.5 * (d.min(axis=2).mean(axis=1) + d.min(axis=1).mean(axis=1))
    return out


def letter_size_mm(paths: ArrayLike) -> np.ndarray:
    """Size of each letter: RMS distance (mm) of its pen path from its centroid in the writing plane."""
    p = _paths_arg(paths, "paths")
    xy = writing_plane_mm(p) if p.shape[2] == 3 else p
    c = xy - xy.mean(axis=1, keepdims=True)
    return np.sqrt((c**2).sum(-1).mean(axis=1))


def dtw_mm(pred_paths: ArrayLike, true_paths: ArrayLike, *, points: int = 100) -> np.ndarray:
    """Per-sample dynamic-time-warping distance (mm) between pen paths in the writing plane.

    Unlike :func:`shape_error_mm` it sees the order and direction of writing:
    both paths (N, T, 3) in metres, or (N, T, 2) in mm in the plane, are
    resampled to ``points`` equal arc-length steps, and the result is the mean
    point distance along the cheapest monotone alignment of the two (steps
    (1, 0), (0, 1), (1, 1); both ends aligned). Zero for a path against
    itself; a path against itself reversed scores about the letter's size.
    """
    p, t = _plane_pair(pred_paths, true_paths)
    n = check_int(points, "points", min_value=2, max_value=10000)
    a, b = resample(p, n, normalize=False), resample(t, n, normalize=False)
    c = np.sqrt(((a[:, :, None, :] - b[:, None, :, :]) ** 2).sum(-1))  # (N, n, n)
    cost = np.full((len(c), n + 1, n + 1), np.inf)
    steps = np.zeros((len(c), n + 1, n + 1))
    cost[:, 0, 0] = 0.0
    # anti-diagonals: every cell of one depends only on the two before it
    for s in range(2, 2 * n + 1):
        i = np.arange(max(1, s - n), min(n, s - 1) + 1)
        j = s - i
        cand = np.stack([cost[:, i - 1, j], cost[:, i, j - 1], cost[:, i - 1, j - 1]])
        cl = np.stack([steps[:, i - 1, j], steps[:, i, j - 1], steps[:, i - 1, j - 1]])
        k = np.argmin(cand, axis=0)
        cost[:, i, j] = np.take_along_axis(cand, k[None], 0)[0] + c[:, i - 1, j - 1]
        steps[:, i, j] = np.take_along_axis(cl, k[None], 0)[0] + 1
    return cost[:, n, n] / steps[:, n, n]


def ink_iou(images_a: ArrayLike, images_b: ArrayLike, *, threshold: float = 0.5) -> np.ndarray:
    """Per-image IoU of the ink (pixels above ``threshold``) of two image sets (N, D); 1 where both are blank."""
    a = as_array(images_a, "images_a", ndim=2) > threshold
    b = as_array(images_b, "images_b", ndim=2) > threshold
    if a.shape != b.shape:
        raise ValueError(f"images_a {a.shape} and images_b {b.shape}: shapes differ")
    inter = (a & b).sum(axis=1)
    union = (a | b).sum(axis=1)
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def blur_images(images: ArrayLike, sigma: float, *, name: str = "images") -> np.ndarray:
    """Square images (N, side*side) blurred by a Gaussian of ``sigma`` pixels -> (N, side*side) float32."""
    X = as_array(images, name, ndim=2)
    sigma = check_float(sigma, "sigma", min_value=0.0, strict_min=True, max_value=1e3)
    side = int(round(np.sqrt(X.shape[1])))
    if side * side != X.shape[1]:
        raise ValueError(f"{name}: expected square images (N, side*side), got {X.shape}")
    import cv2

    out = np.empty(X.shape, dtype=np.float32)
    for i, a in enumerate(X.astype(np.float32)):
        out[i] = cv2.GaussianBlur(a.reshape(side, side), (0, 0), sigma).ravel()
    return out


class LetterClassifier:
    """k-nearest-neighbour letter classifier on 28x28 images (the coherence metric's judge).

    Trained on the training writers' images only. The images are blurred
    (Gaussian, ``blur`` pixels; 0: not) so that thin strokes a pixel apart
    still overlap, then the ``k`` nearest training images (exact search,
    :func:`assocvae.baselines.nearest_neighbours`) on ``embedding``
    (``"pixels"`` or ``"pca:N"``) vote, weighted by inverse distance; ties go
    to the class of the nearest neighbour. On the writer-independent UniPen
    split of ``benchmarks/quality_real.py`` (62 classes) it names 58 % of the
    real test letters: upper and lower case of ``c o s u v w x z ...`` and ``0 O o``, ``1 l I``
    have the same shape once a letter is cropped to its ink, so no
    classifier of the 28x28 image can tell them apart.
    """

    def __init__(self, k: int = 5, *, embedding: str = "pca:40", blur: float = 1.5, metric: str = "euclidean") -> None:
        from .baselines import NearestNeighbourBaseline

        self._nn = NearestNeighbourBaseline(k, metric=metric, embedding=embedding)
        self.k = self._nn.k
        self.blur = check_float(blur, "blur", min_value=0.0, max_value=28.0)
        self.embedding = self._nn.embedding

    def _prepare(self, images: ArrayLike, name: str = "images") -> np.ndarray:
        X = as_array(images, name, ndim=2)
        return X if self.blur <= 0 else blur_images(X, self.blur, name=name).astype(np.float64)

    def fit(self, images: ArrayLike, labels: ArrayLike) -> LetterClassifier:
        """Learn from images (N, 784) and their labels (N,); returns ``self``."""
        X = self._prepare(images)
        lab = np.asarray(labels).astype(str)
        if lab.shape != (X.shape[0],):
            raise ValueError(f"labels: expected shape ({X.shape[0]},), got {lab.shape}")
        self.classes_, inv = np.unique(lab, return_inverse=True)
        if self.embedding.startswith("pca:") and int(self.embedding[4:]) > min(X.shape):
            # a small training set: as many components as it has
            from .baselines import NearestNeighbourBaseline

            self._nn = NearestNeighbourBaseline(self._nn.k, metric=self._nn.metric, embedding=f"pca:{min(X.shape)}")
        self._nn.fit(X, inv[:, None].astype(float))
        self._codes = inv
        return self

    def predict(self, images: ArrayLike) -> np.ndarray:
        """Predicted labels (N,)."""
        if not hasattr(self, "classes_"):
            raise RuntimeError("this classifier is not fitted yet: call fit(images, labels) first")
        d, idx = self._nn.kneighbors(self._prepare(images))
        votes = np.zeros((len(idx), len(self.classes_)))
        w = 1.0 / np.maximum(d, 1e-9)
        np.add.at(votes, (np.repeat(np.arange(len(idx)), idx.shape[1]), self._codes[idx].ravel()), w.ravel())
        best = votes.argmax(axis=1)
        top = votes.max(axis=1, keepdims=True)
        tie = (votes >= top - 1e-12 * top).sum(axis=1) > 1
        best[tie] = self._codes[idx[tie, 0]]
        return self.classes_[best]

    def score(self, images: ArrayLike, labels: ArrayLike) -> float:
        """Share of ``images`` assigned to their ``labels``."""
        lab = np.asarray(labels).astype(str)
        return float(np.mean(self.predict(images) == lab))


@dataclass
class ModelScore:
    """Errors of one model on one test set (means over samples; std over samples).

    ``shape_mm``, ``image_iou``, ``coherence`` and ``size_ratio`` are NaN
    where :func:`score_predictions` was not given what they need.
    """

    name: str
    basis_error: float
    basis_error_std: float
    cartesian_mm: float
    cartesian_mm_std: float
    n_test: int
    seconds_fit: float = float("nan")
    settings: dict = field(default_factory=dict)
    shape_mm: float = float("nan")
    shape_mm_std: float = float("nan")
    dtw_mm: float = float("nan")
    dtw_mm_std: float = float("nan")
    image_iou: float = float("nan")
    image_iou_std: float = float("nan")
    coherence: float = float("nan")
    coherence_casefold: float = float("nan")
    size_ratio: float = float("nan")
    oracle: bool = False

    def to_dict(self) -> dict:
        """The score as a plain dict (JSON-ready)."""
        return asdict(self)


def score_predictions(
    name: str,
    pred_xm: ArrayLike,
    true_xm: ArrayLike,
    true_paths: ArrayLike,
    features: BasisFeatures,
    arm: Arm,
    *,
    images: ArrayLike | None = None,
    labels: ArrayLike | None = None,
    classifier: LetterClassifier | LetterReader | None = None,
    seconds_fit: float = float("nan"),
    settings: Mapping | None = None,
    oracle: bool = False,
    per_sample: dict | None = None,
) -> ModelScore:
    """Every error of predictions ``pred_xm`` against the true weights and pen paths.

    Basis-space, Cartesian, shape error and size ratio always; image agreement
    with ``images`` (the inputs, (N, 784)); coherence with ``labels`` and a
    fitted ``classifier``. ``per_sample``, when given, receives the
    per-sample arrays (for box plots).
    """
    b = basis_error(pred_xm, true_xm)
    paths, truth, c = _paths_and_error(pred_xm, true_paths, features, arm, 0)
    sh = shape_error_mm(paths, truth)
    dtw = dtw_mm(paths, truth)
    size = letter_size_mm(paths) / np.maximum(letter_size_mm(truth), 1e-9)
    iou = coh = coh_fold = np.full(len(b), np.nan)
    if images is not None or classifier is not None:
        rendered = render_paths(paths, plane=arm.writing_plane)
        if images is not None:
            iou = ink_iou(rendered, as_array(images, "images", shape=(len(b), rendered.shape[1])))
        if classifier is not None:
            if labels is None:
                raise ValueError("labels: coherence needs the true labels with the classifier")
            lab = np.asarray(labels).astype(str)
            if lab.shape != (len(b),):
                raise ValueError(f"labels: expected shape ({len(b)},), got {lab.shape}")
            said = classifier.predict(rendered)
            if hasattr(classifier, "glyph"):  # a reader of glyphs: already case-folded
                coh = coh_fold = (said == classifier.glyph(lab)).astype(float)
            else:
                coh = (said == lab).astype(float)
                coh_fold = (np.char.lower(said) == np.char.lower(lab)).astype(float)
    if per_sample is not None:
        per_sample.update(
            basis_error=b,
            cartesian_mm=c,
            shape_mm=sh,
            dtw_mm=dtw,
            image_iou=iou,
            coherent=coh,
            coherent_casefold=coh_fold,
            size_ratio=size,
        )
    return ModelScore(
        name=name,
        basis_error=float(b.mean()),
        basis_error_std=float(b.std()),
        cartesian_mm=float(c.mean()),
        cartesian_mm_std=float(c.std()),
        n_test=int(len(b)),
        seconds_fit=float(seconds_fit),
        settings=dict(settings or {}),
        shape_mm=float(sh.mean()),
        shape_mm_std=float(sh.std()),
        dtw_mm=float(dtw.mean()),
        dtw_mm_std=float(dtw.std()),
        image_iou=float(iou.mean()),
        image_iou_std=float(iou.std()),
        coherence=float(coh.mean()),
        coherence_casefold=float(coh_fold.mean()),
        size_ratio=float(size.mean()),
        oracle=bool(oracle),
    )


def _fmt(mean: float, std: float, digits: int = 3) -> str:
    if not np.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def figure5_table(scores_by_seed: Sequence[Sequence[ModelScore]]) -> str:
    """Markdown table of the Figure 5 comparison, with every metric.

    ``scores_by_seed``: one list of :class:`ModelScore` per seed (same model
    names). Columns: mean over seeds of the per-seed mean, ± std over seeds
    (or over samples with a single seed; coherence and size ratio: ± std over
    seeds, none with a single seed). Oracle rows are marked.
    """
    if not scores_by_seed or not scores_by_seed[0]:
        raise ValueError("scores_by_seed: is empty")
    names = [s.name for s in scores_by_seed[0]]
    for seed in scores_by_seed[1:]:
        if [s.name for s in seed] != names:
            raise ValueError("scores_by_seed: every seed must score the same models in the same order")
    rows = [
        "| model | basis-space error | Cartesian error [mm] | shape error [mm] | DTW [mm] | image IoU | "
        "coherence | coherence, case-folded | size ratio | test samples | fit time [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, name in enumerate(names):
        per_seed = [seed[i] for seed in scores_by_seed]
        cells = []
        for key, digits in (
            ("basis_error", 3),
            ("cartesian_mm", 2),
            ("shape_mm", 2),
            ("dtw_mm", 2),
            ("image_iou", 3),
        ):
            v = np.array([getattr(s, key) for s in per_seed])
            sd = v.std(ddof=1) if len(v) > 1 else getattr(per_seed[0], key + "_std")
            cells.append(_fmt(v.mean(), sd, digits))
        for key, scale, digits in (("coherence", 100.0, 1), ("coherence_casefold", 100.0, 1), ("size_ratio", 1.0, 2)):
            v = scale * np.array([getattr(s, key) for s in per_seed])
            if not np.all(np.isfinite(v)):
                cells.append("–")
            elif len(v) > 1:
                cells.append(_fmt(v.mean(), v.std(ddof=1), digits) + (" %" if scale == 100 else ""))
            else:
                cells.append(f"{v[0]:.{digits}f}" + (" %" if scale == 100 else ""))
        t = np.array([s.seconds_fit for s in per_seed])
        label = f"{name} *(oracle)*" if per_seed[0].oracle and "oracle" not in name else name
        rows.append(
            f"| {label} | " + " | ".join(cells) + f" | {per_seed[0].n_test} | "
            f"{np.nanmean(t) if np.isfinite(t).any() else float('nan'):.1f} |"
        )
    return "\n".join(rows)


Predictor = Callable[[np.ndarray], np.ndarray]
