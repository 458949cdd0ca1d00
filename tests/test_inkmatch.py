"""Ink matching (assocvae.inkmatch): the chamfer distance on known answers, the search on a real model."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae.inkmatch import ink_distance, match_ink


def _canvas(*pixels: tuple[int, int]) -> np.ndarray:
    a = np.zeros((28, 28), dtype=np.float32)
    for r, c in pixels:
        a[r, c] = 1.0
    return a.reshape(1, -1)


def _row(r: int, c0: int = 4, c1: int = 24) -> np.ndarray:
    return _canvas(*[(r, c) for c in range(c0, c1)])


def test_ink_distance_known_answers():
    line = _row(10)
    assert ink_distance(line, line)[0] == 0.0
    # a line shifted by 3 pixels across itself: every ink pixel is 3 pixels from the other's
    assert ink_distance(line, _row(13))[0] == pytest.approx(3.0, abs=1e-5)
    # symmetric, and the same for a line and its reversed drawing (ink has no direction)
    assert ink_distance(_row(13), line)[0] == pytest.approx(ink_distance(line, _row(13))[0])
    blank = np.zeros((1, 784), dtype=np.float32)
    assert ink_distance(blank, blank)[0] == 0.0
    assert ink_distance(blank, line)[0] == pytest.approx(28 * np.sqrt(2.0))
    # one stray pixel far away costs half its distance averaged over the ink it is added to
    stray = np.maximum(line, _canvas((25, 14)))
    d = ink_distance(stray, line)[0]
    assert d == pytest.approx(0.5 * 15.0 / 21.0, abs=1e-5)


def test_ink_distance_masks_ignore_hidden_ink():
    a, b = np.maximum(_row(5), _row(20)), _row(5)
    mask = np.ones((1, 28, 28), dtype=np.float32)
    assert ink_distance(a, b)[0] > 1.0
    mask[0, 14:] = 0.0  # the second line is hidden
    assert ink_distance(a, b, masks=mask)[0] == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(images_a=np.zeros((2, 784)), images_b=np.zeros((3, 784))), "shapes differ"),
        (dict(images_a=np.zeros((2, 700)), images_b=np.zeros((2, 700))), "28x28"),
        (dict(images_a=np.full((1, 784), np.nan), images_b=np.zeros((1, 784))), "images_a"),
        (dict(images_a=np.zeros((2, 784)), images_b=np.zeros((2, 784)), masks=np.ones((1, 784))), "masks"),
    ],
)
def test_ink_distance_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ink_distance(**kwargs)


@pytest.fixture(scope="module")
def skill(quick_report):
    from assocvae.motions_gen import MotionPairs
    from assocvae.pipeline import load_skill

    vae, features, arm = load_skill(quick_report / "models" / "vae.npz")
    pairs = MotionPairs.load(quick_report / "pairs.npz")
    return vae, features, arm, pairs


def test_match_ink_never_worse_than_its_start_and_better_on_average(skill):
    from assocvae import experiments

    vae, features, arm, pairs = skill
    x = pairs.images[:24]
    res = match_ink(vae, x, features, arm, iterations=4, samples=16, elite=4, seed=3, height=0.0, threads=1)
    assert res.motions.shape == (24, pairs.xm.shape[1])
    assert res.latents.shape == (24, vae.latent_dim)
    assert res.history.shape == (4, 24)
    assert np.all(res.cost <= res.start_cost + 1e-12)
    assert np.all(np.diff(res.history, axis=0) <= 1e-12)
    assert res.cost.mean() < res.start_cost.mean()

    # the reported cost is the ink distance of the returned motions' rendered pen paths
    def ink(xm):
        paths = experiments.motion_paths(xm, features, arm)
        return experiments.render_paths(paths, plane=arm.writing_plane, normalise=False)

    # drawn as written: the true motions' pen paths give the training images
    assert ink_distance(ink(pairs.xm[:24]), x).mean() < 0.2
    np.testing.assert_allclose(ink_distance(ink(res.motions), x), res.cost, atol=1e-4)
    # the start is eq. (6): the decoded latent mean
    np.testing.assert_allclose(ink_distance(ink(vae.image_to_motion(x)), x), res.start_cost, atol=1e-4)


def test_match_ink_is_deterministic_and_zero_iterations_is_eq6(skill):
    vae, features, arm, pairs = skill
    x = pairs.images[:10]
    a = match_ink(vae, x, features, arm, iterations=2, samples=8, elite=2, seed=5, chunk=3, height=0.0, threads=1)
    b = match_ink(vae, x, features, arm, iterations=2, samples=8, elite=2, seed=5, chunk=3, height=0.0, threads=1)
    np.testing.assert_array_equal(a.motions, b.motions)
    # an image's result does not depend on the batch it is in, nor its place there
    c = match_ink(vae, x[[7, 2]], features, arm, iterations=2, samples=8, elite=2, seed=5, height=0.0, threads=1)
    np.testing.assert_array_equal(c.motions, a.motions[[7, 2]])
    d = match_ink(vae, x, features, arm, iterations=2, samples=8, elite=2, seed=6, chunk=3, height=0.0, threads=1)
    assert not np.array_equal(d.motions, a.motions)
    z = match_ink(vae, x, features, arm, iterations=0, threads=1)
    np.testing.assert_array_equal(z.motions, vae.image_to_motion(x))
    assert z.history.shape == (0, 10)


def test_match_ink_masks_and_bad_input(skill):
    vae, features, arm, pairs = skill
    x = pairs.images[:4]
    m = np.ones_like(x)
    m[:, :392] = 0.0
    res = match_ink(vae, x, features, arm, masks=m, iterations=1, samples=4, elite=2, threads=1)
    assert np.all(res.cost <= res.start_cost + 1e-12)
    with pytest.raises(ValueError, match="masks"):
        match_ink(vae, x, features, arm, masks=m[:2], iterations=1)
    with pytest.raises(ValueError, match="start"):
        match_ink(vae, x, features, arm, start=np.zeros((4, vae.latent_dim + 1)), iterations=1)
    with pytest.raises(ValueError, match="elite"):
        match_ink(vae, x, features, arm, samples=4, elite=5)
    with pytest.raises(ValueError, match="spread"):
        match_ink(vae, x, features, arm, spread=0.0)


def test_image_to_motion_ink_match_setting(skill, quick_report):
    from assocvae.pipeline import image_to_motion

    vae, features, arm, pairs = skill
    x = pairs.images[:6]
    plain = image_to_motion(x, vae, features=features, arm=arm, ink_match=0, threads=1)
    np.testing.assert_array_equal(plain.xm, vae.image_to_motion(x))
    assert plain.ink is None
    matched = image_to_motion(x, vae, features=features, arm=arm, ink_match=2, trace=0, threads=1)
    assert matched.ink is not None and np.all(matched.ink.cost <= matched.ink.start_cost + 1e-12)
    np.testing.assert_array_equal(matched.xm, matched.ink.motions)
    with pytest.raises(ValueError, match="n_samples"):
        image_to_motion(x, vae, features=features, arm=arm, n_samples=4, ink_match=2)
    # the report of the quick run has the ink-matched row beside eq. (6)
    report = (quick_report / "report.md").read_text()
    assert "| associative VAE, ink-matched |" in report
    assert "| CEM completion, ink-matched |" in report


def test_the_height_term_keeps_the_pen_on_the_paper(skill):
    from assocvae import experiments

    vae, features, arm, pairs = skill
    x = pairs.images[:24]
    z0 = arm.writing_plane.origin[2]

    def lift(xm):
        return np.abs(experiments.motion_paths(xm, features, arm)[..., 2] - z0).mean()

    flat = match_ink(vae, x, features, arm, iterations=3, samples=16, height=0.0, threads=1)
    kept = match_ink(vae, x, features, arm, iterations=3, samples=16, height=20.0, threads=1)
    assert lift(kept.motions) < lift(flat.motions)
    with pytest.raises(ValueError, match="height"):
        match_ink(vae, x, features, arm, height=-1.0)
