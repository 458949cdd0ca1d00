"""Sigma-lognormal model: synthesis, extraction, perturbation, augmentation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from assocvae import data

PARAMS = np.array(
    [
        [1.2, 0.00, -1.6, 0.25, 0.3, 1.5],
        [1.0, 0.15, -1.7, 0.30, 2.0, 3.0],
        [0.8, 0.32, -1.5, 0.22, -1.0, -0.2],
    ]
)


def test_velocity_is_derivative_of_position():
    n = 2000
    pos = data.synthesize(PARAMS, n)
    t0 = min(p[1] + np.exp(p[2] - 3 * p[3]) for p in PARAMS)
    t1 = max(p[1] + np.exp(p[2] + 3 * p[3]) for p in PARAMS)
    t = np.linspace(t0, t1, n)
    v = data.lognormal_velocity(PARAMS, t)
    dv = np.gradient(pos, t, axis=0)
    assert np.abs(dv[5:-5] - v[5:-5]).max() < 1e-3 * np.abs(v).max()


def test_single_component_is_an_arc():
    p = np.array([[2.0, 0.0, -1.5, 0.3, 0.0, np.pi / 2]])
    pos = data.synthesize(p, 500)
    end = pos[-1] - pos[0]
    # arc of length 2 turning 90 degrees (radius 4/pi), sampled over +-3 sigma: Lambda in [Phi(-3), Phi(3)]
    r = 2.0 / (np.pi / 2)
    lam0, lam1 = 0.5 * (1 + math.erf(-3 / math.sqrt(2))), 0.5 * (1 + math.erf(3 / math.sqrt(2)))
    f0, f1 = lam0 * np.pi / 2, lam1 * np.pi / 2
    np.testing.assert_allclose(end, [r * (np.sin(f1) - np.sin(f0)), r * (np.cos(f0) - np.cos(f1))], rtol=1e-9)
    length = np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()
    assert abs(length - 2.0 * 0.9973) < 0.01  # +-3 sigma span holds 99.73 % of D


def _sampled(params, rate=200.0):
    t0 = min(p[1] + np.exp(p[2] - 3 * p[3]) for p in params)
    t1 = max(p[1] + np.exp(p[2] + 3 * p[3]) for p in params)
    m = int((t1 - t0) * rate) + 1
    return data.synthesize(params, m), rate


def test_extraction_recovers_synthetic_strokes():
    pos, rate = _sampled(PARAMS)
    fits, snr = data.extract([pos], rate, smooth=0.0)
    assert snr[0] > 30
    rec = data.synthesize(fits[0], 400)
    a = data.resample(pos, 100)
    b = data.resample(rec, 100)
    assert np.abs(a - b).max() < 0.05


def test_extraction_deterministic_and_validated():
    pos, rate = _sampled(PARAMS)
    a = data.extract([pos, pos * 2], rate, threads=1)
    b = data.extract([pos, pos * 2], rate, threads=2)
    np.testing.assert_array_equal(a[1], b[1])
    with pytest.raises(ValueError, match="at least 4"):
        data.extract([pos[:3]], rate)
    with pytest.raises(ValueError, match="rates"):
        data.extract([pos], -1.0)
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        data.synthesize(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="sigma"):
        data.synthesize(np.array([[1.0, 0, -1, 0.0, 0, 0]]))


def test_perturbation_ranges():
    rng = np.random.default_rng(0)
    base = np.repeat(PARAMS, 400, axis=0)
    p = data.perturb(base, rng)
    d = p[:, 0] / base[:, 0] - 1
    span = (p[:, 5] - p[:, 4]) / (base[:, 5] - base[:, 4]) - 1
    shift = 0.5 * (p[:, 4] + p[:, 5]) - 0.5 * (base[:, 4] + base[:, 5])
    assert np.abs(d).max() <= data.D_RANGE + 1e-12 and np.abs(d).max() > 0.15
    assert np.abs(span).max() <= data.SPAN_RANGE + 1e-12
    assert np.abs(shift).max() <= data.ANGLE_RANGE + 1e-12
    # 3 sigma at the range: the standard deviation is about range / 3
    assert abs(d.std() - data.D_RANGE / 3) < 0.01
    assert abs(shift.std() - data.ANGLE_RANGE / 3) < 0.02
    np.testing.assert_array_equal(p[:, 1:4], base[:, 1:4])  # timing untouched


def _real_like(label, k, seed):
    rng = np.random.default_rng(seed)
    out = []
    for j in range(k):
        p = data.perturb(data.template_params(label), rng, d_range=0.1)
        pos, rate = _sampled(p, 100.0)
        out.append(data.Sample(label, f"w{j % 3}", (pos * 100,), "test", rate=rate, origin=f"{label}{j}"))
    return out


def test_augment_balances_classes():
    samples = _real_like("2", 3, 0) + _real_like("o", 7, 1)
    out = data.augment(samples, 5, seed=0, progress=False)
    labels = [s.label for s in out]
    assert labels.count("2") == 5 and labels.count("o") == 5
    aug = [s for s in out if s.extra.get("augmented")]
    assert len(aug) == 2  # 3 originals of "2" + 2 new; "o" keeps 5 of its 7
    assert all(s.writer == samples[s.extra["parent"]].writer for s in aug)
    again = data.augment(samples, 5, seed=0, progress=False)
    assert all(np.array_equal(a.strokes[0], b.strokes[0]) for a, b in zip(out, again))
    only_new = data.augment(samples, 4, seed=0, include_originals=False, progress=False)
    assert len(only_new) == 8 and all(s.extra["augmented"] for s in only_new)
    # augmented strokes stay close to their parents' shape
    for s in aug:
        a = data.resample(s.strokes[0], 100)
        b = data.resample(samples[s.extra["parent"]].strokes[0], 100)
        assert np.abs(a - b).mean() < 0.5


def test_augment_refuses_bad_samples():
    s = _real_like("2", 1, 0)[0]
    with pytest.raises(ValueError, match="sampling rate"):
        data.augment([data.Sample("2", "w", s.strokes, "x")], 2, progress=False)
    with pytest.raises(ValueError, match="single-stroke"):
        data.augment([data.Sample("2", "w", s.strokes * 2, "x", rate=100.0)], 2, progress=False)


def test_extraction_snr_on_real_strokes(unipen_root):
    s = data.single_stroke(data.load_unipen(unipen_root, ("1a",)))
    sub = [x for x in s[::60] if len(x.strokes[0]) >= 4][:150]
    _, snr = data.extract([x.strokes[0] for x in sub], [x.rate for x in sub])
    assert np.median(snr) >= 15.0
    assert np.percentile(snr, 10) >= 10.0


def test_synthesis_window():
    full = data.synthesize(PARAMS, 300)
    t0 = min(p[1] + np.exp(p[2] - 3 * p[3]) for p in PARAMS)
    t1 = max(p[1] + np.exp(p[2] + 3 * p[3]) for p in PARAMS)
    same = data.synthesize([PARAMS], 300, windows=[[t0, t1]])[0]
    np.testing.assert_allclose(same, full, atol=1e-12)
    part = data.synthesize([PARAMS], 300, windows=[[0.1, 0.3]])[0]
    dt = 0.2 / 299
    v = data.lognormal_velocity(PARAMS, np.array([0.1 + dt]))
    np.testing.assert_allclose((part[2] - part[0]) / (2 * dt), v[0], rtol=1e-3)
    with pytest.raises(ValueError, match="t_end > t_begin"):
        data.synthesize([PARAMS], 10, windows=[[0.3, 0.1]])
    with pytest.raises(ValueError, match="windows"):
        data.synthesize([PARAMS, PARAMS], 10, windows=[[0.0, 1.0]])
