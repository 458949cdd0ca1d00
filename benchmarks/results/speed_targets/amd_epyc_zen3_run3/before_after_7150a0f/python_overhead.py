"""The Python side of cem.complete (1 thread): the engine call replaced by a stored copy of its
result, so what is timed is the checks, the settings, the lock, the motion decode and the result
objects, and of those the building of the engine's settings alone. Median ms of 300 calls
(3000 for the settings; bench_cem's timing loop), for the build on PYTHONPATH, after the
machine header:
  PYTHONPATH=<checkout>/python .venv/bin/python <this file>
Output: python_overhead.txt."""

import sys

import numpy as np

sys.path.insert(0, "benchmarks")
import machine
from assocvae import _core, cem
from assocvae.vae import AssociativeVAE
from bench_cem import _times, occluded_case

print(machine.summary_line(machine.collect((1,))))
model = AssociativeVAE(seed=0, threads=1)
occ, masks = occluded_case()
one, mone = occ[0], masks[0]
opts = _core.cem.CompletionOptions()
stored = _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1)


class _StoredCem:
    """_core.cem with complete_vae answering from the stored result."""

    def __getattr__(self, name):
        return getattr(_core.cem, name)

    def complete_vae(self, *args):
        return [dict(r) for r in stored]


class _StoredCore:
    cem = _StoredCem()
    vae = _core.vae


def median_ms(fn, n=300):
    return round(float(np.median(_times(fn, n, warmup=20))) * 1e3, 4)


real = cem._core
cem._core = _StoredCore()
print("Python side of cem.complete, motion=True: ", median_ms(lambda: cem.complete(model, one, mone, threads=1)), "ms")
print(
    "Python side of cem.complete, motion=False:",
    median_ms(lambda: cem.complete(model, one, mone, threads=1, motion=False)),
    "ms",
)
print("of which the engine settings from no keywords:", median_ms(lambda: cem._completion_options({}), 3000), "ms")
cem._core = real
print(
    "for scale, the engine call:",
    median_ms(lambda: _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1), 100),
    "ms",
)
