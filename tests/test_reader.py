"""The letter reader (assocvae.reader): glyphs, features, a fit that learns, save/load, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import data
from assocvae.reader import GLYPH_GROUPS, LetterReader, glyph, hog_features


def test_glyph_folds_case_and_merges_the_groups():
    assert glyph(["A", "a", "b", "O", "o", "0", "l", "I", "1", "Q", "9", "x"]).tolist() == [
        "a",
        "a",
        "b",
        "0",
        "0",
        "0",
        "1",
        "1",
        "1",
        "9",
        "9",
        "x",
    ]
    assert len(GLYPH_GROUPS) <= 6
    # a character belongs to one group at most
    chars = [c.lower() for g in GLYPH_GROUPS for c in g]
    assert len(chars) == len(set(chars))


def test_hog_features_shape_and_shift_sensitivity():
    hs = data.HandwritingSet.from_samples(data.generate_synthetic(2, classes="abc", seed=0))
    f = hog_features(hs.images)
    assert f.shape == (len(hs), 1816) and f.dtype == np.float32 and np.isfinite(f).all()
    # an image and its mirror differ; the blank image gives zero gradients
    mirror = hs.images.reshape(-1, 28, 28)[:, :, ::-1].reshape(len(hs), -1)
    assert np.abs(hog_features(mirror) - f).max() > 0.1
    assert np.abs(hog_features(np.zeros((1, 784)))[:, :1620]).max() == 0.0


@pytest.fixture(scope="module")
def synthetic():
    hs = data.HandwritingSet.from_samples(data.generate_synthetic(40, classes="acelosz2", seed=0))
    return hs


def test_reader_learns_synthetic_letters_and_is_deterministic(synthetic):
    hs = synthetic
    rng = np.random.default_rng(0)
    idx = rng.permutation(len(hs))
    tr, te = idx[: len(hs) * 3 // 4], idx[len(hs) * 3 // 4 :]
    lab = hs.labels.astype(str)
    r = LetterReader(epochs=8, hidden=64, seed=1).fit(hs.images[tr], lab[tr])
    acc = r.score(hs.images[te], lab[te])
    assert acc > 0.8, acc  # chance: 1/7 (o and 0 are one glyph; here only o)
    assert set(r.classes_) == set(glyph(lab))
    p = r.predict_proba(hs.images[te[:5]])
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-5)
    again = LetterReader(epochs=8, hidden=64, seed=1).fit(hs.images[tr], lab[tr])
    np.testing.assert_array_equal(again.predict_proba(hs.images[te]), r.predict_proba(hs.images[te]))
    # a test that can fail: a reader trained on shuffled labels reads no better than chance
    shuffled = LetterReader(epochs=8, hidden=64, seed=1).fit(hs.images[tr], rng.permutation(lab[tr]))
    assert shuffled.score(hs.images[te], lab[te]) < 0.5


def test_reader_save_load_round_trip_and_corruption(synthetic, tmp_path):
    hs = synthetic
    lab = hs.labels.astype(str)
    r = LetterReader(epochs=2, hidden=16).fit(hs.images, lab)
    path = r.save(tmp_path / "reader.npz")
    back = LetterReader.load(path)
    np.testing.assert_array_equal(back.predict(hs.images), r.predict(hs.images))
    assert repr(back) == repr(r)
    # a reader that only folds case keeps its groups through the file
    plain = LetterReader(epochs=1, hidden=8, groups=()).fit(hs.images, lab)
    assert LetterReader.load(plain.save(tmp_path / "plain.npz")).groups == ()
    assert plain.glyph(["O", "0", "l"]).tolist() == ["o", "0", "l"]
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "bad.npz").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="bad.npz"):
        LetterReader.load(tmp_path / "bad.npz")


def test_reader_bad_input(synthetic):
    hs = synthetic
    with pytest.raises(RuntimeError, match="not fitted"):
        LetterReader().predict(hs.images[:2])
    with pytest.raises(ValueError, match="labels"):
        LetterReader(epochs=1).fit(hs.images[:10], hs.labels[:9])
    with pytest.raises(ValueError, match="images"):
        LetterReader(epochs=1).fit(np.full((4, 784), np.nan), ["a"] * 4)
    with pytest.raises(ValueError, match="28x28"):
        hog_features(np.zeros((2, 700)))
    with pytest.raises(ValueError, match="hidden"):  # the arguments are checked by fit
        LetterReader(hidden=0).fit(hs.images[:4], ["a", "b", "a", "b"])
    with pytest.raises(ValueError, match="groups"):
        LetterReader(groups="0o").fit(hs.images[:4], ["a", "b", "a", "b"])
    with pytest.raises(ValueError, match="labels"):
        glyph("a")
