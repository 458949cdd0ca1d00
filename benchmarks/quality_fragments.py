"""Straight-line strokes among UniPen's single-stroke letters, and in the paper preset's set.

A stroke is taken as a straight line when its chord is over 95 % of its path length and no
point lies farther from the chord than 5 % of that length. For the classes 1, I, l and i a
line is a fair letter; for every other class it is a fragment of a letter written with more
strokes (one bar of an H, one diagonal of an X), which the single-stroke selection keeps.

Prints: (1) the fragments among the single strokes of the shared UniPen copy; (2) with
--report (a paper-preset report folder: handwriting.npz, per_sample.npz), their share of the
balanced set per class, of seed 0's writer-independent test split, and the per-sample
basis-space error and coherence of each model on them and on the other test letters.

  PYTHONPATH=python python benchmarks/quality_fragments.py \
      [--root ../shared/data/unipen] [--report /work/paper_run]

What it found in the paper preset's set (2026-12-24): benchmarks/results/paper_preset.md,
"Straight-line fragments"; its output then: benchmarks/results/paper_preset/fragments/seed0.txt.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

LINE_CLASSES = set("1Ili")


def straight(strokes: np.ndarray) -> np.ndarray:
    """(N, T, 2) resampled strokes -> (N,) bool: straight lines by the rule above."""
    seg = np.linalg.norm(np.diff(strokes, axis=1), axis=2).sum(1)
    a, b = strokes[:, 0], strokes[:, -1]
    chord = np.linalg.norm(b - a, axis=1)
    u = (b - a) / np.maximum(chord[:, None], 1e-12)
    r = strokes - a[:, None, :]
    off = np.abs(r[:, :, 0] * u[:, None, 1] - r[:, :, 1] * u[:, None, 0]).max(1)
    ok = (seg > 0) & (chord > 0)
    return ok & (chord / np.maximum(seg, 1e-12) > 0.95) & (off / np.maximum(seg, 1e-12) < 0.05)


def raw(root: str) -> None:
    from assocvae import data

    samples = data.single_stroke(data.load_unipen(root, ("1a", "1b", "1c"), threads=1))
    line = straight(np.asarray(data.resample([s.strokes[0] for s in samples], 100)))
    tot, frag = collections.Counter(), collections.Counter()
    for s, f in zip(samples, line):
        tot[s.label] += 1
        frag[s.label] += f and s.label not in LINE_CLASSES
    n = sum(frag.values())
    print(f"UniPen 1a/1b/1c: {len(samples)} single strokes, {n} straight fragments ({100 * n / len(samples):.2f} %)")
    worst = sorted((k for k in tot if frag[k]), key=lambda k: -frag[k] / tot[k])[:10]
    print("  by class (fragments / single strokes):", ", ".join(f"{k} {frag[k]}/{tot[k]}" for k in worst))


def report(folder: str) -> None:
    from assocvae.data import writer_split_indices
    from assocvae.pipeline import RunConfig

    d = np.load(f"{folder}/handwriting.npz")
    labels = d["labels"]
    bad = straight(d["strokes"]) & ~np.isin(labels, sorted(LINE_CLASSES))
    print(f"balanced set: {bad.sum()} of {len(bad)} letters are straight fragments ({100 * bad.mean():.2f} %)")
    cls = sorted(set(labels), key=lambda k: -bad[labels == k].mean())[:8]
    print("  by class:", ", ".join(f"{k} {100 * bad[labels == k].mean():.1f} %" for k in cls))
    _, _, te = writer_split_indices(d["writers"], RunConfig.paper().split, seed=0)
    b = bad[te]
    print(f"seed 0's test split: {b.sum()} of {len(te)} ({100 * b.mean():.2f} %)")
    ps = np.load(f"{folder}/per_sample.npz")
    models = [k[: -len("/basis_error")] for k in ps.files if k.endswith("/basis_error")]
    print(f"  {'model':42s} {'basis error: fragments / others / all':>40s} {'coherent %: fragments / others':>34s}")
    for m in models:
        e, c = ps[m + "/basis_error"], ps[m + "/coherent"]
        print(
            f"  {m:42s} {e[b].mean():12.4f} {e[~b].mean():10.4f} {e.mean():10.4f}"
            f" {100 * c[b].mean():18.1f} {100 * c[~b].mean():8.1f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default="../shared/data/unipen", help="the UniPen copy (default ../shared/data/unipen)")
    ap.add_argument("--report", default=None, help="a paper-preset report folder (handwriting.npz, per_sample.npz)")
    args = ap.parse_args()
    raw(args.root)
    if args.report:
        report(args.report)


if __name__ == "__main__":
    main()
