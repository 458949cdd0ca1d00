"""SHA-256 of every output of 8 batch completions and 3 single ones, on 1 and 2 threads, for the build
on PYTHONPATH; 7150a0f and 5dfec53 both print fc0bf6cf0bee0c0356e3f2288648f728f7551b7cbc8cb39909b62c369db3a59b."""

import hashlib
import sys

import numpy as np

sys.path.insert(0, "benchmarks")
from assocvae import cem
from assocvae.vae import AssociativeVAE
from bench_cem import occluded_case

m = AssociativeVAE(seed=0, threads=1)
occ, masks = occluded_case(8)
h = hashlib.sha256()
for th in (1, 2):
    rs = cem.complete_batch(m, occ, masks, threads=th) + [
        cem.complete(m, occ[i], masks[i], threads=th, seed=3) for i in range(3)
    ]
    for r in rs:
        for a in (
            r.latent,
            r.recovered,
            r.decoded,
            r.iteration_images,
            r.iteration_latents,
            r.cost_history,
            r.mean_cost_history,
            r.motion,
        ):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(np.array([r.cost, r.start_cost, r.data_term, r.prior_term]).tobytes())
print(h.hexdigest())
