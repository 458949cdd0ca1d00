"""Median ms of the bare engine call (1 thread) and of cem.complete (1 and 2 threads), 60 calls each
(bench_cem's timing loop), for the build on PYTHONPATH, after the machine header. Run alternately for
checkouts built in worktrees (7150a0f, 5dfec53, then the later one):
  for i in 1 2 3 4 5; do for t in <7150a0f> <5dfec53> <later>; do
    echo "== $t"; PYTHONPATH=$t/python .venv/bin/python <this file>; done; done
Output: alternating.txt."""

import json
import sys

import numpy as np

sys.path.insert(0, "benchmarks")
import machine
from assocvae import _core, cem
from assocvae.vae import AssociativeVAE
from bench_cem import _times, occluded_case

print(machine.summary_line(machine.collect((1, 2))))
model = AssociativeVAE(seed=0, threads=1)
occ, masks = occluded_case()
one, mone = occ[0], masks[0]
opts = _core.cem.CompletionOptions()


def median_ms(fn):
    return round(float(np.median(_times(fn, 60, warmup=5))) * 1e3, 3)


r = {
    "engine1": median_ms(lambda: _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1)),
    "complete1": median_ms(lambda: cem.complete(model, one, mone, threads=1)),
    "complete2": median_ms(lambda: cem.complete(model, one, mone, threads=2)),
}
print(json.dumps(r))
