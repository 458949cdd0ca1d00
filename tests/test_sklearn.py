"""scikit-learn's conventions on every model: parameters, repr, tags, clone, pickling, check_estimator, CV tools."""

from __future__ import annotations

import pickle
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from assocvae._estimator import NotFittedError, r2_score
from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, PaperBaseline, fit_paper_baselines
from assocvae.gmm import PCA, GaussianMixture
from assocvae.reader import LetterReader
from assocvae.vae import AssociativeVAE

sklearn = pytest.importorskip("sklearn")
from sklearn.base import clone, is_classifier, is_regressor  # noqa: E402
from sklearn.model_selection import GridSearchCV, GroupKFold, cross_val_score  # noqa: E402

DOCS = Path(__file__).resolve().parents[1] / "docs" / "sklearn.md"


def pairs(n=48, side=6, dm=5, seed=0):
    """Images of a blob whose place sets a smooth 'motion'; writers in 4 groups."""
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    g = np.linspace(-1, 1, side)
    px, py = np.meshgrid(g, g)
    img = np.exp(-((px[None] - u[:, None, None]) ** 2 + (py[None] - v[:, None, None]) ** 2) / 0.3)
    k = np.arange(dm)
    mot = 3.0 * np.sin(np.outer(u, k + 1) * 0.7) + 2.0 * np.outer(v, np.cos(k)) + 5.0
    labels = np.where(u > 0, "a", "b")
    writers = np.array([f"w{i % 4}" for i in range(n)])
    return img.reshape(n, -1).astype(np.float32), mot, labels, writers


def vae(**kw):
    cfg = dict(
        image_dim=36,
        motion_dim=5,
        latent_dim=2,
        image_hidden=(16,),
        motion_hidden=(8,),
        threads=1,
        epochs=3,
        batch_size=8,
        progress=False,
    )
    cfg.update(kw)
    return AssociativeVAE(**cfg)


def unfitted_models():
    return [
        GaussianMixture(n_components=2, seed=0),
        PCA(0.9),
        vae(),
        PaperBaseline("diag", candidates=(1, 2), threads=1),
        NearestNeighbourBaseline(2, weights="distance"),
        ClassMeanOracle(),
        LetterReader(hidden=8, epochs=1),
    ]


@pytest.mark.parametrize("model", unfitted_models(), ids=lambda m: type(m).__name__)
def test_params_round_trip_clone_and_repr(model):
    params = model.get_params(deep=False)
    assert set(params) == set(type(model)._get_param_names())
    twin = clone(model)
    assert type(twin) is type(model) and twin is not model
    assert twin.get_params(deep=False).keys() == params.keys()
    for k, v in params.items():
        got = twin.get_params(deep=False)[k]
        assert got is v or (isinstance(v, (int, float, str, bool, tuple)) and got == v), k
    text = repr(model)
    assert text.startswith(type(model).__name__ + "(")
    assert repr(type(model)()) == f"{type(model).__name__}()"  # only non-default arguments are shown
    with pytest.raises(ValueError, match="invalid parameter 'no_such'"):
        model.set_params(no_such=1)


def test_repr_and_set_params_follow_sklearn():
    g = GaussianMixture(n_components=2, covariance_type="diag")
    assert repr(g) == "GaussianMixture(covariance_type='diag', n_components=2)"
    assert g.set_params(n_components=3) is g and g.n_components == 3
    # set_params stores as given, fit checks
    bad = GaussianMixture(n_components=2).set_params(n_components=0)
    assert bad.n_components == 0
    with pytest.raises(ValueError, match="n_components"):
        bad.fit(np.random.default_rng(0).normal(size=(10, 2)))
    assert GaussianMixture(n_components=0).n_components == 0  # the constructor stores, fit checks
    reader = LetterReader(hidden=0)  # the same for the reader
    assert reader.hidden == 0
    m = vae()
    assert "latent_dim=2" in repr(m) and "image_dim=36" in repr(m)
    m.set_params(latent_dim=3)
    assert m.latent_dim == 3 and m.config["latent_dim"] == 3 and m.encode(pairs(4)[0], "image")[0].shape == (4, 3)


def test_nested_set_params():
    from sklearn.pipeline import make_pipeline

    pipe = make_pipeline(PCA(n_components=2), GaussianMixture(2, seed=0))
    pipe.set_params(gaussianmixture__n_components=3, pca__n_components=3)
    assert pipe.steps[1][1].n_components == 3 and pipe.steps[0][1].n_components == 3
    X = np.random.default_rng(1).normal(size=(60, 5))
    assert np.isfinite(pipe.fit(X).score(X))


