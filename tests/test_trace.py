"""Ink tracing (assocvae.inference): the pen-path fit on known answers, the fallbacks, the default inference."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import data, experiments
from assocvae.inference import follow_ink, trace, trace_without_model
from assocvae.inference.follow import RULE_MARGIN


def _letters():
    """Three strokes in letter coordinates (y up), normalised as training strokes: an 'o', an 'l', a 'z'."""
    t = np.linspace(0, 2 * np.pi, 100)
    o = np.stack([np.cos(t), 1.3 * np.sin(t)], 1)
    s = np.linspace(0, 1, 100)
    line = np.stack([0.1 * s, 3 * s], 1)
    zz = np.concatenate(
        [
            np.stack([np.linspace(0, 2, 34), np.full(34, 2.0)], 1),
            np.stack([np.linspace(2, 0, 33), np.linspace(2, 0, 33)], 1),
            np.stack([np.linspace(0, 2, 33), np.zeros(33)], 1),
        ]
    )
    return np.stack([trace.letter_path(p[None] * [1, -1])[0] for p in (o, line, zz)])


def test_pixel_path_lies_on_the_rendered_ink():
    uv = _letters()
    img = data.render(uv).reshape(-1, 28, 28)
    px = trace.pixel_path(uv)
    cols = np.clip(px[..., 0].astype(int), 0, 27)
    rows = np.clip(px[..., 1].astype(int), 0, 27)
    on = img[np.arange(len(uv))[:, None], rows, cols]
    assert (on > 0.2).mean() > 0.95
    # the renderer's box: the path spans the 28 pixels on its longer side, less the pen
    span = px.max(axis=1) - px.min(axis=1)
    assert np.all(span.max(axis=1) > 26.5) and np.all(span.max(axis=1) < 28)


def test_letter_path_inverts_pixel_path_up_to_the_normalisation():
    uv = _letters()
    back = trace.letter_path(trace.pixel_path(uv))
    np.testing.assert_allclose(back, uv, atol=1e-3)  # resampling a resampled polygon moves it a little


def test_fit_path_moves_a_displaced_start_back_onto_the_ink():
    uv = _letters()
    x = data.render(uv)
    truth = trace.pixel_path(uv)
    # start 1.5 pixels off and 10 % too small
    c = truth.mean(axis=1, keepdims=True)
    start = c + 0.9 * (truth - c) + [1.5, -1.0]
    before = experiments.shape_error_mm(start, truth)  # in pixels here
    fitted = trace.fit_path(x, start)
    after = experiments.shape_error_mm(fitted, truth)
    assert np.all(before > 1.0)
    assert np.all(after < 0.35), after
    # the start and direction come from the start path, not the ink
    assert np.all(np.linalg.norm(fitted[:, 0] - truth[:, 0], axis=1) < 1.5)
    assert np.all(trace.path_ink_cost(fitted, x) < trace.path_ink_cost(start, x))


def test_the_engine_loop_matches_the_numpy_reference():
    from trace_reference import fit_path_reference

    uv = _letters()
    x = data.render(uv)
    truth = trace.pixel_path(uv)
    rng = np.random.default_rng(0)
    c = truth.mean(axis=1, keepdims=True)
    start = c + 0.8 * (truth - c)[:, ::-1] + rng.normal(0, 0.5, truth.shape)  # reversed, noisy, small
    for kw in ({}, {"iterations": 5, "radius": 1.5, "smooth": 2.0, "prior": 0.3, "coverage": 0.2, "points": 60}):
        got = trace.fit_path(x, start, threads=2, **kw)
        np.testing.assert_allclose(got, fit_path_reference(x, start, **kw), atol=1e-3)
    m = np.ones_like(x)
    m[:, 392:] = 0.0
    got = trace.fit_path(x, start, masks=m, threads=1)
    np.testing.assert_allclose(got, fit_path_reference(x, start, masks=m), atol=1e-3)
    from trace_reference import path_ink_cost_reference

    np.testing.assert_allclose(trace.path_ink_cost(start, x), path_ink_cost_reference(start, x), rtol=1e-9)
    np.testing.assert_allclose(
        trace.path_ink_cost(start, x, masks=m), path_ink_cost_reference(start, x, masks=m), rtol=1e-9
    )
    # the threads split the letters, not the work on one: the same bits
    np.testing.assert_array_equal(trace.fit_path(x, start, threads=1), trace.fit_path(x, start, threads=2))


def test_fit_path_on_its_own_answer_stays_and_zero_iterations_is_the_start():
    uv = _letters()
    x = data.render(uv)
    truth = trace.pixel_path(uv)
    assert experiments.shape_error_mm(trace.fit_path(x, truth), truth).max() < 0.3
    np.testing.assert_allclose(trace.fit_path(x, truth, iterations=0), trace.resample_path(truth, 100))


def test_rule_path_starts_at_an_end_and_covers_the_ink():
    uv = _letters()
    x = data.render(uv)
    truth = trace.pixel_path(uv)
    start = trace.rule_path(x)
    fitted = trace.fit_path(x, start)
    # the 'l' and the 'z' have ends; the rule starts at one of them
    for i in (1, 2):
        ends = truth[i, [0, -1]]
        assert np.linalg.norm(ends - start[i, 0], axis=1).min() < 2.0
    assert experiments.shape_error_mm(fitted, truth).max() < 0.6


def test_masks_keep_the_start_where_the_ink_is_hidden():
    uv = _letters()[:1]
    x = data.render(uv)
    truth = trace.pixel_path(uv)
    start = truth + [0.0, 2.0]
    m = np.ones((1, 28, 28), np.float32)
    m[0, :, :14] = 0.0  # the left half hidden
    fitted = trace.fit_path(x, start, masks=m)
    left = start[0, :, 0] < 12
    right = start[0, :, 0] > 16
    # hidden: near where the start put it (2 pixels below the ink); visible: on the ink
    assert np.abs(fitted[0, :, 1][left].mean() - start[0, :, 1][left].mean()) < 1.0
    vis = experiments.shape_error_mm(fitted[:, right[: fitted.shape[1]]], truth[:, truth[0, :, 0] > 16])
    assert vis[0] < 0.7


def test_fit_path_bad_input():
    x = np.zeros((2, 784), np.float32)
    with pytest.raises(ValueError, match="start"):
        trace.fit_path(x, np.zeros((3, 100, 2)))
    with pytest.raises(ValueError, match="28x28"):
        trace.fit_path(np.zeros((2, 700)), np.zeros((2, 100, 2)))
    with pytest.raises(ValueError, match="images"):
        trace.fit_path(np.full((2, 784), np.nan), np.zeros((2, 100, 2)))
    with pytest.raises(ValueError, match="iterations"):
        trace.fit_path(x, np.zeros((2, 100, 2)), iterations=-1)
    with pytest.raises(ValueError, match="masks"):
        trace.fit_path(x, np.zeros((2, 100, 2)), masks=np.ones((1, 784)))


def test_dtw_known_answers():
    t = np.linspace(0, 1, 100)
    line = np.stack([30 * t, np.zeros(100)], 1)[None]
    assert experiments.dtw_mm(line, line)[0] == pytest.approx(0.0, abs=1e-9)
    # the order matters: reversed, the mean distance along the best alignment is large; chamfer is blind
    rev = line[:, ::-1]
    assert experiments.shape_error_mm(rev, line)[0] < 0.5
    assert experiments.dtw_mm(rev, line)[0] > 7.0
    # a parallel copy 2 mm away: 2 mm; a copy sampled unevenly is resampled by arc length first
    assert experiments.dtw_mm(line + [0.0, 2.0], line)[0] == pytest.approx(2.0, abs=1e-6)
    uneven = np.stack([30 * t**2, np.zeros(100)], 1)[None]
    assert experiments.dtw_mm(uneven, line)[0] < 0.05
    with pytest.raises(ValueError, match="same number"):
        experiments.dtw_mm(line, np.concatenate([line, line]))


@pytest.fixture(scope="module")
def skill(quick_report):
    from assocvae.motions_gen import MotionPairs
    from assocvae.pipeline import load_skill

    vae, features, arm = load_skill(quick_report / "models" / "vae.npz")
    pairs = MotionPairs.load(quick_report / "pairs.npz")
    return vae, features, arm, pairs


def test_follow_ink_writes_the_ink_better_than_its_prior(skill):
    vae, features, arm, pairs = skill
    x = pairs.images[:16]
    prior = vae.image_to_motion(x)
    res = follow_ink(x, prior, features, arm, threads=1)
    assert res.motions.shape == prior.shape and np.all(res.fallback == 0)
    assert np.all(res.cost <= res.start_cost + 0.05)
    assert res.cost.mean() < 0.6 * res.start_cost.mean()
    truth = pairs.path[:16]
    eq6 = experiments.motion_paths(prior, features, arm)
    ours = experiments.motion_paths(res.motions, features, arm)
    assert experiments.shape_error_mm(ours, truth).mean() < 0.6 * experiments.shape_error_mm(eq6, truth).mean()
    # the arm writes it: tracking within a millimetre
    assert np.nanmax(res.tracking_mm) < 1.5 and np.nanmean(res.tracking_mm) < 1.0
    # no model: the same tracer from the rule's start path
    bare = trace_without_model(x, features, arm, threads=1)
    assert experiments.shape_error_mm(experiments.motion_paths(bare.motions, features, arm), truth).mean() < 4.0


def test_follow_ink_takes_the_rule_start_where_the_prior_is_caught(skill):
    """Where the prior's fit stays caught (the quick model is weak; a prior of the neighbouring image is
    worse), the fit from the rule-based start replaces it when it explains the ink better by the margin,
    and runs the prior's way; masks and rule_margin=None turn the second start off."""
    vae, features, arm, pairs = skill
    x = pairs.images[:32]
    prior = vae.image_to_motion(x)
    for p in (prior, np.roll(prior, 1, axis=0)):
        kept = follow_ink(x, p, features, arm, rule_margin=None, threads=1)
        res = follow_ink(x, p, features, arm, threads=1)
        assert not kept.from_rule.any() and res.from_rule.any() and not res.from_rule.all()
        # never worse on the ink than the prior's fit alone; where it took the rule's fit, better by the margin
        assert np.all(res.cost <= kept.cost + 1e-9) and res.cost.mean() < kept.cost.mean()
        np.testing.assert_array_less(res.cost[res.from_rule], kept.cost[res.from_rule] - RULE_MARGIN + 1e-9)
        np.testing.assert_array_equal(res.motions[~res.from_rule], kept.motions[~res.from_rule])
        assert np.all(res.fallback == 0) and np.nanmean(res.tracking_mm) < 1.0
        # the prior's way: each replaced path lies nearer the prior's fit than its own reverse does
        i = res.from_rule
        forward = np.linalg.norm(res.pixels[i] - kept.pixels[i], axis=2).mean(axis=1)
        backward = np.linalg.norm(res.pixels[i, ::-1] - kept.pixels[i], axis=2).mean(axis=1)
        assert np.all(forward <= backward)
    assert not follow_ink(x, prior, features, arm, masks=np.ones_like(x), threads=1).from_rule.any()
    with pytest.raises(ValueError, match="rule_margin"):
        follow_ink(x, prior, features, arm, rule_margin=-1.0)


