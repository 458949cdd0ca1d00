"""Sigma-lognormal strokes: synthesis, extraction, perturbation, augmentation.

A stroke's velocity is a sum of lognormal impulses (Plamondon's kinematic
theory); a component is the row ``(D, t0, mu, sigma, theta_s, theta_e)``
(see ``cpp/data/sigma_lognormal.hpp`` for the equations). Synthesis is the
closed-form pen position of the model; extraction fits the model to a real
stroke's velocity (peak detection, one initial lognormal per speed peak,
Levenberg-Marquardt refinement of all parameters, components added while
the fit is below the target SNR).

Augmentation follows the paper's setup (docs/design.md §4): each
component of a fitted stroke is perturbed with truncated normal noise whose
3-sigma bound is the stated range -- ``D`` by +-20 %, both angles shifted
together by +-pi/9 and the angle span ``theta_e - theta_s`` scaled by +-10 %
-- and the perturbed model is synthesised again over the time interval the
parent stroke was observed in (the fit is unconstrained outside it).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validate import as_array, check_float, check_int
from ._sample import Sample

__all__ = [
    "synthesize",
    "extract",
    "perturb",
    "augment",
    "stroke_velocity",
    "lognormal_velocity",
    "D_RANGE",
    "ANGLE_RANGE",
    "SPAN_RANGE",
]

D_RANGE = 0.20
ANGLE_RANGE = np.pi / 9
SPAN_RANGE = 0.10


def _check_params(params: ArrayLike, name: str = "params") -> np.ndarray:
    p = as_array(params, name, shape=(None, 6))
    if np.any(p[:, 3] <= 0) or np.any(p[:, 3] > 10):
        raise ValueError(f"{name}: sigma (column 3) must be in (0, 10]")
    return p


def _offsets(counts: Sequence[int], name: str) -> np.ndarray:
    off = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=off[1:])
    return off


def synthesize(
    params_list: Sequence, n_times: int = 200, *, windows: ArrayLike | None = None, threads: int = 0
) -> np.ndarray:
    """Pen positions ``(N, n_times, 2)`` of sigma-lognormal strokes.

    ``params_list`` is a sequence of ``(K_i, 6)`` component arrays (or one
    ``(K, 6)`` array, giving ``(n_times, 2)``). Positions are displacements
    from the pen's rest position, taken at equal times over each stroke's
    span ``[min t0 + e^(mu - 3 sigma), max t0 + e^(mu + 3 sigma)]``, or over
    ``windows`` ``(N, 2)`` of ``(t_begin, t_end)`` in seconds.
    """
    n_times = check_int(n_times, "n_times", min_value=2, max_value=1_000_000)
    threads = check_int(threads, "threads", min_value=0)
    single = isinstance(params_list, np.ndarray) and params_list.ndim == 2
    seq = [params_list] if single else list(params_list)
    if not seq:
        return np.zeros((0, n_times, 2))
    arrs = [_check_params(p, f"params_list[{i}]") for i, p in enumerate(seq)]
    if windows is not None:
        windows = as_array(windows, "windows", shape=(len(seq), 2) if not single else (2,))
        windows = windows.reshape(len(seq), 2)
        if np.any(windows[:, 1] <= windows[:, 0]):
            raise ValueError("windows: each (t_begin, t_end) needs t_end > t_begin")
    out = _core.data.sl_synthesize(
        np.concatenate(arrs), _offsets([len(a) for a in arrs], "params"), n_times, threads, windows
    )
    return out[0] if single else out


def lognormal_velocity(params: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Velocity ``(T, 2)`` of one stroke ``params (K, 6)`` at times ``t (T,)``."""
    return _core.data.sl_velocity(_check_params(params), as_array(t, "t", ndim=1))


def stroke_velocity(points: ArrayLike, rate: float, smooth: float = 1.0) -> np.ndarray:
    """Velocity ``(m, 2)`` of a stroke sampled at ``rate`` Hz (Gaussian-smoothed differences)."""
    p = as_array(points, "points", shape=(None, 2))
    rate = check_float(rate, "rate", min_value=0.0, strict_min=True)
    smooth = check_float(smooth, "smooth", min_value=0.0)
    return _core.data.stroke_velocity(p, rate, smooth)


