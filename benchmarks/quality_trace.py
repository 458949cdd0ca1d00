"""What the image -> motion inference writes for writers it has never seen (UniPen).

On the writer-independent split of ``benchmarks/quality_real.py`` (the same letters, pairs and
split; its work folder is reused), with the base associative VAE of ``quality_inkmatch.py``
(z = 16, lambda = 8, weights [50, 1], 8,000 training letters, early stopping; trained once and
kept in ``--work``) and the letter reader (:class:`assocvae.reader.LetterReader`) trained on the
same training writers, every row is scored on the test letters with the shape error (Chamfer),
DTW, size ratio and coherence (the reader on the rendered pen path), the arm's tracking error
and torque effort (against the true motions', solved the same way), and the time per letter:

- the associative VAE: eq. (6); ink-matched (5 iterations, the default before ink tracing); ink
  traced from eq. (6) (the web app's); ink traced from the 5-iteration ink-matched motion; the
  package's default (``image_to_motion``: ink-matched with its default iterations, then traced, with
  the second start from the rule-based path); the same without the second start (``rule_margin=None``);
- ink traced, no learning (:func:`assocvae.inference.trace_without_model`);
- the nearest training letter's motion (1-NN on pixels);
- the true motions (the ceiling of every metric).

Writes ``--out/trace.md`` and ``trace.json``::

    nohup .venv/bin/python benchmarks/quality_trace.py --work /work/qr > /tmp/trace.log 2>&1 &

``--run DIR`` scores a finished ``assocvae run --preset paper`` folder instead (the paper preset's
split): its handwriting set, pairs and writer-independent split of seed 0, its associative VAE
(``models/vae.npz``: z = 4) and all its training letters for the reader and 1-NN; ``--work``
then only caches the reader::

    nohup .venv/bin/python benchmarks/quality_trace.py --run /work/paper_run --work /work/paper_trace \
        --out benchmarks/results/paper_preset/trace_seed0 > /tmp/paper_trace.log 2>&1 &
"""

from __future__ import annotations

import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "python"))

import quality_real as qr  # noqa: E402
from assocvae import data, experiments  # noqa: E402
from assocvae.baselines import NearestNeighbourBaseline  # noqa: E402
from assocvae.ilqr import write_letters  # noqa: E402
from assocvae.inference import follow_ink, image_to_motion, trace_without_model  # noqa: E402
from assocvae.inkmatch import DEFAULT_ITERATIONS as INK_ITERATIONS  # noqa: E402
from assocvae.inkmatch import match_ink  # noqa: E402
from assocvae.motion import BasisFeatures  # noqa: E402
from assocvae.motions_gen import MotionPairs  # noqa: E402
from assocvae.pipeline import RunConfig, load_skill  # noqa: E402
from assocvae.reader import LetterReader  # noqa: E402
from assocvae.robot import Arm  # noqa: E402
from assocvae.vae import AssociativeVAE  # noqa: E402
from machine import header, load_line  # noqa: E402

COLS = [
    ("shape_mm", "shape (Chamfer) [mm]", 2),
    ("dtw_mm", "DTW [mm]", 2),
    ("size_ratio", "size ratio", 2),
    ("coherence", "coherence [%]", 1),
    ("coherence_of_ceiling", "of the true paths' [%]", 1),
    ("tracking_mm", "tracking [mm]", 2),
    ("effort_ratio", "effort / true", 2),
    ("ms", "ms a letter", 1),
]


def add_split_arguments(ap) -> None:
    """The flags that choose the split and model (shared with ``figure4_unseen.py``)."""
    ap.add_argument("--latent", type=int, default=16)
    ap.add_argument("--run", default=None, help="score this `assocvae run --preset paper` folder (see above)")


def run_meta(script: str, argv, **extra) -> dict:
    """The command, date, machine and load of a study's output (shared with ``trace_rule_margin.py``)."""
    return {
        "command": f"benchmarks/{script} " + " ".join(sys.argv[1:] if argv is None else argv),
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": qr.machine(),
        **extra,
        "load": load_line(),
    }


