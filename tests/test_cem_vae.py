"""Completion with a (tiny, quickly trained) associative VAE: the C++ path end to end."""

import numpy as np
import pytest
from assocvae import _core, cem
from assocvae.vae import AssociativeVAE


def _lines(n, rng):
    """Thick lines through the middle (angle, offset) and a 4-D 'motion' describing them."""
    th = rng.uniform(0, np.pi, n)
    off = rng.uniform(-4, 4, n)
    yy, xx = np.mgrid[0:28, 0:28] - 13.5
    d = np.abs(-np.sin(th)[:, None, None] * xx + np.cos(th)[:, None, None] * yy - off[:, None, None])
    img = np.clip(2.0 - d, 0, 1) * (np.hypot(xx, yy) < 13)
    mot = np.stack([np.cos(2 * th), np.sin(2 * th), off / 4, np.cos(2 * th) * off / 4], 1)
    return img.reshape(n, 784).astype(np.float32), mot


@pytest.fixture(scope="module")
def trained():
    X, M = _lines(1500, np.random.default_rng(0))
    m = AssociativeVAE(
        motion_dim=4,
        latent_dim=2,
        image_hidden=(96,),
        motion_hidden=(32,),
        w_v=1.0,
        assoc_weight=1.0,
        seed=0,
        threads=1,
    )
    m.fit(X, M, epochs=30, batch_size=32, progress=False)
    Xt, Mt = _lines(40, np.random.default_rng(1))
    return m, Xt, Mt


class _PythonDecoder:
    """The same model seen only through encode/decode (the Python-callback path)."""

    def __init__(self, m):
        self.m = m

    def encode(self, x, modality):
        return self.m.encode(x, modality)

    def decode(self, z, modality):
        return self.m.decode(z, modality)


def test_completion_closes_the_occlusion_gap(trained):
    m, Xt, Mt = trained
    occ, masks, _ = cem.occlude(Xt, rng=2)
    # eta suited to this tiny, blurry model (the default is chosen for the paper-size model).
    res = cem.complete_batch(m, occ, masks, seed=0, eta=10.0)
    hidden = masks == 0
    rec = np.stack([r.recovered for r in res])
    direct = m.reconstruct(occ, "image")
    # The hidden quarter is filled at least about as well as decoding the occluded image directly
    # (this tiny model leaves little room; the benchmark measures it on real data).
    assert np.abs(rec - Xt)[hidden].mean() < 1.1 * np.abs(direct - Xt)[hidden].mean()
    err = lambda y: np.linalg.norm(y - Mt, axis=1).mean()  # noqa: E731
    ea, eb = err(m.image_to_motion(Xt)), err(m.image_to_motion(occ))
    ec = err(np.stack([r.motion for r in res]))
    assert eb > ea
    assert (eb - ec) / (eb - ea) > 0.3
    for r, o, k in zip(res, occ, masks):
        assert r.cost <= r.start_cost
        # start_cost is eq. (8) at the encoder mean.
        start_img = m.decode(r.start_latent[None], "image")[0].astype(np.float64)
        z0 = r.start_latent.astype(np.float64)
        expect = 0.5 * z0 @ z0 + 10.0 * np.linalg.norm((start_img - o)[k == 1])
        assert r.start_cost == pytest.approx(expect, rel=1e-5)
        assert r.motion.shape == (4,)
        assert r.iteration_images.shape == (20, 784)
        np.testing.assert_allclose(r.motion, m.decode(r.latent[None], "motion")[0])
        np.testing.assert_allclose(r.decoded, m.decode(r.latent[None], "image")[0], rtol=1e-5, atol=1e-6)


def test_start_is_encoder_mean_of_occluded_image(trained):
    m, Xt, _ = trained
    occ, mask, _ = cem.occlude(Xt[0], quarter=2)
    r = cem.complete(m, occ, mask, iterations=3)
    np.testing.assert_allclose(r.start_latent, m.encode(occ[None] * mask, "image")[0][0], rtol=1e-5, atol=1e-6)
    # Hidden pixels of the input do not matter (the encoder sees background there).
    r2 = cem.complete(m, np.where(mask == 1, occ, 1.0), mask, iterations=3)
    np.testing.assert_array_equal(r.latent, r2.latent)


