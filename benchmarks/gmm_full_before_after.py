"""EM with full covariances: this checkout's engine against another's, in alternation, same start.

Used for the triangular full-covariance products (the E-step's x L_k^{-T} band by band, the
M-step's scatter as its lower triangle): the other checkout is an older commit with its engine
built in place (``scripts/dev.sh`` there, or ``_core`` copied into its ``python/assocvae``). Both
fit bench_gmm's case (default full-joint: N 20,000, D 931, K 5) from the same start for
--max-iter iterations, each in its own subprocess, old and new taking turns so that both see the
same load. Printed: the machine header (processor, load, BLAS peak), each run's EM seconds and
lower bound, the ratio of the medians, and whether the two give the same lower bound bits.

  python benchmarks/gmm_full_before_after.py --old /path/to/old-checkout/python --rounds 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_gmm  # noqa: E402  (benchmarks/bench_gmm.py: the cases and the worker)
import machine  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", required=True, help="the other checkout's python/ folder (holding assocvae)")
    ap.add_argument("--new", default=str(HERE.parent / "python"), help="default: this checkout's python/")
    ap.add_argument("--case", choices=["full-joint", "full"], default="full-joint")
    ap.add_argument("--max-iter", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2, help="old/new pairs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="bench_gmm's small case (a smoke run)")
    args = ap.parse_args()
    for name in ("old", "new"):
        if not (Path(getattr(args, name)) / "assocvae").is_dir():
            raise SystemExit(f"--{name}: {getattr(args, name)} holds no assocvae package")
    print(f"date {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; command: python " + " ".join(sys.argv))
    print(machine.header(), flush=True)
    X, K = bench_gmm.make_case(args.case, args.quick, args.seed)
    w, mu, cov = bench_gmm.initial_params(X, K, bench_gmm.covariance_type(args.case), 1e-6, args.seed)
    print(f"case {args.case}: N={X.shape[0]} D={X.shape[1]} K={K}, {args.max_iter} EM iterations", flush=True)
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "case.npz"
        np.savez(data, X=X, w=w, mu=mu, cov=cov)
        del X
        for _ in range(args.rounds):
            for name in ("old", "new"):
                env = dict(os.environ, PYTHONPATH=getattr(args, name))
                cmd = [sys.executable, str(HERE / "bench_gmm.py"), "--impl", "ours", "--case", args.case]
                cmd += ["--data", str(data), "--max-iter", str(args.max_iter), "--seed", str(args.seed)]
                out = subprocess.run(cmd, capture_output=True, text=True, env=env)
                if out.returncode != 0:
                    print(out.stderr)
                    raise SystemExit(f"{name} worker failed")
                r = json.loads(out.stdout.strip().splitlines()[-1])
                runs[name].append(r)
                print(
                    f"{name}: EM {r['fit_s']:.2f} s, {r['per_iter_s']:.3f} s an iteration, "
                    f"lower bound {r['lower_bound']!r}",
                    flush=True,
                )
    med = {k: statistics.median(r["fit_s"] for r in v) for k, v in runs.items()}
    bounds = {r["lower_bound"] for v in runs.values() for r in v}
    print(
        f"median EM seconds: old {med['old']:.2f}, new {med['new']:.2f}; old / new {med['old'] / med['new']:.2f}x; "
        f"lower bounds {'the same bits' if len(bounds) == 1 else 'differ: ' + repr(sorted(bounds))}"
    )
    print(machine.load_line())


if __name__ == "__main__":
    main()
