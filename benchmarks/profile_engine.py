"""A steady loop over one engine workload, to be run under a sampling profiler.

It measures nothing by itself beyond the time per call it prints at the end: its use is to give
``perf`` (or any sampling profiler) a long, uniform stretch of one workload, so that the share of
each kernel in the samples can be read. Three workloads:

* ``cem``: one CEM completion (20 x 20, the paper's 784-500-500-4 image VAE freshly initialised,
  bench_cem's first occluded test image) through the bare engine call, ``--repeats`` times;
* ``gmm-em``: ``--iterations`` EM iterations of the diagonal GMM on the first ``--rows`` rows of
  bench_gmm's diag case (D 931, K 350) from bench_gmm's shared start;
* ``gmm-fit``: the diagonal GMM's whole fit on bench_gmm's diag case (N 70,000, D 931, K 350:
  its own k-means start, then 3 EM iterations), as in ``bench_gmm.py --case diag --init own``.

With ``--header`` it prints the machine header first (processor, load, kernel path, BLAS peaks;
the peaks take a few seconds of full load, so leave it off inside a profile you want clean).

  PYTHONPATH=python perf record -e cpu-clock -F 2000 -o /tmp/perf.data \\
      .venv/bin/python benchmarks/profile_engine.py --what cem --threads 1
  perf report -i /tmp/perf.data --no-children --sort symbol | head -40

To compare two builds, run it with ``PYTHONPATH=<other checkout>/python`` as well. The profiles
recorded so far are in benchmarks/results/cem.md and benchmarks/results/gmm.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import machine  # noqa: E402  (benchmarks/machine.py: processor, load, ISA path, BLAS peaks)


def _cem(args: argparse.Namespace) -> None:
    import bench_cem
    from assocvae import _core
    from assocvae.vae import AssociativeVAE

    model = AssociativeVAE(seed=0, threads=args.threads)
    occ, masks = bench_cem.occluded_case()
    opts = _core.cem.CompletionOptions()
    t = time.perf_counter()
    for _ in range(args.repeats):
        _core.cem.complete_vae(model.core, None, occ[:1], masks[:1], opts, args.threads)
    print(f"cem: {(time.perf_counter() - t) / args.repeats * 1e3:.3f} ms a completion, {args.repeats} completions")


def _gmm_em(args: argparse.Namespace) -> None:
    import bench_gmm
    from assocvae.gmm import GaussianMixture

    X, K = bench_gmm.make_case("diag", False, 0)
    X = X[: args.rows]
    w, mu, cov = bench_gmm.initial_params(X, K, "diag", 1e-6, 0)
    t = time.perf_counter()
    GaussianMixture(
        K,
        covariance_type="diag",
        max_iter=args.iterations,
        tol=0.0,
        reg_covar=1e-6,
        weights_init=w,
        means_init=mu,
        covariances_init=cov,
    ).fit(X)
    print(f"gmm-em: {time.perf_counter() - t:.2f} s for {args.iterations} EM iterations, X {X.shape}, K {K}")


def _gmm_fit(args: argparse.Namespace) -> None:
    import bench_gmm
    from assocvae.gmm import GaussianMixture

    X, K = bench_gmm.make_case("diag", False, 0)
    t = time.perf_counter()
    GaussianMixture(K, covariance_type="diag", tol=1e-3, reg_covar=1e-6, max_iter=3, random_state=0).fit(X)
    print(f"gmm-fit: {time.perf_counter() - t:.1f} s, X {X.shape}, K {K}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--what", choices=["cem", "gmm-em", "gmm-fit"], required=True, help="the workload")
    ap.add_argument("--repeats", type=int, default=400, help="cem: completions (default 400)")
    ap.add_argument("--threads", type=int, default=1, help="cem: engine threads (default 1)")
    ap.add_argument("--iterations", type=int, default=5, help="gmm-em: EM iterations (default 5)")
    ap.add_argument("--rows", type=int, default=20000, help="gmm-em: rows of the diag case (default 20,000)")
    ap.add_argument("--header", action="store_true", help="print the machine header first (runs the BLAS peaks)")
    args = ap.parse_args(argv)
    if args.header:
        print(machine.header((1, 2)), flush=True)
    {"cem": _cem, "gmm-em": _gmm_em, "gmm-fit": _gmm_fit}[args.what](args)
    print(machine.load_line())


if __name__ == "__main__":
    main()
