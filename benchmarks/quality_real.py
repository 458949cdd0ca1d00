"""What limits the associative VAE on real handwriting: a one-factor-at-a-time study on UniPen.

Every cell trains the associative VAE with one setting changed from a base
configuration and scores it on the writer-independent test split of the
shared UniPen copy with every metric of :mod:`assocvae.experiments`
(basis-space, Cartesian and shape error, image IoU, coherence, size ratio),
as the mean ± std over seeds. Beside it, per seed: the best of the paper's
four GMM baselines, the nearest-neighbour baseline and the class-mean oracle,
all on the base training set.

Factors (base value first): loss scaling (the paper's formula, the authors'
code: motion reconstruction and association summed over the minibatch),
the weight of both prior KL terms (1; 0.1, 0.01),
lambda (8; 0, 1, 50), latent size (4; 2, 8, 16), training-set size (8000;
2000, all), epochs (100; 30, 300), motion standardisation (on; off),
sigma-lognormal augmentation of the training letters (off; on, doubling
them).

The work is resumable: the handwriting set, the motion pairs and every
finished cell are kept under ``--work`` and reused, so the study can be
stopped and run again. Run it in the background::

    nohup .venv/bin/python benchmarks/quality_real.py --work /tmp/quality_real > /tmp/quality_real.log 2>&1 &

Coherence in this study is judged by the k-nearest-neighbour
:class:`assocvae.experiments.LetterClassifier` it was run with, so that its committed cells stay
comparable; the letter reader's coherence (:class:`assocvae.reader.LetterReader`, the package's
judge) for the current inference is in ``benchmarks/quality_trace.py``.

It writes ``--out`` (default ``benchmarks/results/quality_real``): ``table.md``,
``cells.json`` and ``study.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))

from assocvae import data, experiments  # noqa: E402
from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, fit_paper_baselines  # noqa: E402
from assocvae.motion import BasisFeatures  # noqa: E402
from assocvae.motions_gen import augmented_pairs as package_augmented_pairs  # noqa: E402
from assocvae.motions_gen import generate_motions  # noqa: E402
from assocvae.robot import Arm  # noqa: E402
from assocvae.vae import AssociativeVAE  # noqa: E402

BASE = {
    "scaling": "paper",
    "lambda": 8.0,
    "latent": 4,
    "size": 8000,
    "epochs": 100,
    "standardise": True,
    "augment": False,
    "kl": 1.0,
}
LEVELS = {
    "scaling": ["authors"],
    "kl": [0.1, 0.01],
    "lambda": [0.0, 1.0, 50.0],
    "latent": [2, 8, 16, 32],
    "size": [2000, "all"],
    "standardise": [False],
    "augment": [True],
    "epochs": [30, 300],
}


#: Cells run first (for every seed) before the rest: the most informative changes.
PRIORITY = [
    "base",
    "scaling=authors",
    "lambda=0.0",
    "lambda=50.0",
    "latent=16",
    "kl=0.1",
    "kl=0.01",
    "standardise=False",
    "size=all",
]


def cell_list(factors):
    cells = [("base", dict(BASE))]
    for f in factors:
        for v in LEVELS[f]:
            c = dict(BASE)
            c[f] = v
            cells.append((f"{f}={v}", c))
    rank = {name: i for i, name in enumerate(PRIORITY)}
    return sorted(cells, key=lambda lc: rank.get(lc[0], len(PRIORITY)))


def cell_key(c: dict) -> str:
    # settings at their base value added after cells were run do not change the old cells' keys
    late = {"kl": 1.0}
    return "_".join(f"{k}-{c[k]}" for k in sorted(c) if not (k in late and c[k] == late[k]))


def machine() -> dict:
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version()}


def prepare(args, work: Path):
    """UniPen single strokes (capped per class) -> handwriting set -> motion pairs, cached in ``work``."""
    hs_path = work / "handwriting.npz"
    samples = data.single_stroke(data.load_unipen(args.root, ("1a", "1b", "1c")))
    rng = np.random.default_rng(0)
    by_class: dict[str, list[int]] = {}
    for i, s in enumerate(samples):
        by_class.setdefault(s.label, []).append(i)
    keep = []
    for c in sorted(by_class):
        idx = by_class[c]
        if len(idx) > args.max_per_class:
            idx = sorted(rng.choice(idx, args.max_per_class, replace=False).tolist())
        keep.extend(idx)
    keep = sorted(keep)
    samples = [samples[i] for i in keep]
    if hs_path.exists():
        hs = data.HandwritingSet.load(hs_path)
    else:
        hs = data.HandwritingSet.from_samples(samples, meta={"source": "unipen", "cap": args.max_per_class})
        hs.save(hs_path)
    if len(hs) != len(samples):
        raise SystemExit(f"{hs_path}: holds {len(hs)} letters, expected {len(samples)}; use a new --work")
    pairs = generate_motions(hs, out=work / "pairs.npz", threads=args.threads, progress=True)
    return samples, hs, pairs


def augmented_pairs(args, work: Path, samples, pairs, rows):
    """Motion pairs of sigma-lognormal re-syntheses of the training letters ``rows`` (as many again)."""
    src = [samples[int(pairs.index[r])] for r in rows]
    return package_augmented_pairs(
        src,
        seed=0,
        out=work / "pairs_augmented.npz",
        meta={"source": "unipen-augmented"},
        threads=args.threads,
        progress=True,
    )


def train_subset(tr, size, seed=1234):
    if size == "all" or size >= len(tr):
        return tr
    return np.sort(np.random.default_rng(seed).choice(tr, int(size), replace=False))


def score(name, pred, pairs, te, features, arm, clf, **kw):
    return experiments.score_predictions(
        name,
        pred,
        pairs.xm[te],
        pairs.path[te],
        features,
        arm,
        images=pairs.images[te],
        labels=pairs.labels[te].astype(str),
        classifier=clf,
        **kw,
    ).to_dict()


def run_cell(c, seed, pairs, split, features, arm, clf, args, work, samples):
    tr, va, te = split
    rows = train_subset(tr, c["size"])
    X, M = pairs.images[rows], pairs.xm[rows]
    if c["augment"]:
        ap = augmented_pairs(args, work, samples, pairs, rows)
        X, M = np.vstack([X, ap.images]), np.vstack([M, ap.xm])
    if c["scaling"] == "authors":
        w = AssociativeVAE.authors_scaling(64, assoc_weight=c["lambda"])
    else:
        w = {"w_v": 50.0, "w_m": 1.0, "assoc_weight": c["lambda"]}
    w["kl_weight_v"] = c.get("kl", 1.0) * w.get("kl_weight_v", 1.0)
    w["kl_weight_m"] = c.get("kl", 1.0) * w.get("kl_weight_m", 1.0)
    vae = AssociativeVAE(latent_dim=int(c["latent"]), lr=1e-3, seed=seed, threads=args.threads, **w)
    stats = {} if c["standardise"] else {"motion_mean": np.zeros(M.shape[1]), "motion_std": np.ones(M.shape[1])}
    t0 = time.perf_counter()
    hist = vae.fit(
        X,
        M,
        validation=(pairs.images[va], pairs.xm[va]),
        epochs=int(c["epochs"]),
        batch_size=64,
        seed=seed,
        early_stopping=args.patience,
        progress=False,
        **stats,
    )
    secs = time.perf_counter() - t0
    s = score(
        "associative VAE",
        vae.image_to_motion(pairs.images[te]),
        pairs,
        te,
        features,
        arm,
        clf,
        seconds_fit=secs,
        settings={"epochs_run": hist["epochs"], "train_rows": int(len(X))},
    )
    return s


def run_baselines(seed, pairs, split, features, arm, clf, args):
    tr, va, te = split
    rows = train_subset(tr, BASE["size"])
    X, M = pairs.images[rows], pairs.xm[rows]
    out = []
    t0 = time.perf_counter()
    models = fit_paper_baselines(X, M, seed=seed, threads=args.threads, progress=False)
    gsecs = (time.perf_counter() - t0) / len(models)
    gs = [
        score(f"GMM {k}", m.predict(pairs.images[te]), pairs, te, features, arm, clf, seconds_fit=gsecs)
        for k, m in models.items()
    ]
    best = min(gs, key=lambda s: s["basis_error"])
    best["name"] = f"best GMM ({best['name'][4:]})"
    out.append(best)
    nn = NearestNeighbourBaseline(1).fit(X, M)
    out.append(score(nn.name, nn.predict(pairs.images[te]), pairs, te, features, arm, clf))
    cm = ClassMeanOracle().fit(M, pairs.labels[rows].astype(str))
    out.append(score(cm.name, cm.predict(pairs.labels[te].astype(str)), pairs, te, features, arm, clf, oracle=True))
    return out


#: The table's columns: score key, heading, scale, decimals.
COLUMNS = [
    ("basis_error", "basis-space error", 1.0, 3),
    ("cartesian_mm", "Cartesian [mm]", 1.0, 2),
    ("shape_mm", "shape [mm]", 1.0, 2),
    ("image_iou", "image IoU", 1.0, 3),
    ("coherence", "coherence [%]", 100.0, 1),
    ("size_ratio", "size ratio", 1.0, 2),
]


def table_head(first: str, cols=COLUMNS) -> list[str]:
    """The markdown heading and rule of a table of ``cols`` after a ``first`` and a seeds column."""
    return [f"| {first} | seeds | " + " | ".join(c[1] for c in cols) + " |", "|" + " --- |" * (len(cols) + 2)]


def table_row(label: str, recs: list, cols=COLUMNS) -> str:
    """One markdown row: mean ± std over the seeds' score records ``recs`` (one value: as it is)."""
    cells_txt = []
    for key, _, scale, d in cols:
        v = scale * np.array([r[key] for r in recs], dtype=float)
        cells_txt.append(f"{v.mean():.{d}f} ± {v.std(ddof=1):.{d}f}" if len(v) > 1 else f"{v[0]:.{d}f}")
    return f"| {label} | {len(recs)} | " + " | ".join(cells_txt) + " |"


