"""Figure 4 for writers the model has never seen: 20 random test letters of the UniPen split.

For each letter: the input image, then the pen path written by eq. (6), by 1-NN (the nearest
training letter's motion) and by the package's default inference (ink-matched, then ink traced),
in the writing plane as a reader sees it (a dot where the pen starts). Reuses the work folder of
``benchmarks/quality_trace.py`` (its pairs, split and trained model), or with ``--run`` an
``assocvae run --preset paper`` folder (the paper preset's split and model)::

    PYTHONPATH=python .venv/bin/python benchmarks/figure4_unseen.py --work /work/qr
    PYTHONPATH=python .venv/bin/python benchmarks/figure4_unseen.py --run /work/paper_run --work /tmp/x \
        --figure benchmarks/results/paper_preset/figure4_unseen_writers.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "python"))

import quality_real as qr  # noqa: E402
from assocvae import experiments  # noqa: E402
from assocvae.baselines import NearestNeighbourBaseline  # noqa: E402
from assocvae.inference import image_to_motion  # noqa: E402
from quality_trace import add_split_arguments, split_and_model  # noqa: E402


def main(argv=None) -> int:
    ap = qr.build_parser()
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", default=str(HERE / "results" / "inference" / "figure4_unseen_writers.png"))
    add_split_arguments(ap)
    args = ap.parse_args(argv)
    work = Path(args.work)
    _hs, pairs, features, arm, (_tr, _va, te), rows, vae = split_and_model(args, work)
    pick = np.sort(np.random.default_rng(args.seed).choice(te, args.n, replace=False))
    x = pairs.images[pick]
    traced = image_to_motion(x, vae, features=features, arm=arm)  # the package's default inference
    nn = NearestNeighbourBaseline(1).fit(pairs.images[rows], pairs.xm[rows])
    motions = {
        "eq. (6)": vae.image_to_motion(x),
        "1-NN": nn.predict(x),
        "default (traced)": traced.xm,
    }
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows = 1 + len(motions)
    fig, axes = plt.subplots(n_rows, args.n, figsize=(1.1 * args.n, 1.25 * n_rows))
    truth = pairs.path[pick]
    for j in range(args.n):
        axes[0, j].imshow(x[j].reshape(28, 28), cmap="gray_r", vmin=0, vmax=1)
        axes[0, j].set_title(f"'{pairs.labels[pick[j]]}'", fontsize=8)
        for i, (name, xm) in enumerate(motions.items(), start=1):
            p = experiments.motion_paths(xm[j : j + 1], features, arm)
            sh = experiments.shape_error_mm(p, truth[j : j + 1])[0]
            uv = arm.writing_plane.letter_coordinates(p[0])
            ax = axes[i, j]
            ax.plot(uv[:, 0], uv[:, 1], color=f"C{i - 1}", lw=1.2)
            ax.plot(uv[0, 0], uv[0, 1], "o", color="k", ms=2.5)
            ax.set_aspect("equal")
            ax.set_xlim(-1.8, 1.8)
            ax.set_ylim(-1.8, 1.8)
            ax.text(0.5, -0.08, f"{sh:.1f} mm", transform=ax.transAxes, ha="center", va="top", fontsize=6)
            if j == 0:
                ax.set_ylabel(name, fontsize=8)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(
        f"{args.n} random letters of writers outside the training set (UniPen{', paper preset' if args.run else ''}); "
        "shape error under each path",
        fontsize=9,
    )
    fig.tight_layout()
    path = Path(args.figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
