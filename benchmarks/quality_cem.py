"""Quality of CEM completion on occluded real handwriting (paper Fig. 6 setting).

UniPen single-stroke characters (``../shared/data/unipen``), writer-independent
80/10/10 split. One random 14x14 quarter of each test image is hidden, and the
motion is derived from (a) the full image, (b) the occluded image encoded
directly, (c) the CEM completion of the occluded image (eq. 8, 20 x 20). We
report the error of each against the true motion, the share of the (b)-(a) gap
that (c) removes (target >= 30 %), and the pixel error of the recovered hidden
quarter.

The motion modality. The paper pairs each image with the Baxter arm's joint
motion from iLQR (147 basis weights). When this script runs without those pairs,
it pairs each image with the *pen-tip trajectory* that drew it instead: the
100-point stroke (letter units, [-1.5, 1.5]) fitted per coordinate with the
paper's basis (K = 20 sigmoids 1/(1+exp(-tau (z - t0_k))), tau = 2K, t0_k evenly
in [1/K, 1], plus an offset: 2 x 21 = 42 weights). Errors are given in that basis
space and in Cartesian millimetres on the writing plane (the paper's scaling,
1 letter unit = 30 mm; mean distance over the 100 points of the trajectory).

eta and the first proposal's std are chosen on the validation split, never on
the test split. Usage::

    PYTHONPATH=python python benchmarks/quality_cem.py [--train 30000] [--epochs 30]
        [--test 1000] [--model-cache /tmp/cem_quality_vae.npz]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from assocvae import cem, data
from assocvae.vae import AssociativeVAE

MM_PER_UNIT = 30.0
K = 20


def basis(T: int = 100) -> np.ndarray:
    """(T, K + 1) sigmoid basis with a constant column (docs/design.md §7)."""
    z = np.linspace(0.0, 1.0, T)[:, None]
    t0 = np.linspace(1.0 / K, 1.0, K)[None]
    return np.hstack([1.0 / (1.0 + np.exp(-2 * K * (z - t0))), np.ones((T, 1))])


def to_weights(strokes: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Least-squares basis weights (N, 2 (K+1)) of strokes (N, T, 2): x weights then y weights."""
    W, *_ = np.linalg.lstsq(B, strokes.transpose(1, 0, 2).reshape(B.shape[0], -1), rcond=None)
    W = W.reshape(B.shape[1], strokes.shape[0], 2)  # (K+1, N, 2)
    return W.transpose(1, 2, 0).reshape(strokes.shape[0], -1)


def to_strokes(weights: np.ndarray, B: np.ndarray) -> np.ndarray:
    W = weights.reshape(weights.shape[0], 2, B.shape[1])  # (N, 2, K+1)
    return np.einsum("tk,nck->ntc", B, W)