def summarise(results: dict, cells, seeds, baselines) -> str:
    rows = table_head("cell")
    line = table_row

    for label, c in cells:
        recs = [results[f"{cell_key(c)}_seed{s}"] for s in seeds if f"{cell_key(c)}_seed{s}" in results]
        if recs:
            rows.append(line(f"associative VAE, {label}", recs))
    names = []
    for s in seeds:
        for r in baselines.get(str(s), []):
            if r["name"] not in names:
                names.append(r["name"])
    for n in names:
        recs = [r for s in seeds for r in baselines.get(str(s), []) if r["name"] == n]
        rows.append(line(n + (" *(oracle)*" if recs[0].get("oracle") and "oracle" not in n else ""), recs))
    return "\n".join(rows)


def plot(results, cells, seeds, out: Path, baselines=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, means, sds, shapes, shsd = [], [], [], [], []
    for label, c in cells:
        recs = [results[f"{cell_key(c)}_seed{s}"] for s in seeds if f"{cell_key(c)}_seed{s}" in results]
        if not recs:
            continue
        b = np.array([r["basis_error"] for r in recs])
        sh = np.array([r["shape_mm"] for r in recs])
        labels.append(label)
        means.append(b.mean())
        sds.append(b.std(ddof=1) if len(b) > 1 else 0)
        shapes.append(sh.mean())
        shsd.append(sh.std(ddof=1) if len(sh) > 1 else 0)
    if not labels:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.35 * len(labels) + 1.8), sharey=True)
    y = np.arange(len(labels))
    axes[0].barh(y, means, xerr=sds, color="C0")
    axes[0].set_xlabel("basis-space error (mean ± std over seeds)")
    axes[1].barh(y, shapes, xerr=shsd, color="C1")
    axes[1].set_xlabel("shape error [mm] (mean ± std over seeds)")
    refs: dict[str, list] = {}
    for recs in (baselines or {}).values():
        for r in recs:
            refs.setdefault(r["name"], []).append(r)
    for j, (name, recs) in enumerate(refs.items()):
        style = dict(color=f"C{j + 2}", ls="--", lw=1.2, label=name)
        axes[0].axvline(np.mean([r["basis_error"] for r in recs]), **style)
        axes[1].axvline(np.mean([r["shape_mm"] for r in recs]), **style)
    if refs:
        fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="lower center", ncol=len(refs), frameon=False)
    axes[0].set_yticks(y)
    axes[0].set_yticklabels(labels, fontsize=8)
    axes[0].invert_yaxis()
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    path = out / "study.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=str(HERE.parent.parent / "shared" / "data" / "unipen"))
    ap.add_argument("--work", default="/tmp/assocvae_quality_real", help="cache: data, pairs, finished cells")
    ap.add_argument("--out", default=str(HERE / "results" / "quality_real"))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--factors", default=",".join(LEVELS))
    ap.add_argument("--max-per-class", type=int, default=400, help="real letters kept per class")
    ap.add_argument("--patience", type=int, default=20, help="early stopping on the validation loss")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--report-only", action="store_true", help="write the table from the finished cells, run none")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if not Path(args.root, "data").is_dir():
        print(f"UniPen copy not found at {args.root}", file=sys.stderr)
        return 2
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    factors = [f for f in args.factors.split(",") if f]
    for f in factors:
        if f not in LEVELS:
            raise SystemExit(f"--factors: unknown {f!r}; choose from {', '.join(LEVELS)}")
    work = Path(args.work)
    (work / "cells").mkdir(parents=True, exist_ok=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    samples, hs, pairs = prepare(args, work)
    features, arm = BasisFeatures.from_config(pairs.meta["basis"]), Arm.baxter_right()
    split = data.writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    tr, va, te = split
    labels = pairs.labels.astype(str)
    clf = experiments.LetterClassifier().fit(pairs.images[tr], labels[tr])
    renders = experiments.render_paths(pairs.path[te])
    judge = {
        "accuracy_test_images": clf.score(pairs.images[te], labels[te]),
        "accuracy_ilqr_paths": clf.score(renders, labels[te]),
        "iou_ilqr_paths": float(experiments.ink_iou(renders, pairs.images[te]).mean()),
    }
    print(
        f"[study] {len(pairs)} pairs; split train/val/test {len(tr)}/{len(va)}/{len(te)} letters "
        f"({len(set(pairs.writers[te]))} test writers); classifier {judge}",
        flush=True,
    )

    results: dict = {}
    baselines: dict = {}
    for p in (work / "cells").glob("*.json"):
        rec = json.loads(p.read_text())
        if p.name.startswith("baselines_seed"):
            baselines[p.stem.split("seed")[1]] = rec
        else:
            results[p.stem] = rec
    # cells finished on another machine (committed with the results): the same pairs and split, so kept
    done = out / "cells.json"
    if done.exists():
        try:
            prev = json.loads(done.read_text())
            same = (
                prev["meta"]["pairs"] == len(pairs)
                and prev["meta"]["base"] == BASE
                and prev["meta"]["test_writers"] == sorted(set(map(str, pairs.writers[te])))
            )
        except (ValueError, KeyError, TypeError):
            same = False
        if same:
            for k, v in prev["cells"].items():
                results.setdefault(k, v)
            for k, v in prev["baselines"].items():
                baselines.setdefault(k, v)
            print(f"[study] {len(prev['cells'])} finished cells reused from {done}", flush=True)
    cells = cell_list(factors)
    meta = {
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d"),
        "command": " ".join(sys.argv),
        "pairs": len(pairs),
        "train": len(tr),
        "validation": len(va),
        "test": len(te),
        "test_writers": sorted(set(map(str, pairs.writers[te]))),
        "classifier": judge,
        "base": BASE,
    }

    def write():
        table = summarise(results, cells, seeds, baselines)
        text = [
            "# Associative VAE on real handwriting: one factor at a time",
            "",
            f"{meta['date']}, {meta['machine']['cpu']} ({meta['machine']['cores']} cores); `{meta['command']}`.",
            "",
            f"UniPen single strokes, at most {args.max_per_class} per class: {meta['pairs']} pairs; "
            f"writer-independent split {meta['train']}/{meta['validation']}/{meta['test']} "
            f"(test writers {', '.join(meta['test_writers'])}). Base: {json.dumps(BASE)}; early stopping "
            f"patience {args.patience} on the validation loss. Baselines are trained on the base training "
            "set. Mean ± std over seeds (a single value: one seed so far).",
            "",
            f"Coherence judge: {100 * judge['accuracy_test_images']:.1f} % on the real test images, "
            f"{100 * judge['accuracy_ilqr_paths']:.1f} % on the rendered iLQR pen paths (IoU "
            f"{judge['iou_ilqr_paths']:.3f}).",
            "",
            table,
            "",
            "![study](study.png)",
            "",
        ]
        tmp = out / "table.md.tmp"
        tmp.write_text("\n".join(text))
        os.replace(tmp, out / "table.md")
        tmp = out / "cells.json.tmp"
        tmp.write_text(json.dumps({"meta": meta, "cells": results, "baselines": baselines}, indent=1, default=str))
        os.replace(tmp, out / "cells.json")
        plot(results, cells, seeds, out, baselines)

    def do_cell(label, c, s):
        key = f"{cell_key(c)}_seed{s}"
        if key in results:
            return
        t0 = time.perf_counter()
        results[key] = run_cell(c, s, pairs, split, features, arm, clf, args, work, samples)
        results[key]["cell"] = label
        tmp = work / "cells" / f"{key}.json.tmp"
        tmp.write_text(json.dumps(results[key], default=str))
        os.replace(tmp, work / "cells" / f"{key}.json")
        r = results[key]
        print(
            f"[study] {label} seed {s}: basis {r['basis_error']:.3f} shape {r['shape_mm']:.2f} mm "
            f"coherence {100 * r['coherence']:.1f} % size {r['size_ratio']:.2f} "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
        write()

    def do_baselines(s):
        if str(s) in baselines:
            return
        t0 = time.perf_counter()
        baselines[str(s)] = run_baselines(s, pairs, split, features, arm, clf, args)
        (work / "cells" / f"baselines_seed{s}.json").write_text(json.dumps(baselines[str(s)], default=str))
        print(f"[study] baselines seed {s}: {time.perf_counter() - t0:.0f} s", flush=True)
        write()

    if args.report_only:
        write()
        print(f"[study] table of {len(results)} finished cells: {out / 'table.md'}", flush=True)
        return 0
    # seed by seed, the priority cells first, the baselines after the first few cells of a seed, so that
    # a study stopped early still holds complete comparisons for the seeds it reached
    first = [lc for lc in cells if lc[0] in PRIORITY]
    rest = [lc for lc in cells if lc[0] not in PRIORITY]
    for s in seeds:
        for i, (label, c) in enumerate(first):
            do_cell(label, c, s)
            if i == 2:
                do_baselines(s)
        do_baselines(s)
    for s in seeds:
        for label, c in rest:
            do_cell(label, c, s)
    write()
    print(f"[study] done in {time.perf_counter() - t_start:.0f} s; {out / 'table.md'}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
