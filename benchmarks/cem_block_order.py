"""Is bench_cem.py's CEM ratio against PyTorch fair? Its alternating blocks checked two ways.

bench_cem.py times our completion and the same algorithm in PyTorch in alternating blocks of
calls, with a settle sleep after each pair. This script measures, after the machine header:

1. ``order``: whether the ratio depends on which side runs right after the settle sleep:
   bench_cem's ``_paired`` with a fixed order (ours first, then PyTorch first) and with the
   alternating order bench_cem uses, ``--pairs`` calls in blocks of ``--block``, on 1 and 2
   threads, ``--rounds`` times;
2. ``threads``: how much CPU PyTorch's worker threads take while our 2-thread (and 1-thread)
   completions run right after a PyTorch block and a settle sleep of 0.3 s and 1 s (the
   per-thread counters in /proc/self/task, so Linux only), and our block times after the same
   sleep with no PyTorch call.

It needs torch (the peers' venv: ``bash scripts/setup_peers.sh .venv-peers``). The model is the
paper's 784-500-500-4 image VAE freshly initialised, the image bench_cem's first occluded one.

  PYTHONPATH=python .venv-peers/bin/python benchmarks/cem_block_order.py
  PYTHONPATH=python .venv-peers/bin/python benchmarks/cem_block_order.py --parts order --rounds 1

What it found on the AMD EPYC, and why bench_cem alternates the first side: benchmarks/results/cem.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import machine  # noqa: E402  (benchmarks/machine.py: processor, load, ISA path, BLAS peaks)
import numpy as np  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--parts", default="order,threads", help="comma list of order, threads (default both)")
    ap.add_argument("--pairs", type=int, default=120, help="order: calls per side and comparison (default 120)")
    ap.add_argument("--block", type=int, default=10, help="order: calls per block (default 10)")
    ap.add_argument("--settle", type=float, default=0.3, help="order: sleep after each pair of blocks [s] (0.3)")
    ap.add_argument("--rounds", type=int, default=2, help="order: repetitions of the four comparisons (default 2)")
    args = ap.parse_args(argv)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = set(parts) - {"order", "threads"}
    if unknown:
        ap.error(f"--parts: unknown {sorted(unknown)}")

    import torch
    from assocvae import cem
    from assocvae.vae import AssociativeVAE
    from bench_cem import TorchCompletion, _paired, occluded_case

    print(machine.header((1, 2)), flush=True)
    model = AssociativeVAE(seed=0, threads=1)
    occ, masks = occluded_case()
    one, mone = occ[0], masks[0]

    def ours(nt=2):
        return cem.complete(model, one, mone, threads=nt)

    for _ in range(5):
        ours()
    before = set(os.listdir("/proc/self/task"))
    peer = TorchCompletion(model, torch)

    def peer_call(nt=2):
        torch.set_num_threads(nt)
        return peer.complete(one, mone)

    peer_call()
    torch_threads = set(os.listdir("/proc/self/task")) - before

    if "order" in parts:
        print("1. the order after the settle sleep (median ms of the blocks; ratio: median of PyTorch / ours per pair)")
        for _ in range(args.rounds):
            for nt in (1, 2):
                rows = []
                for label, (first, second), swap in (
                    ("ours first", (lambda nt=nt: ours(nt), lambda nt=nt: peer_call(nt)), False),
                    ("PyTorch first", (lambda nt=nt: peer_call(nt), lambda nt=nt: ours(nt)), True),
                ):
                    x, y = _paired(first, second, args.pairs, args.block, args.settle, alternate=False)
                    a, b = (y, x) if swap else (x, y)
                    rows.append(
                        f"{label}: ours {np.median(a) * 1e3:.2f}, PyTorch {np.median(b) * 1e3:.2f}, "
                        f"{np.median(b / a):.3f}x"
                    )
                a, b = _paired(lambda nt=nt: ours(nt), lambda nt=nt: peer_call(nt), args.pairs, args.block, args.settle)
                rows.append(
                    f"alternating: ours {np.median(a) * 1e3:.2f}, PyTorch {np.median(b) * 1e3:.2f}, "
                    f"{np.median(b / a):.3f}x"
                )
                print(f"  {nt} thread(s): " + " | ".join(rows), flush=True)

    if "threads" in parts:
        tick = os.sysconf("SC_CLK_TCK")

        def cpu_seconds(tids):
            total = 0
            for t in tids:
                try:
                    with open(f"/proc/self/task/{t}/stat") as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                except FileNotFoundError:
                    continue
                total += int(fields[11]) + int(fields[12])  # utime, stime
            return total / tick

        def block(fn, n=10):
            fn()
            ts = []
            c0, t0 = cpu_seconds(torch_threads), time.perf_counter()
            for _ in range(n):
                t = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t)
            return float(np.median(ts)) * 1e3, (cpu_seconds(torch_threads) - c0) / (time.perf_counter() - t0)

        print(
            f"2. PyTorch's threads while ours run (threads before torch: {len(before)}; "
            f"started by torch: {len(torch_threads)})"
        )
        for settle in (0.3, 1.0):
            for nt in (2, 1):
                res = []
                for _ in range(6):
                    block(lambda nt=nt: peer_call(nt))
                    time.sleep(settle)
                    res.append(block(ours))
                print(
                    f"  after a {nt}-thread PyTorch block and {settle} s: ours {[round(a, 2) for a, _ in res]} ms; "
                    f"torch threads' CPU share meanwhile {[round(b, 2) for _, b in res]}"
                )
        res = []
        for _ in range(6):
            time.sleep(0.3)
            res.append(block(ours))
        print(f"  no PyTorch, 0.3 s sleep: ours {[round(a, 2) for a, _ in res]} ms")
    print(machine.load_line())


if __name__ == "__main__":
    main()
