"""The letter-level metrics (shape error, image agreement, size, coherence) on paths with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import data, experiments
from assocvae.robot.writing import writing_targets


def _letters(n=6, seed=0):
    hs = data.HandwritingSet.from_samples(data.generate_synthetic(n, classes="abco", seed=seed))
    return hs


def test_shape_error_known_answers():
    rng = np.random.default_rng(0)
    path = np.cumsum(rng.normal(size=(3, 50, 2)), axis=1)
    z = np.zeros((3, 50, 1))
    p3 = np.concatenate([path, z], axis=2) / 1000.0  # metres
    np.testing.assert_allclose(experiments.shape_error_mm(p3, p3), 0.0, atol=1e-12)
    # the same letter written backwards, or starting elsewhere on a closed curve: no shape error
    np.testing.assert_allclose(experiments.shape_error_mm(p3[:, ::-1], p3), 0.0, atol=1e-12)
    ring = (
        np.stack([np.cos(np.linspace(0, 2 * np.pi, 60)), np.sin(np.linspace(0, 2 * np.pi, 60)), np.zeros(60)], axis=1)[
            None
        ]
        * 0.01
    )
    np.testing.assert_allclose(experiments.shape_error_mm(np.roll(ring, 17, axis=1), ring), 0.0, atol=1e-12)
    # ... while the point-by-point Cartesian error does see both
    assert np.linalg.norm(p3[:, ::-1] - p3, axis=2).mean() > 1e-3
    # a straight stroke shifted sideways by d scores d (in mm), in either argument order
    line = np.stack([np.linspace(0, 0.03, 40), np.zeros(40), np.zeros(40)], axis=1)[None]
    shifted = line + np.array([0.0, 0.0025, 0.0])
    np.testing.assert_allclose(experiments.shape_error_mm(shifted, line), 2.5, rtol=1e-12)
    np.testing.assert_allclose(experiments.shape_error_mm(line, shifted), 2.5, rtol=1e-12)
    # a shift out of the writing plane (z) is not a shape error
    np.testing.assert_allclose(experiments.shape_error_mm(line + [0, 0, 0.01], line), 0.0, atol=1e-12)
    # a half-length stroke: one direction 0, the other the mean gap of the missing half
    half = line[:, :20]
    e = experiments.shape_error_mm(half, line)[0]
    assert 1.0 < e < 6.0
    # chunking does not change the result
    big = np.concatenate([p3] * 5)
    np.testing.assert_array_equal(
        experiments.shape_error_mm(big, big[::-1], chunk=2), experiments.shape_error_mm(big, big[::-1])
    )
    with pytest.raises(ValueError, match="same number"):
        experiments.shape_error_mm(p3, p3[:2])


def test_letter_size_and_ratio():
    ring = np.stack(
        [
            np.cos(np.linspace(0, 2 * np.pi, 400, endpoint=False)),
            np.sin(np.linspace(0, 2 * np.pi, 400, endpoint=False)),
            np.zeros(400),
        ],
        axis=1,
    )[None]
    np.testing.assert_allclose(experiments.letter_size_mm(0.01 * ring), 10.0, rtol=1e-9)
    np.testing.assert_allclose(experiments.letter_size_mm(0.005 * ring + 0.3), 5.0, rtol=1e-9)


def test_rendered_true_path_reproduces_the_training_image():
    hs = _letters()
    targets = writing_targets(hs.strokes)  # the pen path a perfect motion draws
    rendered = experiments.render_paths(targets)
    assert rendered.shape == hs.images.shape
    iou = experiments.ink_iou(rendered, hs.images)
    assert iou.min() > 0.98, iou.min()
    # a mirrored letter does not
    mirrored = targets.copy()
    mirrored[..., 1] = 2 * targets[..., 1].mean(axis=1, keepdims=True) - targets[..., 1]
    assert experiments.ink_iou(experiments.render_paths(mirrored), hs.images).mean() < 0.8
    # IoU by hand
    a = np.zeros((2, 4))
    b = np.zeros((2, 4))
    a[0, :2] = 1
    b[0, 1:3] = 1
    np.testing.assert_allclose(experiments.ink_iou(a, b), [1 / 3, 1.0])


def test_score_predictions_with_every_metric():
    from assocvae.motion import BasisFeatures
    from assocvae.robot import Arm

    arm, bf = Arm.baxter_right(), BasisFeatures()
    rng = np.random.default_rng(3)
    xm = rng.normal(size=(4, 147)) * 0.01
    paths = experiments.motion_paths(xm, bf, arm)
    images = experiments.render_paths(paths)
    labels = np.array(list("abab"))
    clf = experiments.LetterClassifier(1, embedding="pixels").fit(images, labels)
    per = {}
    s = experiments.score_predictions(
        "same", xm, xm, paths, bf, arm, images=images, labels=labels, classifier=clf, per_sample=per
    )
    assert s.basis_error == 0 and s.cartesian_mm == 0 and s.shape_mm == 0
    assert s.image_iou == 1.0 and s.coherence == 1.0 and s.size_ratio == pytest.approx(1.0)
    assert set(per) >= {"shape_mm", "image_iou", "coherent"}
    s2 = experiments.score_predictions("other", xm[::-1], xm, paths, bf, arm)
    assert s2.shape_mm > 0 and np.isnan(s2.image_iou) and np.isnan(s2.coherence)
    with pytest.raises(ValueError, match="labels"):
        experiments.score_predictions("x", xm, xm, paths, bf, arm, classifier=clf)
    table = experiments.figure5_table([[s, s2]])
    assert "shape error [mm]" in table and "| other |" in table and "100.0 %" in table


def test_letter_classifier_on_real_letters(unipen_root):
    """Trained on some UniPen writers, it names most letters of the others."""
    samples = data.single_stroke(data.load_unipen(unipen_root, ("1a",)))
    hs = data.HandwritingSet.from_samples(samples)
    tr, te = data.writer_split_indices(hs.writers, (0.8, 0.2), seed=0)
    rng = np.random.default_rng(0)
    tr = np.sort(rng.choice(tr, min(len(tr), 4000), replace=False))
    te = np.sort(rng.choice(te, min(len(te), 800), replace=False))
    clf = experiments.LetterClassifier().fit(hs.images[tr], hs.labels[tr])
    acc = clf.score(hs.images[te], hs.labels[te])
    chance = np.max(np.unique(hs.labels[te], return_counts=True)[1]) / len(te)
    assert acc > 0.8 and acc > 3 * chance, (acc, chance)
    # shuffled training labels teach it nothing
    bad = experiments.LetterClassifier().fit(hs.images[tr], rng.permutation(hs.labels[tr]))
    assert bad.score(hs.images[te], hs.labels[te]) < 0.3
