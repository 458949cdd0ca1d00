"""The CEM completion of the build on PYTHONPATH, for comparing builds (before / after a change).

Run it once per build, the builds in turn (each a checkout with its engine built in place,
``scripts/dev.sh`` there), so that every build sees the same state of the machine; it prints the
machine line (processor, load, engine path, BLAS peak) first. What it measures (``--measure``,
a comma list):

* ``times``: the median of ``--calls`` calls (bench_cem's timing loop, 5 warm-up calls) of the
  bare engine call on 1 thread and of ``cem.complete`` on 1 and 2 threads, as one JSON line;
* ``bits``: one SHA-256 over every output of 8 batch completions and 3 single ones, on 1 and on
  2 threads (the same hash for two builds: the change kept every bit);
* ``overhead``: the Python side of ``cem.complete`` on 1 thread, with the engine call answered
  from a stored copy of its result (checks, settings, lock, motion decode, result objects), and
  of that the building of the engine's settings from no keywords; the engine call for scale.

The image is bench_cem's first occluded test image, the model the paper's 784-500-500-4 image
VAE freshly initialised (timings do not depend on the weights).

  for i in 1 2 3 4 5; do for t in /work/wt_old /work/main; do
    echo "== $t"; PYTHONPATH=$t/python .venv/bin/python benchmarks/cem_before_after.py; done; done
  PYTHONPATH=python .venv/bin/python benchmarks/cem_before_after.py --measure bits,overhead

Figures recorded so far: benchmarks/results/cem.md.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import machine  # noqa: E402  (benchmarks/machine.py: processor, load, ISA path, BLAS peaks)
import numpy as np  # noqa: E402


def times(model, one, mone, calls: int) -> None:
    from assocvae import _core, cem
    from bench_cem import _times

    opts = _core.cem.CompletionOptions()

    def median_ms(fn):
        return round(float(np.median(_times(fn, calls, warmup=5))) * 1e3, 3)

    r = {
        "engine1": median_ms(lambda: _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1)),
        "complete1": median_ms(lambda: cem.complete(model, one, mone, threads=1)),
        "complete2": median_ms(lambda: cem.complete(model, one, mone, threads=2)),
    }
    print(json.dumps(r), flush=True)


def bits(model) -> None:
    from assocvae import cem
    from bench_cem import occluded_case

    occ, masks = occluded_case(8)
    h = hashlib.sha256()
    for th in (1, 2):
        rs = cem.complete_batch(model, occ, masks, threads=th) + [
            cem.complete(model, occ[i], masks[i], threads=th, seed=3) for i in range(3)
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
    print("SHA-256 of the outputs:", h.hexdigest(), flush=True)


def overhead(model, one, mone) -> None:
    from assocvae import _core, cem
    from bench_cem import _times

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
    try:
        print(
            "Python side of cem.complete, motion=True: ",
            median_ms(lambda: cem.complete(model, one, mone, threads=1)),
            "ms",
        )
        print(
            "Python side of cem.complete, motion=False:",
            median_ms(lambda: cem.complete(model, one, mone, threads=1, motion=False)),
            "ms",
        )
        print(
            "of which the engine settings from no keywords:", median_ms(lambda: cem._completion_options({}), 3000), "ms"
        )
    finally:
        cem._core = real
    print(
        "for scale, the engine call:",
        median_ms(lambda: _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1), 100),
        "ms",
        flush=True,
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--measure", default="times", help="comma list of times, bits, overhead (default times)")
    ap.add_argument("--calls", type=int, default=60, help="times: calls per median (default 60)")
    args = ap.parse_args(argv)
    parts = [p.strip() for p in args.measure.split(",") if p.strip()]
    unknown = set(parts) - {"times", "bits", "overhead"}
    if unknown:
        ap.error(f"--measure: unknown {sorted(unknown)}")

    from assocvae.vae import AssociativeVAE
    from bench_cem import occluded_case

    print(machine.summary_line(machine.collect((1, 2))), flush=True)
    model = AssociativeVAE(seed=0, threads=1)
    occ, masks = occluded_case()
    one, mone = occ[0], masks[0]
    if "times" in parts:
        times(model, one, mone, args.calls)
    if "bits" in parts:
        bits(model)
    if "overhead" in parts:
        overhead(model, one, mone)


if __name__ == "__main__":
    main()