def test_tags_and_kinds():
    from sklearn.utils import get_tags

    assert is_regressor(vae()) and is_regressor(NearestNeighbourBaseline()) and is_regressor(PaperBaseline())
    assert is_classifier(LetterReader())
    assert get_tags(GaussianMixture()).estimator_type == "DensityEstimator"
    assert get_tags(PCA()).transformer_tags is not None
    t = get_tags(vae())
    assert t.target_tags.required and t.target_tags.multi_output and not t.target_tags.single_output
    t = get_tags(ClassMeanOracle())
    assert t.input_tags.string and t.input_tags.one_d_array and not t.input_tags.two_d_array
    old = vae()._get_tags()
    assert old["multioutput_only"] and old["requires_y"] and not old["allow_nan"]


def test_not_fitted_is_sklearns_and_ours():
    from sklearn.exceptions import NotFittedError as SkNotFitted
    from sklearn.utils.validation import check_is_fitted

    X, M, labels, _ = pairs(12)
    for model, arg in (
        (GaussianMixture(2), X),
        (vae(), X),
        (NearestNeighbourBaseline(), X),
        (PaperBaseline(), X),
        (ClassMeanOracle(), labels),
        (LetterReader(), np.zeros((2, 784))),
    ):
        with pytest.raises(SkNotFitted):
            check_is_fitted(model)
        with pytest.raises(SkNotFitted) as err:
            model.predict(arg)
        assert isinstance(err.value, NotFittedError) and isinstance(err.value, RuntimeError)
    assert not hasattr(GaussianMixture(2), "precisions_")


def _same_prediction(a, b, X):
    np.testing.assert_array_equal(a.predict(X), b.predict(X))


def test_pickle_every_model_fitted_and_unfitted():
    X, M, labels, _ = pairs(40)
    fitted = [
        GaussianMixture(2, seed=0).fit(M),
        PCA(0.9).fit(X),
        NearestNeighbourBaseline(2).fit(X, M),
        PaperBaseline("full+pca", candidates=(1, 2), threads=1).fit(X, M),
        fit_paper_baselines(X, M, variants=("diag",), candidates_diag=(2,), progress=False, threads=1)["diag"],
        ClassMeanOracle().fit(labels, M),
    ]
    for m in fitted:
        back = pickle.loads(pickle.dumps(m))
        if isinstance(m, PCA):
            np.testing.assert_array_equal(back.transform(X), m.transform(X))
        elif isinstance(m, GaussianMixture):
            np.testing.assert_array_equal(back.score_samples(M), m.score_samples(M))
        else:
            _same_prediction(back, m, labels if isinstance(m, ClassMeanOracle) else X)
    for m in unfitted_models():
        back = pickle.loads(pickle.dumps(m))
        assert back.get_params(deep=False).keys() == m.get_params(deep=False).keys()
        assert repr(back) == repr(m)


def test_pickle_vae_uses_its_own_file_format():
    X, M, _, _ = pairs(32)
    unfitted = AssociativeVAE(motion_dim=5)  # the example: its engine object cannot be pickled itself
    back = pickle.loads(pickle.dumps(unfitted))
    np.testing.assert_array_equal(back.sample(3, seed=1)[1], unfitted.sample(3, seed=1)[1])
    m = vae(seed=4, lr=2e-3)
    m.meta = {"basis": "test"}
    m.fit(X, M)
    blob = pickle.dumps(m)
    assert b"assocvae.vae" in blob and b"assocvae._core" not in blob  # the npz bundle, not an engine object
    back = pickle.loads(blob)
    np.testing.assert_array_equal(back.predict(X), m.predict(X))
    np.testing.assert_array_equal(back.motion_mean, m.motion_mean)
    assert back.get_params() == m.get_params() and back.meta == {"basis": "test"}
    assert back.history_ == m.history_ and back.n_features_in_ == 36
    back.fit(X, M, epochs=1)  # a working model with its own lock
    # a corrupted payload is refused by the file's checksum
    state = m.__getstate__()
    raw = bytearray(state["_model_file"])
    i = raw.index(b"param/")
    raw[i + 200] ^= 0xFF
    state["_model_file"] = bytes(raw)
    broken = AssociativeVAE.__new__(AssociativeVAE)
    with pytest.raises(ValueError):
        broken.__setstate__(state)


def test_vae_is_a_multi_output_regressor():
    X, M, _, writers = pairs(48)
    m = vae(epochs=2)
    hist = m.fit(X, M)  # fit(X, y): the history comes back, as before
    assert hist["epochs"] == 2 and m.history_ is hist
    assert m.predict(X).shape == M.shape
    np.testing.assert_array_equal(m.predict(X), m.image_to_motion(X))
    assert m.score(X, M) == pytest.approx(r2_score(M, m.predict(X)))
    assert len(m.fit(X, M, epochs=1)["train"]["total"]) == 1  # fit's own arguments still win
    s = cross_val_score(vae(), X, M, groups=writers, cv=GroupKFold(n_splits=4))
    assert s.shape == (4,) and np.all(np.isfinite(s))
    grid = GridSearchCV(vae(), {"latent_dim": [2, 3], "epochs": [1, 2]}, cv=GroupKFold(n_splits=2))
    grid.fit(X, M, groups=writers)
    assert set(grid.best_params_) == {"latent_dim", "epochs"}
    assert grid.best_estimator_.latent_dim == grid.best_params_["latent_dim"]
    assert grid.predict(X).shape == M.shape


