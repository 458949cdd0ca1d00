"""Median ms of the bare engine call (1 thread) and of cem.complete (1 and 2 threads), 60 calls each,
for the build on PYTHONPATH. Run alternately for two checkouts (7150a0f in a worktree, then 5dfec53):
  for i in 1 2 3 4 5; do for t in <7150a0f> <5dfec53>; do PYTHONPATH=$t/python .venv/bin/python <this file>; done; done
Output: alternating.txt (2026-12-24 15:18-15:20 UTC, AMD EPYC family 25 model 1, load average 0.6-0.9)."""

import json
import sys
import time

import numpy as np

sys.path.insert(0, "benchmarks")
from assocvae import _core, cem
from assocvae.vae import AssociativeVAE
from bench_cem import _test_images

m = AssociativeVAE(seed=0, threads=1)
occ, masks, _ = cem.occlude(_test_images(4, seed=1), rng=0)
one, mone = occ[0], masks[0]
opts = _core.cem.CompletionOptions()


def t(fn, n=60):
    for _ in range(5):
        fn()
    ts = []
    for _ in range(n):
        a = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - a)
    return np.median(ts) * 1e3


r = {
    "engine1": t(lambda: _core.cem.complete_vae(m.core, None, one[None], mone[None], opts, 1)),
    "complete1": t(lambda: cem.complete(m, one, mone, threads=1)),
    "complete2": t(lambda: cem.complete(m, one, mone, threads=2)),
}
print(json.dumps(r))