def errors(pred_w: np.ndarray, true_w: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    basis_err = np.linalg.norm(pred_w - true_w, axis=1).mean()
    d = np.linalg.norm(to_strokes(pred_w, B) - to_strokes(true_w, B), axis=2).mean(axis=1)
    return float(basis_err), float(d.mean() * MM_PER_UNIT)


def evaluate(model, images, weights, B, *, eta, initial_std, seed, threads):
    occ, masks, _ = cem.occlude(images, rng=np.random.default_rng(seed))
    hidden = masks == 0
    t = time.perf_counter()
    res = cem.complete_batch(model, occ, masks, eta=eta, initial_std=initial_std, seed=seed, threads=threads)
    secs = time.perf_counter() - t
    a = errors(model.image_to_motion(images), weights, B)
    b = errors(model.image_to_motion(occ), weights, B)
    c = errors(np.stack([r.motion for r in res]), weights, B)
    rec = np.stack([r.recovered for r in res])
    direct = model.reconstruct(occ, "image")
    full = model.reconstruct(images, "image")
    pix = {}
    for name, x in (("cem", rec), ("direct", direct), ("full", full), ("blank", occ)):
        e = (x - images)[hidden]
        pix[name] = float(np.abs(e).mean())
        pix[name + "_rmse"] = float(np.sqrt((e**2).mean()))
    return {"a": a, "b": b, "c": c, "pix": pix, "secs": secs, "n": len(images)}


def gap(r, k: int) -> float:
    a, b, c = r["a"][k], r["b"][k], r["c"][k]
    return (b - c) / (b - a) if b != a else float("nan")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--unipen", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "unipen"))
    ap.add_argument("--train", type=int, default=30000, help="training pairs used (subset of the train split)")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--test", type=int, default=1000, help="test images evaluated")
    ap.add_argument("--val", type=int, default=200, help="validation images for choosing eta")
    ap.add_argument("--model-cache", default=None, help="save/load the trained model here")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    root = os.path.abspath(args.unipen)
    if not os.path.isdir(root):
        raise SystemExit(f"UniPen data not found at {root} (pass --unipen)")
    t0 = time.perf_counter()
    samples = data.single_stroke(data.load_unipen(root, threads=args.threads))
    hw = data.HandwritingSet.from_samples(samples, threads=args.threads, progress=False)
    train, val, test = hw.split_by_writer((0.8, 0.1, 0.1), seed=args.seed)
    print(
        f"data: {len(hw)} single-stroke characters, {len(np.unique(hw.writers))} writers; "
        f"writer-independent split {len(train)}/{len(val)}/{len(test)} ({time.perf_counter() - t0:.0f} s)"
    )
    B = basis(hw.strokes.shape[1])
    rng = np.random.default_rng(args.seed)
    tr = rng.permutation(len(train))[: args.train]
    Xtr, Wtr = train.images[tr], to_weights(train.strokes[tr], B)
    va = rng.permutation(len(val))[: args.val]
    Xva, Wva = val.images[va], to_weights(val.strokes[va], B)
    te = rng.permutation(len(test))[: args.test]
    Xte, Wte = test.images[te], to_weights(test.strokes[te], B)
    fit_err = np.linalg.norm(to_strokes(Wte, B) - test.strokes[te], axis=2).mean() * MM_PER_UNIT
    print(f"motion modality: pen trajectory in the 42-D basis (fit residual {fit_err:.2f} mm)")

    if args.model_cache and os.path.exists(args.model_cache):
        model = AssociativeVAE.load(args.model_cache)
        print(f"model: loaded {args.model_cache}")
    else:
        model = AssociativeVAE(
            motion_dim=Wtr.shape[1], latent_dim=4, motion_hidden=(200, 200), threads=args.threads, seed=args.seed
        )
        t = time.perf_counter()
        h = model.fit(Xtr, Wtr, validation=(Xva, Wva), epochs=args.epochs, batch_size=64, seed=args.seed, progress=True)
        print(
            f"model: trained {h['epochs']} epochs on {len(Xtr)} pairs in {time.perf_counter() - t:.0f} s "
            f"(validation total {h['validation']['total'][-1]:.1f})"
        )
        if args.model_cache:
            model.save(args.model_cache)

    # Choose eta / initial std on the validation split (by the basis-space gap removed).
    best = None
    for eta in (3.0, 10.0, 30.0):
        for istd in (0.5, 1.0):
            r = evaluate(model, Xva, Wva, B, eta=eta, initial_std=istd, seed=args.seed + 1, threads=args.threads)
            g = gap(r, 0)
            print(
                f"  validation eta={eta:5.1f} initial_std={istd:.1f}: gap removed {g * 100:6.1f} % (basis), "
                f"{gap(r, 1) * 100:6.1f} % (mm); hidden-pixel MAE {r['pix']['cem']:.4f}"
            )
            if best is None or g > best[0]:
                best = (g, eta, istd)
    _, eta, istd = best
    r = evaluate(model, Xte, Wte, B, eta=eta, initial_std=istd, seed=args.seed + 2, threads=args.threads)
    print(
        f"\nTest split ({r['n']} images, writers unseen in training), one random quarter hidden, "
        f"CEM 20 x 20, eta={eta}, initial_std={istd}, elite 5:"
    )
    print(f"  {'':38s} {'basis-space':>12s} {'Cartesian mm':>13s}")
    print(f"  {'(a) full image -> motion':38s} {r['a'][0]:12.4f} {r['a'][1]:13.3f}")
    print(f"  {'(b) occluded image -> motion':38s} {r['b'][0]:12.4f} {r['b'][1]:13.3f}")
    print(f"  {'(c) CEM completion -> motion':38s} {r['c'][0]:12.4f} {r['c'][1]:13.3f}")
    print(f"  {'gap (b)-(a) removed by (c)':38s} {gap(r, 0) * 100:11.1f}% {gap(r, 1) * 100:12.1f}%   (target >= 30 %)")
    p = r["pix"]
    print("  hidden-quarter pixel error (MAE / RMSE), ink in [0, 1]:")
    for name, what in (
        ("cem", "CEM recovered"),
        ("direct", "occluded image encoded, decoded"),
        ("full", "full image encoded, decoded"),
        ("blank", "left blank (0)"),
    ):
        print(f"    {what:34s} {p[name]:.4f} / {p[name + '_rmse']:.4f}")
    print(f"  completion time {r['secs'] / r['n'] * 1e3:.1f} ms per image (batched, threads={args.threads})")


if __name__ == "__main__":
    main()