def test_engine_path_matches_python_decoder_path(trained):
    m, Xt, _ = trained
    occ, masks, _ = cem.occlude(Xt[:3], rng=5)
    a = cem.complete_batch(m, occ, masks, seed=3, iterations=8)
    b = cem.complete_batch(_PythonDecoder(m), occ, masks, seed=3, iterations=8)
    for ra, rb in zip(a, b):
        np.testing.assert_allclose(ra.latent, rb.latent, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(ra.cost_history, rb.cost_history, rtol=1e-4)


def test_deterministic_over_threads_and_batch_equals_single(trained):
    m, Xt, _ = trained
    occ, masks, _ = cem.occlude(Xt[:6], rng=9)
    one = cem.complete_batch(m, occ, masks, seed=11, threads=1, iterations=6)
    two = cem.complete_batch(m, occ, masks, seed=11, threads=2, iterations=6)
    for r1, r2 in zip(one, two):
        np.testing.assert_array_equal(r1.latent, r2.latent)
        np.testing.assert_array_equal(r1.iteration_images, r2.iteration_images)
    single = cem.complete(m, occ[0].reshape(28, 28), masks[0].reshape(28, 28), seed=11, iterations=6)
    np.testing.assert_array_equal(single.latent, one[0].latent)
    # the single image runs with its 20-row decodes split by rows and its one-row decodes by
    # columns over the threads: the images are bit-identical too (repeated: a race between the
    # ranks would show only now and then)
    for threads in (2, 3, 2, 3):
        split = cem.complete(m, occ[0], masks[0], seed=11, iterations=6, threads=threads)
        np.testing.assert_array_equal(split.latent, one[0].latent)
        np.testing.assert_array_equal(split.cost_history, one[0].cost_history)
        np.testing.assert_array_equal(
            split.iteration_images, one[0].iteration_images.reshape(split.iteration_images.shape)
        )
        np.testing.assert_array_equal(split.recovered.ravel(), one[0].recovered.ravel())
    assert single.recovered.shape == (28, 28) and single.iteration_images.shape == (6, 28, 28)


def test_options_change_the_search(trained):
    m, Xt, _ = trained
    occ, mask, _ = cem.occlude(Xt[1], quarter=0)
    base = cem.complete(m, occ, mask, iterations=10)
    for kw in (
        {"weighting": "exponential"},
        {"covariance": "full"},
        {"eta": 2.0},
        {"distance": "squared"},
        {"snapshot": "best"},
        {"elite": 3},
    ):
        r = cem.complete(m, occ, mask, iterations=10, **kw)
        assert r.cost <= r.start_cost
        assert not np.array_equal(r.iteration_latents, base.iteration_latents)
    # a misspelt setting is refused, not ignored; the defaults are the engine's
    with pytest.raises(TypeError, match="unknown completion setting.*iteration"):
        cem.complete(m, occ, mask, iteration=10)
    with pytest.raises(TypeError, match="unknown completion setting"):
        cem.complete_batch(m, occ[None], mask[None], sample=4)
    assert cem.COMPLETION_DEFAULTS["iterations"] == _core.cem.Options().iterations
    assert cem.COMPLETION_DEFAULTS["eta"] == _core.cem.CompletionOptions().eta
    best = cem.complete(m, occ, mask, iterations=10, snapshot="best")
    # With snapshot="best" each image is the decoded cheapest sample of its iteration.
    np.testing.assert_allclose(
        best.iteration_images[-1], m.decode(best.iteration_latents[-1:], "image")[0], rtol=1e-5, atol=1e-6
    )
    early = cem.complete(m, occ, mask, iterations=200, std_tolerance=1e-2, variance_floor=0.0)
    assert early.converged and early.iterations_run < 200


def test_vae_bad_input(trained):
    m, Xt, _ = trained
    with pytest.raises(ValueError, match="starts"):
        cem.complete_batch(m, Xt[:2], np.ones((2, 784)), starts=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="masks"):
        cem.complete_batch(m, Xt[:2], np.ones((3, 784)))
    with pytest.raises(ValueError, match="images"):
        cem.complete_batch(m, Xt[:2] * 3, np.ones((2, 784)))
