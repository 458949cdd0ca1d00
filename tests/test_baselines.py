"""The paper's GMM baselines: four variants, BIC selection, GMR predictions, save/load."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae.baselines import VARIANTS, PaperBaseline, fit_paper_baselines


def paired_data(n=500, side=12, dm=9, seed=0):
    """Images of a blob whose position and size set a smooth 'motion' vector."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:side, 0:side] / (side - 1)
    cls = rng.integers(0, 3, size=n)
    cx = np.array([0.3, 0.5, 0.7])[cls] + rng.normal(scale=0.05, size=n)
    cy = np.array([0.7, 0.4, 0.6])[cls] + rng.normal(scale=0.05, size=n)
    s = 0.01 + 0.004 * cls
    imgs = np.exp(-((xx[None] - cx[:, None, None]) ** 2 + (yy[None] - cy[:, None, None]) ** 2) / s[:, None, None])
    imgs = np.clip(imgs + rng.normal(scale=0.01, size=imgs.shape), 0, 1).reshape(n, -1)
    t = np.linspace(0, 1, dm)
    motions = (
        np.outer(cx, np.sin(np.pi * t))
        + np.outer(cy, np.cos(np.pi * t))
        + 2.0 * cls[:, None]
        + rng.normal(scale=0.01, size=(n, dm))
    )
    return imgs.astype(np.float32), motions


def test_four_variants_predict_better_than_the_mean(tmp_path):
    imgs, mot = paired_data(600)
    tr, te = slice(0, 500), slice(500, 600)
    models = fit_paper_baselines(
        imgs[tr], mot[tr], candidates_full=(1, 3), candidates_diag=(3, 6), seed=0, progress=False, reg_covar=1e-4
    )
    assert set(models) == set(VARIANTS)
    base = np.mean((mot[te] - mot[tr].mean(0)) ** 2)
    for name, m in models.items():
        pred = m.predict(imgs[te])
        assert pred.shape == (100, mot.shape[1]) and np.all(np.isfinite(pred))
        err = np.mean((pred - mot[te]) ** 2)
        assert err < 0.2 * base, (name, err, base)
        st = m.settings
        assert st["variant"] == name and st["n_components"] in (1, 3, 6)
        assert set(st["bic"]) == ({"1", "3"} if st["covariance_type"] == "full" else {"3", "6"})
        if st["pca"]:
            assert 0 < st["pca_image_components"] < imgs.shape[1]
            assert m.gmm.means_.shape[1] == st["pca_image_components"] + st["pca_motion_components"]
        else:
            assert m.gmm.means_.shape[1] == imgs.shape[1] + mot.shape[1]
    # the full-covariance model picks more than one component on 3 classes
    assert models["full+pca"].settings["n_components"] == 3
    # save / load round trip
    for name, m in models.items():
        path = m.save(tmp_path / f"{name}.npz")
        back = PaperBaseline.load(path)
        np.testing.assert_allclose(back.predict(imgs[te]), m.predict(imgs[te]), rtol=1e-12)
        assert back.settings == m.settings


def test_paper_sizes_reachable_and_subset():
    imgs, mot = paired_data(400)
    models = fit_paper_baselines(
        imgs, mot, variants=("diag+pca",), candidates_diag=(350,), seed=1, progress=False, max_iter=5, tol=1e-6
    )
    m = models["diag+pca"]
    assert list(models) == ["diag+pca"] and m.gmm.n_components == 350
    assert m.predict(imgs[:3]).shape == (3, mot.shape[1])


def test_bad_input():
    imgs, mot = paired_data(60)
    with pytest.raises(ValueError, match="samples"):
        fit_paper_baselines(imgs, mot[:50], progress=False)
    with pytest.raises(ValueError, match="variants"):
        fit_paper_baselines(imgs, mot, variants=("spherical",), progress=False)
    with pytest.raises(ValueError, match="candidates_full"):
        fit_paper_baselines(imgs, mot, candidates_full=(100,), progress=False)
    bad = imgs.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="images"):
        fit_paper_baselines(bad, mot, progress=False)
    m = fit_paper_baselines(imgs, mot, variants=("diag+pca",), candidates_diag=(2,), progress=False)["diag+pca"]
    with pytest.raises(ValueError, match="images"):
        m.predict(imgs[:, :10])


def test_cached_candidates_are_reused_with_their_warnings(tmp_path):
    imgs, mot = paired_data(300)
    kw = dict(
        variants=("diag", "full+pca"),
        candidates_full=(1, 3),
        candidates_diag=(3, 6),
        seed=0,
        progress=False,
        reg_covar=1e-4,
        max_iter=2,
        tol=0.0,
        cache_dir=tmp_path / "cache",
    )
    first = fit_paper_baselines(imgs, mot, **kw)
    files = {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").glob("*.npz")}
    assert len(files) == 4
    again = fit_paper_baselines(imgs, mot, **kw)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").glob("*.npz")} == files  # nothing refitted
    for name in first:
        np.testing.assert_array_equal(again[name].predict(imgs[:20]), first[name].predict(imgs[:20]))
        assert again[name].settings == first[name].settings
        assert first[name].settings["warnings"]  # max_iter=2 does not converge: the reused fit says so too
