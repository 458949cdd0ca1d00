"""One CEM completion (20 x 20, 1 thread), 400 times, for a sampling profile of the engine.

Run from the repository root (old: a checkout of c11a619; new: the commit after it):
  PYTHONPATH=<checkout>/python perf record -e cpu-clock -F 2000 -o perf.data \
      .venv/bin/python benchmarks/results/speed_targets/amd_epyc_zen3/masked_part_before_after/profile_cem.py
  perf report -i perf.data --no-children --sort symbol      # profile_cem_{old,new}.txt: its first lines
"""

import sys
import time

sys.path.insert(0, "benchmarks")
import bench_cem  # noqa: E402
from assocvae import _core, cem  # noqa: E402
from assocvae.vae import AssociativeVAE  # noqa: E402

model = AssociativeVAE(seed=0, threads=1)
occ, masks, _ = cem.occlude(bench_cem._test_images(4, seed=1), rng=0)
opts = _core.cem.CompletionOptions()
t = time.perf_counter()
for _ in range(400):
    _core.cem.complete_vae(model.core, None, occ[:1], masks[:1], opts, 1)
print((time.perf_counter() - t) / 400 * 1e3, "ms")
