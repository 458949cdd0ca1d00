"""Tests of assocvae.cem: the optimiser, occlusions and completion."""

import numpy as np
import pytest
from assocvae import _core, cem


class SigmoidModel:
    """A known generative map: x = sigmoid(W z + b) over 784 pixels, encoder = least squares."""

    def __init__(self, d=3, seed=0):
        rng = np.random.default_rng(seed)
        self.W = rng.normal(0, 1.5, (784, d)).astype(np.float32)
        self.b = rng.normal(-1.0, 0.5, 784).astype(np.float32)
        self.calls = 0

    def decode(self, z, modality):
        assert modality == "image"
        self.calls += 1
        z = np.asarray(z, dtype=np.float32)
        return 1.0 / (1.0 + np.exp(-(z @ self.W.T + self.b)))

    def encode(self, x, modality):
        assert modality == "image"
        x = np.clip(np.asarray(x, dtype=np.float64), 1e-3, 1 - 1e-3)
        logits = np.log(x / (1 - x)) - self.b
        mean = np.linalg.lstsq(self.W, logits.T, rcond=None)[0].T
        return mean.astype(np.float32), np.zeros_like(mean, dtype=np.float32)


def test_minimize_quadratic_and_determinism():
    c = np.array([1.0, -2.0, 0.5])

    def f(z):
        return ((z - c) ** 2).sum(axis=1)

    r = cem.minimize(f, np.zeros(3), 2.0, iterations=60, samples=30, smoothing=0.7, variance_floor=1e-12)
    assert np.abs(r.x - c).max() < 1e-3
    assert r.cost <= r.start_cost
    assert r.mean_history.shape == (60, 3) and r.cost_history.shape == (60,)
    assert np.all(np.diff(r.cost_history) <= 0)
    r2 = cem.minimize(f, np.zeros(3), 2.0, iterations=60, samples=30, smoothing=0.7, variance_floor=1e-12)
    np.testing.assert_array_equal(r.x, r2.x)
    rf = cem.minimize(
        f, np.zeros(3), cov0=np.eye(3) * 4, covariance="full", weighting="exponential", iterations=80, samples=30
    )
    assert np.abs(rf.x - c).max() < 1e-2


def test_minimize_bad_input():
    f = lambda z: (z**2).sum(axis=1)  # noqa: E731
    with pytest.raises(ValueError, match="elite"):
        cem.minimize(f, np.zeros(2), elite=50)
    with pytest.raises(ValueError, match="smoothing"):
        cem.minimize(f, np.zeros(2), smoothing=0.0)
    with pytest.raises(ValueError, match="weighting"):
        cem.minimize(f, np.zeros(2), weighting="softmax")
    with pytest.raises(ValueError, match="std0"):
        cem.minimize(f, np.zeros(2), std0=-1.0)
    with pytest.raises(ValueError, match="cov0"):
        cem.minimize(f, np.zeros(2), cov0=np.eye(3))
    with pytest.raises(ValueError, match="mean0"):
        cem.minimize(f, np.array([np.nan, 0.0]))
    with pytest.raises(TypeError, match="cost"):
        cem.minimize(3, np.zeros(2))
    with pytest.raises(ValueError, match="costs"):
        cem.minimize(lambda z: np.zeros(1), np.zeros(2))


