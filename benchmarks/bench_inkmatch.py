"""Time of ink matching (assocvae.inkmatch) per letter, beside eq. (6), on 1 and 2 threads.

Run:  PYTHONPATH=python python benchmarks/bench_inkmatch.py --report REPORT [--letters 400]

REPORT is the folder of an ``assocvae run`` (its ``models/vae.npz`` and ``pairs.npz``); the
letters are the first of its writer-independent test split (seed 0). Prints the machine, then
per thread count (the pen paths' and the search's; the network runs on the model's own
threads setting) the milliseconds per letter of eq. (6) (encode, decode, pen path) and of
ink matching at each ``--iterations``, and the mean ink distance (pixels) before and after.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))
sys.path.insert(0, str(HERE))

from assocvae import experiments  # noqa: E402
from assocvae.data import writer_split_indices  # noqa: E402
from assocvae.inkmatch import match_ink  # noqa: E402
from assocvae.motions_gen import MotionPairs  # noqa: E402
from assocvae.pipeline import load_skill  # noqa: E402
from machine import header  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--report", required=True, help="an assocvae run folder (models/vae.npz, pairs.npz)")
    ap.add_argument("--letters", type=int, default=400)
    ap.add_argument("--iterations", default="2,5,10")
    ap.add_argument("--threads", default="1,2")
    args = ap.parse_args(argv)
    report = Path(args.report)
    vae, features, arm = load_skill(report / "models" / "vae.npz")
    pairs = MotionPairs.load(report / "pairs.npz")
    _, _, te = writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    x = pairs.images[te[: args.letters]]
    print(header())
    print(f"{len(x)} test letters of {report}; latent size {vae.latent_dim}\n")
    print("| threads | method | ms per letter | cost [px]: start -> end |")
    print("| --- | --- | --- | --- |")
    for th in [int(t) for t in args.threads.split(",")]:
        t0 = time.perf_counter()
        xm = vae.image_to_motion(x)
        experiments.motion_paths(xm, features, arm, threads=th)
        ms = 1000 * (time.perf_counter() - t0) / len(x)
        print(f"| {th} | eq. (6) | {ms:.2f} | |")
        for it in [int(i) for i in args.iterations.split(",")]:
            t0 = time.perf_counter()
            r = match_ink(vae, x, features, arm, iterations=it, threads=th)
            ms = 1000 * (time.perf_counter() - t0) / len(x)
            ink = f"{r.start_cost.mean():.2f} -> {r.cost.mean():.2f}"
            print(f"| {th} | ink matching, {it} iterations | {ms:.1f} | {ink} |")
    print("\nload average after: " + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
