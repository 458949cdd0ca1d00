"""Why the associative VAE writes small, mean-looking letters on real handwriting, and ink matching.

On the writer-independent UniPen split of ``benchmarks/quality_real.py``
(same letters, pairs, split and letter classifier; its cached work folder is
reused), per seed:

1. the base associative VAE (z = 16, the run default; lambda = 8, weights
   [50, 1], 8,000 training letters, early stopping patience 20) is trained
   (or loaded from ``--work``) and scored with eq. (6), with ink matching
   (:mod:`assocvae.inkmatch`) at ``--iterations``, and motion -> motion
   through its own motion VAE (the motion decoder's ceiling), and with eq. (6)
   on as many letters of its own training set (seen writers);
2. image-neighbour predictors on the same training letters: the motion of the
   nearest training letter (Gaussian-blurred pixels), the mean motion of the k
   nearest, and an *oracle* that knows the true motion and picks the best of
   the k nearest letters' motions -- what the image alone can tell about the
   motion's basis weights;
3. the true basis weights, scored as a prediction (the representation's floor
   of the image metrics: coherence and IoU of a perfect motion).

Writes ``--out/inkmatch.md`` and ``inkmatch.json`` (``inkmatch_wmW.*`` with ``--w-m W``);
resumable per seed::

    nohup .venv/bin/python benchmarks/quality_inkmatch.py --work /work/qr > /tmp/inkmatch.log 2>&1 &

Coherence in this study is judged by the k-nearest-neighbour
:class:`assocvae.experiments.LetterClassifier` it was run with, so that its committed cells stay
comparable; the letter reader's coherence (:class:`assocvae.reader.LetterReader`, the package's
judge) for the current inference is in ``benchmarks/quality_trace.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))
sys.path.insert(0, str(HERE))

import quality_real as qr  # noqa: E402
from assocvae import data, experiments  # noqa: E402
from assocvae.baselines import nearest_neighbours  # noqa: E402
from assocvae.inkmatch import match_ink  # noqa: E402
from assocvae.motion import BasisFeatures  # noqa: E402
from assocvae.motions_gen import MotionPairs  # noqa: E402
from assocvae.robot import Arm  # noqa: E402
from assocvae.vae import AssociativeVAE  # noqa: E402
from machine import header  # noqa: E402

COLS = [*qr.COLUMNS[:5], ("coherence_casefold", "coherence, case-folded [%]", 100.0, 1), qr.COLUMNS[5]]


def run_seed(seed, pairs, split, features, arm, clf, args, work: Path) -> dict:
    tr, va, te = split
    rows = qr.train_subset(tr, qr.BASE["size"])

    def score(name, pred, **kw):
        return qr.score(name, pred, pairs, te, features, arm, clf, **kw)

    tag = "" if args.w_m == 1.0 else f"_wm{args.w_m:g}"
    path = work / "inkmatch" / f"vae_z16{tag}_seed{seed}.npz"
    if path.exists():
        vae = AssociativeVAE.load(path)
        secs = float("nan")
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        vae = AssociativeVAE(
            latent_dim=16, lr=1e-3, seed=seed, threads=args.threads, w_v=50.0, w_m=args.w_m, assoc_weight=8.0
        )
        t0 = time.perf_counter()
        vae.fit(
            pairs.images[rows],
            pairs.xm[rows],
            validation=(pairs.images[va], pairs.xm[va]),
            epochs=qr.BASE["epochs"],
            batch_size=64,
            seed=seed,
            early_stopping=args.patience,
            progress=False,
        )
        secs = time.perf_counter() - t0
        vae.save(path)
    X = pairs.images[te]
    out: dict = {"seconds_fit": secs}
    out["eq6"] = score("associative VAE, eq. (6)", vae.image_to_motion(X))
    for it in args.iterations:
        t0 = time.perf_counter()
        res = match_ink(vae, X, features, arm, iterations=it, seed=seed, threads=args.threads)
        ms = 1000 * (time.perf_counter() - t0) / len(X)
        out[f"ink{it}"] = score(f"associative VAE, ink-matched ({it} iterations)", res.motions)
        out[f"ink{it}"].update(
            ms_per_letter=ms, ink_px_start=float(res.start_cost.mean()), ink_px=float(res.cost.mean())
        )
    seen = np.random.default_rng(seed).choice(rows, min(len(te), len(rows)), replace=False)
    out["seen"] = qr.score(
        "associative VAE, eq. (6), on letters of its training writers",
        vae.image_to_motion(pairs.images[seen]),
        pairs,
        seen,
        features,
        arm,
        clf,
    )
    out["m2m"] = score(
        "motion -> motion through the motion VAE (not a prediction)", vae.reconstruct(pairs.xm[te], "motion")
    )
    # image neighbours on the same training letters
    blurred = experiments.blur_images(X, 1.5), experiments.blur_images(pairs.images[rows], 1.5)
    _, nb = nearest_neighbours(*blurred, max(args.k))
    M = pairs.xm[rows]
    # is it the writing direction? the nearest training letter's pen path reversed in time against as written
    near, true_path = pairs.path[rows][nb[:, 0]], pairs.path[te]
    fwd = np.linalg.norm(near - true_path, axis=2).mean(axis=1)
    rev = np.linalg.norm(near[:, ::-1] - true_path, axis=2).mean(axis=1)
    out["nearest_closer_reversed"] = float(np.mean(rev < fwd))
    out["nn1"] = score("nearest training letter's motion (blurred pixels)", M[nb[:, 0]])
    truth = pairs.xm[te]
    for k in args.k:
        out[f"knn{k}"] = score(f"mean motion of the {k} nearest training letters", M[nb[:, :k]].mean(axis=1))
        err = np.linalg.norm(M[nb[:, :k]] - truth[:, None], axis=2)
        best = nb[np.arange(len(nb)), err.argmin(axis=1)]
        out[f"oracle{k}"] = score(f"oracle: the best of the {k} nearest letters' motions", M[best], oracle=True)
    out["truth"] = score("the true basis weights (floor of the image metrics)", truth, oracle=True)
    return out


def table(results: dict) -> str:
    first = results[next(iter(results))]
    keys = [k for k, v in first.items() if isinstance(v, dict)]
    rows = qr.table_head("predictor", COLS)
    for k in keys:
        recs = [results[s][k] for s in sorted(results) if k in results[s]]
        rows.append(qr.table_row(recs[0]["name"], recs, COLS))
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=str(HERE.parent.parent / "shared" / "data" / "unipen"))
    ap.add_argument("--work", default="/tmp/assocvae_quality_real", help="quality_real.py's work folder (reused)")
    ap.add_argument("--out", default=str(HERE / "results" / "quality_real"))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--iterations", default="2,5,10", help="ink-matching iterations to score")
    ap.add_argument("--k", default="5,20,50", help="neighbour counts of the k-NN mean and the oracle")
    ap.add_argument("--max-per-class", type=int, default=400)
    ap.add_argument("--patience", type=int, default=20)
    ap.add_argument("--w-m", type=float, default=1.0, help="the motion VAE's weight w_m (default 1, the paper's)")
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args(argv)
    args.iterations = [int(v) for v in args.iterations.split(",") if v]
    args.k = [int(v) for v in args.k.split(",") if v]
    if not Path(args.root, "data").is_dir():
        print(f"UniPen copy not found at {args.root}", file=sys.stderr)
        return 2
    work, out = Path(args.work), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(header(), flush=True)
    if (work / "pairs.npz").exists():
        # the study's pairs as they are: their cache key may predate a change of the key's
        # definition, and regenerating them gives the same motions
        pairs = MotionPairs.load(work / "pairs.npz")
    else:
        _, _, pairs = qr.prepare(args, work)
    features, arm = BasisFeatures.from_config(pairs.meta["basis"]), Arm.baxter_right()
    split = data.writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    tr, _, te = split
    clf = experiments.LetterClassifier().fit(pairs.images[tr], pairs.labels[tr].astype(str))
    stem = "inkmatch" if args.w_m == 1.0 else f"inkmatch_wm{args.w_m:g}"
    store = out / f"{stem}.json"
    results: dict = json.loads(store.read_text())["seeds"] if store.exists() else {}
    for s in [int(v) for v in args.seeds.split(",") if v]:
        if str(s) in results:
            continue
        t0 = time.perf_counter()
        results[str(s)] = run_seed(s, pairs, split, features, arm, clf, args, work)
        print(f"[inkmatch] seed {s}: {time.perf_counter() - t0:.0f} s", flush=True)
        text = [
            "# Ink matching and what the image tells about the motion (UniPen, writer-independent)",
            "",
            f"`{' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
            "",
            f"{len(te)} test letters of unseen writers (the split of `quality_real.py`); models (w_m = {args.w_m:g}) "
            f"and neighbours on its 8,000 base training letters. Mean ± std over seeds.",
            "",
            table(results),
            "",
            "Share of the test letters whose nearest training letter's pen path is closer reversed in "
            "time than as written: "
            + ", ".join(f"{100 * results[s]['nearest_closer_reversed']:.1f} %" for s in sorted(results))
            + " (per seed).",
            "",
        ]
        for name, body in (
            (f"{stem}.md", "\n".join(text)),
            (f"{stem}.json", json.dumps({"seeds": results}, indent=1, default=str)),
        ):
            tmp = out / (name + ".tmp")
            tmp.write_text(body)
            os.replace(tmp, out / name)
    print(table(results), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
