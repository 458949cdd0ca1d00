"""What a benchmark figure was measured on: processor, load, the engine's instruction-set
path and this machine's measured BLAS peaks (numpy's sgemm and dgemm on large square
matrices, per thread count, each in a fresh process so the thread count takes effect).

Every speed benchmark prints :func:`header` before its figures and :func:`load_line`
after them, so a figure read anywhere says how close it came to that machine's limit.
Set ``ASSOCVAE_ISA=avx2`` (or ``generic``) to measure the engine's other code paths on
a CPU that has AVX-512.

Run alone:  PYTHONPATH=python python benchmarks/machine.py [--threads 1,2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_PEAK = """
import json, time, numpy as np
n = {n}
out = {{}}
for name in ("float32", "float64"):
    a = np.random.default_rng(0).random((n, n)).astype(name)
    b = np.random.default_rng(1).random((n, n)).astype(name)
    a @ b
    best = best_cpu = 0.0
    for _ in range({repeats}):
        t, c = time.perf_counter(), time.process_time(); a @ b
        best = max(best, 2 * n**3 / (time.perf_counter() - t))
        best_cpu = max(best_cpu, 2 * n**3 / (time.process_time() - c))
    out[name] = best
    out[name + "_cpu"] = best_cpu
print(json.dumps(out))
"""


def processor() -> dict:
    """Model name, family and model number from /proc/cpuinfo (Linux), logical CPU count."""
    info = {"model_name": "unknown", "family": None, "model": None, "logical_cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, val = line.partition(":")
                key, val = key.strip(), val.strip()
                if key == "model name" and info["model_name"] == "unknown":
                    info["model_name"] = val
                elif key == "cpu family" and info["family"] is None:
                    info["family"] = int(val)
                elif key == "model" and info["model"] is None:
                    info["model"] = int(val)
                elif not line.strip() and info["model"] is not None:
                    break
    except OSError:
        pass
    return info


def blas_peak(threads: int, n: int = 2048, repeats: int = 3) -> dict:
    """numpy's float32 and float64 matmul rate (FLOP/s, best of ``repeats``) on n x n, ``threads`` threads:
    ``sgemm``/``dgemm`` per wall-clock second, ``sgemm_cpu``/``dgemm_cpu`` per CPU-second (robust to load)."""
    env = dict(os.environ)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = str(threads)
    out = subprocess.run(
        [sys.executable, "-c", _PEAK.format(n=n, repeats=repeats)], env=env, capture_output=True, text=True, check=True
    )
    r = json.loads(out.stdout)
    return {"sgemm": r["float32"], "dgemm": r["float64"], "sgemm_cpu": r["float32_cpu"], "dgemm_cpu": r["float64_cpu"]}


def engine_isa() -> dict:
    """The engine's vector instruction-set path (and the CPU's best, if ASSOCVAE_ISA caps it)."""
    from assocvae import _core

    return {"simd_level": _core.simd_level(), "hardware_simd_level": _core.hardware_simd_level()}


def collect(threads=(1, 2)) -> dict:
    """Everything :func:`header` prints, as a dict (for --json outputs)."""
    info = {"processor": processor(), "load_before": list(os.getloadavg()), **engine_isa()}
    info["blas_peak"] = {str(t): blas_peak(t) for t in threads}
    return info


def header(threads=(1, 2), info: dict | None = None) -> str:
    """One paragraph: processor, load, engine ISA path, BLAS peaks per thread count."""
    info = info or collect(threads)
    p = info["processor"]
    cap = (
        ""
        if info["simd_level"] == info["hardware_simd_level"]
        else f" (capped by ASSOCVAE_ISA; CPU has {info['hardware_simd_level']})"
    )
    peaks = "; ".join(
        f"{t} thread{'s' if t != '1' else ''}: sgemm {v['sgemm'] / 1e9:.1f}, dgemm {v['dgemm'] / 1e9:.1f} GFLOP/s"
        for t, v in info["blas_peak"].items()
    )
    la = info["load_before"]
    return (
        f"machine: {p['model_name']} (family {p['family']}, model {p['model']}), {p['logical_cpus']} logical CPUs; "
        f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}\n"
        f"engine kernels: {info['simd_level']}{cap}\n"
        f"BLAS peak (numpy matmul 2048^3): {peaks}"
    )


def summary_line(info: dict) -> str:
    """:func:`header` in one line (for logs and tables)."""
    p, la = info["processor"], info["load_before"]
    peaks = ", ".join(f"sgemm {v['sgemm'] / 1e9:.1f} GFLOP/s on {t}" for t, v in info["blas_peak"].items())
    return (
        f"{p['model_name']} (family {p['family']}, model {p['model']}, {p['logical_cpus']} CPUs), "
        f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, engine {info['simd_level']}, BLAS peak {peaks}"
    )


def load_line() -> str:
    la = os.getloadavg()
    return f"load average after: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", default="1,2", help="thread counts for the BLAS peak, e.g. 1,2")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    threads = tuple(int(t) for t in args.threads.split(","))
    info = collect(threads)
    print(header(threads, info))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(info, f, indent=1)


if __name__ == "__main__":
    main()