def test_occlude_quarters():
    rng = np.random.default_rng(1)
    imgs = rng.uniform(0, 1, (50, 784)).astype(np.float32)
    occ, masks, q = cem.occlude(imgs, rng=np.random.default_rng(3))
    assert occ.shape == imgs.shape and masks.shape == imgs.shape and q.shape == (50,)
    assert set(np.unique(q)) <= {0, 1, 2, 3} and len(np.unique(q)) > 1
    for i in range(50):
        m = masks[i].reshape(28, 28)
        r, c = divmod(int(q[i]), 2)
        assert m[r * 14 : (r + 1) * 14, c * 14 : (c + 1) * 14].sum() == 0
        assert m.sum() == 784 - 196
        np.testing.assert_array_equal(occ[i][masks[i] == 1], imgs[i][masks[i] == 1])
        assert np.all(occ[i][masks[i] == 0] == 0)
    # Deterministic for a seed; fixed quarter; single 28x28 image.
    occ2, _, q2 = cem.occlude(imgs, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(q, q2)
    o1, m1, q1 = cem.occlude(imgs[0].reshape(28, 28), quarter=3)
    assert o1.shape == (28, 28) and int(q1) == 3 and m1[14:, 14:].sum() == 0
    with pytest.raises(ValueError, match="quarter"):
        cem.occlude(imgs, quarter=4)
    with pytest.raises(ValueError, match="images"):
        cem.occlude(np.zeros((3, 100)))
    with pytest.raises(ValueError, match="images"):
        cem.occlude(imgs * 2)


def test_complete_recovers_hidden_quarter_with_known_decoder():
    model = SigmoidModel()
    ztrue = np.array([0.8, -0.5, 0.3], dtype=np.float32)
    full = model.decode(ztrue[None], "image")[0]
    occ, mask, _ = cem.occlude(full, quarter=1)
    r = cem.complete(
        model,
        occ.reshape(28, 28),
        mask.reshape(28, 28),
        iterations=30,
        samples=20,
        eta=50.0,
        distance="squared",
        seed=4,
        initial_std=0.5,
    )
    assert r.recovered.shape == (28, 28) and r.iteration_images.shape == (30, 28, 28)
    hidden = mask.reshape(28, 28) == 0
    err = np.abs(r.recovered - full.reshape(28, 28))[hidden].mean()
    base = np.abs(occ.reshape(28, 28) - full.reshape(28, 28))[hidden].mean()
    assert err < 0.1 * base
    np.testing.assert_array_equal(r.recovered[~hidden], occ.reshape(28, 28)[~hidden])
    # The reported cost is eq. (8) evaluated in numpy.
    x = model.decode(r.latent[None], "image")[0]
    vis = mask == 1
    expect = 0.5 * float(r.latent.astype(np.float64) @ r.latent) + 50.0 * float(((x - occ)[vis] ** 2).sum())
    assert r.cost == pytest.approx(expect, rel=1e-4)
    assert r.cost == pytest.approx(r.prior_term + 50.0 * r.data_term, rel=1e-6)
    assert r.cost <= r.start_cost
    assert np.all(np.diff(r.cost_history) <= 0)
    assert r.motion is None  # this model has no motion decoder


def test_complete_batch_matches_single_and_seeds():
    model = SigmoidModel(seed=2)
    z = np.random.default_rng(5).normal(0, 0.7, (4, 3)).astype(np.float32)
    imgs = model.decode(z, "image")
    occ, masks, _ = cem.occlude(imgs, rng=7)
    batch = cem.complete_batch(model, occ, masks, iterations=5, seed=9)
    assert len(batch) == 4
    # complete() with seed s reproduces item 0 of a batch with seed s.
    first = cem.complete(model, occ[0], masks[0], iterations=5, seed=9)
    np.testing.assert_array_equal(first.latent, batch[0].latent)
    assert not np.array_equal(batch[0].latent, batch[1].latent)
    assert _core.cem.item_seed(9, 0) != _core.cem.item_seed(9, 1)
    again = cem.complete(model, occ[0], masks[0], iterations=5, seed=9)
    np.testing.assert_array_equal(first.latent, again.latent)
    other = cem.complete(model, occ[0], masks[0], iterations=5, seed=10)
    assert not np.array_equal(first.latent, other.latent)


def test_complete_bad_input():
    model = SigmoidModel()
    img = np.zeros((28, 28), np.float32)
    mask = np.ones((28, 28), np.float32)
    with pytest.raises(ValueError, match="mask"):
        cem.complete(model, img, np.ones((27, 28)))
    with pytest.raises(ValueError, match="every pixel is hidden"):
        cem.complete(model, img, np.zeros((28, 28)))
    bad = img.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        cem.complete(model, bad, mask)
    half = mask.copy()
    half[3, 3] = 0.5
    with pytest.raises(ValueError, match="0 \\(hidden\\) or 1"):
        cem.complete(model, img, half)
    with pytest.raises(ValueError, match="image"):
        cem.complete(model, np.zeros(100), np.ones(100))
    with pytest.raises(ValueError, match="eta"):
        cem.complete(model, img, mask, eta=0)
    with pytest.raises(ValueError, match="distance"):
        cem.complete(model, img, mask, distance="l1")
    with pytest.raises(TypeError, match="iterations"):
        cem.complete(model, img, mask, iterations=2.5)
    with pytest.raises(ValueError, match="every pixel is hidden \\(image 1\\)"):
        cem.complete_batch(model, np.zeros((2, 784)), np.stack([np.ones(784), np.zeros(784)]))
    # A bool mask is fine.
    r = cem.complete(model, img, mask.astype(bool), iterations=2)
    assert r.iterations_run == 2


def test_minimize_keywords_are_the_search_settings():
    """minimize forwards its keyword settings to the engine by name: they must be exactly
    the search settings of CompletionSettings (a new engine setting is added to both)."""
    import inspect

    keywords = set(inspect.signature(cem.minimize).parameters) - {"cost", "mean0", "std0", "cov0"}
    assert keywords == set(cem._SEARCH)


def test_completion_options_set_what_is_given_and_keep_the_engine_defaults_otherwise():
    def fields(o):
        out = {k: getattr(o, k) for k in cem._OUTER}
        out.update({k: getattr(o.cem, k) for k in cem._SEARCH})
        out["elite"] = out["elite"] or None  # the engine's 0 is spelled None here
        return out

    assert fields(cem._completion_options({})) == cem.COMPLETION_DEFAULTS
    given = {"iterations": 7, "eta": 12.5, "elite": 3, "distance": "squared"}
    assert fields(cem._completion_options(given)) == {**cem.COMPLETION_DEFAULTS, **given}
    for bad in (True, 7.0):  # a given value is coerced, so the wrong type is refused
        with pytest.raises(TypeError, match="iterations"):
            cem._completion_options({"iterations": bad})
    with pytest.raises(ValueError, match="eta"):
        cem._completion_options({"eta": float("nan")})
    with pytest.raises(ValueError, match="elite"):
        cem._completion_options({"elite": 0})
