"""``assocvae run``: the main job, end to end on the built-in synthetic data.

For now the pipeline is: generate the synthetic handwriting set, render it,
write ``handwriting.npz`` and a PNG grid of samples into the output folder.
:func:`run_pipeline` is the single place later stages hook into.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

__all__ = ["register", "run_pipeline"]


def register(subparsers) -> None:
    """Add ``assocvae run``."""
    p = subparsers.add_parser("run", help="run the main job end to end on the built-in data")
    p.add_argument("--out", default="report", help="output folder (default ./report)")
    p.add_argument("--quick", action="store_true", help="small settings (a quick check)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="0: all cores")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run_pipeline)


def run_pipeline(args: argparse.Namespace) -> int:
    """Run every stage in order, writing into ``args.out``; returns 0."""
    from .data import build_set, save_grid

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = not getattr(args, "no_progress", False)
    t0 = time.perf_counter()
    per_class = 50 if args.quick else 1000
    hset = build_set("synthetic", per_class=per_class, seed=args.seed, threads=args.threads, progress=progress)
    set_path = hset.save(out / "handwriting.npz")
    grid_path = save_grid(hset, out / "handwriting_samples.png")
    print(f"handwriting set: {len(hset)} samples, {len(hset.classes)} classes -> {set_path}")
    print(f"sample grid -> {grid_path}")
    print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {out.resolve()}")
    return 0