def split_and_model(args, work: Path):
    """(handwriting set, pairs, features, arm, (train, validation, test) indices, the rows the model
    and 1-NN learn from, the associative VAE): a ``--run`` folder's, or the quality_real split's with
    the base model (trained once into ``work``)."""
    if args.run is not None:
        run = Path(args.run)
        hs = data.HandwritingSet.load(run / "handwriting.npz")
        pairs = MotionPairs.load(run / "pairs.npz")
        vae, features, arm = load_skill(run / "models" / "vae.npz")
        tr, va, te = data.writer_split_indices(pairs.writers, RunConfig.paper().split, seed=0)
        return hs, pairs, features, arm, (tr, va, te), tr, vae
    _samples, hs, pairs = qr.prepare(args, work)
    features, arm = BasisFeatures.from_config(pairs.meta["basis"]), Arm.baxter_right()
    tr, va, te = data.writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    rows = qr.train_subset(tr, qr.BASE["size"])
    mp = work / f"vae_z{args.latent}.npz"
    if mp.exists():
        return hs, pairs, features, arm, (tr, va, te), rows, AssociativeVAE.load(mp)
    vae = AssociativeVAE(
        latent_dim=args.latent, lr=1e-3, seed=0, threads=args.threads, w_v=50.0, w_m=1.0, assoc_weight=8.0
    )
    vae.fit(
        pairs.images[rows],
        pairs.xm[rows],
        validation=(pairs.images[va], pairs.xm[va]),
        epochs=100,
        batch_size=64,
        seed=0,
        early_stopping=20,
        progress=False,
    )
    vae.save(mp)
    return hs, pairs, features, arm, (tr, va, te), rows, vae


