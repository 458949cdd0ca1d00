"""Gaussian mixtures, PCA and GMR against scikit-learn and gmr, plus bad input."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from assocvae._io import FileFormatError
from assocvae.gmm import (
    GMR,
    PCA,
    ConvergenceWarning,
    GaussianMixture,
    RegularizationWarning,
    select_by_bic,
)

#: data for fits that must be refused by their arguments (checked in fit, scikit-learn's convention)
_X2 = np.random.default_rng(0).normal(size=(20, 2))


def blobs(n=600, d=5, k=3, seed=0, spread=4.0):
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=spread, size=(k, d))
    labels = rng.integers(0, k, size=n)
    A = rng.normal(size=(k, d, d)) * 0.5 + np.eye(d)
    X = centres[labels] + np.einsum("nij,nj->ni", A[labels], rng.normal(size=(n, d)))
    return X, labels


def rendered_images(n=400, side=10, seed=0):
    """Image-like data: 2-4 Gaussian strokes on a side x side canvas, with
    correlated pixels and constant borders (singular raw covariances)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:side, 0:side] / (side - 1)
    imgs = np.zeros((n, side, side))
    shapes = rng.integers(0, 3, size=n)
    for i in range(n):
        base = [(0.3, 0.3), (0.7, 0.7)] if shapes[i] == 0 else [(0.3, 0.7), (0.7, 0.3)]
        if shapes[i] == 2:
            base = [(0.5, 0.3), (0.5, 0.7), (0.5, 0.5)]
        for cx, cy in base:
            cx += rng.normal(scale=0.04)
            cy += rng.normal(scale=0.04)
            imgs[i] += np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / 0.01)
    imgs[:, 0, :] = 0.0  # a constant row: zero variance
    return np.clip(imgs, 0, 1).reshape(n, -1)


def _sk():
    return pytest.importorskip("sklearn.mixture")


def _step_both(X, ct, K, steps, seed=0, reg=1e-6):
    skm = _sk()
    rng = np.random.default_rng(seed)
    D = X.shape[1]
    w0 = np.full(K, 1.0 / K)
    mu0 = X[rng.choice(len(X), K, replace=False)]
    var = X.var(axis=0) + 0.1
    prec0 = np.stack([np.diag(1.0 / var)] * K) if ct == "full" else np.tile(1.0 / var, (K, 1))
    sk = skm.GaussianMixture(
        K,
        covariance_type=ct,
        weights_init=w0,
        means_init=mu0,
        precisions_init=prec0,
        max_iter=1,
        warm_start=True,
        tol=0.0,
        reg_covar=reg,
    )
    me = GaussianMixture(
        K,
        covariance_type=ct,
        weights_init=w0,
        means_init=mu0,
        precisions_init=prec0,
        max_iter=1,
        warm_start=True,
        tol=0.0,
        reg_covar=reg,
    )
    out = []
    for _ in range(steps):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sk.fit(X)
            me.fit(X)
        out.append((sk.lower_bound_, me.lower_bound_))
        assert D == me.means_.shape[1]
    return sk, me, np.array(out)