def test_r2_matches_sklearn():
    from sklearn.metrics import r2_score as sk_r2

    rng = np.random.default_rng(3)
    y = rng.normal(size=(30, 4))
    y[:, 2] = 1.0  # a constant column
    p = y + rng.normal(scale=0.3, size=y.shape)
    assert r2_score(y, p) == pytest.approx(sk_r2(y, p))
    p[:, 2] = 1.0
    assert r2_score(y, p) == pytest.approx(sk_r2(y, p))


def test_baselines_in_cv_with_groups():
    X, M, labels, writers = pairs(48)
    cv = GroupKFold(n_splits=4)
    for model in (PaperBaseline("full", candidates=(1, 2), threads=1), NearestNeighbourBaseline(1)):
        s = cross_val_score(model, X, M, groups=writers, cv=cv)
        assert s.shape == (4,) and np.all(np.isfinite(s)) and s.mean() > 0, type(model).__name__
    s = cross_val_score(ClassMeanOracle(), labels, M, groups=writers, cv=cv)
    assert s.shape == (4,) and s.mean() > 0
    grid = GridSearchCV(NearestNeighbourBaseline(), {"k": [1, 3]}, cv=cv).fit(X, M, groups=writers)
    assert grid.best_params_["k"] in (1, 3)
    # the oracle's two argument orders give the same model
    a, b = ClassMeanOracle().fit(labels, M), ClassMeanOracle().fit(M, labels)
    np.testing.assert_array_equal(a.means_, b.means_)
    # the fitted-parts constructor still makes a fitted baseline; clone gives an unfitted one
    full = fit_paper_baselines(X, M, variants=("full",), candidates_full=(2,), candidates_diag=(2,), progress=False)[
        "full"
    ]
    assert full.predict(X).shape == M.shape and full.get_params(deep=False)["name"] == "full"
    twin = clone(full)
    assert not twin.__sklearn_is_fitted__() and twin.gmm is None
    assert twin.fit(X, M).predict(X).shape == M.shape


def test_reader_is_a_classifier():
    from assocvae import data

    samples = data.generate_synthetic(6, classes="ac", n_writers=3, n_times=60, threads=1)
    hs = data.HandwritingSet.from_samples(samples, progress=False, threads=1)
    r = LetterReader(hidden=8, epochs=2, jitter=False)
    s = cross_val_score(r, hs.images, hs.labels, groups=hs.writers, cv=GroupKFold(n_splits=3))
    assert s.shape == (3,) and np.all((s >= 0) & (s <= 1))
    back = pickle.loads(pickle.dumps(r.fit(hs.images, hs.labels)))
    np.testing.assert_array_equal(back.predict(hs.images), r.predict(hs.images))


#: checks that cannot pass because the package refuses the input on purpose (check name -> why)
EXPECTED_FAILED = {
    "check_dtype_object": "arrays of dtype object are refused with TypeError by every public function "
    "(tests/test_bad_inputs.py), not read as numbers",
}


def test_gaussian_mixture_passes_check_estimator():
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*does not inherit from `sklearn.base.BaseEstimator`")
        results = check_estimator(GaussianMixture(), expected_failed_checks=EXPECTED_FAILED, on_fail=None, on_skip=None)
        pca_results = check_estimator(PCA(), expected_failed_checks=EXPECTED_FAILED, on_fail=None, on_skip=None)
    status = {r["check_name"]: r["status"] for r in results}
    failed = sorted(k for k, v in status.items() if v == "failed")
    assert failed == [], failed
    assert status["check_dtype_object"] == "xfail"
    assert status["check_do_not_raise_errors_in_init_or_set_params"] == "passed"
    assert sum(v == "passed" for v in status.values()) >= 35
    # PCA too: object arrays are its one expected failure
    pca_status = {r["check_name"]: r["status"] for r in pca_results}
    assert sorted(k for k, v in pca_status.items() if v == "failed") == []
    assert pca_status["check_dtype_object"] == "xfail"
    assert pca_status["check_do_not_raise_errors_in_init_or_set_params"] == "passed"


def test_docs_example_runs(capsys):
    """The fenced python block of docs/sklearn.md, run as it stands."""
    text = DOCS.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    scope: dict = {}
    exec(compile(blocks[0], str(DOCS), "exec"), scope)
    out = capsys.readouterr().out
    for name in ("aVAE", "GMM full + PCA", "nearest neighbour", "class mean (oracle)"):
        assert re.search(rf"^{re.escape(name)} +R\^2 +-?\d", out, flags=re.M), out
    assert "best:" in out
    assert len(scope["scores"]) == 4 and all(len(s) == 4 for s in scope["scores"].values())
    assert scope["scores"]["class mean (oracle)"].mean() > 0.5
