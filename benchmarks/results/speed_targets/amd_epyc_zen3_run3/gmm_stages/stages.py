"""Where the diag GMM fit of bench_gmm.py's case (N 70,000, D 931, K 350) spends its time:
greedy k-means++ seeding, then Lloyd's iterations without and with the split-and-merge refinement
(the fit's default), each timed alone on 2 threads; and the diag E-step's two products
(log_prob, N 20,000) against numpy's dgemm on one such product.
  OPENBLAS_NUM_THREADS=1 PYTHONPATH=python .venv/bin/python <this file>       # stages.txt
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, "benchmarks")
import bench_gmm
import machine
from assocvae import _core

print(machine.header((1, 2)))


def best(f, r=3):
    b = 1e9
    for _ in range(r):
        t = time.perf_counter()
        f()
        b = min(b, time.perf_counter() - t)
    return b


rng = np.random.default_rng(0)
N, D, K = 20000, 931, 350
Xs = rng.random((N, D))
mu, cov, w = rng.random((K, D)), rng.random((K, D)) + 0.5, np.full(K, 1.0 / K)
flops = 2 * 2 * N * D * K  # X^2 (1/var)^T and X (mu/var)^T
for th in (1, 2):
    t = best(lambda th=th: _core.gmm.log_prob(w, mu, cov, "diag", Xs, True, th))
    print(f"E-step log_prob, N {N}, {th} thread(s): {t:.3f} s = {flops / t / 1e9:.1f} GFLOP/s over its two products")
P = 1.0 / cov
t = best(lambda: (Xs * Xs) @ P.T)
nb = os.environ.get("OPENBLAS_NUM_THREADS", "all")
print(f"numpy (OpenBLAS, {nb} thread(s)), one product with X*X: {2 * N * D * K / t / 1e9:.1f} GFLOP/s")

X, K = bench_gmm.make_case("diag", False, 0)
X = np.ascontiguousarray(X, dtype=np.float64)
t = time.perf_counter()
_core.gmm.kmeanspp_seeds(X, K, 0, 2)
print(f"k-means++ seeding, N {X.shape[0]}, K {K}, 2 threads: {time.perf_counter() - t:.2f} s", flush=True)
for refine in (False, True):
    t = time.perf_counter()
    r = _core.gmm.kmeans(X, K, 300, 1e-4, 0, 2, None, refine)
    print(
        f"k-means (seeding + Lloyd), refine={refine}: {time.perf_counter() - t:.2f} s, "
        f"{r['n_iter']} iterations, inertia {r['inertia']:.1f}",
        flush=True,
    )
print(machine.load_line())