def _scaled(points: np.ndarray) -> np.ndarray:
    c = points - points.mean(axis=0)
    r = np.abs(c).max()
    return c * (1.5 / r) if r > 0 else c


def extract(
    strokes: Sequence,
    rates: float | ArrayLike,
    *,
    target_snr_db: float = 20.0,
    max_components: int = 16,
    max_iterations: int = 60,
    smooth: float = 1.0,
    threads: int = 0,
) -> tuple[list, np.ndarray]:
    """Fit sigma-lognormal components to strokes sampled in time.

    ``strokes``: sequence of ``(m_i, 2)`` arrays (m_i >= 4), ``rates``: their
    sampling rates in Hz (scalar or ``(N,)``). Each stroke is centred and
    scaled into [-1.5, 1.5] first (the fit is scale-free). Returns
    ``(params, snr_db)``: a list of ``(K_i, 6)`` arrays and the velocity
    reconstruction SNR in dB, ``10 log10(sum |v|^2 / sum |v - v_model|^2)``.
    """
    seq = [as_array(s, f"strokes[{i}]", shape=(None, 2)) for i, s in enumerate(strokes)]
    for i, s in enumerate(seq):
        if len(s) < 4:
            raise ValueError(f"strokes[{i}]: needs at least 4 points, got {len(s)}")
    rates = np.broadcast_to(as_array(rates, "rates", ndim=(0, 1)), (len(seq),)).astype(np.float64)
    if np.any(rates <= 0):
        raise ValueError("rates: must be positive (samples without a sampling rate cannot be fitted)")
    if np.any(rates > 1e7):
        raise ValueError(f"rates: must be <= 1e7 Hz, got {rates.max()}")
    target_snr_db = check_float(target_snr_db, "target_snr_db")
    max_components = check_int(max_components, "max_components", min_value=1, max_value=64)
    max_iterations = check_int(max_iterations, "max_iterations", min_value=1)
    smooth = check_float(smooth, "smooth", min_value=0.0)
    threads = check_int(threads, "threads", min_value=0)
    if not seq:
        return [], np.zeros(0)
    xy = np.concatenate([_scaled(s) for s in seq])
    params, off, snr = _core.data.sl_extract(
        xy,
        _offsets([len(s) for s in seq], "strokes"),
        np.ascontiguousarray(rates),
        target_snr_db,
        max_components,
        max_iterations,
        smooth,
        threads,
    )
    return [params[off[i] : off[i + 1]] for i in range(len(seq))], snr


def _truncnorm(rng: np.random.Generator, bound: float, size: int | tuple[int, ...]) -> np.ndarray:
    """Normal noise with 3 sigma = bound, clipped to [-bound, bound]."""
    return np.clip(rng.normal(0.0, bound / 3.0, size), -bound, bound)


def perturb(
    params: ArrayLike,
    rng: np.random.Generator,
    *,
    d_range: float = D_RANGE,
    angle_range: float = ANGLE_RANGE,
    span_range: float = SPAN_RANGE,
) -> np.ndarray:
    """One perturbed copy of ``params (K, 6)`` (see the module docstring).

    Per component: ``D *= 1 + e_D``, the span ``theta_e - theta_s`` is scaled
    by ``1 + e_S`` about its mid-angle and both angles shifted by ``e_A``;
    each ``e`` is normal with 3 sigma at its range and clipped to it.
    """
    p = _check_params(params)
    d_range = check_float(d_range, "d_range", min_value=0.0)
    angle_range = check_float(angle_range, "angle_range", min_value=0.0)
    span_range = check_float(span_range, "span_range", min_value=0.0)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return _perturb_batch(p[None], rng, d_range, angle_range, span_range)[0]


def _perturb_batch(
    p: np.ndarray, rng: np.random.Generator, d_range: float, angle_range: float, span_range: float
) -> np.ndarray:
    """Vectorised :func:`perturb` of ``(..., K, 6)`` parameters (a new array)."""
    p = p.copy()
    shape = p.shape[:-1]
    p[..., 0] *= 1.0 + _truncnorm(rng, d_range, shape)
    mid = 0.5 * (p[..., 4] + p[..., 5])
    half = 0.5 * (p[..., 5] - p[..., 4]) * (1.0 + _truncnorm(rng, span_range, shape))
    shift = _truncnorm(rng, angle_range, shape)
    p[..., 4] = mid - half + shift
    p[..., 5] = mid + half + shift
    return p


