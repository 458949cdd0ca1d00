"""Inference on incomplete input: completing occluded images in latent space.

The paper's eq. (8): starting from the encoder mean of an occluded image x~,
search the latent space with the cross-entropy method for

    z* = argmin_z  -log p0(z) + eta * D(x(z), x~)   over the visible pixels,

with p0 = N(0, I) (so -log p0(z) = 0.5 ||z||^2 + const) and x(z) the image
decoder's output; then derive the motion from z* with the motion decoder. The
search runs in the C++ engine (:mod:`assocvae._core.cem`), a batch of
``samples`` latents decoded at once per iteration, with the GIL released.

Functions:

* :func:`complete` -- one image and its visibility mask (1 = visible).
* :func:`complete_batch` -- many images, in parallel over images.
* :func:`occlude` -- the paper's occlusions: one random 14x14 quarter hidden.
* :func:`minimize` -- the general cross-entropy optimiser for a Python cost.

Hidden pixels never enter the data term; the encoder that gives the starting
latent sees them as background (0).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._settings import engine_settings
from ._sync import ModelLock
from ._validate import as_array, check_float, check_int

if TYPE_CHECKING:
    from typing_extensions import Unpack  # in typing from Python 3.11; annotations only

    from .vae import AssociativeVAE

__all__ = [
    "CompletionResult",
    "CompletionSettings",
    "COMPLETION_DEFAULTS",
    "MinimizeResult",
    "complete",
    "complete_batch",
    "occlude",
    "minimize",
    "quarter_mask",
    "IMAGE_SIDE",
    "DEFAULT_ETA",
]

IMAGE_SIDE = 28

# The engine's settings (cpp/cem/cem.hpp, cpp/cem/completion.hpp): the defaults below are
# read from them, and their validate() is the one place the settings are checked.
_C = _core.cem.CompletionOptions()
_O = _C.cem

#: Default weight of the data term (Euclidean distance over visible pixels), chosen on the
#: validation split of benchmarks/quality_cem.py (grid 3, 10, 30); defined by the engine.
DEFAULT_ETA = _C.eta


@dataclass(frozen=True)
class CompletionResult:
    """Outcome of one completion.

    Attributes:
        latent: z*, the best latent found, shape (d,), float32.
        start_latent: the encoder mean of the occluded image the search started from.
        recovered: the observed image with its hidden pixels filled from the decoder
            (visible pixels kept exactly), same shape as the input image.
        decoded: the decoder's image for z*, same shape as the input image.
        iteration_images: (T, image shape...): the image at every iteration -- by default
            the decoded proposal mean after that iteration's refit (``snapshot="mean"``),
            or the decoded cheapest sample of that iteration (``snapshot="best"``).
        iteration_latents: (T, d): the latents those images were decoded from.
        cost_history: (T,): the best cost found up to each iteration.
        mean_cost_history: (T,): the average cost of each iteration's samples.
        cost: cost of z*; ``prior_term`` (0.5 ||z*||^2) + eta * ``data_term``.
        prior_term, data_term: the two terms of the cost at z*.
        start_cost: cost of the starting latent.
        motion: the motion derived from z* (the model's motion decoder, un-standardised),
            or None when the model has no motion decoder or ``motion=False``.
        iterations_run: iterations performed (fewer than asked when a tolerance stopped it).
        converged: whether a tolerance test stopped the search.
        evaluations: number of latents whose cost was evaluated.
    """

    latent: np.ndarray
    start_latent: np.ndarray
    recovered: np.ndarray
    decoded: np.ndarray
    iteration_images: np.ndarray
    iteration_latents: np.ndarray
    cost_history: np.ndarray
    mean_cost_history: np.ndarray
    cost: float
    prior_term: float
    data_term: float
    start_cost: float
    motion: np.ndarray | None
    iterations_run: int
    converged: bool
    evaluations: int


@dataclass(frozen=True)
class MinimizeResult:
    """Outcome of :func:`minimize` (see that function for the meaning of each history)."""

    x: np.ndarray
    cost: float
    mean: np.ndarray
    covariance: np.ndarray
    start_cost: float
    final_mean_cost: float
    iterations_run: int
    converged: bool
    evaluations: int
    mean_history: np.ndarray
    best_sample_history: np.ndarray
    best_sample_cost_history: np.ndarray
    mean_sample_cost_history: np.ndarray
    cost_history: np.ndarray
    max_std_history: np.ndarray


def _cem_options(*, elite: int | None, **settings: Any) -> _core.cem.Options:
    """The engine's cem.Options from the keyword settings (``elite=None``: samples // 4, at least 2)."""
    if elite is not None:
        elite = check_int(elite, "elite")
        if elite == 0:  # 0 is the engine's "automatic"; here that is spelled None
            raise ValueError("elite: must be >= 1 (None: samples // 4, at least 2), got 0")
    return engine_settings(_core.cem.Options, elite=0 if elite is None else elite, **settings)


def minimize(
    cost: Callable[[np.ndarray], ArrayLike],
    mean0: ArrayLike,
    std0: float | ArrayLike = 1.0,
    *,
    cov0: ArrayLike | None = None,
    iterations: int = _O.iterations,
    samples: int = _O.samples,
    elite: int | None = None,
    weighting: str = _O.weighting,
    temperature: float = _O.temperature,
    covariance: str = _O.covariance,
    smoothing: float = _O.smoothing,
    variance_floor: float = _O.variance_floor,
    std_tolerance: float = _O.std_tolerance,
    cost_tolerance: float = _O.cost_tolerance,
    patience: int = _O.patience,
    seed: int = _O.seed,
) -> MinimizeResult:
    """Minimise ``cost`` over R^d with the cross-entropy method.

    ``cost`` takes a batch of points, a (S, d) float64 array, and returns S costs.
    The first proposal is N(mean0, diag(std0^2)) (``std0`` a scalar or (d,)), or
    N(mean0, cov0) when ``cov0`` (d, d) is given. Each iteration draws ``samples``
    points and refits the proposal to the ``elite`` cheapest (default samples // 4,
    at least 2), or, with ``weighting="exponential"``, to all of them weighted by
    exp(-temperature (c - c_min) / (c_max - c_min)); the new proposal is blended
    with the old one by ``smoothing`` (1 = replace) and its variances (eigenvalues
    for ``covariance="full"``) floored at ``variance_floor``. It stops after
    ``iterations``, or when the largest std falls below ``std_tolerance`` (if > 0),
    or when the best cost improved by less than ``cost_tolerance`` over ``patience``
    iterations (if patience > 0). The best point ever evaluated is returned.
    """
    if not callable(cost):
        raise TypeError(f"cost: expected a callable, got {type(cost).__name__}")
    mean0 = as_array(mean0, "mean0", ndim=1)
    d = mean0.shape[0]
    if cov0 is not None:
        spread = as_array(cov0, "cov0", shape=(d, d))
    else:
        if isinstance(std0, (int, float, np.integer, np.floating)) and not isinstance(std0, bool):
            std0 = np.full(d, float(std0))
        spread = as_array(std0, "std0", shape=(d,))
        if np.any(spread <= 0):
            raise ValueError("std0: must be > 0")
    # the keyword settings above, by name (the names of CompletionSettings' search)
    opts = _cem_options(**{k: v for k, v in locals().items() if k in _SEARCH})

    def wrapped(z: np.ndarray) -> np.ndarray:
        return np.asarray(cost(z), dtype=np.float64).reshape(-1)

    r = _core.cem.minimize(wrapped, mean0, spread, opts)
    return MinimizeResult(
        x=r["best"],
        cost=float(r["best_cost"]),
        mean=r["mean"],
        covariance=r["covariance"],
        start_cost=float(r["start_cost"]),
        final_mean_cost=float(r["final_mean_cost"]),
        iterations_run=int(r["iterations_run"]),
        converged=bool(r["converged"]),
        evaluations=int(r["evaluations"]),
        mean_history=r["mean_history"],
        best_sample_history=r["best_sample_history"],
        best_sample_cost_history=r["best_sample_cost_history"],
        mean_sample_cost_history=r["mean_sample_cost_history"],
        cost_history=r["best_cost_history"],
        max_std_history=r["max_std_history"],
    )


# ----------------------------------------------------------------------------- occlusion


def quarter_mask(quarter: int, side: int = IMAGE_SIDE) -> np.ndarray:
    """Visibility mask (side, side) float32 with one quarter hidden (0).

    Quarters are numbered 0 = top-left, 1 = top-right, 2 = bottom-left, 3 = bottom-right.
    """
    quarter = check_int(quarter, "quarter", min_value=0, max_value=3)
    side = check_int(side, "side", min_value=2, max_value=65536)
    if side % 2:
        raise ValueError(f"side: must be even, got {side}")
    h = side // 2
    m = np.ones((side, side), dtype=np.float32)
    r, c = divmod(quarter, 2)
    m[r * h : (r + 1) * h, c * h : (c + 1) * h] = 0.0
    return m


def occlude(
    images: ArrayLike,
    quarter: int | ArrayLike | None = None,
    rng: np.random.Generator | int | None = None,
    fill: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hide one quarter of each image, as in the paper's Figure 6.

    Args:
        images: (N, 784), (N, 28, 28), (784,) or (28, 28) images in [0, 1].
        quarter: None (a random quarter per image, drawn from ``rng``), an int in
            0..3 (0 = top-left, 1 = top-right, 2 = bottom-left, 3 = bottom-right) for
            every image, or a sequence of N such ints.
        rng: a ``numpy.random.Generator``, an int seed, or None (seed 0) -- used only
            when ``quarter`` is None.
        fill: value written into the hidden pixels (default 0, background).

    Returns:
        ``(occluded, masks, quarters)``: occluded images and float32 masks (1 = visible)
        of the input's shape, and the int array of hidden quarters (N,) (a 0-d array
        for a single image).
    """
    images = as_array(images, "images", dtype=np.float32, ndim=(1, 2, 3), min_value=0.0, max_value=1.0)
    fill = check_float(fill, "fill", min_value=0.0, max_value=1.0)
    single = images.ndim == 1 or (images.ndim == 2 and images.shape == (IMAGE_SIDE, IMAGE_SIDE))
    flat = images.reshape(1 if single else images.shape[0], -1)
    if flat.shape[1] != IMAGE_SIDE * IMAGE_SIDE:
        raise ValueError(f"images: expected (N, 784), (N, 28, 28), (784,) or (28, 28), got {images.shape}")
    n = flat.shape[0]
    if quarter is None:
        if rng is None or isinstance(rng, (int, np.integer)):
            rng = np.random.default_rng(0 if rng is None else int(rng))
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected a numpy Generator, an int or None, got {type(rng).__name__}")
        quarters = rng.integers(0, 4, size=n)
    else:
        try:
            q = np.asarray(quarter)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"quarter: cannot be read as an array ({exc})") from None
        if q.ndim == 0:
            quarters = np.full(n, check_int(quarter, "quarter", min_value=0, max_value=3))
        else:
            quarters = as_array(q, "quarter", dtype=np.int64, shape=(n,), min_value=0, max_value=3)
    masks = np.stack([quarter_mask(int(k)).reshape(-1) for k in quarters])
    occluded = np.where(masks == 1.0, flat, np.float32(fill)).astype(np.float32)
    shape = images.shape if not single else images.shape
    out_q = quarters.astype(np.int64)
    if single:
        return occluded.reshape(shape), masks.reshape(shape), out_q.reshape(())
    return occluded.reshape(shape), masks.reshape(shape), out_q


# ----------------------------------------------------------------------------- completion


def _as_mask(mask: ArrayLike, name: str) -> np.ndarray:
    try:
        m = np.asarray(mask) if mask is not None else None
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{name}: cannot be read as an array ({exc})") from None
    if m is not None and m.dtype == bool:
        m = m.astype(np.float32)
    m = as_array(m, name, dtype=np.float32, ndim=(1, 2, 3))
    bad = (m != 0.0) & (m != 1.0)
    if np.any(bad):
        raise ValueError(f"{name}: entries must be 0 (hidden) or 1 (visible), got {m[bad].flat[0]}")
    return m


def _image_rows(images: ArrayLike, masks: ArrayLike, single: bool) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Validate images and masks and return them as (N, 784) float32 rows plus the image shape."""
    side2 = IMAGE_SIDE * IMAGE_SIDE
    name_i, name_m = ("image", "mask") if single else ("images", "masks")
    imgs = as_array(images, name_i, dtype=np.float32, ndim=(1, 2) if single else (2, 3), min_value=0.0, max_value=1.0)
    m = _as_mask(masks, name_m)
    if m.shape != imgs.shape:
        raise ValueError(f"{name_m}: expected the shape of {name_i} {imgs.shape}, got {m.shape}")
    if single:
        if imgs.size != side2 or imgs.shape not in ((side2,), (IMAGE_SIDE, IMAGE_SIDE)):
            raise ValueError(f"image: expected shape (784,) or (28, 28), got {imgs.shape}")
        shape = imgs.shape
        rows, mrows = imgs.reshape(1, side2), m.reshape(1, side2)
    else:
        if imgs.shape[1:] not in ((side2,), (IMAGE_SIDE, IMAGE_SIDE)):
            raise ValueError(f"images: expected shape (N, 784) or (N, 28, 28), got {imgs.shape}")
        shape = imgs.shape[1:]
        rows, mrows = imgs.reshape(-1, side2), m.reshape(-1, side2)
    visible = mrows.sum(axis=1)
    if np.any(visible == 0):
        i = int(np.flatnonzero(visible == 0)[0])
        where = "" if single else f" (image {i})"
        raise ValueError(f"{name_m}: every pixel is hidden{where}; at least one must be visible")
    return np.ascontiguousarray(rows), np.ascontiguousarray(mrows), shape


def _engine(model: object) -> _core.vae.Model | None:
    """The C++ associative VAE behind ``model`` (or None for a Python-only model)."""
    core = getattr(model, "core", None)
    return core if isinstance(core, _core.vae.Model) else None


def _encode_means(model: Any, rows: np.ndarray) -> np.ndarray:
    if not hasattr(model, "encode"):
        raise TypeError("model: expected an AssociativeVAE (or an object with encode/decode)")
    out = model.encode(rows, "image")
    mean = out[0] if isinstance(out, tuple) else out
    return np.ascontiguousarray(np.asarray(mean, dtype=np.float32).reshape(rows.shape[0], -1))


def _reading(model: object) -> contextlib.AbstractContextManager:
    """The model's reader lock (no training while a completion runs), if it has one."""
    lock = getattr(model, "lock", None)
    return lock.reading() if isinstance(lock, ModelLock) else contextlib.nullcontext()


class CompletionSettings(TypedDict, total=False):
    """The search settings :func:`complete` and :func:`complete_batch` take as keywords (their
    defaults are the engine's, :data:`COMPLETION_DEFAULTS`; the meanings are in :func:`complete`)."""

    iterations: int
    samples: int
    eta: float
    seed: int
    elite: int | None
    weighting: str
    temperature: float
    covariance: str
    smoothing: float
    variance_floor: float
    initial_std: float
    distance: str
    snapshot: str
    std_tolerance: float
    cost_tolerance: float
    patience: int


#: The defaults of :class:`CompletionSettings`, read from the engine (``elite`` None: samples // 4, at least 2).
COMPLETION_DEFAULTS: dict[str, Any] = {
    "iterations": _O.iterations,
    "samples": _O.samples,
    "eta": _C.eta,
    "seed": _O.seed,
    "elite": None,
    "weighting": _O.weighting,
    "temperature": _O.temperature,
    "covariance": _O.covariance,
    "smoothing": _O.smoothing,
    "variance_floor": _O.variance_floor,
    "initial_std": _C.initial_std,
    "distance": _C.distance,
    "snapshot": _C.snapshot,
    "std_tolerance": _O.std_tolerance,
    "cost_tolerance": _O.cost_tolerance,
    "patience": _O.patience,
}
_OUTER = ("eta", "initial_std", "distance", "snapshot")  # CompletionOptions' own; the rest is its cem search
_SEARCH = tuple(k for k in COMPLETION_DEFAULTS if k not in _OUTER)  # cem.Options' settings (minimize's keywords)


def _completion_options(settings: Mapping[str, Any]) -> _core.cem.CompletionOptions:
    """Keyword settings -> the engine's CompletionOptions (validated there); unknown names are refused.

    Only the settings given are coerced and set: the others keep the engine's defaults, which
    are what :data:`COMPLETION_DEFAULTS` reads."""
    unknown = sorted(set(settings) - set(COMPLETION_DEFAULTS))
    if unknown:
        raise TypeError(f"unknown completion setting(s) {', '.join(unknown)}; known: {', '.join(COMPLETION_DEFAULTS)}")
    opts = engine_settings(_core.cem.CompletionOptions, **{k: v for k, v in settings.items() if k in _OUTER})
    search = {k: v for k, v in settings.items() if k in _SEARCH and k != "elite"}
    opts.cem = _cem_options(elite=settings.get("elite"), **search)
    opts.validate()
    return opts


def complete_batch(
    model: AssociativeVAE | Any,
    images: ArrayLike,
    masks: ArrayLike,
    *,
    starts: ArrayLike | None = None,
    motion: bool = True,
    threads: int = 0,
    **settings: Unpack[CompletionSettings],
) -> list[CompletionResult]:
    """Complete N occluded images; see :func:`complete` for the arguments.

    ``images`` is (N, 784) or (N, 28, 28), ``masks`` the same shape (1 = visible).
    Images run in parallel on ``threads`` threads (0 = all hardware threads); image i
    uses the seed ``_core.cem.item_seed(seed, i)``, so ``complete_batch(...)[0]``
    equals ``complete(model, images[0], masks[0], seed=seed)`` and the results do not
    depend on the thread count. ``starts`` (N, d) overrides the encoder means.
    """
    rows, mrows, shape = _image_rows(images, masks, single=False)
    return _complete_rows(model, rows, mrows, shape, starts, motion, threads, settings)


def _complete_rows(
    model: AssociativeVAE | Any,
    rows: np.ndarray,
    mrows: np.ndarray,
    shape: tuple[int, ...],
    starts: ArrayLike | None,
    motion: bool,
    threads: int,
    settings: Mapping[str, Any],
) -> list[CompletionResult]:
    """complete_batch on rows and masks that _image_rows has checked; results in ``shape``."""
    opts = _completion_options(settings)
    threads = check_int(threads, "threads", min_value=0)
    if not isinstance(motion, bool):
        raise TypeError(f"motion: expected a bool, got {type(motion).__name__}")
    observed = np.ascontiguousarray(rows * mrows)  # hidden pixels as background
    engine = _engine(model)
    starts_arr = None
    if starts is not None:
        starts_arr = as_array(starts, "starts", dtype=np.float32, ndim=2)
        if starts_arr.shape[0] != rows.shape[0]:
            raise ValueError(f"starts: expected {rows.shape[0]} rows, got shape {starts_arr.shape}")
    if engine is not None:
        if rows.shape[1] != engine.image_dim:
            raise ValueError(f"images: the model expects {engine.image_dim} pixels, got {rows.shape[1]}")
        if starts_arr is not None and starts_arr.shape[1] != engine.latent_dim:
            raise ValueError(f"starts: expected shape (N, {engine.latent_dim}), got {starts_arr.shape}")
        with _reading(model):
            raw = _core.cem.complete_vae(engine, starts_arr, observed, mrows, opts, threads)
    else:
        if not hasattr(model, "decode"):
            raise TypeError("model: expected an AssociativeVAE (or an object with encode/decode)")
        if starts_arr is None:
            starts_arr = _encode_means(model, observed)

        def decode(z: np.ndarray) -> np.ndarray:
            return np.asarray(model.decode(z, "image"), dtype=np.float32).reshape(z.shape[0], -1)

        raw = _core.cem.complete_callback(decode, rows.shape[1], starts_arr, observed, mrows, opts)
        for i, r in enumerate(raw):
            r["start_latent"] = starts_arr[i].copy()
    motions = None
    if motion and engine is not None and raw:
        motions = model.decode(np.stack([r["best_latent"] for r in raw]), "motion")
    out = []
    for i, r in enumerate(raw):
        t = int(r["iterations_run"])
        out.append(
            CompletionResult(
                latent=r["best_latent"],
                start_latent=r["start_latent"],
                recovered=r["recovered"].reshape(shape),
                decoded=r["decoded"].reshape(shape),
                iteration_images=r["iteration_images"].reshape((t, *shape)),
                iteration_latents=r["iteration_latents"],
                cost_history=r["best_cost_history"],
                mean_cost_history=r["mean_cost_history"],
                cost=float(r["best_cost"]),
                prior_term=float(r["prior_term"]),
                data_term=float(r["data_term"]),
                start_cost=float(r["start_cost"]),
                motion=None if motions is None else motions[i],
                iterations_run=t,
                converged=bool(r["converged"]),
                evaluations=int(r["evaluations"]),
            )
        )
    return out


def complete(
    model: AssociativeVAE | Any,
    image: ArrayLike,
    mask: ArrayLike,
    *,
    start: ArrayLike | None = None,
    motion: bool = True,
    threads: int = 0,
    **settings: Unpack[CompletionSettings],
) -> CompletionResult:
    """Complete one occluded image by the cross-entropy method in latent space (eq. 8).

    Args:
        model: a trained :class:`assocvae.vae.AssociativeVAE` (the search then runs
            entirely in C++), or any object with ``encode(x, "image") -> (mean, log_var)``
            and ``decode(z, "image") -> probabilities`` (decoded through Python).
        image: (784,) or (28, 28) image in [0, 1]; hidden pixels are ignored.
        mask: same shape, 1 = visible, 0 = hidden (bool accepted); at least one visible.
        iterations, samples: the search budget (the paper: 20 x 20).
        eta: weight of the data term (> 0).
        seed: seed of the search (same seed, same result).
        elite: number of cheapest samples the proposal is refitted to (default
            samples // 4, at least 2); ignored for ``weighting="exponential"``.
        weighting: "elite" (top-k refit) or "exponential" (weights
            exp(-temperature (c - c_min)/(c_max - c_min)), PI-BB style).
        covariance: "diagonal" or "full" proposal covariance.
        smoothing: blend factor of each refit with the previous proposal (1 = replace).
        variance_floor: lower bound on the proposal variances (eigenvalues).
        initial_std: std of the first proposal around the start latent.
        distance: "euclidean" (eq. 8: norm over visible pixels), "squared", or
            "mean_squared" (squared distance divided by the number of visible pixels).
        snapshot: what ``iteration_images`` shows: "mean" (decoded proposal mean after
            each iteration) or "best" (decoded cheapest sample of each iteration).
        std_tolerance, cost_tolerance, patience: optional early stop (see :func:`minimize`).
        start: (d,) latent to start from instead of the encoder mean.
        motion: derive the motion of z* (when the model has a motion decoder).
        threads: threads that share the work (0 = all hardware threads): with an
            AssociativeVAE each decoder layer is split by columns over them, otherwise
            each batch of decodes is split by rows; the result does not depend on it.

    Returns:
        A :class:`CompletionResult`.
    """
    rows, mrows, shape = _image_rows(image, mask, single=True)
    starts = None
    if start is not None:
        starts = as_array(start, "start", dtype=np.float32, ndim=1).reshape(1, -1)
    return _complete_rows(model, rows, mrows, shape, starts, motion, threads, settings)[0]
