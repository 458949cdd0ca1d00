"""The README's picture: letter images, the arm motion the model derives from each, the letter it writes.

    PYTHONPATH=python python scripts/readme_figure.py [--report REPORT] [--out docs/_static/readme.png]

Without ``--report`` it first runs a small main job (``RunConfig.quick`` with more letters and
epochs, on the built-in synthetic letters: no download) into a temporary folder; with it, it uses that run's model and
motion pairs. The letters are test letters of the run's writer-independent split (writers the model
never saw), one per class of ``--classes`` where present. The motion is the package's default
inference (``assocvae.inference.image_to_motion``); the written letter is its pen path in the writing plane, seen as
the writer sees the paper, over the demonstration's (the iLQR motion of the letter) in grey. Saved
with ``assocvae.plots.save_figure``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _pick(labels: np.ndarray, test: np.ndarray, classes: str, n: int) -> np.ndarray:
    """One test letter per class of ``classes`` (in that order), then others, ``n`` in all."""
    picks = [int(test[labels[test] == c][0]) for c in classes if np.any(labels[test] == c)]
    picks += [int(i) for i in test if int(i) not in picks]
    return np.array(picks[:n])


def draw(report: Path, out: Path, *, classes: str, n: int) -> Path:
    """Draw the figure from the model and pairs of ``report`` into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from assocvae import plots
    from assocvae.data import writer_split_indices
    from assocvae.experiments import writing_plane_mm
    from assocvae.inference import image_to_motion
    from assocvae.motions_gen import MotionPairs

    pairs = MotionPairs.load(report / "pairs.npz")
    _, _, test = writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    pick = _pick(pairs.labels, test, classes, n)
    motion = image_to_motion(pairs.images[pick], report / "models" / "vae.npz")
    t = np.arange(motion.q.shape[1]) * 0.01  # 100 steps of 10 ms

    def as_written(paths: np.ndarray) -> np.ndarray:
        """Pen paths in the writing plane, in mm, as the writer sees the paper: letters are placed
        with (u, v) -> (-v, -u) (docs/design.md §5), so right is -y and up is -x."""
        xy = writing_plane_mm(paths)
        return np.stack([-xy[..., 1], -xy[..., 0]], axis=-1)

    written, shown = as_written(motion.path), as_written(pairs.path[pick])
    fig, axes = plt.subplots(len(pick), 3, figsize=(7.5, 2.3 * len(pick)), gridspec_kw={"width_ratios": [1, 1.6, 1]})
    axes = np.atleast_2d(axes)
    for row, i in enumerate(pick):
        ax = axes[row, 0]
        ax.imshow(1.0 - pairs.images[i].reshape(28, 28), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax = axes[row, 1]
        ax.plot(t, motion.q[row], lw=1.2)
        ax.set_xlabel("time [s]", fontsize=7)
        ax.set_ylabel("joint angles [rad]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax = axes[row, 2]
        centre = written[row].mean(axis=0)
        ax.plot(*(shown[row] - centre).T, color="0.8", lw=3, label="demonstration")
        ax.plot(*(written[row] - centre).T, color="C3", lw=1.5, label="written")
        ax.plot(*(written[row, 0] - centre), "o", color="C3", ms=4)  # where the pen starts
        ax.set_aspect("equal")
        ax.set_xlabel("mm", fontsize=7)
        ax.tick_params(labelsize=6)
    for ax, title in zip(axes[0], ("the image (28 x 28)", "the motion the model derives", "the letter the arm writes")):
        ax.set_title(title, fontsize=9)
    axes[-1, 2].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=2, frameon=False)
    fig.tight_layout()
    return plots.save_figure(fig, out, dpi=100)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--report", type=Path, help="an assocvae run folder to reuse (default: a fresh quick run)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "_static" / "readme.png")
    ap.add_argument("--classes", default="2ae", help="classes of the letters drawn, one row each")
    ap.add_argument("--letters", type=int, default=3, help="rows")
    args = ap.parse_args(argv)
    if any((ROOT / "python" / "assocvae").glob("_core*.so")):  # the checkout's in-place build, else the installed one
        sys.path.insert(0, str(ROOT / "python"))
    if args.report is not None:
        print(draw(args.report, args.out, classes=args.classes, n=args.letters))
        return 0
    from assocvae.pipeline import RunConfig, run_main_job

    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report"
        # the quick run's settings, with more letters and epochs: about a minute on two cores
        config = RunConfig.quick(per_class=30, epochs=60, gmm=False, cem_images=0, progress=False)
        run_main_job(config, report)
        print(draw(report, args.out, classes=args.classes, n=args.letters))
    return 0


if __name__ == "__main__":
    sys.exit(main())
