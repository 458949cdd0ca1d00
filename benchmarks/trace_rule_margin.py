"""How much better the fit from the rule-based start must explain the ink to replace the prior's.

The default ink tracer (:func:`assocvae.inference.follow_ink`) fits the ink twice on whole images:
from the associative VAE's (ink-matched) motion and from the rule-based start path, and keeps the
rule's fit, run the prior's way, where its ink cost is lower by more than ``rule_margin`` pixels.
This benchmark chooses that margin on *validation* letters (writers outside the training set, not the
test writers), with the split and model of ``quality_trace.py`` (``--run DIR``: a finished paper preset
run; otherwise the quality_real split with its base model in ``--work``) and the reader cached there
by ``quality_trace.py``. Each row: the share of letters that took the rule's fit, shape (Chamfer),
DTW, size ratio, coherence (and its share of the reader's rate on the true paths), and the tracer's
time per letter (the ink matching before it excluded)::

    PYTHONPATH=python .venv/bin/python benchmarks/trace_rule_margin.py --run /work/paper_run \\
        --work /work/paper_trace --letters 1500 --out benchmarks/results/inference/rule_margin
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "python"))

import quality_real as qr  # noqa: E402
from assocvae import experiments  # noqa: E402
from assocvae.inference import follow_ink  # noqa: E402
from assocvae.inkmatch import DEFAULT_ITERATIONS as INK_ITERATIONS  # noqa: E402
from assocvae.inkmatch import match_ink  # noqa: E402
from assocvae.reader import LetterReader  # noqa: E402
from machine import header  # noqa: E402
from quality_trace import add_split_arguments, run_meta, split_and_model  # noqa: E402


def main(argv=None) -> int:
    ap = qr.build_parser()
    ap.add_argument("--letters", type=int, default=1500, help="validation letters scored (a random subset)")
    ap.add_argument("--margins", default="0,0.025,0.05,0.1,0.2", help="rule_margin values (pixels), comma-separated")
    add_split_arguments(ap)
    args = ap.parse_args(argv)
    margins = [float(m) for m in args.margins.split(",") if m.strip()]
    print(header(threads=(2,)), flush=True)
    work = Path(args.work)
    rp = work / "reader.npz"
    if not rp.exists():
        print(f"{rp}: no reader; run benchmarks/quality_trace.py with the same --work first", file=sys.stderr)
        return 2
    _hs, pairs, features, arm, (_tr, va, _te), _rows, vae = split_and_model(args, work)
    reader = LetterReader.load(rp)
    idx = np.sort(va[np.random.default_rng(1).permutation(len(va))[: args.letters]])
    x, lab = pairs.images[idx], pairs.labels.astype(str)[idx]
    ceiling = reader.score(experiments.render_paths(pairs.path[idx], plane=arm.writing_plane), lab)
    prior = match_ink(vae, x, features, arm, iterations=INK_ITERATIONS, threads=args.threads).motions
    rows = []
    for margin in [None, *margins]:
        t0 = time.perf_counter()
        res = follow_ink(x, prior, features, arm, rule_margin=margin, threads=args.threads)
        secs = time.perf_counter() - t0
        s = experiments.score_predictions(
            "", res.motions, pairs.xm[idx], pairs.path[idx], features, arm, images=x, labels=lab, classifier=reader
        )
        row = {
            "rule_margin": margin,
            "rule_share": float(res.from_rule.mean()),
            "shape_mm": s.shape_mm,
            "dtw_mm": s.dtw_mm,
            "size_ratio": s.size_ratio,
            "coherence": s.coherence,
            "coherence_of_ceiling": s.coherence / ceiling,
            "ms": 1000 * secs / len(idx),
        }
        rows.append(row)
        print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    meta = run_meta(
        "trace_rule_margin.py",
        argv,
        letters=int(len(idx)),
        writers=int(len(set(pairs.writers[idx]))),
        ceiling_true_paths=ceiling,
    )
    lines = [
        "# The second start's margin, on validation letters",
        "",
        f"`{meta['command']}`, {meta['date']}, {meta['machine']['cpu']}, {meta['machine']['cores']} cores; "
        f"{meta['load']}.",
        "",
        f"{meta['letters']} validation letters of {meta['writers']} writers outside the training set; the reader "
        f"names {100 * ceiling:.1f} % of their true paths rendered. Prior: the associative VAE's motion, "
        f"ink-matched ({INK_ITERATIONS} iterations). ms: the tracer alone (both fits, IK + iLQR), 2 threads.",
        "",
        "| rule_margin [px] | took the rule's fit | shape [mm] | DTW [mm] | size ratio | coherence [%] "
        "| of the true paths' [%] | ms a letter |",
        "|" + " --- |" * 8,
    ]
    for r in rows:
        m = "none (prior's fit only)" if r["rule_margin"] is None else f"{r['rule_margin']:g}"
        lines.append(
            f"| {m} | {100 * r['rule_share']:.1f} % | {r['shape_mm']:.2f} | {r['dtw_mm']:.2f} | {r['size_ratio']:.3f} "
            f"| {100 * r['coherence']:.1f} | {100 * r['coherence_of_ceiling']:.1f} | {r['ms']:.1f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "rule_margin.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1, default=str))
    (out / "rule_margin.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