def test_follow_ink_fallbacks(skill):
    vae, features, arm, pairs = skill
    blank = np.zeros((1, 784), np.float32)
    dot = np.zeros((1, 28, 28), np.float32)
    dot[0, 14, 14] = 1.0
    x = np.concatenate([pairs.images[:1], blank, dot.reshape(1, -1)])
    prior = vae.image_to_motion(x)
    res = follow_ink(x, prior, features, arm, threads=1)
    assert res.fallback.tolist() == [0, 1, 2]
    np.testing.assert_array_equal(res.motions[1:], prior[1:])
    # a mask that hides all the ink: the prior
    m = np.zeros((1, 784), np.float32)
    hid = follow_ink(pairs.images[:1], prior[:1], features, arm, masks=m, threads=1)
    assert hid.fallback.tolist() == [1]
    # ink touching the border, and a noisy scan: traced, no crash, the arm still writes it
    border = np.roll(pairs.images[:1].reshape(1, 28, 28), -int(np.argmax(pairs.images[0].reshape(28, 28).any(0))), 2)
    noisy = np.clip(pairs.images[1:2] + (np.random.default_rng(0).random((1, 784)) > 0.97) * 0.8, 0, 1)
    odd = follow_ink(np.concatenate([border.reshape(1, -1), noisy]), prior[:2], features, arm, threads=1)
    assert odd.fallback.tolist() == [0, 0] and np.all(np.isfinite(odd.motions))
    assert np.all(odd.cost <= odd.start_cost + 0.05)
    with pytest.raises(ValueError, match="no prior motion"):
        trace_without_model(blank, features, arm)
    with pytest.raises(ValueError, match="prior"):
        follow_ink(x, prior[:2], features, arm)


