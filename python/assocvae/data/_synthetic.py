"""Built-in synthetic handwriting: the default data, no download needed.

Each character is a single-stroke template designed here as a chain of
circular arcs through via points (letter units, y up; digits and capitals
span y in [0, 2], lower case has x-height 1 with ascenders to 2 and
descenders to -1). Every arc becomes one sigma-lognormal component: the arc
from P to Q turning by dtheta has chord direction alpha, so theta_s = alpha
- dtheta/2, theta_e = alpha + dtheta/2 and D = |PQ| (dtheta/2) / sin(dtheta/2);
consecutive components overlap in time, which rounds the corners the way a
real pen does. Samples vary through the kinematic model itself -- per
component D, angles, span, timing (mu, sigma, t0) -- plus a per-writer style
(slant, width, tempo), all drawn from a seeded numpy Generator, so the set
is a deterministic function of the seed.

The classes are the digits 0-9 and the letters usually written in one
stroke (see ``SYNTHETIC_CLASSES``): lower case a b c d e g h l m n o p q r s
u v w y z and capitals C G J L M N O S U V W Z. Letters normally written
with a pen lift (i j t f k x, A B D E F H I K P Q R T X Y) are left out, as
in the paper's single-stroke selection.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .. import _core
from .._validate import check_float, check_int
from ._lognormal import _perturb_batch
from ._sample import Sample

__all__ = ["TEMPLATES", "SYNTHETIC_CLASSES", "template_params", "generate_synthetic"]

# (x, y) start, then (x, y, turn in degrees, CCW positive) per arc.
TEMPLATES: dict[str, list[tuple]] = {
    "0": [(0.5, 2.0), (0.0, 1.0, 90), (0.5, 0.0, 90), (1.0, 1.0, 90), (0.5, 2.0, 90)],
    "1": [(0.25, 1.55), (0.6, 2.0, 0), (0.6, 0.0, 0)],
    "2": [(0.05, 1.5), (0.5, 2.0, -60), (0.95, 1.45, -90), (0.0, 0.0, -30), (1.0, 0.0, 0)],
    "3": [
        (0.1, 1.75),
        (0.5, 2.0, -50),
        (0.9, 1.55, -100),
        (0.4, 1.05, -100),
        (0.95, 0.55, -120),
        (0.5, 0.0, -90),
        (0.05, 0.3, -60),
    ],
    "4": [(0.15, 2.0), (0.0, 0.8, 0), (1.0, 0.8, 0), (0.75, 1.6, 0), (0.75, 0.0, 0)],
    "5": [(0.9, 2.0), (0.2, 2.0, 0), (0.12, 1.15, 0), (0.85, 0.9, -80), (0.5, 0.0, -120), (0.05, 0.25, -50)],
    "6": [(0.8, 2.0), (0.1, 0.8, 60), (0.5, 0.0, 90), (0.9, 0.5, 90), (0.5, 1.0, 90), (0.1, 0.55, 90)],
    "7": [(0.0, 2.0), (1.0, 2.0, 0), (0.35, 0.0, 0)],
    "8": [
        (0.8, 1.75),
        (0.5, 2.0, 60),
        (0.15, 1.55, 90),
        (0.5, 1.05, 60),
        (0.9, 0.5, -60),
        (0.5, 0.0, -90),
        (0.1, 0.5, -90),
        (0.5, 1.05, -60),
        (0.8, 1.75, 60),
    ],
    "9": [(0.9, 1.6), (0.5, 2.0, 90), (0.1, 1.5, 90), (0.5, 1.05, 90), (0.9, 1.5, 90), (0.9, 1.9, 0), (0.8, 0.0, 0)],
    "a": [
        (0.85, 0.8),
        (0.45, 1.0, 60),
        (0.05, 0.5, 90),
        (0.45, 0.0, 90),
        (0.85, 0.45, 90),
        (0.9, 1.0, 0),
        (0.95, 0.0, 0),
    ],
    "b": [
        (0.1, 2.0),
        (0.1, 0.0, 0),
        (0.15, 0.6, 0),
        (0.55, 1.0, -90),
        (0.9, 0.5, -90),
        (0.5, 0.0, -90),
        (0.1, 0.2, -60),
    ],
    "c": [(0.9, 0.85), (0.5, 1.0, 60), (0.05, 0.5, 100), (0.5, 0.0, 100), (0.9, 0.15, 50)],
    "d": [
        (0.85, 0.8),
        (0.45, 1.0, 60),
        (0.05, 0.5, 90),
        (0.45, 0.0, 90),
        (0.85, 0.45, 90),
        (0.9, 2.0, 0),
        (0.9, 0.0, 0),
    ],
    "e": [(0.1, 0.5), (0.9, 0.55, 10), (0.5, 1.0, 110), (0.05, 0.5, 90), (0.5, 0.0, 90), (0.9, 0.15, 50)],
    "g": [
        (0.85, 0.8),
        (0.45, 1.0, 60),
        (0.05, 0.5, 90),
        (0.45, 0.0, 90),
        (0.85, 0.45, 90),
        (0.9, 1.0, 0),
        (0.85, -0.6, 0),
        (0.45, -1.0, -90),
        (0.1, -0.7, -60),
    ],
    "h": [(0.1, 2.0), (0.1, 0.0, 0), (0.15, 0.6, 0), (0.5, 1.0, -80), (0.85, 0.6, -70), (0.9, 0.0, 0)],
    "l": [(0.45, 2.0), (0.45, 0.1, 0), (0.7, 0.0, 60)],
    "m": [
        (0.05, 1.0),
        (0.05, 0.0, 0),
        (0.1, 0.7, 0),
        (0.3, 1.0, -80),
        (0.5, 0.7, -70),
        (0.5, 0.0, 0),
        (0.55, 0.7, 0),
        (0.75, 1.0, -80),
        (0.95, 0.7, -70),
        (0.95, 0.0, 0),
    ],
    "n": [(0.1, 1.0), (0.1, 0.0, 0), (0.15, 0.6, 0), (0.5, 1.0, -80), (0.85, 0.6, -70), (0.9, 0.0, 0)],
    "o": [(0.5, 1.0), (0.05, 0.5, 90), (0.5, 0.0, 90), (0.95, 0.5, 90), (0.5, 1.0, 90)],
    "p": [
        (0.1, 1.0),
        (0.1, -1.0, 0),
        (0.12, 0.6, 0),
        (0.5, 1.0, -90),
        (0.9, 0.5, -90),
        (0.5, 0.0, -90),
        (0.1, 0.2, -60),
    ],
    "q": [
        (0.85, 0.8),
        (0.45, 1.0, 60),
        (0.05, 0.5, 90),
        (0.45, 0.0, 90),
        (0.85, 0.45, 90),
        (0.9, 1.0, 0),
        (0.9, -1.0, 0),
        (1.1, -0.8, 60),
    ],
    "r": [(0.1, 1.0), (0.1, 0.0, 0), (0.15, 0.6, 0), (0.5, 1.0, -70), (0.85, 0.9, -30)],
    "s": [
        (0.85, 0.9),
        (0.45, 1.0, 50),
        (0.1, 0.75, 100),
        (0.5, 0.5, 60),
        (0.9, 0.25, -100),
        (0.5, 0.0, -100),
        (0.1, 0.1, -40),
    ],
    "u": [(0.1, 1.0), (0.1, 0.35, 0), (0.5, 0.0, 90), (0.9, 0.35, 90), (0.9, 1.0, 0), (0.95, 0.0, 0)],
    "v": [(0.0, 1.0), (0.5, 0.0, 0), (1.0, 1.0, 0)],
    "w": [(0.0, 1.0), (0.25, 0.0, 0), (0.5, 0.8, 0), (0.75, 0.0, 0), (1.0, 1.0, 0)],
    "y": [
        (0.1, 1.0),
        (0.1, 0.35, 0),
        (0.5, 0.0, 90),
        (0.9, 0.35, 90),
        (0.9, 1.0, 0),
        (0.85, -0.6, 0),
        (0.45, -1.0, -90),
        (0.1, -0.7, -60),
    ],
    "z": [(0.05, 1.0), (0.95, 1.0, 0), (0.05, 0.0, 0), (0.95, 0.0, 0)],
    "C": [(1.0, 1.75), (0.55, 2.0, 60), (0.0, 1.0, 100), (0.55, 0.0, 100), (1.0, 0.25, 60)],
    "G": [
        (1.0, 1.75),
        (0.55, 2.0, 60),
        (0.0, 1.0, 100),
        (0.55, 0.0, 100),
        (1.0, 0.4, 60),
        (1.0, 0.9, 0),
        (0.6, 0.9, 0),
    ],
    "J": [(0.7, 2.0), (0.7, 0.4, 0), (0.35, 0.0, -90), (0.0, 0.35, -60)],
    "L": [(0.1, 2.0), (0.1, 0.0, 0), (0.9, 0.0, 0)],
    "M": [(0.0, 0.0), (0.05, 2.0, 0), (0.5, 0.6, 0), (0.95, 2.0, 0), (1.0, 0.0, 0)],
    "N": [(0.0, 0.0), (0.0, 2.0, 0), (1.0, 0.0, 0), (1.0, 2.0, 0)],
    "O": [(0.5, 2.0), (0.0, 1.0, 90), (0.5, 0.0, 90), (1.0, 1.0, 90), (0.5, 2.0, 90)],
    "S": [
        (0.95, 1.8),
        (0.5, 2.0, 50),
        (0.05, 1.55, 100),
        (0.5, 1.0, 60),
        (0.95, 0.45, -100),
        (0.5, 0.0, -100),
        (0.05, 0.2, -40),
    ],
    "U": [(0.0, 2.0), (0.0, 0.6, 0), (0.5, 0.0, 90), (1.0, 0.6, 90), (1.0, 2.0, 0)],
    "V": [(0.0, 2.0), (0.5, 0.0, 0), (1.0, 2.0, 0)],
    "W": [(0.0, 2.0), (0.25, 0.0, 0), (0.5, 1.5, 0), (0.75, 0.0, 0), (1.0, 2.0, 0)],
    "Z": [(0.0, 2.0), (1.0, 2.0, 0), (0.0, 0.0, 0), (1.0, 0.0, 0)],
}

SYNTHETIC_CLASSES = tuple(sorted(TEMPLATES))

_BASE_SIGMA = 0.25
_OVERLAP = 0.55  # fraction of a component's duration before the next one starts


def template_params(label: str, *, tempo: float = 1.0) -> np.ndarray:
    """Sigma-lognormal components ``(K, 6)`` of the template for ``label``."""
    if label not in TEMPLATES:
        raise ValueError(f"label: no synthetic template for {label!r} (have {''.join(SYNTHETIC_CLASSES)})")
    tempo = check_float(tempo, "tempo", min_value=0.0, strict_min=True)
    pts = TEMPLATES[label]
    rows = []
    t_centre = 0.0
    prev_dur = None
    for (x0, y0, *_), (x1, y1, turn) in zip(pts[:-1], pts[1:]):
        dth = np.deg2rad(turn)
        chord = float(np.hypot(x1 - x0, y1 - y0))
        alpha = float(np.arctan2(y1 - y0, x1 - x0))
        D = chord if abs(dth) < 1e-9 else chord * (dth / 2) / np.sin(dth / 2)
        dur = (0.12 + 0.08 * D) / tempo  # median time e^mu of the impulse, seconds
        if prev_dur is not None:
            t_centre += _OVERLAP * (prev_dur + dur)
        mu = np.log(dur)
        rows.append([D, t_centre - dur, mu, _BASE_SIGMA, alpha - dth / 2, alpha + dth / 2])
        prev_dur = dur
    return np.array(rows, dtype=np.float64)


def generate_synthetic(
    per_class: int = 100,
    *,
    classes: Iterable[str] | None = None,
    seed: int = 0,
    n_writers: int = 20,
    variation: float = 0.5,
    n_times: int = 200,
    threads: int = 0,
) -> list[Sample]:
    """Synthetic single-stroke characters, ``per_class`` of each class.

    ``classes`` defaults to :data:`SYNTHETIC_CLASSES`. Sample ``j`` of a class
    is written by synthetic writer ``j % n_writers`` (``"syn-07"``), whose
    style (slant, width, tempo) is drawn once from the seed. Per sample the
    components are perturbed like the augmentation of real strokes
    (:func:`assocvae.data.perturb`) with the ranges scaled by ``variation``,
    and the timing jittered (mu +-0.1, sigma +-10 %, t0 +-10 ms). Strokes are
    ``(n_times, 2)`` pen positions in time order (y up, not normalised).
    """
    per_class = check_int(per_class, "per_class", min_value=1, max_value=10_000_000)
    seed = check_int(seed, "seed", min_value=0)
    n_writers = check_int(n_writers, "n_writers", min_value=1, max_value=1_000_000)
    variation = check_float(variation, "variation", min_value=0.0, max_value=3.0)
    n_times = check_int(n_times, "n_times", min_value=2, max_value=100_000)
    threads = check_int(threads, "threads", min_value=0)
    classes = SYNTHETIC_CLASSES if classes is None else tuple(classes)
    for c in classes:
        if c not in TEMPLATES:
            raise ValueError(f"classes: no synthetic template for {c!r}")
    rng = np.random.default_rng(seed)
    slant = rng.normal(0.0, 0.12, n_writers)
    width = np.exp(rng.normal(0.0, 0.08, n_writers))
    tempo = np.exp(rng.normal(0.0, 0.15, n_writers))
    writer_of = np.arange(per_class) % n_writers
    chunks: list[np.ndarray] = []
    meta: list[tuple[str, int]] = []
    for c in classes:
        base = np.stack([template_params(c, tempo=float(tempo[w])) for w in range(n_writers)])  # (W, K, 6)
        p = _perturb_batch(base[writer_of], rng, 0.2 * variation, np.pi / 9 * variation, 0.1 * variation)
        shape = p.shape[:-1]
        p[..., 2] += np.clip(rng.normal(0, 0.1 / 3, shape), -0.1, 0.1)
        p[..., 3] *= 1.0 + np.clip(rng.normal(0, 0.1 / 3, shape), -0.1, 0.1)
        p[..., 1] += np.clip(rng.normal(0, 0.01 / 3, shape), -0.01, 0.01)
        chunks.append(p)
        meta.extend((c, int(w)) for w in writer_of)
    flat = np.concatenate([p.reshape(-1, 6) for p in chunks])
    counts = np.concatenate([np.full(len(p), p.shape[1]) for p in chunks])
    off = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=off[1:])
    pos = _core.data.sl_synthesize(flat, off, n_times, threads)
    # writer style: slant (shear) and width
    wr = np.array([w for _, w in meta])
    pos[:, :, 0] = width[wr][:, None] * (pos[:, :, 0] + slant[wr][:, None] * pos[:, :, 1])
    return [
        Sample(
            label=c,
            writer=f"syn-{w:02d}",
            strokes=(xy,),
            source="synthetic",
            rate=float("nan"),
            origin=f"synthetic seed {seed}",
            extra={"params": flat[off[i] : off[i + 1]]},
        )
        for i, ((c, w), xy) in enumerate(zip(meta, pos))
    ]
