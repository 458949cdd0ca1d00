"""The nearest-neighbour baseline and the class-mean oracle: exact, deterministic, saved and loaded."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, nearest_neighbours


def _brute(Q, R, k, metric="euclidean"):
    if metric == "cosine":
        Qn = Q / np.linalg.norm(Q, axis=1, keepdims=True)
        Rn = R / np.linalg.norm(R, axis=1, keepdims=True)
        D = 1.0 - Qn @ Rn.T
    else:
        D = np.sqrt(((Q[:, None, :] - R[None, :, :]) ** 2).sum(-1))
    idx = np.stack([np.lexsort((np.arange(len(R)), d))[:k] for d in D])
    return np.take_along_axis(D, idx, axis=1), idx


@pytest.mark.parametrize("metric", ["euclidean", "cosine"])
@pytest.mark.parametrize("k", [1, 3, 7])
def test_nearest_neighbours_match_brute_force(metric, k):
    rng = np.random.default_rng(k)
    R = rng.random((300, 40))
    Q = rng.random((57, 40))
    d, i = nearest_neighbours(Q, R, k, metric=metric, chunk=16)
    bd, bi = _brute(Q, R, k, metric)
    np.testing.assert_array_equal(i, bi)
    np.testing.assert_allclose(d, bd, rtol=1e-9, atol=1e-12)


def test_ties_go_to_the_lower_index_and_self_is_excluded():
    R = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    d, i = nearest_neighbours(np.array([[1.0, 0.0]]), R, 3)
    assert i.tolist() == [[1, 3, 0]] and d[0, :2].tolist() == [0.0, 0.0]
    d, i = nearest_neighbours(R, R, 1, exclude_self=True)
    assert i[:, 0].tolist() == [1, 3, 0, 1]
    # near-duplicates that float32 products cannot tell apart are ranked exactly
    base = np.full((1, 784), 0.5)
    far = base + 1e-4
    near = base + 1e-5
    R = np.vstack([far, near])
    d, i = nearest_neighbours(base, R, 1)
    assert i[0, 0] == 1
    with pytest.raises(ValueError, match="k"):
        nearest_neighbours(base, R, 3)
    with pytest.raises(ValueError, match="metric"):
        nearest_neighbours(base, R, 1, metric="manhattan")
    with pytest.raises(ValueError, match="all-zero"):
        nearest_neighbours(np.zeros((1, 784)), R, 1, metric="cosine")


def test_nn_baseline_copies_and_averages(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.random((50, 30)).astype(np.float32)
    M = rng.normal(size=(50, 5))
    nn1 = NearestNeighbourBaseline(1).fit(X, M)
    # a training image gets its own motion back
    np.testing.assert_array_equal(nn1.predict(X[:10]), M[:10])
    q = X[:5] + 0.01
    _, idx = _brute(q.astype(np.float64), X.astype(np.float64), 4)
    nn4 = NearestNeighbourBaseline(4).fit(X, M)
    np.testing.assert_allclose(nn4.predict(q), M[idx].mean(axis=1), rtol=1e-12)
    assert "4 nearest" in nn4.name and "pixels" in nn1.name
    nnd = NearestNeighbourBaseline(4, weights="distance").fit(X, M)
    np.testing.assert_array_equal(nnd.predict(X[:3]), M[:3])  # exact matches take all the weight
    # a learned embedding
    nnp = NearestNeighbourBaseline(1, embedding="pca:5").fit(X, M)
    assert nnp.predict(X[:3]).shape == (3, 5) and "PCA-5" in nnp.name
    for m in (nn1, nnd, nnp):
        back = NearestNeighbourBaseline.load(m.save(tmp_path / f"{m.k}{m.embedding}.npz"))
        np.testing.assert_array_equal(back.predict(q), m.predict(q))
        assert back.settings() == m.settings()
    with pytest.raises(ValueError, match="embedding"):  # the arguments are checked by fit
        NearestNeighbourBaseline(1, embedding="umap").fit(X, M)
    with pytest.raises(ValueError, match="neighbours for only"):
        NearestNeighbourBaseline(60).fit(X, M)
    with pytest.raises(RuntimeError, match="not fitted"):
        NearestNeighbourBaseline(1).predict(X)
    with pytest.raises(ValueError, match="images"):
        nn1.predict(X[:, :10])


def test_class_mean_oracle(tmp_path):
    M = np.array([[1.0, 2.0], [3.0, 4.0], [10.0, 0.0]])
    o = ClassMeanOracle().fit(M, ["a", "a", "b"])
    np.testing.assert_array_equal(o.predict(["b", "a"]), [[10.0, 0.0], [2.0, 3.0]])
    back = ClassMeanOracle.load(o.save(tmp_path / "cm.npz"))
    np.testing.assert_array_equal(back.predict(["a"]), [[2.0, 3.0]])
    assert "oracle" in o.name
    with pytest.raises(ValueError, match="'z' was not in the training data"):
        o.predict(["z"])
    with pytest.raises(ValueError, match="labels"):
        ClassMeanOracle().fit(M, ["a"])


def test_fast_on_a_unipen_sized_search():
    """All training letters against a test split: a UniPen-sized search is a few matrix products."""
    rng = np.random.default_rng(1)
    R = (rng.random((20000, 784)) < 0.15).astype(np.float32)
    Q = R[:500] + 0.0
    d, i = nearest_neighbours(Q, R, 1)
    np.testing.assert_array_equal(i[:, 0], np.arange(500))
    assert np.all(d == 0)
