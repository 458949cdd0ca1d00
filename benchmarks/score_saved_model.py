"""Score a model that ``assocvae run`` saved, on one seed's writer-independent test split,
with the pipeline's own metric functions -- for a run that has not reached its evaluation
stage yet (e.g. the paper preset, whose report comes only after all its seeds).

Run:  PYTHONPATH=python python benchmarks/score_saved_model.py --out REPORT [--model vae] [--seed 0]
      [--preset paper] [--ink-match N] [--trace N] [--gmm diag,full+pca,...] [--json FILE]

The split comes from the run's configuration (``--preset paper`` or the default
``RunConfig``); the letter reader (:class:`assocvae.reader.LetterReader`) is refitted on that
seed's training writers, as the pipeline does. Prints the score as JSON with the reader's two
ceilings (the real test images, the true pen paths rendered). ``--ink-match N`` scores the
motions chosen by N iterations of ink matching (:mod:`assocvae.inkmatch`) instead of eq. (6);
``--trace N`` then follows the ink (:func:`assocvae.inference.follow_ink`; the package's
default inference is ``--ink-match 2 --trace 30``). ``--gmm``
also fits those paper baselines (BIC over the run's candidate counts, its EM settings) on
the seed's training pairs and scores them beside the model, with each fit's seconds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from assocvae import experiments
from assocvae.baselines import VARIANTS, fit_paper_baselines
from assocvae.data import writer_split_indices
from assocvae.inference import follow_ink
from assocvae.inkmatch import match_ink
from assocvae.motions_gen import MotionPairs
from assocvae.pipeline import RunConfig, load_skill
from assocvae.reader import LetterReader


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="the run's report folder (holding pairs.npz and models/)")
    ap.add_argument("--model", default="vae", help="file name in models/ without .npz (default vae)")
    ap.add_argument("--seed", type=int, default=0, help="the seed whose split to use (default 0)")
    ap.add_argument("--preset", choices=("paper",), default=None, help="the run's preset (default: none)")
    ap.add_argument("--ink-match", type=int, default=0, help="iterations of ink matching (default 0: eq. 6)")
    ap.add_argument(
        "--trace", type=int, default=0, help="iterations of ink tracing after that (default 0; the package's 30)"
    )
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--gmm", default="", help="also fit and score these GMM baselines, e.g. diag,full+pca")
    ap.add_argument("--json", default=None, help="also write the scores here")
    args = ap.parse_args(argv)
    variants = [v.strip() for v in args.gmm.split(",") if v.strip()]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"--gmm: unknown {v!r}; choose from {', '.join(VARIANTS)}")
    out = Path(args.out)
    cfg = RunConfig.paper() if args.preset == "paper" else RunConfig()
    t0 = time.perf_counter()
    pairs = MotionPairs.load(out / "pairs.npz")
    vae, features, arm = load_skill(out / "models" / f"{args.model}.npz")
    tr, _va, te = writer_split_indices(pairs.writers, cfg.split, seed=args.seed)
    labels = np.asarray(pairs.labels).astype(str)
    clf = LetterReader(seed=args.seed).fit(pairs.images[tr], labels[tr])
    X, M = pairs.images[te], pairs.xm[te]
    ceilings = {
        "reader_real_test_images": clf.score(X, labels[te]),
        "reader_true_paths_rendered": clf.score(
            experiments.render_paths(pairs.path[te], plane=arm.writing_plane), labels[te]
        ),
    }
    if args.ink_match > 0:
        pred = match_ink(vae, X, features, arm, iterations=args.ink_match, seed=args.seed, threads=args.threads).motions
    else:
        pred = vae.image_to_motion(X)
    if args.trace > 0:
        pred = follow_ink(X, pred, features, arm, iterations=args.trace, threads=args.threads).motions
    name = (
        f"{args.model} (seed {args.seed})"
        + (f", ink-matched ({args.ink_match} iterations)" if args.ink_match else "")
        + (f", ink traced ({args.trace} iterations)" if args.trace else "")
    )

    def scored(label, motions, seconds):
        score = experiments.score_predictions(
            label, motions, M, pairs.path[te], features, arm, images=X, labels=labels[te], classifier=clf
        )
        d = score.to_dict()
        d.pop("settings", None)
        d.update(ceilings)
        d["seconds"] = seconds
        print(json.dumps(d, indent=1), flush=True)
        return d

    results = [scored(name, pred, time.perf_counter() - t0)]
    for v in variants:
        t1 = time.perf_counter()
        bl = fit_paper_baselines(
            pairs.images[tr],
            pairs.xm[tr],
            variants=(v,),
            **cfg.gmm_settings(),
            seed=args.seed,
            threads=args.threads,
        )[v]
        fit_s = time.perf_counter() - t1
        d = scored(f"GMM {v} (seed {args.seed})", bl.predict(X), fit_s)
        d["components"] = bl.settings.get("n_components")
        results.append(d)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