def augment(
    samples: Sequence[Sample],
    per_class: int,
    *,
    seed: int = 0,
    include_originals: bool = True,
    n_times: int = 200,
    target_snr_db: float = 20.0,
    min_snr_db: float = 10.0,
    d_range: float = D_RANGE,
    angle_range: float = ANGLE_RANGE,
    span_range: float = SPAN_RANGE,
    threads: int = 0,
    progress: bool = True,
) -> list[Sample]:
    """Balance single-stroke samples to exactly ``per_class`` per label.

    Every stroke is fitted with :func:`extract`; a class keeps up to
    ``per_class`` of its originals (a seeded random subset, if
    ``include_originals``) and is filled up with perturbed re-syntheses of
    its strokes (parents drawn uniformly among the fits with SNR >=
    ``min_snr_db``, all fits if none reach it). Augmented samples keep their
    parent's label and writer (so writer-independent splits stay clean) and
    carry ``extra = {"augmented": True, "parent": index, "params": ...}``.
    """
    per_class = check_int(per_class, "per_class", min_value=1, max_value=10_000_000)
    seed = check_int(seed, "seed", min_value=0)
    for name, v in (("d_range", d_range), ("angle_range", angle_range), ("span_range", span_range)):
        check_float(v, name, min_value=0.0)
    samples = list(samples)
    for i, s in enumerate(samples):
        if not isinstance(s, Sample):
            raise TypeError(f"samples[{i}]: expected a Sample, got {type(s).__name__}")
        if len(s.strokes) != 1:
            raise ValueError(f"samples[{i}]: augmentation needs single-stroke samples ({s.origin})")
        if not np.isfinite(s.rate) or s.rate <= 0:
            raise ValueError(f"samples[{i}]: no sampling rate, cannot fit lognormals ({s.origin})")
    usable = [i for i, s in enumerate(samples) if len(s.strokes[0]) >= 4]
    from tqdm.auto import tqdm

    params: dict[int, np.ndarray] = {}
    snr: dict[int, float] = {}
    chunk = 2000
    with tqdm(total=len(usable), desc="fit lognormals", unit="stroke", disable=not progress) as bar:
        for b in range(0, len(usable), chunk):
            idx = usable[b : b + chunk]
            ps, ss = extract(
                [samples[i].strokes[0] for i in idx],
                [samples[i].rate for i in idx],
                target_snr_db=target_snr_db,
                threads=threads,
            )
            for i, p, s in zip(idx, ps, ss):
                params[i] = p
                snr[i] = float(s)
            bar.update(len(idx))
    by_class: dict[str, list[int]] = defaultdict(list)
    for i in usable:
        by_class[samples[i].label].append(i)
    rng = np.random.default_rng(seed)
    out: list[Sample] = []
    plans = []  # (parent, perturbed params)
    for label in sorted(by_class):
        members = by_class[label]
        kept = []
        if include_originals:
            kept = list(rng.permutation(members)[: min(per_class, len(members))])
            out.extend(samples[i] for i in kept)
        good = [i for i in members if snr[i] >= min_snr_db] or members
        for parent in rng.choice(good, size=per_class - len(kept), replace=True):
            plans.append(
                (
                    int(parent),
                    perturb(params[int(parent)], rng, d_range=d_range, angle_range=angle_range, span_range=span_range),
                )
            )
    if plans:
        # re-synthesise over the parent's observed interval: the fit is only constrained there
        win = np.array([[0.0, (len(samples[i].strokes[0]) - 1) / samples[i].rate] for i, _ in plans])
        pos = synthesize([p for _, p in plans], n_times, windows=win, threads=threads)
        for (parent, p), xy in zip(plans, pos):
            src = samples[parent]
            out.append(
                Sample(
                    label=src.label,
                    writer=src.writer,
                    strokes=(xy,),
                    source=src.source,
                    split=src.split,
                    rate=float("nan"),
                    origin=f"augmented from {src.origin}",
                    extra={"augmented": True, "parent": parent, "params": p},
                )
            )
    order = sorted(range(len(out)), key=lambda j: out[j].label)  # stable: originals first per class
    return [out[j] for j in order]