@pytest.mark.parametrize("ct", ["full", "diag"])
def test_em_steps_match_sklearn_random(ct):
    X, _ = blobs(500, 6, 3, seed=1)
    sk, me, lb = _step_both(X, ct, 4, 8)
    np.testing.assert_allclose(lb[:, 1], lb[:, 0], rtol=1e-6)
    np.testing.assert_allclose(me.weights_, sk.weights_, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(me.means_, sk.means_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(me.covariances_, sk.covariances_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(me.precisions_cholesky_, sk.precisions_cholesky_, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(me.score_samples(X), sk.score_samples(X), rtol=1e-6)
    np.testing.assert_allclose(me.predict_proba(X), sk.predict_proba(X), atol=1e-8)
    np.testing.assert_allclose(me.bic(X), sk.bic(X), rtol=1e-6)
    np.testing.assert_allclose(me.aic(X), sk.aic(X), rtol=1e-6)
    np.testing.assert_allclose(me.score(X), sk.score(X), rtol=1e-6)
    assert np.array_equal(me.predict(X), sk.predict(X))


@pytest.mark.parametrize("ct", ["full", "diag"])
def test_em_steps_match_sklearn_sparse_responsibilities(ct):
    # far-apart clusters: most responsibilities underflow to exactly zero and
    # the M-step takes its sparse (gathered rows) path
    X, _ = blobs(800, 6, 8, seed=14, spread=40.0)
    sk, me, lb = _step_both(X, ct, 8, 6, seed=3)
    np.testing.assert_allclose(lb[:, 1], lb[:, 0], rtol=1e-6)
    assert np.mean(sk.predict_proba(X) == 0.0) > 0.7
    np.testing.assert_allclose(me.means_, sk.means_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(me.covariances_, sk.covariances_, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("ct", ["full", "diag"])
def test_em_steps_match_sklearn_images(ct):
    X = rendered_images(300, 10)
    _, _, lb = _step_both(X, ct, 3, 6, reg=1e-3)
    np.testing.assert_allclose(lb[:, 1], lb[:, 0], rtol=1e-6)


def test_fit_recovers_clusters_and_matches_sklearn_quality():
    skm = _sk()
    X, labels = blobs(900, 4, 3, seed=2, spread=8.0)
    me = GaussianMixture(3, seed=0, n_init=2).fit(X)
    assert me.converged_ and me.n_iter_ >= 1
    sk = skm.GaussianMixture(3, random_state=0, n_init=2).fit(X)
    assert me.lower_bound_ >= sk.lower_bound_ - 1e-3
    # the labels agree with the truth up to a permutation
    pred = me.predict(X)
    agree = sum(np.bincount(pred[labels == k]).max() for k in range(3)) / len(X)
    assert agree > 0.98
    diffs = np.diff(me.lower_bounds_)
    assert np.all(diffs > -1e-9)  # EM never decreases the likelihood


def test_deterministic_for_seed_and_threads():
    X, _ = blobs(700, 5, 4, seed=3)
    a = GaussianMixture(4, covariance_type="diag", seed=5, threads=2).fit(X)
    b = GaussianMixture(4, covariance_type="diag", seed=5, threads=2).fit(X)
    assert np.array_equal(a.means_, b.means_) and a.lower_bound_ == b.lower_bound_
    c = GaussianMixture(4, covariance_type="diag", seed=5, threads=1).fit(X)
    np.testing.assert_allclose(c.means_, a.means_, rtol=1e-9, atol=1e-9)
    d = GaussianMixture(4, covariance_type="full", seed=5, threads=2).fit(X)
    e = GaussianMixture(4, covariance_type="full", seed=5, threads=2).fit(X)
    assert np.array_equal(d.covariances_, e.covariances_)


def test_n_init_keeps_best():
    X, _ = blobs(600, 3, 6, seed=4, spread=3.0)
    one = GaussianMixture(6, seed=1, n_init=1, max_iter=200).fit(X)
    many = GaussianMixture(6, seed=1, n_init=4, max_iter=200).fit(X)
    assert many.lower_bound_ >= one.lower_bound_ - 1e-12


def test_select_by_bic_finds_true_k():
    X, _ = blobs(900, 3, 3, seed=5, spread=10.0)
    best, table = select_by_bic(X, [1, 2, 3, 5], seed=0, progress=False)
    assert best.n_components == 3 and set(table) == {1, 2, 3, 5}


def test_sample_statistics():
    X, _ = blobs(2000, 3, 2, seed=6)
    g = GaussianMixture(2, seed=0).fit(X)
    S, y = g.sample(20000, seed=1)
    assert S.shape == (20000, 3) and y.shape == (20000,)
    np.testing.assert_allclose(np.bincount(y) / 20000, g.weights_, atol=0.02)
    m = (g.weights_[:, None] * g.means_).sum(0)
    np.testing.assert_allclose(S.mean(0), m, atol=0.1)


@pytest.mark.parametrize("ct", ["full", "diag"])
def test_gmr_matches_gmr_package(ct):
    gmr = pytest.importorskip("gmr")
    X, _ = blobs(800, 5, 3, seed=7)
    g = GaussianMixture(3, covariance_type=ct, seed=0).fit(X)
    covs = g.covariances_ if ct == "full" else np.stack([np.diag(v) for v in g.covariances_])
    ref = gmr.GMM(n_components=3, priors=g.weights_, means=g.means_, covariances=covs)
    in_dims, out_dims = np.array([0, 2, 3]), np.array([1, 4])
    ours = GMR(g, in_dims, out_dims).predict(X[:, in_dims])
    theirs = ref.predict(in_dims, X[:, in_dims])
    np.testing.assert_allclose(ours, theirs, rtol=1e-7, atol=1e-8)


def test_gmr_gating_components_and_covariance():
    X, _ = blobs(600, 4, 3, seed=8)
    g = GaussianMixture(3, seed=0).fit(X)
    r = GMR(g, [0, 1], [2, 3])
    mean, log_h, comps = r.predict(X[:10, :2], return_gating=True, return_components=True)
    np.testing.assert_allclose(np.exp(log_h).sum(1), 1.0, rtol=1e-12)
    np.testing.assert_allclose((np.exp(log_h)[:, :, None] * comps).sum(1), mean, rtol=1e-10)
    C = r.predict_covariance(X[:10, :2])
    assert C.shape == (10, 2, 2) and np.all(np.linalg.eigvalsh(C) > 0)
    # a single Gaussian: GMR is the linear-Gaussian conditional
    g1 = GaussianMixture(1, seed=0).fit(X)
    S = g1.covariances_[0]
    A = S[2:, :2] @ np.linalg.inv(S[:2, :2])
    want = g1.means_[0, 2:] + (X[:5, :2] - g1.means_[0, :2]) @ A.T
    np.testing.assert_allclose(GMR(g1, [0, 1], [2, 3]).predict(X[:5, :2]), want, rtol=1e-10)
    _, _, Sc = GMR(g1, [0, 1], [2, 3]).conditional()
    np.testing.assert_allclose(Sc[0], S[2:, 2:] - A @ S[:2, 2:], rtol=1e-10, atol=1e-12)


def test_pca_matches_sklearn():
    skd = pytest.importorskip("sklearn.decomposition")
    rng = np.random.default_rng(9)
    X = rng.normal(size=(500, 12)) @ rng.normal(size=(12, 12)) * np.linspace(3, 0.01, 12)
    p = PCA(0.99).fit(X)
    ref = skd.PCA(n_components=p.n_components_).fit(X)
    np.testing.assert_allclose(p.explained_variance_, ref.explained_variance_, rtol=1e-8)
    np.testing.assert_allclose(np.abs(p.components_ @ ref.components_.T), np.eye(p.n_components_), atol=1e-6)
    assert p.explained_variance_ratio_.sum() >= 0.99
    assert p.explained_variance_ratio_[:-1].sum() < 0.99
    Z = p.transform(X)
    np.testing.assert_allclose(np.abs(Z), np.abs(ref.transform(X)), rtol=1e-6, atol=1e-8)
    full = PCA(1.0).fit(X)
    np.testing.assert_allclose(full.inverse_transform(full.transform(X)), X, atol=1e-8)
    # N < D goes through the Gram matrix
    Y = rng.normal(size=(20, 50))
    q = PCA(n_components=10).fit(Y)
    ref2 = skd.PCA(n_components=10).fit(Y)
    np.testing.assert_allclose(q.explained_variance_, ref2.explained_variance_, rtol=1e-8)


def test_save_load_roundtrip(tmp_path):
    X, _ = blobs(300, 3, 2, seed=10)
    g = GaussianMixture(2, covariance_type="diag", seed=0).fit(X)
    g.save(tmp_path / "g.npz")
    h = GaussianMixture.load(tmp_path / "g.npz")
    np.testing.assert_array_equal(h.score_samples(X), g.score_samples(X))
    assert h.converged_ == g.converged_ and h.covariance_type == "diag"
    p = PCA(0.9).fit(X)
    p.save(tmp_path / "p.npz")
    np.testing.assert_array_equal(PCA.load(tmp_path / "p.npz").transform(X), p.transform(X))
    raw = bytearray((tmp_path / "g.npz").read_bytes())
    at = bytes(raw).find(g.means_.tobytes())
    assert at > 0
    raw[at + 3] ^= 0xFF  # corrupt one stored mean
    (tmp_path / "bad.npz").write_bytes(bytes(raw))
    with pytest.raises(FileFormatError):
        GaussianMixture.load(tmp_path / "bad.npz")
    (tmp_path / "short.npz").write_bytes(bytes(raw[: len(raw) // 2]))
    with pytest.raises(FileFormatError):
        GaussianMixture.load(tmp_path / "short.npz")
    with pytest.raises(FileFormatError):
        PCA.load(tmp_path / "g.npz")


def test_singular_covariance_regularised_with_warning():
    rng = np.random.default_rng(11)
    X = np.hstack([rng.normal(size=(200, 2)), np.ones((200, 1))])  # a constant feature
    for ct in ("full", "diag"):
        with pytest.warns(RegularizationWarning):
            g = GaussianMixture(2, covariance_type=ct, reg_covar=0.0, seed=0, max_iter=20, tol=1e-2).fit(X)
        assert np.all(np.isfinite(g.score_samples(X)))
        assert np.all(np.isfinite(g.covariances_))
    # the default reg_covar handles it silently
    g = GaussianMixture(2, seed=0).fit(X)
    assert np.all(np.isfinite(g.score_samples(X)))


def test_bad_input():
    X, _ = blobs(50, 3, 2)
    with pytest.raises(ValueError, match="n_samples"):
        GaussianMixture(60).fit(X)
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        GaussianMixture(2).fit(bad)
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="NaN or Inf"):
        GaussianMixture(2).fit(bad)
    with pytest.raises(ValueError, match="covariance_type"):
        GaussianMixture(2, covariance_type="spherical").fit(_X2)
    with pytest.raises(TypeError):
        GaussianMixture(2.5).fit(_X2)
    with pytest.raises(ValueError, match="X"):
        GaussianMixture(2).fit(X[:, 0])
    with pytest.raises(RuntimeError, match="not fitted"):
        GaussianMixture(2).score(X)
    with pytest.raises(ValueError, match="together"):
        GaussianMixture(2, means_init=X[:2]).fit(_X2)
    g = GaussianMixture(2, seed=0).fit(X)
    with pytest.raises(ValueError, match="shape"):
        g.score_samples(X[:, :2])
    with pytest.raises(ValueError, match="in_dims"):
        GMR(g, [0, 5], [1])
    with pytest.raises(ValueError, match="disjoint"):
        GMR(g, [0, 1], [1, 2])
    with pytest.raises(ValueError, match="X_in"):
        GMR(g, [0, 1], [2]).predict(X[:, :1])
    with pytest.raises(TypeError, match="gmm"):
        GMR("model", [0], [1])
    with pytest.raises(ValueError, match="variance"):  # PCA's arguments are checked by fit
        PCA(1.5).fit(X)
    with pytest.raises(ValueError, match="shape"):
        PCA(0.9).fit(X).transform(X[:, :2])
    with pytest.raises(ValueError, match="positive definite"):
        GaussianMixture(1, weights_init=[1.0], means_init=np.zeros((1, 2)), covariances_init=-np.eye(2)[None]).fit(_X2)


def test_convergence_warning():
    X, _ = blobs(300, 3, 3, seed=12)
    with pytest.warns(ConvergenceWarning):
        g = GaussianMixture(3, max_iter=1, tol=0.0, seed=0).fit(X)
    assert not g.converged_ and g.n_iter_ == 1


def test_progress_bar_runs():
    X, _ = blobs(200, 2, 2, seed=13)
    g = GaussianMixture(2, seed=0, progress=True, n_init=2).fit(X)
    assert g.converged_


def separated_blobs(n=2000, d=20, k=8, seed=0, sep=3.0):
    """k unit-variance spherical clusters, centre coordinates N(0, sep^2)."""
    rng = np.random.default_rng(seed)
    C = sep * rng.normal(size=(k, d))
    y = rng.integers(0, k, size=n)
    return C[y] + rng.normal(size=(n, d)), y


def _found(pred, y, k):
    tab = np.zeros((k, pred.max() + 1), dtype=int)
    np.add.at(tab, (y, pred), 1)
    return len(set(np.argmax(tab, axis=1).tolist()))


def test_random_state_is_sklearns_name_for_seed():
    X, _ = blobs(400, 3, 3, seed=15)
    a = GaussianMixture(3, random_state=4).fit(X)
    b = GaussianMixture(3, seed=4).fit(X)
    c = GaussianMixture(3, seed=4, random_state=4).fit(X)
    assert np.array_equal(a.means_, b.means_) and np.array_equal(a.means_, c.means_)
    assert a.seed is None and a.random_state == 4  # stored as given (scikit-learn's convention)
    assert a.settings()["seed"] == b.settings()["seed"] == 4
    with pytest.raises(ValueError, match="random_state"):
        GaussianMixture(3, seed=1, random_state=2).fit(_X2)
    with pytest.raises(ValueError, match="random_state"):
        GaussianMixture(3, random_state=-1).fit(_X2)
    with pytest.raises(TypeError, match="random_state"):
        GaussianMixture(3, random_state=1.5).fit(_X2)
    # a numpy RandomState is drawn from at fit time, as in scikit-learn
    g = GaussianMixture(3, random_state=np.random.RandomState(0)).fit(X)
    assert np.all(np.isfinite(g.means_))
    assert g.settings()["seed"] is None


@pytest.mark.parametrize("init", ["kmeans", "k-means++", "random", "random_from_data"])
def test_init_params_choices(init):
    X, y = separated_blobs(900, 6, 4, seed=16, sep=4.0)
    g = GaussianMixture(4, covariance_type="diag", init_params=init, random_state=0, max_iter=300, tol=1e-6).fit(X)
    assert g.converged_ and np.isfinite(g.lower_bound_)
    assert np.all(np.diff(g.lower_bounds_) > -1e-9)
    h = GaussianMixture(
        4, covariance_type="diag", init_params=init, random_state=0, max_iter=300, tol=1e-6, threads=1
    ).fit(X)
    np.testing.assert_allclose(h.means_, g.means_, rtol=1e-9, atol=1e-9)
    if init in ("kmeans", "k-means++"):  # seeded starts on separated data: all four clusters
        assert _found(g.predict(X), y, 4) == 4
    assert g.settings()["init_params"] == init


def test_init_params_bad_value_names_the_choices():
    with pytest.raises(ValueError, match=re.escape("'kmeans', 'k-means++', 'random', 'random_from_data'")):
        GaussianMixture(2, init_params="kmeans||").fit(_X2)
    with pytest.raises(ValueError, match="kmeans_iter"):
        GaussianMixture(2, kmeans_iter=-1).fit(_X2)
    with pytest.raises(ValueError, match="kmeans_tol"):
        GaussianMixture(2, kmeans_tol=-1.0).fit(_X2)


def test_default_init_is_kmeans_to_convergence():
    from assocvae import _core

    X, y = separated_blobs(1500, 10, 6, seed=17, sep=1.0)  # overlapping: Lloyd iterates
    assert GaussianMixture(6).init_params == "kmeans"
    r = _core.gmm.kmeans(X, 6, 300, 1e-4, 3, 0, refine=False)
    assert r["converged"] and 1 < r["n_iter"] < 300
    rr = _core.gmm.kmeans(X, 6, 300, 1e-4, 3, 0)  # split-and-merge never raises the cost
    assert rr["inertia"] <= r["inertia"] and rr["converged"]
    d = ((X[:, None, :] - r["centres"][None]) ** 2).sum(-1)
    assert np.array_equal(np.argmin(d, axis=1), r["labels"])
    # Lloyd from the same seeds reaches scikit-learn's KMeans's fixed point
    skc = pytest.importorskip("sklearn.cluster")
    seeds = _core.gmm.kmeanspp_seeds(X, 6, 3, 0)
    assert np.array_equal(X[seeds], _core.gmm.kmeans(X, 6, 0, 1e-4, 3, 0)["centres"])
    for tol in (1e-4, 0.0):
        r = _core.gmm.kmeans(X, 6, 300, tol, 0, 0, centres=X[seeds])  # Lloyd alone
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sk = skc.KMeans(6, init=X[seeds], n_init=1, tol=tol).fit(X)
        assert np.array_equal(r["labels"], sk.labels_)
        np.testing.assert_allclose(r["centres"], sk.cluster_centers_, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(r["inertia"], sk.inertia_, rtol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_separated_mixture_every_cluster_found_and_matches_sklearn(seed):
    skm = _sk()
    K = 12
    X, y = separated_blobs(3000, 40, K, seed=seed)
    kw = dict(covariance_type="diag", max_iter=30, tol=0.0, random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # neither converges (tol=0)
        me = GaussianMixture(K, **kw).fit(X)
        sk = skm.GaussianMixture(K, **kw).fit(X)
    assert _found(me.predict(X), y, K) == K
    assert _found(me.predict(X), y, K) >= _found(sk.predict(X), y, K)
    ours, theirs = me.score(X), sk.score(X)
    assert ours >= theirs - 1e-3 * abs(theirs)
    if _found(sk.predict(X), y, K) == K:
        assert abs(ours - theirs) <= 1e-3 * abs(theirs)