def test_image_to_motion_traces_by_default(skill):
    from assocvae.pipeline import image_to_motion

    vae, features, arm, pairs = skill
    x = pairs.images[:6]
    res = image_to_motion(x, vae, features=features, arm=arm, ink_match=1, threads=1)
    assert res.traced is not None and res.ink is not None
    np.testing.assert_array_equal(res.xm, res.traced.motions)
    for bad, err in ((-1, ValueError), ("3", TypeError), (2.5, TypeError)):
        with pytest.raises(err, match="trace"):
            image_to_motion(x, vae, features=features, arm=arm, trace=bad)
    plain = image_to_motion(x, vae, features=features, arm=arm, ink_match=0, threads=1)
    assert plain.traced is None  # the paper's eq. (6)
    truth = pairs.path[:6]
    assert experiments.shape_error_mm(res.path, truth).mean() < experiments.shape_error_mm(plain.path, truth).mean()
    # occluded: the visible ink is followed, the rest comes from the completion
    m = np.ones_like(x)
    m[:, :392] = 0.0
    occ = image_to_motion(x * m, vae, features=features, arm=arm, masks=m, cem_iterations=3, threads=1)
    assert occ.traced is not None and occ.completions is not None
    assert np.all(occ.traced.cost <= occ.traced.start_cost + 0.05)
