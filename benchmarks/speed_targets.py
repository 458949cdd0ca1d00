"""The engine's speed targets (issue 18) on this machine, on each of its kernel paths, in one run.

For every kernel path asked for (``ASSOCVAE_ISA``: by default the CPU's best and, on a CPU with
AVX-512, the AVX2 path too) this runs three benchmarks, each in its own subprocess with its own
machine header (processor, load, kernel path, numpy's sgemm/dgemm peak):

* ``bench_vae.py``: associative VAE training at batch 64, steps/s against PyTorch and the share
  of this machine's single-precision GEMM peak, on 1 and 2 threads;
* ``bench_cem.py``: one CEM completion (20 iterations x 20 samples) against the same algorithm in
  PyTorch, in alternating blocks, on 1 thread and on all threads;
* ``bench_gmm.py --case diag --init own``: the diagonal GMM's whole fit (N 70,000, D 931, K 350)
  against scikit-learn, each from its own default start.

It then prints one table: each target, the figure measured on each path, and whether the
target is met there. The benchmarks' own outputs (text and JSON) go to ``--out``, so every
figure of the table can be read in the run that produced it. PyTorch and scikit-learn are the
peers (``pip install -e .[peers]`` or scripts/setup_peers.sh); without torch the PyTorch ratios
are left blank.

  PYTHONPATH=python python benchmarks/speed_targets.py --out benchmarks/results/speed_targets/<machine>
  PYTHONPATH=python python benchmarks/speed_targets.py --isa avx2 --quick --out /tmp/t   # smoke run
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import machine  # benchmarks/machine.py: processor, load, ISA path, BLAS peaks

HERE = Path(__file__).resolve().parent

# (name, what is compared, threshold); a figure meets its target when it is at least the threshold,
# except the CEM latency (at most).
TARGETS = (
    ("train_1", "VAE training, batch 64, 1 thread: share of the 1-thread sgemm peak", 0.60),
    ("train_2", "VAE training, batch 64, 2 threads: share of the 2-thread sgemm peak", 0.55),
    ("train_2_torch", "VAE training, batch 64, 2 threads: ours / PyTorch", 2.0),
    ("cem_1_torch", "CEM 20 x 20, 1 thread: PyTorch / ours (alternating blocks)", 2.0),
    ("cem_n_torch", "CEM 20 x 20, all threads: PyTorch / ours (alternating blocks)", 2.0),
    ("cem_n_ms", "CEM 20 x 20, all threads: ms per completion (5 ms: the issue's machine)", 5.0),
    ("gmm_diag", "GMM diag EM, whole fit: scikit-learn / ours", 3.0),
)
AT_MOST = {"cem_n_ms"}


def bench_commands(quick: bool, out: Path, tag: str) -> dict[str, list[str]]:
    """The three benchmark command lines of one kernel path (their JSON lands in ``out``)."""
    vae = ["--steps", "10", "--repeats", "1"] if quick else ["--steps", "150", "--repeats", "3"]
    if importlib.util.find_spec("torch") is None:
        vae.append("--no-torch")  # bench_cem skips its PyTorch peer by itself
    cem = ["--repeats", "4", "--batch", "4"] if quick else ["--repeats", "30", "--batch", "32"]
    gmm = ["--quick"] if quick else []
    return {
        "vae": ["bench_vae.py", *vae, "--json", str(out / f"vae_{tag}.json")],
        "cem": ["bench_cem.py", *cem, "--json", str(out / f"cem_{tag}.json")],
        "gmm": [
            "bench_gmm.py",
            "--case",
            "diag",
            "--max-iter",
            "3",
            "--init",
            "own",
            *gmm,
            "--json",
            str(out / f"gmm_{tag}.json"),
        ],
    }


def run_bench(args: list[str], isa: str, log: Path) -> None:
    """One benchmark in a subprocess on kernel path ``isa``; its output goes to ``log`` and to the terminal."""
    env = dict(os.environ, ASSOCVAE_ISA=isa)
    cmd = [sys.executable, str(HERE / args[0]), *args[1:]]
    print(f"\n$ ASSOCVAE_ISA={isa} python benchmarks/{' '.join(args)}", flush=True)
    with open(log, "w") as f:
        f.write(f"# {time.strftime('%Y-%m-%d %H:%M:%S %Z')}: ASSOCVAE_ISA={isa} python benchmarks/{' '.join(args)}\n")
        f.flush()
        proc = subprocess.run(cmd, env=env, stdout=f, stderr=subprocess.STDOUT, cwd=HERE.parent)
    text = log.read_text()
    print(text[text.index("\n") + 1 :], end="", flush=True)
    if proc.returncode != 0:
        raise SystemExit(f"speed_targets: {args[0]} failed on path {isa} (exit {proc.returncode}); see {log}")


def figures(out: Path, tag: str) -> dict[str, float | None]:
    """The targets' figures of one kernel path, read from its benchmarks' JSON files."""
    vae = json.loads((out / f"vae_{tag}.json").read_text())
    cem = json.loads((out / f"cem_{tag}.json").read_text())
    gmm = json.loads((out / f"gmm_{tag}.json").read_text())
    t2 = vae["threads_2"]
    alt = cem["alternating"]
    n = str(cem["threads"])
    return {
        "train_1": vae["threads_1"]["fraction_of_peak"],
        "train_2": t2["fraction_of_peak"],
        "train_2_torch": None if t2["torch_steps_per_s"] is None else t2["ours_steps_per_s"] / t2["torch_steps_per_s"],
        "cem_1_torch": alt["1"]["ratio"] if "1" in alt else None,
        "cem_n_torch": alt[n]["ratio"] if n in alt else None,
        "cem_n_ms": 1e3 * (alt[n]["ours_s"] if n in alt else cem["median_s"][f"cem.complete, {n} threads"]),
        "gmm_diag": gmm["cases"]["diag"]["speedup"],
    }


def met(name: str, value: float | None, threshold: float) -> str:
    if value is None:
        return "not measured"
    ok = value <= threshold if name in AT_MOST else value >= threshold
    return "met" if ok else "missed"


def fmt(name: str, value: float | None) -> str:
    if value is None:
        return "-"
    if name.startswith("train_") and not name.endswith("torch"):
        return f"{100 * value:.1f} %"
    if name.endswith("_ms"):
        return f"{value:.2f} ms"
    return f"{value:.3f}x"  # three decimals: 1.997x is not read as the 2x it misses


def table(paths: list[str], figs: dict[str, dict[str, float | None]], smoke: bool = False) -> str:
    """The targets as a Markdown table, one column pair (figure, verdict) per kernel path (no verdicts
    for a smoke run, whose figures are not comparable to the targets)."""
    head = "| target | threshold | " + " | ".join(f"{p} | {p}: target" for p in paths) + " |"
    rule = "| --- | --- |" + " --- | --- |" * len(paths)
    rows = [head, rule]
    for name, what, threshold in TARGETS:
        thr = ("at most " if name in AT_MOST else "at least ") + fmt(name, threshold)
        cells = " | ".join(
            f"{fmt(name, figs[p][name])} | {'smoke run' if smoke else met(name, figs[p][name], threshold)}"
            for p in paths
        )
        rows.append(f"| {what} | {thr} | {cells} |")
    return "\n".join(rows)


def default_paths() -> list[str]:
    """The CPU's best kernel path and, where that is AVX-512, the AVX2 path too."""
    from assocvae import _core

    best = _core.hardware_simd_level()
    return [best, "avx2"] if best == "avx512" else [best]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--isa", default=None, help="kernel paths, e.g. avx512,avx2 (default: the CPU's best, and avx2)")
    ap.add_argument("--out", required=True, help="folder for the benchmarks' outputs and the table (made if absent)")
    ap.add_argument("--quick", action="store_true", help="small smoke run (figures not comparable to the targets)")
    args = ap.parse_args(argv)

    from assocvae import _core

    paths = args.isa.split(",") if args.isa else default_paths()
    for p in paths:
        if p not in ("avx512", "avx2", "generic"):
            raise SystemExit(f"speed_targets: --isa: unknown kernel path {p!r} (expected avx512, avx2 or generic)")
        if _core.hardware_simd_level() != p and (p == "avx512" or _core.hardware_simd_level() == "generic"):
            raise SystemExit(f"speed_targets: --isa: this CPU cannot run the {p} path")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = machine.collect()
    print(f"date {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; command: python " + " ".join(sys.argv))
    print(machine.header(info=info))
    figs = {}
    for p in paths:
        for name, cmd in bench_commands(args.quick, out, p).items():
            run_bench(cmd, p, out / f"{name}_{p}.txt")
        figs[p] = figures(out, p)
    text = table(paths, figs, smoke=args.quick)
    summary = f"{time.strftime('%Y-%m-%d %H:%M %Z')}, {machine.summary_line(info)}; {machine.load_line()}" + (
        " (--quick: a smoke run, not comparable to the targets)" if args.quick else ""
    )
    print("\n" + summary + "\n\n" + text)
    tmp = out / "targets.md.tmp"
    tmp.write_text(summary + "\n\n" + text + "\n")
    tmp.replace(out / "targets.md")
    (out / "targets.json.tmp").write_text(json.dumps({"machine": info, "figures": figs}, indent=1))
    (out / "targets.json.tmp").replace(out / "targets.json")


if __name__ == "__main__":
    main()
