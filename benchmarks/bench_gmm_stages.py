"""Where the diagonal GMM's whole fit spends its time, stage by stage.

On bench_gmm.py's diag case (N 70,000, D 931, K 350: the case of the "GMM diag, whole fit" speed
target) it times, after the machine header:

* ``estep``: the diag E-step (``_core.gmm.log_prob``) on ``--estep-rows`` random rows, whose two
  products (X^2 (1/var)^T and X (mu/var)^T) it converts to GFLOP/s, on 1 and on ``--threads``
  threads (best of ``--repeats``); and, for scale, numpy's product with X*X on the same shapes
  (set OPENBLAS_NUM_THREADS to choose numpy's threads);
* ``kmeans``: the fit's start alone: the greedy k-means++ seeding, then the seeding with Lloyd's
  iterations to convergence without and with the split-and-merge refinement (the fit's default),
  with their iteration counts and inertia, on ``--threads`` threads.

What the whole fit adds to the k-means (its 3 EM iterations and the M-step from the labels) is
the difference to ``bench_gmm.py --case diag --max-iter 3 --init own``. Figures recorded so far:
benchmarks/results/gmm.md.

  OPENBLAS_NUM_THREADS=1 PYTHONPATH=python .venv/bin/python benchmarks/bench_gmm_stages.py
  PYTHONPATH=python .venv/bin/python benchmarks/bench_gmm_stages.py --parts kmeans --threads 2
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_gmm  # noqa: E402  (benchmarks/bench_gmm.py: the cases)
import machine  # noqa: E402
import numpy as np  # noqa: E402


def _best(f, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def estep(rows: int, threads: int, repeats: int) -> None:
    from assocvae import _core

    rng = np.random.default_rng(0)
    D, K = 931, 350
    X = rng.random((rows, D))
    mu, cov, w = rng.random((K, D)), rng.random((K, D)) + 0.5, np.full(K, 1.0 / K)
    flops = 2 * 2 * rows * D * K  # X^2 (1/var)^T and X (mu/var)^T
    for th in sorted({1, threads}):
        t = _best(lambda th=th: _core.gmm.log_prob(w, mu, cov, "diag", X, True, th), repeats)
        print(f"E-step log_prob, N {rows}, {th} thread(s): {t:.3f} s = {flops / t / 1e9:.1f} GFLOP/s, its two products")
    P = 1.0 / cov
    t = _best(lambda: (X * X) @ P.T, repeats)
    nb = os.environ.get("OPENBLAS_NUM_THREADS", "all")
    print(
        f"numpy (OpenBLAS, {nb} thread(s)), one product with X*X: {2 * rows * D * K / t / 1e9:.1f} GFLOP/s", flush=True
    )


def kmeans(threads: int) -> None:
    from assocvae import _core

    X, K = bench_gmm.make_case("diag", False, 0)
    X = np.ascontiguousarray(X, dtype=np.float64)
    t = time.perf_counter()
    _core.gmm.kmeanspp_seeds(X, K, 0, threads)
    print(f"k-means++ seeding, N {X.shape[0]}, K {K}, {threads} threads: {time.perf_counter() - t:.2f} s", flush=True)
    for refine in (False, True):
        t = time.perf_counter()
        r = _core.gmm.kmeans(X, K, 300, 1e-4, 0, threads, None, refine)
        print(
            f"k-means (seeding + Lloyd), refine={refine}: {time.perf_counter() - t:.2f} s, "
            f"{r['n_iter']} iterations, inertia {r['inertia']:.1f}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--parts", default="estep,kmeans", help="comma list of estep, kmeans (default both)")
    ap.add_argument("--threads", type=int, default=2, help="engine threads (default 2)")
    ap.add_argument("--repeats", type=int, default=3, help="estep: best of this many (default 3)")
    ap.add_argument("--estep-rows", type=int, default=20000, help="estep: rows (default 20,000)")
    args = ap.parse_args(argv)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = set(parts) - {"estep", "kmeans"}
    if unknown:
        ap.error(f"--parts: unknown {sorted(unknown)}")
    print(machine.header((1, 2)), flush=True)
    if "estep" in parts:
        estep(args.estep_rows, args.threads, args.repeats)
    if "kmeans" in parts:
        kmeans(args.threads)
    print(machine.load_line())


if __name__ == "__main__":
    main()
