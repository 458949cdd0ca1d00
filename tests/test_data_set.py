"""Synthetic generator, HandwritingSet splits and files."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import data
from assocvae._io import FileFormatError


@pytest.fixture(scope="module")
def small_set():
    return data.HandwritingSet.from_samples(
        data.generate_synthetic(30, seed=3), progress=False, meta={"source": "synthetic"}
    )


def test_synthetic_classes_and_determinism():
    a = data.generate_synthetic(5, seed=1)
    b = data.generate_synthetic(5, seed=1)
    c = data.generate_synthetic(5, seed=2)
    assert len(a) == 5 * len(data.SYNTHETIC_CLASSES)
    assert set(data.SYNTHETIC_CLASSES) >= set("0123456789") and "i" not in data.SYNTHETIC_CLASSES
    assert all(x.num_strokes == 1 and x.source == "synthetic" for x in a)
    assert all(np.array_equal(x.strokes[0], y.strokes[0]) for x, y in zip(a, b))
    assert not all(np.allclose(x.strokes[0], y.strokes[0]) for x, y in zip(a, c))
    # samples of a class vary, but stay close to their template
    zeros = data.preprocess([x for x in a if x.label == "0"])
    assert np.abs(zeros[0] - zeros[1]).max() > 1e-3
    tmpl = data.resample(data.synthesize(data.template_params("0")), 100)
    assert np.abs(zeros - tmpl).mean() < 0.3


def test_synthetic_bad_args():
    with pytest.raises(ValueError, match="no synthetic template"):
        data.generate_synthetic(2, classes=["i"])
    with pytest.raises(ValueError):
        data.generate_synthetic(0)
    with pytest.raises(TypeError):
        data.generate_synthetic(2.5)


def test_set_fields(small_set):
    h = small_set
    n = 30 * len(data.SYNTHETIC_CLASSES)
    assert len(h) == n
    assert h.strokes.shape == (n, 100, 2) and h.strokes.dtype == np.float64
    assert h.images.shape == (n, 784) and h.images.dtype == np.float32
    assert h.labels.dtype.kind == "U" and h.writers.dtype.kind == "U"
    assert set(h.class_counts().values()) == {30}
    it = h[5]
    assert it.stroke.shape == (100, 2) and isinstance(it.label, str)
    sub = h[np.array([0, 2, 4])]
    assert len(sub) == 3 and sub.labels[1] == h.labels[2]
    assert len(h[:10]) == 10 and len(h.subset(h.labels == "0")) == 30
    with pytest.raises(IndexError):
        h[len(h)]


def test_split_by_writer(small_set):
    tr, va, te = small_set.split_by_writer(seed=0)
    assert len(tr) + len(va) + len(te) == len(small_set)
    sets = [set(p.writers.tolist()) for p in (tr, va, te)]
    assert not (sets[0] & sets[1]) and not (sets[0] & sets[2]) and not (sets[1] & sets[2])
    assert all(sets)
    assert 0.65 < len(tr) / len(small_set) < 0.9
    again = small_set.split_by_writer(seed=0)
    assert np.array_equal(again[0].labels, tr.labels)
    other = small_set.split_by_writer(seed=1)
    assert set(other[2].writers.tolist()) != sets[2] or set(other[1].writers.tolist()) != sets[1]
    with pytest.raises(ValueError, match="fractions"):
        small_set.split_by_writer((0.5, 0.6))


def test_split_random(small_set):
    parts = small_set.split_random((0.8, 0.1, 0.1), seed=4)
    assert [len(p) for p in parts] == [
        int(round(0.8 * len(small_set))),
        int(round(0.9 * len(small_set))) - int(round(0.8 * len(small_set))),
        len(small_set) - int(round(0.9 * len(small_set))),
    ]


def test_save_load_roundtrip(small_set, tmp_path):
    p = small_set.save(tmp_path / "s.npz")
    h = data.HandwritingSet.load(p)
    np.testing.assert_array_equal(h.strokes, small_set.strokes)
    np.testing.assert_array_equal(h.images, small_set.images)
    np.testing.assert_array_equal(h.labels, small_set.labels)
    assert h.meta["source"] == "synthetic"
    raw = bytearray(p.read_bytes())
    (tmp_path / "t.npz").write_bytes(bytes(raw[: len(raw) // 2]))
    with pytest.raises(FileFormatError):
        data.HandwritingSet.load(tmp_path / "t.npz")


def test_set_validation():
    with pytest.raises(ValueError, match="labels"):
        data.HandwritingSet(np.zeros((2, 100, 2)), np.zeros((2, 784)), ["a"], ["w", "w"])
    with pytest.raises(ValueError, match="images"):
        data.HandwritingSet(np.zeros((1, 100, 2)), np.full((1, 784), 2.0), ["a"], ["w"])
