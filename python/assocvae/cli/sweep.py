"""``assocvae sweep CONFIG.toml``: a grid or random search over the associative VAE's settings on Ray Tune.

assocvae sweep study.toml --out sweep/ [--ray [ADDRESS]] [--ray-cpus N] [--restart]

Started again with the same file and ``--out`` after being stopped (even killed
in the middle of a trial), it continues: finished trials are not trained again,
an interrupted one continues from its last rung.

The sweep file is described in :mod:`assocvae.sweep`; the results are
``OUT/results.csv``, ``OUT/results.md`` and ``OUT/sweep.png``. Needs the
optional extra ``cluster`` (Ray).
"""

from __future__ import annotations

import argparse
import sys
import time

from .motions import add_ray_arguments

__all__ = ["register"]


def _sweep(args: argparse.Namespace) -> int:
    from ..sweep import load_sweep_config, run_sweep

    cfg = load_sweep_config(args.config)  # a bad file is reported before Ray starts
    out = args.out or f"sweep-{cfg.name}"
    t0 = time.perf_counter()
    result = run_sweep(
        args.config,
        out,
        ray=args.ray or "local",
        ray_cpus=args.ray_cpus,
        resume=not args.restart,
        progress=not args.no_progress,
    )
    best = result.best
    print(f"{len(result.rows)} trials in {time.perf_counter() - t0:.1f} s; best {cfg.metric} {best[cfg.metric]:.4g}:")
    shown = ("assoc_weight", "latent_dim", "lr", "epochs", "seed")
    print("  " + (f"cell {best['cell']}: " if best.get("cell") else "") + ", ".join(f"{k}={best[k]}" for k in shown))
    failed = [r for r in result.rows if str(r["status"]).startswith("error")]
    if failed:
        print(
            f"warning: {len(failed)} of {len(result.rows)} trials failed (their status in results.md)", file=sys.stderr
        )
    for kind, path in result.files.items():
        print(f"{kind}: {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="grid or random search over the associative VAE's settings on Ray Tune (extra: cluster)",
        description="Train the associative VAE for every setting of a sweep file (TOML) on Ray Tune, score each "
        "trial on the writer-independent validation split, write results.csv, results.md and sweep.png. "
        "Needs Ray: pip install 'assocvae[cluster]'.",
    )
    p.add_argument("config", help="sweep file (.toml; see assocvae.sweep or examples/sweeps/)")
    p.add_argument("--out", help="results folder (default ./sweep-NAME); a stopped sweep continues there")
    add_ray_arguments(p, per_task=False, what="the Ray cluster of the trials", note=" (default: a local instance)")
    p.add_argument("--restart", action="store_true", help="start over instead of continuing the sweep in --out")
    p.add_argument("--no-progress", action="store_true", help="quiet")
    p.set_defaults(func=_sweep)
