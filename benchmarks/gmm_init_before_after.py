"""The four paper GMM baselines of a report, refitted by another checkout of assocvae, scored alike.

Used for issue 19's before/after: an older commit's initialisation against the current one on the
same pairs and writer-independent split. The other checkout needs its engine built in place
(``scripts/dev.sh`` there, or ``_core`` copied into its ``python/assocvae``).

  python benchmarks/gmm_init_before_after.py --report report --old /path/to/old-checkout
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))

FIT = r"""
import json, sys, time, numpy as np
from assocvae.baselines import fit_paper_baselines
from assocvae.data import writer_split_indices
from assocvae.motions_gen import MotionPairs
rep, out = sys.argv[1], sys.argv[2]
p = MotionPairs.load(f"{rep}/pairs.npz")
cfg = json.load(open(f"{rep}/results.json"))["config"]
tr, va, te = writer_split_indices(p.writers, tuple(cfg["split"]), seed=0)
t = time.perf_counter()
bl = fit_paper_baselines(p.images[tr], p.xm[tr], candidates_full=tuple(cfg["gmm_full_candidates"]),
                         candidates_diag=tuple(cfg["gmm_diag_candidates"]), pca_variance=cfg["pca_variance"],
                         max_iter=cfg["gmm_max_iter"], seed=0, threads=0, progress=False)
seconds = time.perf_counter() - t
np.savez(out, te=te, **{k: b.predict(p.images[te]) for k, b in bl.items()})
print(json.dumps({"seconds": seconds, "components": {k: b.settings.get("n_components") for k, b in bl.items()}}))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--report", required=True, help="a report folder of assocvae run (pairs.npz, results.json)")
    ap.add_argument("--old", required=True, help="the other checkout (its python/ is imported)")
    args = ap.parse_args(argv)

    from assocvae import experiments
    from assocvae.data import writer_split_indices
    from assocvae.motion import BasisFeatures
    from assocvae.motions_gen import MotionPairs
    from assocvae.robot import Arm

    rep = Path(args.report)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "old.npz"
        env = dict(os.environ, PYTHONPATH=str(Path(args.old) / "python"))
        proc = subprocess.run([sys.executable, "-c", FIT, str(rep), str(out)], env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            print(proc.stderr[-3000:], file=sys.stderr)
            return 1
        info = json.loads(proc.stdout.strip().splitlines()[-1])
        old = dict(np.load(out))
    pairs = MotionPairs.load(rep / "pairs.npz")
    cfg = json.loads((rep / "results.json").read_text())
    tr, _, te = writer_split_indices(pairs.writers, tuple(cfg["config"]["split"]), seed=0)
    if not np.array_equal(old["te"], te):
        print("the other checkout split the writers differently; not comparable", file=sys.stderr)
        return 1
    labels = np.asarray(pairs.labels).astype(str)
    clf = experiments.LetterClassifier(cfg["config"]["classifier_k"]).fit(pairs.images[tr], labels[tr])
    features, arm = BasisFeatures.from_config(pairs.meta["basis"]), Arm.baxter_right()
    now = {s["name"]: s for s in cfg["scores"][0]}
    print(f"old checkout: fit {info['seconds']:.1f} s, components {info['components']}")
    print(
        "| GMM | before: components | before: basis-space error | before: shape [mm] | after: components | "
        "after: basis-space error | after: shape [mm] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for k in ("full", "diag", "full+pca", "diag+pca"):
        s = experiments.score_predictions(
            k,
            old[k],
            pairs.xm[te],
            pairs.path[te],
            features,
            arm,
            images=pairs.images[te],
            labels=labels[te],
            classifier=clf,
        )
        n = now[f"GMM {k}"]
        print(
            f"| {k} | {info['components'][k]} | {s.basis_error:.3f} | {s.shape_mm:.2f} | "
            f"{n['settings'].get('n_components')} | {n['basis_error']:.3f} | {n['shape_mm']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