def main(argv=None):
    ap = qr.build_parser()
    ap.add_argument("--limit", type=int, default=0, help="score this many test letters (0: all)")
    add_split_arguments(ap)
    args = ap.parse_args(argv)
    if args.run is None and not Path(args.root, "data").is_dir():
        print(f"UniPen copy not found at {args.root}", file=sys.stderr)
        return 2
    print(header(threads=(2,)), flush=True)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    out_dir = Path(args.out).parent / "inference" if args.out.endswith("quality_real") else Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    hs, pairs, features, arm, (tr, va, te), rows, vae = split_and_model(args, work)
    labels = pairs.labels.astype(str)
    rp = work / "reader.npz"
    t0 = time.perf_counter()
    if rp.exists():
        reader = LetterReader.load(rp)
    else:
        reader = LetterReader(seed=0).fit(pairs.images[tr], labels[tr], progress=True)
        reader.save(rp)
    reader_s = time.perf_counter() - t0
    # what a reader that only folds case confuses on unseen writers: where the glyph groups come from
    rp0 = work / "reader_casefold.npz"
    if rp0.exists():
        folded = LetterReader.load(rp0)
    elif args.run is not None:  # the groups were chosen on the quality_real split; not refitted here
        folded = reader
    else:
        folded = LetterReader(groups=(), seed=0).fit(pairs.images[tr], labels[tr], progress=True)
        folded.save(rp0)
    if args.limit:
        te = np.sort(te[np.random.default_rng(0).permutation(len(te))[: args.limit]])
    x, lab = pairs.images[te], labels[te]
    truth_render = experiments.render_paths(pairs.path[te], plane=arm.writing_plane)
    ceiling_real = reader.score(x, lab)
    said, truth_g = folded.predict(x), folded.glyph(lab)
    wrong = said != truth_g
    pairs_seen: dict[tuple[str, str], int] = {}
    for a, b in zip(truth_g[wrong], said[wrong]):
        key = tuple(sorted((str(a), str(b))))
        pairs_seen[key] = pairs_seen.get(key, 0) + 1
    confusions = sorted(pairs_seen.items(), key=lambda kv: -kv[1])[:15]
    folded_acc = float(np.mean(~wrong))
    ceiling_paths = reader.score(truth_render, lab)
    print(f"reader: real test images {ceiling_real:.3f}, true paths rendered {ceiling_paths:.3f}", flush=True)
    true_sol = write_letters(hs.strokes[pairs.index[te]], arm, threads=args.threads)
    true_effort = np.asarray(true_sol.effort_cost)
    results = {}

    def score(name, xm, secs, traced=None):
        s = experiments.score_predictions(
            name, xm, pairs.xm[te], pairs.path[te], features, arm, images=x, labels=lab, classifier=reader
        ).to_dict()
        s["coherence_of_ceiling"] = s["coherence"] / ceiling_paths
        s["ms"] = 1000 * secs / len(te)
        if traced is not None:
            ok = traced.fallback == 0
            s["tracking_mm"] = float(np.nanmean(traced.tracking_mm))
            s["effort_ratio"] = float(np.nanmean(traced.effort[ok]) / true_effort[ok].mean())
            s["fallbacks"] = int((~ok).sum())
        results[name] = s
        print(
            f"{name:50s} " + " ".join(f"{k}={s.get(k, float('nan')):.3f}" for k, _, _ in COLS),
            flush=True,
        )

    t0 = time.perf_counter()
    xm6 = vae.image_to_motion(x)
    score("associative VAE, eq. (6)", xm6, time.perf_counter() - t0)
    t0 = time.perf_counter()
    ink5 = match_ink(vae, x, features, arm, iterations=5, threads=args.threads)
    t_ink5 = time.perf_counter() - t0
    score("associative VAE, ink-matched (5 iterations: the default before)", ink5.motions, t_ink5)
    t0 = time.perf_counter()
    tr6 = follow_ink(x, xm6, features, arm, threads=args.threads)
    score("associative VAE, eq. (6), ink traced (the web app's prior)", tr6.motions, time.perf_counter() - t0, tr6)
    t0 = time.perf_counter()
    tri5 = follow_ink(x, ink5.motions, features, arm, threads=args.threads)
    score("associative VAE, ink-matched (5), ink traced", tri5.motions, t_ink5 + time.perf_counter() - t0, tri5)
    t0 = time.perf_counter()
    dflt = image_to_motion(x, vae, features=features, arm=arm, threads=args.threads)
    score(
        f"associative VAE, ink-matched ({INK_ITERATIONS}), ink traced (the default)",
        dflt.xm,
        time.perf_counter() - t0,
        dflt.traced,
    )
    t0 = time.perf_counter()
    ink2 = match_ink(vae, x, features, arm, iterations=INK_ITERATIONS, threads=args.threads)
    only = follow_ink(x, ink2.motions, features, arm, rule_margin=None, threads=args.threads)
    score(
        f"associative VAE, ink-matched ({INK_ITERATIONS}), ink traced, no second start (the default before)",
        only.motions,
        time.perf_counter() - t0,
        only,
    )
    t0 = time.perf_counter()
    bare = trace_without_model(x, features, arm, threads=args.threads)
    score("ink traced, no learning", bare.motions, time.perf_counter() - t0, bare)
    nn = NearestNeighbourBaseline(1).fit(pairs.images[rows], pairs.xm[rows])
    t0 = time.perf_counter()
    score("1-NN on pixels, motion copied", nn.predict(x), time.perf_counter() - t0)
    score("the true motions (ceiling)", pairs.xm[te], 0.0)
    results["the true motions (ceiling)"]["tracking_mm"] = float(np.mean(true_sol.mean_error_mm))
    results["the true motions (ceiling)"]["effort_ratio"] = 1.0

    meta = run_meta(
        "quality_trace.py",
        argv,
        test_letters=int(len(te)),
        test_writers=int(len(set(pairs.writers[te]))),
        reader={
            "real_images": ceiling_real,
            "true_paths": ceiling_paths,
            "fit_s": reader_s,
            "groups": reader.groups,
            "casefold_only_real_images": folded_acc if args.run is None else None,
            "casefold_only_confusions": [[a, b, n] for (a, b), n in confusions] if args.run is None else None,
        },
    )
    (out_dir / "trace.json").write_text(json.dumps({"meta": meta, "rows": results}, indent=1, default=str))
    lines = [
        "# Image -> motion on unseen writers (UniPen, writer-independent split)",
        "",
        f"`{meta['command']}`, {meta['date']}, {meta['machine']['cpu']}, {meta['machine']['cores']} cores; "
        f"{meta['load']}.",
        "",
        f"{meta['test_letters']} test letters of {meta['test_writers']} writers outside the training set. Reader "
        f"(coherence judge): {100 * ceiling_real:.1f} % of the real test images, {100 * ceiling_paths:.1f} % of the "
        f"true paths rendered (glyphs: case-folded, {', '.join('/'.join(g) for g in reader.groups)} as one).",
        "Tracking and effort: the written motion's mean distance from its targets and its iLQR torque-effort term, "
        "against the true motions' solved the same way (traced rows only). Times: the whole batch on 2 threads, "
        "divided by the letters.",
        "",
        "| row | " + " | ".join(c[1] for c in COLS) + " |",
        "|" + " --- |" * (len(COLS) + 1),
    ]
    for name, s in results.items():
        cells = []
        for k, _, d in COLS:
            v = s.get(k, float("nan"))
            v = 100 * v if k.startswith("coherence") else v
            cells.append("–" if not np.isfinite(v) else f"{v:.{d}f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if args.run is None:
        lines += [
            "",
            f"The glyph groups: a reader that only folds case (`LetterReader(groups=())`, the same training) names "
            f"{100 * folded_acc:.1f} % of the real test images; its most frequent confusions (pairs, both ways, "
            f"of {int(wrong.sum())} errors): " + ", ".join(f"{a}/{b} {n}" for (a, b), n in confusions) + ".",
        ]
    (out_dir / "trace.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
