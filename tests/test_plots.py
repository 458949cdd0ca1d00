import numpy as np
import pytest
from assocvae import plots


def _paths(n, t=50):
    s = np.linspace(0, 2 * np.pi, t)
    base = np.stack([np.cos(s), np.sin(s), np.zeros_like(s)], axis=1) * 0.03 + [0.8, -0.3, 0.25]
    return np.repeat(base[None], n, axis=0)


def test_figures_render_to_png(tmp_path):
    rng = np.random.default_rng(0)
    imgs = rng.random((3, 784)).astype(np.float32)
    figs = {
        "grid": plots.image_grid(imgs, ["a", "b", "c"]),
        "fig4": plots.motion_from_images_figure(imgs, {"VAE": _paths(3), "GMM": _paths(3)}),
        "fig5": plots.model_comparison_figure({"VAE": [1.0, 1.2], "GMM": [2.0, 2.5]}),
        "fig5_spread": plots.model_comparison_figure(
            {"VAE": [1.0, 1.2], "GMM": [2.0, 2.5]}, per_sample={"VAE": rng.random(30), "GMM": rng.random(30)}
        ),
        "fig6": plots.occlusion_figure(imgs, rng.random((3, 4, 784)), _paths(3)),
        "grid2": plots.latent_grid_figure(rng.random((4, 784)), _paths(4), nrows=2, ncols=2),
        "scatter": plots.latent_scatter_figure({"image": rng.normal(size=(3, 4))}, ["a", "b", "a"]),
        "scatter_pca": plots.latent_scatter_figure(
            {"image": rng.normal(size=(3, 4)), "motion": rng.normal(size=(3, 4))}, ["a", "b", "a"], dims="pca"
        ),
    }
    for name, fig in figs.items():
        out = plots.save_figure(fig, tmp_path / f"{name}.png")
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_inputs_are_checked():
    imgs = np.zeros((2, 784), np.float32)
    with pytest.raises(ValueError, match="paths_by_model"):
        plots.motion_from_images_figure(imgs, {"VAE": _paths(3)})
    with pytest.raises(ValueError, match="not square"):
        plots.image_grid(np.zeros((2, 10)))
    with pytest.raises(ValueError, match="snapshots"):
        plots.occlusion_figure(imgs, np.zeros((2, 3, 784)), _paths(2))


def test_principal_plane_spans_the_codes_largest_directions():
    rng = np.random.default_rng(3)
    d = 16
    q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    e0, e1 = q[:, 0], q[:, 1]
    centre = rng.normal(size=d)
    a, b, c = (rng.standard_normal(20000) for _ in range(3))
    codes = centre + 3.0 * a[:, None] * e0 + 1.0 * b[:, None] * e1 + 0.1 * c[:, None] * q[:, 2]
    grid = plots.principal_plane(codes, n=3, extent=2.0)
    assert grid.shape == (9, d) and grid.dtype == np.float32
    np.testing.assert_allclose(grid[4], centre, atol=0.05)  # the middle of the grid is the mean
    step_rows, step_cols = grid[7] - grid[4], grid[5] - grid[4]  # +2 sd along each direction
    assert abs(abs(step_rows @ e0) - 6.0) < 0.15 and abs(step_rows @ e1) < 0.15
    assert abs(abs(step_cols @ e1) - 2.0) < 0.1 and abs(step_cols @ e0) < 0.15
    np.testing.assert_array_equal(grid, plots.principal_plane(codes, n=3, extent=2.0))  # deterministic
    with pytest.raises(ValueError, match="at least 2"):
        plots.principal_plane(np.zeros((5, 1)))
    with pytest.raises(ValueError, match="dims"):
        plots.latent_scatter_figure({"image": codes[:4]}, list("abab"), dims="tsne")


def test_figure5_says_what_its_bars_are():
    rng = np.random.default_rng(1)
    fig = plots.model_comparison_figure(
        {"VAE": [0.30, 0.32, 0.31], "GMM": [0.40, 0.41, 0.39]},
        per_sample={"VAE": rng.random(50), "GMM": rng.random(50) + 1},
    )
    bars, boxes = fig.axes
    assert "std over seeds" in bars.get_title() and "3 seeds" in bars.get_ylabel()
    assert "50 test samples" in boxes.get_title() and "per test sample" in boxes.get_ylabel()
    np.testing.assert_allclose([p.get_height() for p in bars.patches], [0.31, 0.40])
    one = plots.model_comparison_figure({"VAE": [0.3]})
    assert len(one.axes) == 1 and "one seed" in one.axes[0].get_title()
    with pytest.raises(ValueError, match="same number of seeds"):
        plots.model_comparison_figure({"VAE": [0.3, 0.2], "GMM": [0.4]})
    with pytest.raises(ValueError, match="per_sample"):
        plots.model_comparison_figure({"VAE": [0.3], "GMM": [0.4]}, per_sample={"VAE": [0.1, 0.2]})


def test_figure4_panels_keep_their_tick_labels_apart():
    # a 5 cm letter in a 2-inch panel: at most 3 ticks a side, or the labels print over one another
    rng = np.random.default_rng(4)
    paths = np.stack([np.c_[0.8 + 0.05 * rng.random(40), -0.36 + 0.05 * rng.random(40), np.zeros(40)]] * 2)
    fig = plots.motion_from_images_figure(rng.random((2, 784)), {"VAE": paths})
    panels = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(panels) == 2
    fig.canvas.draw()
    for ax in panels:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            inside = [t for t in axis.get_majorticklocs() if lo <= t <= hi]
            assert 1 <= len(inside) <= 4
