"""Benchmarks of the handwriting data pipeline.

    PYTHONPATH=python python benchmarks/bench_data.py [--snr-strokes N] [--render N] [--skip-python]

Prints, side by side where there is a reference:
- UniPen load time of the shared copy (C++ engine on all cores and on one)
  against a plain-Python parser of the same format written here;
- render throughput: the C++ rasteriser against OpenCV polylines;
- synthetic generation and augmentation throughput;
- reconstruction SNR of the sigma-lognormal extraction over the UniPen
  single-stroke set (median, 10th percentile; a seeded random subset of
  ``--snr-strokes`` strokes, 0 = all of them).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

import numpy as np
from assocvae import data

ROOT = Path(__file__).resolve().parents[1]
UNIPEN = Path(os.environ.get("ASSOCVAE_SHARED_DATA", ROOT.parent / "shared" / "data")) / "unipen"


# --- a plain-Python UniPen parser (reference for the timing) -----------------
_KW = re.compile(r"^\.([A-Z_]+)\s*(.*)$")


def _py_parse(path: str, include_root: str, state: dict) -> None:
    with open(path, "rb") as f:
        lines = f.read().decode("latin-1").splitlines()
    pen = None
    for line in lines:
        m = _KW.match(line)
        if m:
            if pen is not None and pen[1]:
                state["comps"].append(pen)
            pen = None
            kw, rest = m.groups()
            if kw in ("PEN_DOWN", "PEN_UP"):
                pen = (kw == "PEN_DOWN", [])
            elif kw == "INCLUDE":
                _py_parse(os.path.join(include_root, rest.strip()), include_root, state)
            elif kw == "COORD":
                cols = rest.split()
                state["ncol"], state["ix"], state["iy"] = len(cols), cols.index("X"), cols.index("Y")
            elif kw == "SEGMENT":
                parts = rest.split(None, 3)
                if len(parts) == 4:
                    state["segs"].append((parts[1], parts[3].strip().strip('"')))
        elif pen is not None:
            vals = line.split()
            n = state["ncol"]
            for k in range(0, len(vals), n):
                pen[1].append((float(vals[k + state["ix"]]), float(vals[k + state["iy"]])))
    if pen is not None and pen[1]:
        state["comps"].append(pen)


def python_load_unipen(root: Path, categories=("1a", "1b", "1c")) -> int:
    """Parse the copy in plain Python with the same component rules; returns the segment count."""
    count = 0
    for cat in categories:
        for dirpath, dirnames, filenames in os.walk(root / "data" / cat):
            dirnames.sort()
            for fn in sorted(filenames):
                st = {"comps": [], "segs": [], "ncol": 2, "ix": 0, "iy": 1}
                _py_parse(os.path.join(dirpath, fn), str(root / "include"), st)
                for delin, _label in st["segs"]:
                    strokes = []
                    for item in delin.split(","):
                        a, _, b = item.partition("-")
                        ca, _, ma = a.partition(":")
                        cb, _, nb = (b or a).partition(":")
                        ca, cb = int(ca), int(cb)
                        for c in range(ca, cb + 1):
                            down, pts = st["comps"][c]
                            lo = int(ma) if (c == ca and ma) else 0
                            hi = int(nb) + 1 if (c == cb and nb and b) else len(pts)
                            if down:
                                strokes.append(np.array(pts[lo:hi]))
                    count += 1
    return count


_CPU = {}


def timeit(fn, repeat=1):
    """Best wall time over ``repeat`` runs; the CPU time of that run (all threads) goes to _CPU["last"]."""
    best = float("inf")
    out = None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if wall < best:
            best, _CPU["last"] = wall, cpu
    return best, out


def cpu() -> str:
    return f"[cpu {_CPU['last']:.2f} s]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--snr-strokes", type=int, default=3000, help="strokes for the SNR figure (0: all)")
    ap.add_argument("--render", type=int, default=100_000, help="strokes to render")
    ap.add_argument("--augment", type=int, default=2000, help="strokes to fit for the augmentation figure")
    ap.add_argument("--skip-python", action="store_true", help="skip the plain-Python UniPen parser (slow)")
    args = ap.parse_args(argv)
    print(
        f"# assocvae data benchmarks ({os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}); "
        "wall times, [cpu] = process CPU time of all threads"
    )

    have_unipen = (UNIPEN / "data").is_dir()
    if have_unipen:
        t_all, samples = timeit(lambda: data.load_unipen(UNIPEN), repeat=2)
        print(f"unipen load   engine, all cores : {t_all:7.2f} s {cpu()} ({len(samples)} segments)")
        t_one, _ = timeit(lambda: data.load_unipen(UNIPEN, threads=1))
        print(f"unipen load   engine, 1 thread  : {t_one:7.2f} s {cpu()}")
        if not args.skip_python:
            t_py, n_py = timeit(lambda: python_load_unipen(UNIPEN))
            print(
                f"unipen load   plain Python      : {t_py:7.2f} s {cpu()} ({n_py} segments)   "
                f"ratio python/engine = {t_py / t_all:.1f}x"
            )
        single = data.single_stroke(samples)
        print(f"single-stroke segments          : {len(single)}")
        strokes = data.preprocess(single)
    else:
        print(f"(UniPen copy not found at {UNIPEN}: using synthetic strokes)")
        single = []
        strokes = data.preprocess(data.generate_synthetic(2400))

    n = args.render
    batch = strokes[np.arange(n) % len(strokes)]
    t_eng, _ = timeit(lambda: data.render(batch), repeat=2)
    c_eng = _CPU["last"]
    print(f"render        engine            : {n / t_eng:9.0f} strokes/s  ({t_eng:.2f} s for {n}) {cpu()}")
    m = min(n, 5000)
    t_cv, _ = timeit(lambda: data.render(batch[:m], backend="opencv"))
    c_cv = _CPU["last"]
    cv_rate = m / t_cv
    print(
        f"render        OpenCV polylines  : {cv_rate:9.0f} strokes/s  ({100_000 / cv_rate:.2f} s per 100000) "
        f"{cpu()}   ratio (wall) = {n / t_eng / cv_rate:.1f}x, (cpu) = {(c_cv / m) / (c_eng / n):.1f}x"
    )

    t_syn, syn = timeit(lambda: data.generate_synthetic(1000))
    print(
        f"synthetic     generate          : {len(syn) / t_syn:9.0f} samples/s ({t_syn:.2f} s for 1000 x "
        f"{len(data.SYNTHETIC_CLASSES)} classes) {cpu()}"
    )
    t_set, _ = timeit(lambda: data.HandwritingSet.from_samples(syn, progress=False))
    print(f"synthetic     preprocess+render : {len(syn) / t_set:9.0f} samples/s {cpu()}")

    if single:
        rng = np.random.default_rng(0)
        usable = [s for s in single if len(s.strokes[0]) >= 4]
        sub = [usable[i] for i in rng.choice(len(usable), min(args.augment, len(usable)), replace=False)]
        per_class = max(1, 2 * len(sub) // len({s.label for s in sub}))
        t_aug, out = timeit(lambda: data.augment(sub, per_class, seed=0, progress=False))
        n_new = sum(1 for s in out if s.extra.get("augmented"))
        print(
            f"augmentation  fit+resynthesise  : {len(sub) / t_aug:9.0f} fitted strokes/s "
            f"({t_aug:.2f} s: {len(sub)} fits, {n_new} new samples) {cpu()}"
        )
        k = args.snr_strokes or len(usable)
        pick = usable if k >= len(usable) else [usable[i] for i in rng.choice(len(usable), k, replace=False)]
        t_fit, (params, snr) = timeit(lambda: data.extract([s.strokes[0] for s in pick], [s.rate for s in pick]))
        ncomp = np.mean([len(p) for p in params])
        print(
            f"extraction    SNR over {len(pick)} single strokes: median {np.median(snr):.1f} dB, "
            f"p10 {np.percentile(snr, 10):.1f} dB, mean {ncomp:.1f} components, {len(pick) / t_fit:.0f} strokes/s "
            f"{cpu()}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
