"""The engine's matrix products against this machine's BLAS, shape by shape, on each
instruction-set path (issue 18: measure where the gap to the BLAS peak is).

For every product the engine computes in the paper's networks at batch 64 (forward,
input gradients A B^T, weight gradients A^T B), in a CEM decode (20 rows), in one
image's encoder (one row) and for large squares, the table gives GFLOP/s of the
engine's single-thread GEMM on each ISA path this CPU has (``avx512``, ``avx2``;
``generic`` with --generic) next to numpy's sgemm (OpenBLAS, 1 thread) on the same
shape, and the ratio. The engine and numpy run
alternately in one process, so load from other jobs slows both alike; each figure is
the best of --repeats. The header gives the processor, load and the BLAS peak on
2048^3 (benchmarks/machine.py), the footer the load after.

Run:  PYTHONPATH=python python benchmarks/bench_gemm.py [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads OpenBLAS
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import machine  # noqa: E402  benchmarks/machine.py
import numpy as np  # noqa: E402
from assocvae import _core  # noqa: E402

BATCH, CEM_ROWS = 64, 20
IMG, MOT, Z = 784, 147, 4
NETS = {"image": (IMG, (500, 500)), "motion": (MOT, (200, 200))}


def training_shapes():
    """(label, m, n, k, trans_a, trans_b) of one training step's products (both modalities)."""
    out = []
    for name, (D, H) in NETS.items():
        enc = [D, *H, 2 * Z]
        dec = [Z, *reversed(H), D]
        for part, dims in (("enc", enc), ("dec", dec)):
            for i, (a, c) in enumerate(zip(dims[:-1], dims[1:])):
                tag = f"{name} {part} {a}->{c}"
                out.append((f"{tag} forward", BATCH, c, a, False, False))
                if not (part == "enc" and i == 0):  # no gradient into the data
                    out.append((f"{tag} input grad", BATCH, a, c, False, True))
                out.append((f"{tag} weight grad", a, c, BATCH, True, False))
    return out


def other_shapes():
    H = NETS["image"][1]
    dec = [Z, *reversed(H), IMG]
    out = [(f"CEM decode {a}->{c}", CEM_ROWS, c, a, False, False) for a, c in zip(dec[:-1], dec[1:])]
    # one image -> motion: one-row products, bound by reading the weights (GB/s = 2 x GFLOP/s)
    enc = [IMG, *H, 2 * Z]
    out += [(f"one image, encode {a}->{c}", 1, c, a, False, False) for a, c in zip(enc[:-1], enc[1:])]
    out += [(f"square {n}", n, n, n, False, False) for n in (512, 1536)]
    return out


def _best(f, repeats):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def measure(shape, isas, repeats, rng):
    label, m, n, k, ta, tb = shape
    a = rng.random((k, m) if ta else (m, k), dtype=np.float32)
    b = rng.random((n, k) if tb else (k, n), dtype=np.float32)
    flops = 2.0 * m * n * k
    inner = max(1, int(3e8 // flops))  # about 0.3 GFLOP per timed call
    opa, opb = (a.T if ta else a), (b.T if tb else b)
    np.testing.assert_allclose(
        _core.vae.gemm(a, b, isas[0], trans_a=ta, trans_b=tb), opa @ opb, rtol=2e-4, atol=1e-3 * k
    )
    row = {"shape": label, "m": m, "n": n, "k": k, "trans_a": ta, "trans_b": tb}
    row["numpy"] = flops * inner / _best(lambda: [opa @ opb for _ in range(inner)], repeats)
    for isa in isas:
        row[isa] = (
            flops
            * inner
            / _best(lambda isa=isa: _core.vae.gemm(a, b, isa, repeat=inner, trans_a=ta, trans_b=tb), repeats)
        )
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--generic", action="store_true", help="also time the portable kernel (slow)")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    isas = [i for i in ("avx512", "avx2") if _core.vae.isa_supported(i)]
    if args.generic or not isas:
        isas.append("generic")
    info = machine.collect((1,))
    print(machine.header((1,), info))
    rng = np.random.default_rng(0)
    rows = []
    head = f"{'product':38} {'m x n x k':>16} {'numpy':>7}" + "".join(f" {i:>7} {'/np':>5}" for i in isas)
    print("GFLOP/s, 1 thread\n" + head)
    step = {i: 0.0 for i in ["numpy", *isas]}
    train = training_shapes()
    for shape in train + other_shapes():
        r = measure(shape, isas, args.repeats, rng)
        rows.append(r)
        if shape in train:
            for key in step:
                step[key] += 2.0 * r["m"] * r["n"] * r["k"] / r[key]
        dims = f"{r['m']}x{r['n']}x{r['k']}" + ("'" if r["trans_a"] else "") + ("^T" if r["trans_b"] else "")
        line = f"{r['shape']:38} {dims:>16} {r['numpy'] / 1e9:7.1f}"
        line += "".join(f" {r[i] / 1e9:7.1f} {r[i] / r['numpy']:5.2f}" for i in isas)
        print(line, flush=True)
    total = sum(2.0 * m * n * k for _, m, n, k, _, _ in train)
    peak = info["blas_peak"]["1"]["sgemm"]
    print(f"\none training step's products ({total / 1e6:.1f} MFLOP, batch {BATCH}), summed times:")
    for key, secs in step.items():
        rate = total / secs
        print(f"  {key:>7}: {secs * 1e3:6.2f} ms = {rate / 1e9:6.1f} GF/s = {100 * rate / peak:5.1f} % of sgemm peak")
    print(machine.load_line())
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": info, "rows": rows, "step_seconds": step}, f, indent=1)


if __name__ == "__main__":
    main()
