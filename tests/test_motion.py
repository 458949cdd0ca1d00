"""Motion features: basis functions, least-squares fit, layout, round trip
through the arm, standardisation."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae.motion import BasisFeatures, Standardizer, weight_index
from assocvae.robot import Arm, writing_ik


def _min_jerk(points, T=100):
    """Pen path through `points` with a minimum-jerk profile per segment
    (handwriting slows down at corners)."""
    points = np.asarray(points, float)
    S = len(points) - 1
    t = np.linspace(0, S, T)
    k = np.minimum(t.astype(int), S - 1)
    tau = t - k
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    return points[k] + (points[k + 1] - points[k]) * s[:, None]


def _letters():
    t = np.linspace(0, 1, 100)
    return np.stack(
        [
            np.stack([np.cos(2 * np.pi * t + 0.5), 1.4 * np.sin(2 * np.pi * t + 0.5)], 1),  # o
            np.stack([1.2 * np.sin(2 * np.pi * t), 1.5 * np.cos(np.pi * t)], 1),  # s-like
            _min_jerk([(-1, 1.5), (0, -1.5), (1, 1.5)]),  # v
            _min_jerk([(-1, 1.5), (1, 1.5), (-1, -1.5), (1, -1.5)]),  # z
            _min_jerk([(-1.5, 1.5), (-0.75, -1.5), (0, 1.5), (0.75, -1.5), (1.5, 1.5)]),  # w
            _min_jerk([(-1.2, -1.5), (-1.2, 1.5), (0, 0), (1.2, 1.5), (1.2, -1.5)]),  # M
            np.stack(
                [np.interp(t, [0, 0.6, 1], [0, 0, 1]) + 0.4 * np.sin(3 * np.pi * t), 1.5 - 3 * t], 1
            ),  # wavy stroke
        ]
    )


def test_design_matrices_follow_the_formulas():
    K, T = 20, 100
    z = np.linspace(0, 1, T)
    sig = BasisFeatures("sigmoid", K, T)
    t0 = np.arange(1, K + 1) / K
    want = np.column_stack([np.ones(T), 1 / (1 + np.exp(-2 * K * (z[:, None] - t0)))])
    np.testing.assert_allclose(sig.design, want, rtol=1e-14)
    gau = BasisFeatures("gaussian", K, T)
    mu = np.linspace(0.1, 0.9, K)
    g = np.exp(-((z[:, None] - mu) ** 2) * K)
    np.testing.assert_allclose(gau.design, np.column_stack([np.ones(T), g / g.sum(1, keepdims=True)]), rtol=1e-13)
    assert sig.rank == K + 1
    assert gau.rank < K + 1  # normalised Gaussians sum to one: the offset is redundant
    np.testing.assert_allclose(sig.phase, z)


@pytest.mark.parametrize("kind", ["sigmoid", "gaussian"])
def test_fit_is_the_least_squares_solution(kind):
    bf = BasisFeatures(kind)
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(size=(5, 100, 7)), axis=1) * 0.01
    w = bf.fit(q)
    assert w.shape == (5, 147)
    A = bf.design
    for s in range(5):
        ref = np.linalg.lstsq(A, q[s], rcond=bf.rcond)[0]  # (21, 7), same truncation
        # Same fitted trajectory (the weights may differ in the null space for Gaussians).
        # (ill-conditioned Gaussian design: singular values near the cut-off differ slightly)
        np.testing.assert_allclose(A @ w[s].reshape(7, 21).T, A @ ref, atol=1e-8 if kind == "sigmoid" else 1e-6)
        if kind == "sigmoid":
            np.testing.assert_allclose(w[s].reshape(7, 21).T, ref, atol=1e-8)
    np.testing.assert_allclose(bf.evaluate(w), np.einsum("tk,njk->ntj", A, w.reshape(5, 7, 21)), rtol=0, atol=1e-9)


def test_sigmoid_round_trip_recovers_weights():
    bf = BasisFeatures("sigmoid")
    w = np.random.default_rng(1).normal(size=(3, 147))
    np.testing.assert_allclose(bf.fit(bf.evaluate(w)), w, atol=1e-8)


def test_weight_layout_is_joint_major():
    bf = BasisFeatures("sigmoid")
    q = np.zeros((100, 7))
    q[:, 2] = np.linspace(-1, 1, 100) ** 3
    q[:, 5] = 0.7  # constant: offset only
    w = bf.fit(q)
    assert w.shape == (147,)
    blocks = w.reshape(7, 21)
    assert np.abs(blocks[[0, 1, 3, 4, 6]]).max() < 1e-12
    assert np.abs(blocks[2]).max() > 0.1
    assert blocks[5, 0] == pytest.approx(0.7, abs=1e-10)
    assert np.abs(blocks[5, 1:]).max() < 1e-9
    assert weight_index(5, 0) == 105 and weight_index(2, 20) == 62


def test_round_trip_through_the_arm_is_submillimetre():
    """trajectory -> weights -> trajectory -> FK on IK paths of letters: mean error <= 0.5 mm."""
    arm = Arm.baxter_right()
    letters = _letters()
    q, reports = writing_ik(letters, arm, progress=False)
    assert all(r.ok for r in reports), [r.summary() for r in reports]
    p = arm.position(q.reshape(-1, 7)).reshape(q.shape[0], 100, 3)
    bf = BasisFeatures("sigmoid")
    qr = bf.evaluate(bf.fit(q))
    pr = arm.position(qr.reshape(-1, 7)).reshape(p.shape)
    err = np.linalg.norm(p - pr, axis=-1) * 1e3  # mm
    assert err.mean() <= 0.5, err.mean(axis=1)
    assert err.mean(axis=1).max() <= 0.5, err.mean(axis=1)
    # The Gaussian alternative on the smooth letters.
    gf = BasisFeatures("gaussian")
    pg = arm.position(gf.reconstruct(q[:2]).reshape(-1, 7)).reshape(2, 100, 3)
    assert (np.linalg.norm(p[:2] - pg, axis=-1) * 1e3).mean() <= 0.5


def test_threads_give_identical_results():
    bf = BasisFeatures("sigmoid")
    q = np.random.default_rng(2).normal(size=(64, 100, 7))
    np.testing.assert_array_equal(bf.fit(q, threads=1), bf.fit(q, threads=2))
    w = bf.fit(q)
    np.testing.assert_array_equal(bf.evaluate(w, threads=1), bf.evaluate(w, threads=2))


def test_basis_bad_input():
    with pytest.raises(ValueError, match="kind"):
        BasisFeatures("cosine")
    with pytest.raises(ValueError, match="n_basis"):
        BasisFeatures("sigmoid", 0)
    with pytest.raises(TypeError, match="n_steps"):
        BasisFeatures("sigmoid", 20, 10.5)
    bf = BasisFeatures()
    with pytest.raises(ValueError, match="100 time steps"):
        bf.fit(np.zeros((2, 50, 7)))
    with pytest.raises(ValueError, match="NaN"):
        bf.fit(np.full((100, 7), np.nan))
    with pytest.raises(ValueError, match="multiple of 21"):
        bf.evaluate(np.zeros(146))
    with pytest.raises(ValueError):
        bf.fit(np.zeros(100))
    assert BasisFeatures.from_config(bf.to_config()).to_config() == bf.to_config()


def test_standardizer(tmp_path):
    rng = np.random.default_rng(3)
    x = rng.normal(3.0, 2.0, size=(500, 147))
    x[:, 10] = 4.2  # constant dimension
    s = Standardizer().fit(x)
    z = s.transform(x)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-12)
    np.testing.assert_allclose(np.delete(z.std(0), 10), 1, atol=1e-12)
    np.testing.assert_allclose(z[:, 10], 0, atol=1e-12)
    assert s.std[10] == 1.0
    np.testing.assert_allclose(s.inverse_transform(z), x, atol=1e-12)
    np.testing.assert_allclose(s.inverse_transform(z[0]), x[0], atol=1e-12)
    path = s.save(tmp_path / "std.npz")
    s2 = Standardizer.load(path)
    np.testing.assert_array_equal(s2.mean, s.mean)
    np.testing.assert_array_equal(s2.std, s.std)
    s3 = Standardizer.from_arrays({**s.to_arrays("xm_"), "other": np.zeros(2)}, "xm_")
    np.testing.assert_array_equal(s3.std, s.std)
    with pytest.raises(RuntimeError, match="fit"):
        Standardizer().transform(x)
    with pytest.raises(ValueError, match="147"):
        s.transform(np.zeros((2, 10)))
    with pytest.raises(ValueError, match="std"):
        Standardizer(np.zeros(3), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="missing"):
        Standardizer.from_arrays({"mean": np.zeros(3)})
