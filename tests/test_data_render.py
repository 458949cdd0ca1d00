"""Preprocessing (resample, normalise) and rendering properties."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import data


def _circle(n=300, r=1.0, aspect=1.0):
    t = np.linspace(0, 2 * np.pi, n)
    return np.stack([r * np.cos(t), aspect * r * np.sin(t)], axis=1)


def test_resample_equal_arc_length():
    rng = np.random.default_rng(0)
    p = np.cumsum(rng.normal(size=(57, 2)), axis=0)
    q = data.resample(p, 100, normalize=False)
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    total = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    assert q.shape == (100, 2)
    np.testing.assert_allclose(q[0], p[0])
    np.testing.assert_allclose(q[-1], p[-1])
    # points lie on the polyline at s = j L / 99: compare with a numpy reference
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    target = np.linspace(0, total, 100)
    ref = np.stack([np.interp(target, s, p[:, 0]), np.interp(target, s, p[:, 1])], axis=1)
    np.testing.assert_allclose(q, ref, atol=1e-9)
    assert seg.max() <= total / 99 + 1e-9


def test_normalise_box_and_centre():
    q = data.resample(_circle(aspect=0.5) * 7 + 3, 100)
    np.testing.assert_allclose(q.mean(axis=0), 0, atol=1e-12)
    assert np.isclose(np.abs(q).max(), 1.5)
    assert np.abs(q[:, 1]).max() < 0.8  # aspect kept
    np.testing.assert_allclose(data.normalize(_circle(100) * 3), data.resample(_circle(100) * 3, 100), atol=0.05)


def test_resample_degenerate_and_bad():
    q = data.resample(np.ones((5, 2)), 10)
    assert np.all(q == 0)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        data.resample(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        data.resample([np.zeros((3, 2)), np.array([[0, 0], [np.nan, 1.0]])])
    with pytest.raises(ValueError, match="n_points"):
        data.resample(np.zeros((5, 2)), 1)


def test_preprocess_samples():
    s = [data.Sample("o", "w", (_circle() * 5,), "x"), data.Sample("l", "w", (np.array([[0, 0], [0, 2.0]]),), "x")]
    x = data.preprocess(s)
    assert x.shape == (2, 100, 2) and x.dtype == np.float64
    assert np.allclose(x[1, :, 0], 0) and np.isclose(np.abs(x[1]).max(), 1.5)
    with pytest.raises(TypeError):
        data.preprocess([np.zeros((3, 2))])


def test_render_properties():
    strokes = data.resample([_circle(), _circle(aspect=0.4), np.array([[0, -1.0], [0, 1.0]])], 100)
    img = data.render(strokes)
    assert img.shape == (3, 784) and img.dtype == np.float32
    assert img.min() >= 0 and img.max() <= 1
    im = img.reshape(3, 28, 28)
    ink = im > 0.05
    # the longer side touches both edges, the character is centred
    for k in range(3):
        rows = np.flatnonzero(ink[k].any(axis=1))
        cols = np.flatnonzero(ink[k].any(axis=0))
        assert rows[0] == 0 and rows[-1] == 27 or cols[0] == 0 and cols[-1] == 27
        assert abs((rows[0] + rows[-1]) / 2 - 13.5) <= 1 and abs((cols[0] + cols[-1]) / 2 - 13.5) <= 1
    # a flat ellipse keeps its aspect: fewer inked rows than columns
    assert ink[1].any(axis=1).sum() < ink[1].any(axis=0).sum() - 5
    # ink fraction = pen-swept area / crop area; crop side = 400 + 12 px for a full-height stroke
    side = 400 + 12
    ring = np.pi * 400 * 12 / side**2
    bar = (400 * 12 + np.pi * 6**2) / side**2
    assert abs(img[0].mean() - ring) < 0.05 * ring
    assert abs(img[2].mean() - bar) < 0.1 * bar
    # each row of the vertical bar holds one pen width of ink: 12 / 412 * 28 pixels
    np.testing.assert_allclose(im[2, 5:23].sum(axis=1), 12 / side * 28, rtol=0.05)


def test_render_single_and_multistroke_and_point():
    one = data.render(_circle(100), flat=False)
    assert one.shape == (28, 28)
    multi = data.render([[np.array([[-1.0, 0], [1.0, 0]]), np.array([[0, -1.0], [0, 1.0]])]])
    cross = multi.reshape(28, 28)
    assert cross[14].mean() > 0.5 and cross[:, 14].mean() > 0.5
    dot = data.render([np.zeros((1, 2))]).reshape(28, 28)
    assert dot.mean() > 0.7 and dot[0, 0] < dot[14, 14]


def test_engine_matches_opencv_reference():
    rng = np.random.default_rng(1)
    strokes = data.resample([np.cumsum(rng.normal(size=(40, 2)), axis=0) for _ in range(50)], 100)
    a = data.render(strokes)
    b = data.render(strokes, backend="opencv")
    assert np.abs(a - b).mean() < 0.03
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.9


def test_render_deterministic_over_threads():
    rng = np.random.default_rng(2)
    strokes = data.resample([np.cumsum(rng.normal(size=(30, 2)), axis=0) for _ in range(300)], 100)
    np.testing.assert_array_equal(data.render(strokes, threads=1), data.render(strokes, threads=2))


def test_render_bad_input():
    with pytest.raises(ValueError, match=r"\(N, n, 2\)"):
        data.render(np.zeros((4, 100, 3)))
    with pytest.raises(ValueError, match="NaN"):
        data.render(np.full((1, 5, 2), np.nan))
    with pytest.raises(TypeError):
        data.render("abc")
    with pytest.raises(ValueError, match="size"):
        data.render(np.zeros((5, 2)), size=1)
    with pytest.raises(ValueError, match="backend"):
        data.render(np.zeros((5, 2)), backend="gl")
    with pytest.raises(ValueError, match="empty"):
        data.render([[]])


def test_engine_boundary_checks():
    from assocvae import _core

    core = _core.data
    with pytest.raises(ValueError, match="axis 1"):
        core.resample(np.zeros((5, 3)), np.array([0, 5]), 10, True, 0)
    with pytest.raises(ValueError, match="end at the number of points"):
        core.resample(np.zeros((5, 2)), np.array([0, 4]), 10, True, 0)
    with pytest.raises(ValueError, match="increase strictly"):
        core.render(np.zeros((5, 2)), np.array([0, 0, 5]), np.array([0, 2]))
    with pytest.raises(ValueError, match="axis 1"):
        core.sl_synthesize(np.zeros((2, 5)), np.array([0, 2]))
    with pytest.raises(ValueError, match="sigma"):
        core.sl_synthesize(np.array([[1.0, 0, -1, -0.5, 0, 0]]), np.array([0, 1]))
    with pytest.raises(ValueError, match="rates"):
        core.sl_extract(np.zeros((8, 2)), np.array([0, 8]), np.array([100.0, 100.0]))
    with pytest.raises(TypeError):
        core.resample("x", np.array([0, 1]), 10, True, 0)
