"""Inference on one shared object from several Python threads equals sequential calls.

(The VAE's own encode/elbo threading and the refusal of two concurrent fits on
one model are in test_vae.py::test_inference_is_thread_safe_and_fit_is_exclusive.)
"""

from __future__ import annotations

import threading

import numpy as np
import pytest


def _hammer(fn, n_threads=6, repeats=3):
    """Run fn() on n_threads threads at once (started together), repeats times each."""
    barrier = threading.Barrier(n_threads)
    out = [[] for _ in range(n_threads)]
    errors = []

    def work(i):
        try:
            barrier.wait()
            for _ in range(repeats):
                out[i].append(fn())
        except Exception as exc:  # reported below
            errors.append(exc)

    ts = [threading.Thread(target=work, args=(i,)) for i in range(n_threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors, errors
    return [r for rs in out for r in rs]


def _same(a, b):
    if isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def vae():
    from assocvae.vae import AssociativeVAE

    rng = np.random.default_rng(0)
    m = AssociativeVAE(latent_dim=2, image_hidden=(32,), motion_hidden=(16,), threads=2, seed=1)
    m.fit(rng.random((64, 784), dtype=np.float32), rng.normal(size=(64, 147)), epochs=2, progress=False)
    return m


def test_vae_image_to_motion_and_sampling_threads(vae):
    x = np.random.default_rng(1).random((40, 784), dtype=np.float32)
    ref = (vae.image_to_motion(x), vae.image_to_motion(x, n_samples=3, seed=5), vae.encode(x, "image"))
    for r in _hammer(
        lambda: (vae.image_to_motion(x), vae.image_to_motion(x, n_samples=3, seed=5), vae.encode(x, "image"))
    ):
        _same(r, ref)


def test_cem_complete_threads(vae):
    from assocvae import cem

    img = np.random.default_rng(2).random(784).astype(np.float32)
    mask = cem.quarter_mask(2).reshape(-1)

    def run():
        r = cem.complete(vae, img, mask, iterations=4, samples=10, seed=3, threads=1)
        return r.latent, r.recovered, r.motion, r.cost_history

    ref = run()
    for r in _hammer(run, n_threads=4, repeats=2):
        _same(r, ref)


def test_gmm_and_gmr_predict_threads():
    from assocvae.gmm import GMR, GaussianMixture

    rng = np.random.default_rng(3)
    X = np.r_[rng.normal(size=(200, 4)), rng.normal(size=(200, 4)) + 3]
    g = GaussianMixture(3, seed=0, threads=2).fit(X)
    r = GMR(g, [0, 1], [2, 3])
    ref = (g.predict(X), g.score_samples(X), g.predict_proba(X), r.predict(X[:, :2]))
    for out in _hammer(lambda: (g.predict(X), g.score_samples(X), g.predict_proba(X), r.predict(X[:, :2]))):
        _same(out, ref)


def test_arm_kinematics_threads():
    from assocvae.robot import Arm

    arm = Arm.baxter_right()
    q = arm.random_configurations(500, seed=4)
    ref = (
        arm.position(q, threads=2),
        arm.jacobian(q, threads=1),
        arm.mass_matrix(q, threads=2),
        arm.inverse_dynamics(q, q * 0.1, q * 0.2, threads=1),
    )
    for out in _hammer(
        lambda: (
            arm.position(q, threads=2),
            arm.jacobian(q, threads=1),
            arm.mass_matrix(q, threads=2),
            arm.inverse_dynamics(q, q * 0.1, q * 0.2, threads=1),
        )
    ):
        _same(out, ref)


def test_basis_and_baseline_threads():
    from assocvae.baselines import fit_paper_baselines
    from assocvae.motion import BasisFeatures

    rng = np.random.default_rng(5)
    bf = BasisFeatures()
    qs = np.cumsum(rng.normal(size=(20, 100, 7)) * 0.01, 1)
    b = fit_paper_baselines(
        rng.random((60, 8)),
        rng.normal(size=(60, 3)),
        variants=("full",),
        candidates_full=(2,),
        candidates_diag=(2,),
        progress=False,
        threads=1,
    )["full"]
    X = rng.random((30, 8))
    ref = (bf.fit(qs, threads=2), b.predict(X))
    for out in _hammer(lambda: (bf.fit(qs, threads=2), b.predict(X))):
        _same(out, ref)
