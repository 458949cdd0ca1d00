"""Figures: image grids, 3-D Cartesian letters, and the paper's Figures 4-6.

All functions take plain arrays and return a matplotlib ``Figure``; nothing
is shown. :func:`save_figure` writes a figure atomically. The non-interactive
Agg backend is used unless another backend was already selected.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._io import atomic_write
from ._validate import as_array, check_int

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

__all__ = [
    "save_figure",
    "image_grid",
    "plot_letter_3d",
    "motion_from_images_figure",
    "model_comparison_figure",
    "occlusion_figure",
    "latent_grid_figure",
    "training_curve_figure",
    "latent_scatter_figure",
    "principal_plane",
]


def _plt() -> ModuleType:
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg", force=False)
        except Exception:  # pragma: no cover - backend already fixed by the user
            pass
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Save ``fig`` to ``path`` (format from the suffix) atomically and close it."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    _plt().close(fig)
    return atomic_write(path, lambda f: f.write(buf.getvalue()))


def _as_images(images: ArrayLike, name: str = "images") -> np.ndarray:
    arr = as_array(images, name, dtype=np.float32, ndim=(2, 3))
    if arr.ndim == 2:
        side = int(round(np.sqrt(arr.shape[1])))
        if side * side != arr.shape[1]:
            raise ValueError(f"{name}: rows of {arr.shape[1]} values are not square images")
        arr = arr.reshape(-1, side, side)
    return arr


def _paths(paths: ArrayLike, name: str, n: int) -> np.ndarray:
    p = as_array(paths, name, ndim=3)
    if p.shape[0] != n or p.shape[2] != 3:
        raise ValueError(f"{name}: expected shape ({n}, T, 3), got {p.shape}")
    return p


def _show(ax: Axes, image: np.ndarray, title: str | None = None) -> None:
    ax.imshow(1.0 - image, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.axis("off")
    if title is not None:
        ax.set_title(title, fontsize=8)


def image_grid(
    images: ArrayLike, labels: Sequence[str] | None = None, *, ncols: int = 10, title: str | None = None
) -> Figure:
    """A grid of grayscale images (ink = 1 shown dark on white)."""
    plt = _plt()
    imgs = _as_images(images)
    n = len(imgs)
    ncols = max(1, min(check_int(ncols, "ncols", min_value=1, max_value=1000), n))
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(1.1 * ncols, 1.25 * nrows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        ax.axis("off")
        if i < n:
            _show(ax, imgs[i], None if labels is None else str(labels[i]))
    if title:
        fig.suptitle(title)
    return fig


def plot_letter_3d(
    ax: Axes3D, path: ArrayLike, *, color: str = "C0", label: str | None = None, mark_start: bool = True
) -> Axes3D:
    """Draw a Cartesian pen path (T, 3) in metres on a 3-D axis."""
    p = as_array(path, "path", shape=(None, 3))
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=1.5, label=label)
    if mark_start:
        ax.scatter(p[:1, 0], p[:1, 1], p[:1, 2], color=color, s=12)
    ax.set_xlabel("x [m]", fontsize=7)
    ax.set_ylabel("y [m]", fontsize=7)
    ax.set_zlabel("z [m]", fontsize=7)
    ax.tick_params(labelsize=6)
    return ax


def _writer_view(ax: Axes3D) -> None:
    """View the writing plane so the letter reads upright (as the writer sees it).

    Letters are placed with (u, v) -> (-v, -u) in the robot's base frame
    (docs/design.md §5), so the view has -y to the right and -x up.
    """
    from matplotlib.ticker import MaxNLocator

    ax.view_init(elev=-90, azim=180)
    ax.set_zticks([])
    ax.set_zlabel("")
    # at most 3 ticks a side: a 5 cm letter in panels 2 inches wide otherwise prints labels
    # (-0.355 -0.360 ...) over one another
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(3))


def motion_from_images_figure(
    images: ArrayLike,
    paths_by_model: Mapping[str, np.ndarray],
    *,
    titles: Sequence[str] | None = None,
    panel_notes: Mapping[str, Sequence[str]] | None = None,
) -> Figure:
    """Figure 4: each input image next to the Cartesian letter each model derives from it.

    ``paths_by_model`` maps a model name to an array (N, T, 3) of pen paths;
    ``panel_notes`` optionally maps a model name to one short text per image
    (for example its shape error), written under that panel.
    """
    plt = _plt()
    imgs = _as_images(images)
    n = len(imgs)
    models = list(paths_by_model)
    paths = {m: _paths(paths_by_model[m], f"paths_by_model[{m!r}]", n) for m in models}
    cols = 1 + len(models)
    fig = plt.figure(figsize=(2.2 * cols, 2.1 * n))
    for i in range(n):
        _show(fig.add_subplot(n, cols, i * cols + 1), imgs[i], None if titles is None else str(titles[i]))
        for j, m in enumerate(models):
            ax3 = fig.add_subplot(n, cols, i * cols + 2 + j, projection="3d")
            plot_letter_3d(ax3, paths[m][i], color=f"C{j}")
            _writer_view(ax3)
            if i == 0:
                ax3.set_title(m, fontsize=8, pad=16)
            notes = (panel_notes or {}).get(m)
            if notes is not None:
                if len(notes) != n:
                    raise ValueError(f"panel_notes[{m!r}]: expected {n} texts, got {len(notes)}")
                ax3.text2D(0.5, -0.02, str(notes[i]), transform=ax3.transAxes, ha="center", va="top", fontsize=7)
    fig.tight_layout()
    return fig


def model_comparison_figure(
    errors_by_model: Mapping[str, Sequence[float]],
    *,
    ylabel: str = "basis-space error",
    per_sample: Mapping[str, Sequence[float]] | None = None,
) -> Figure:
    """Figure 5: the mean error per model, and its spread over the test samples.

    ``errors_by_model``: per model, one mean error per seed. The bars are
    their mean, the whiskers their standard deviation over seeds (none with
    one seed); the axis and the title say so. ``per_sample`` (optional): per
    model, the error of every test sample of one seed, drawn under the bars
    as a box per model (quartiles, whiskers at 1.5 interquartile ranges,
    the mean as a dot) so the spread the table's std describes is visible.
    """
    plt = _plt()
    names = list(errors_by_model)
    if not names:
        raise ValueError("errors_by_model: is empty")
    vals = [as_array(errors_by_model[k], f"errors_by_model[{k!r}]", ndim=1) for k in names]
    seed_counts = {len(v) for v in vals}
    if len(seed_counts) != 1:
        raise ValueError(f"errors_by_model: every model needs the same number of seeds, got {sorted(seed_counts)}")
    n_seeds = seed_counts.pop()
    means = [float(v.mean()) for v in vals]
    stds = [float(v.std(ddof=1)) if n_seeds > 1 else 0.0 for v in vals]
    spread = None
    if per_sample is not None:
        missing = [k for k in names if k not in per_sample]
        if missing:
            raise ValueError(f"per_sample: no errors for {missing}")
        spread = [as_array(per_sample[k], f"per_sample[{k!r}]", ndim=1) for k in names]
    width = 1.3 * len(names) + 1.5
    rows = 2 if spread else 1
    fig, axes = plt.subplots(rows, 1, figsize=(width, 3.6 * rows), squeeze=False)
    ax = axes[0, 0]
    colors = [f"C{i % 10}" for i in range(len(names))]
    ax.bar(range(len(names)), means, yerr=stds if n_seeds > 1 else None, capsize=4, color=colors)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=20, ha="right", fontsize=8)
    seeds = f"{n_seeds} seeds" if n_seeds > 1 else "1 seed"
    ax.set_ylabel(f"{ylabel}\n(mean over test samples, {seeds})", fontsize=8)
    ax.set_title(
        "mean; whiskers: std over seeds" if n_seeds > 1 else "mean (one seed: no spread over seeds)", fontsize=9
    )
    ax.grid(axis="y", alpha=0.3)
    if spread:
        ax = axes[1, 0]
        box = ax.boxplot(spread, positions=range(len(names)), widths=0.6, showfliers=False, patch_artist=True)
        for patch, c in zip(box["boxes"], colors):
            patch.set_facecolor(c)
            patch.set_alpha(0.5)
        ax.plot(range(len(names)), [float(v.mean()) for v in spread], "ko", ms=3)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(f"{ylabel}\n(per test sample, one seed)", fontsize=8)
        ax.set_title(f"spread over {len(spread[0])} test samples; dot: mean", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def training_curve_figure(history: Mapping[str, Mapping]) -> Figure:
    """The total loss per epoch (log scale) of a training history (``AssociativeVAE.fit``'s), train and
    validation."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3))
    drawn = 0
    for part in ("train", "validation"):
        curve = (history.get(part) or {}).get("total")
        if curve is not None and len(curve):
            ax.plot(as_array(curve, f"history[{part!r}]['total']", ndim=1), label=part)
            drawn += 1
    if not drawn:
        plt.close(fig)
        raise ValueError("history: has no 'train' or 'validation' losses")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    return fig


def occlusion_figure(
    occluded: ArrayLike,
    snapshots: ArrayLike,
    paths: ArrayLike,
    *,
    iterations: Sequence[int] = (3, 8, 13, 18),
    notes: Sequence[str] | None = None,
) -> Figure:
    """Figure 6: occluded input, recovered images at the given iterations, final Cartesian letter.

    ``snapshots`` is (N, len(iterations), 784) or (N, len(iterations), 28, 28); ``paths`` (N, T, 3);
    ``notes``: one short text per row (for example the shape error), under its motion panel.
    """
    plt = _plt()
    occ = _as_images(occluded, "occluded")
    snaps = as_array(snapshots, "snapshots", dtype=np.float32, ndim=(3, 4))
    n = len(occ)
    if snaps.shape[0] != n or snaps.shape[1] != len(iterations):
        raise ValueError(f"snapshots: expected shape ({n}, {len(iterations)}, ...), got {snaps.shape}")
    snaps = snaps.reshape(n, len(iterations), occ.shape[1], occ.shape[2])
    p = _paths(paths, "paths", n)
    cols = 2 + len(iterations)
    fig = plt.figure(figsize=(1.6 * cols, 1.7 * n))
    for i in range(n):
        _show(fig.add_subplot(n, cols, i * cols + 1), occ[i], "input" if i == 0 else None)
        for j, it in enumerate(iterations):
            _show(fig.add_subplot(n, cols, i * cols + 2 + j), snaps[i, j], f"iter {it}" if i == 0 else None)
        ax3 = fig.add_subplot(n, cols, i * cols + cols, projection="3d")
        plot_letter_3d(ax3, p[i])
        _writer_view(ax3)
        if i == 0:
            ax3.set_title("motion", fontsize=8, pad=16)
        if notes is not None:
            if len(notes) != n:
                raise ValueError(f"notes: expected {n} texts, got {len(notes)}")
            ax3.text2D(0.5, -0.02, str(notes[i]), transform=ax3.transAxes, ha="center", va="top", fontsize=7)
    fig.tight_layout()
    return fig


def latent_grid_figure(images: ArrayLike, paths: ArrayLike, *, nrows: int, ncols: int) -> Figure:
    """A grid of decoded images (top) and decoded Cartesian letters (bottom) over two latent axes.

    ``images`` (nrows*ncols, 784) and ``paths`` (nrows*ncols, T, 3), row-major over the grid.
    """
    plt = _plt()
    imgs = _as_images(images)
    p = as_array(paths, "paths", ndim=3)
    if p.shape[2] != 3:
        raise ValueError(f"paths: expected shape (N, T, 3), got {p.shape}")
    if len(imgs) != nrows * ncols or len(p) != nrows * ncols:
        raise ValueError(f"images/paths: expected {nrows * ncols} grid points, got {len(imgs)} and {len(p)}")
    fig = plt.figure(figsize=(1.2 * ncols * 2, 1.2 * nrows))
    for r in range(nrows):
        for c in range(ncols):
            k = r * ncols + c
            _show(fig.add_subplot(nrows, 2 * ncols, r * 2 * ncols + c + 1), imgs[k])
            ax2 = fig.add_subplot(nrows, 2 * ncols, r * 2 * ncols + ncols + c + 1)
            ax2.plot(-p[k, :, 1], -p[k, :, 0], lw=1)  # upright, as in _writer_view
            ax2.set_aspect("equal")
            ax2.axis("off")
    fig.suptitle("decoded images (left) and motions (right) over two latent dimensions", fontsize=9)
    return fig


def principal_plane(codes: ArrayLike, *, n: int = 5, extent: float = 2.0) -> np.ndarray:
    """A grid of latents over the plane of the codes' two largest principal directions.

    ``codes`` (N, d), d >= 2: the grid (n*n, d), row-major, runs through the
    codes' mean over +-``extent`` standard deviations along the first
    direction (rows) and the second (columns). With z = 16 two raw latent
    axes show little of the code; this plane shows the most.
    """
    z = as_array(codes, "codes", ndim=2)
    if z.shape[1] < 2 or z.shape[0] < 2:
        raise ValueError(f"codes: need at least 2 codes of at least 2 dimensions, got {z.shape}")
    n = check_int(n, "n", min_value=1, max_value=100)
    centre, axes, spread = _principal_axes(z)
    t = np.linspace(-extent, extent, n)
    grid = centre + np.repeat(t, n)[:, None] * spread[0] * axes[0] + np.tile(t, n)[:, None] * spread[1] * axes[1]
    return grid.astype(np.float32)


def _principal_axes(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, two principal directions (2, d) with a fixed sign, and their standard deviations."""
    z = np.asarray(z, dtype=np.float64)
    centre = z.mean(axis=0)
    _, s, vt = np.linalg.svd(z - centre, full_matrices=False)
    axes = vt[:2] * np.where(vt[:2, :].sum(axis=1, keepdims=True) < 0, -1.0, 1.0)  # sign: deterministic
    return centre, axes, s[:2] / np.sqrt(len(z))


def latent_scatter_figure(
    codes_by_modality: Mapping[str, np.ndarray], labels: ArrayLike, *, dims: tuple[int, int] | str = (0, 1)
) -> Figure:
    """Scatter of latent codes (N, d) per modality, coloured by class label.

    ``dims``: two latent indices, or ``"pca"``: every modality projected on the
    two principal directions of all codes together (one projection, so the
    modalities stay comparable).
    """
    plt = _plt()
    labels = np.asarray(labels)
    classes = sorted(set(labels.tolist()))
    cmap = plt.get_cmap("tab20", max(len(classes), 1))
    index = {c: i for i, c in enumerate(classes)}
    codes = {}
    for name, c in codes_by_modality.items():
        z = as_array(c, f"codes_by_modality[{name!r}]", ndim=2)
        if len(z) != len(labels):
            raise ValueError(f"codes_by_modality[{name!r}]: {len(z)} codes for {len(labels)} labels")
        codes[name] = z
    if isinstance(dims, str):
        if dims != "pca":
            raise ValueError(f"dims: two latent indices or 'pca', got {dims!r}")
        pooled = np.concatenate(list(codes.values()))
        if pooled.shape[1] < 2:
            raise ValueError(f"dims='pca' needs codes of at least 2 dimensions, got {pooled.shape[1]}")
        centre, axes, _ = _principal_axes(pooled)
        codes = {k: (z - centre) @ axes.T for k, z in codes.items()}
        names = ("first principal direction", "second principal direction")
        dims = (0, 1)
    else:
        names = (f"z{dims[0]}", f"z{dims[1]}")
    fig, axes_ = plt.subplots(1, len(codes), figsize=(4.2 * len(codes), 4), squeeze=False)
    for ax, (name, z) in zip(axes_.flat, codes.items()):
        colors = [cmap(index[c]) for c in labels.tolist()]
        ax.scatter(z[:, dims[0]], z[:, dims[1]], c=colors, s=4)
        ax.set_title(f"{name} codes", fontsize=9)
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
    fig.tight_layout()
    return fig
