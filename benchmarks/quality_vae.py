"""Associative VAE quality on a synthetic stand-in for image/motion pairs.

The pairs are built here, independently of the motion pipeline: ten stroke
templates (letter-like parametric pen paths), perturbed per writer (slant,
aspect) and per sample (rotation, scale, smooth wobble, time warp), centred,
scaled into [-1.5, 1.5]^2 and resampled to 100 points by arc length. The image
is the stroke drawn with a thick line on a 400x400 canvas spanning
[-1.5, 1.5]^2, cropped to the ink's bounding box and reduced to 28x28 in
[0, 1] (ink = 1). The "motion" is a smooth nonlinear function of the pen path
standing in for the 7 joint trajectories, q_j(t) = tanh(a_j . p(t) + b_j) +
c_j p_x(t) p_y(t), each fitted by least squares with 20 sigmoid bases plus an
offset (7 x 21 = 147 weights). This is NOT robot motion: no inverse
kinematics or iLQR is involved, so no Cartesian (mm) error is reported.

The test split holds out whole writers. Printed per model (association on,
lambda = 8, vs off, lambda = 0): image reconstruction error (mean absolute
pixel error), motion reconstruction error and image -> motion error (mean
Euclidean distance in basis-weight space), and the error of predicting the
training-mean motion for scale.

With ``--pairs FILE`` the pairs are read instead from an ``.npz`` holding
``images (N, 784)``, ``xm (N, 147)`` and optionally ``writers (N,)`` (e.g. a
motion-pairs file of the data pipeline); then the test split holds out 10 % of
the writers (or a random 10 % of the rows without writer ids).

Run:  PYTHONPATH=python python benchmarks/quality_vae.py [--epochs 60] [--n 8000] [--pairs FILE]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from assocvae.vae import AssociativeVAE

T = 100
K = 20


def templates(t):
    """Ten letter-like pen paths over phase t in [0, 1] (x right, y up)."""
    two_pi = 2 * np.pi
    return [
        np.c_[np.cos(two_pi * t + np.pi / 2), np.sin(two_pi * t + np.pi / 2)],  # o
        np.c_[0.1 * np.sin(np.pi * t), 1 - 2 * t],  # l
        np.c_[np.cos(np.pi / 4 + 1.5 * np.pi * t), np.sin(np.pi / 4 + 1.5 * np.pi * t)],  # c
        np.c_[2 * t - 1, -np.sin(np.pi * t) + 0.5],  # u
        np.c_[2 * t - 1, np.abs(4 * t - 2) - 1],  # v
        np.c_[np.sin(two_pi * t) * 0.6 * (1 - 2 * t) * -1, 1 - 2 * t],  # s
        np.c_[
            np.where(t < 0.6, np.sin(np.pi * t / 0.6) * 0.8, -0.8 + (t - 0.6) * 4), np.where(t < 0.6, 1 - t * 2.5, -1.0)
        ],  # 2
        np.c_[t * np.cos(3 * np.pi * t) * 0.9, t * np.sin(3 * np.pi * t) * 0.9],  # spiral (e)
        np.c_[np.where(t < 1 / 3, 3 * t, np.where(t < 2 / 3, 2 - 3 * t, 3 * t - 2)) * 2 - 1, 1 - 2 * t],  # z
        np.c_[2 * t - 1, np.abs(np.sin(two_pi * t)) * -1 + 0.5],  # w
    ]


def resample(p, n=T):
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.r_[0, np.cumsum(seg)]
    u = np.linspace(0, s[-1], n)
    return np.c_[np.interp(u, s, p[:, 0]), np.interp(u, s, p[:, 1])]


def normalise(p):
    p = p - p.mean(axis=0)
    ext = np.abs(p).max()
    return p * (1.5 / max(ext, 1e-9))


def render(p, canvas=400, width=12):
    img = np.zeros((canvas, canvas), np.uint8)
    px = ((p[:, 0] + 1.5) / 3.0 * (canvas - 1)).round().astype(np.int32)
    py = ((1.5 - p[:, 1]) / 3.0 * (canvas - 1)).round().astype(np.int32)
    cv2.polylines(img, [np.c_[px, py].reshape(-1, 1, 2)], False, 255, width, cv2.LINE_AA)
    ys, xs = np.nonzero(img)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    side = max(y1 - y0, x1 - x0)
    sq = np.zeros((side, side), np.uint8)  # keep the aspect: centre the crop in a square
    oy, ox = (side - (y1 - y0)) // 2, (side - (x1 - x0)) // 2
    sq[oy : oy + y1 - y0, ox : ox + x1 - x0] = img[y0:y1, x0:x1]
    return cv2.resize(sq, (28, 28), interpolation=cv2.INTER_AREA).astype(np.float32).ravel() / 255.0


def sigmoid_basis():
    z = np.linspace(0, 1, T)
    t0 = np.linspace(1 / K, 1, K)
    phi = 1 / (1 + np.exp(-2 * K * (z[:, None] - t0[None])))
    return np.c_[phi, np.ones(T)]  # (T, 21)


def make_pairs(n, seed=0, writers=20):
    rng = np.random.default_rng(seed)
    mix = np.random.default_rng(1234)  # the fixed "arm": same map for every sample
    A, b, c = mix.normal(size=(7, 2)), mix.normal(size=7) * 0.3, mix.normal(size=7) * 0.3
    phi = sigmoid_basis()
    pinv = np.linalg.pinv(phi)
    style = rng.normal(size=(writers, 2)) * [0.25, 0.12]  # slant, log-aspect per writer
    images, motions, label, writer = [], [], [], []
    for i in range(n):
        w, k = i % writers, rng.integers(10)
        warp = rng.uniform(0.8, 1.25)
        t = np.linspace(0, 1, 400) ** warp
        p = templates(t)[k]
        th = rng.normal() * 0.2
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        S = np.diag(np.exp([style[w, 1], -style[w, 1]]) * rng.uniform(0.85, 1.15, 2))
        shear = np.array([[1, style[w, 0]], [0, 1]])
        p = p @ (R @ S @ shear).T
        for _ in range(3):
            f, ph = rng.uniform(0.5, 3), rng.uniform(0, 2 * np.pi, 2)
            p = p + 0.04 * np.c_[np.sin(2 * np.pi * f * t + ph[0]), np.sin(2 * np.pi * f * t + ph[1])]
        p = normalise(resample(p))
        q = np.tanh(p @ A.T + b) + c * (p[:, :1] * p[:, 1:2])  # (T, 7)
        motions.append((pinv @ q).T.ravel())
        images.append(render(p))
        label.append(k)
        writer.append(w)
    return np.array(images), np.array(motions), np.array(label), np.array(writer)


def evaluate(m, xv, xm):
    rec_v = np.abs(m.reconstruct(xv, "image") - xv).mean()
    rec_m = np.linalg.norm(m.reconstruct(xm, "motion") - xm, axis=1).mean()
    i2m = np.linalg.norm(m.image_to_motion(xv) - xm, axis=1).mean()
    i2m_s = np.linalg.norm(m.image_to_motion(xv, n_samples=10, seed=1) - xm, axis=1).mean()
    return rec_v, rec_m, i2m, i2m_s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=8000)
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pairs", default=None, help="read pairs from this .npz instead of synthesising")
    ap.add_argument(
        "--save-predictions",
        default=None,
        help="write the test rows' image -> motion predictions of both models here (.npz)",
    )
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    if args.pairs:
        with np.load(args.pairs, allow_pickle=False) as z:
            xv = np.asarray(z["images"], np.float32).reshape(len(z["images"]), -1)
            xm = np.asarray(z["xm"], np.float64)
            writer = np.asarray(z["writers"]) if "writers" in z.files else None
        rng = np.random.default_rng(args.seed)
        if writer is not None and len(np.unique(writer)) >= 10:
            ids = rng.permutation(np.unique(writer))
            k = max(1, len(ids) // 10)
            test, val = np.isin(writer, ids[:k]), np.isin(writer, ids[k : 2 * k])
            how = "held-out writers"
        else:
            u = rng.uniform(size=len(xv))
            test, val = u < 0.1, (u >= 0.1) & (u < 0.2)
            how = "random rows"
        source = f"pairs from {args.pairs}"
    else:
        xv, xm, label, writer = make_pairs(args.n, args.seed)
        test = writer >= 18  # writers 18, 19 held out
        val = writer == 17
        how = "held-out writers"
        source = "synthetic pairs"
    train = ~(test | val)
    print(
        f"{len(xv)} {source} ({time.perf_counter() - t0:.1f} s): "
        f"{train.sum()} train, {val.sum()} validation, {test.sum()} test ({how})"
    )
    base = np.linalg.norm(xm[test] - xm[train].mean(axis=0), axis=1).mean()
    print(
        f"{'model':<22} {'img recon |err|':>15} {'motion recon':>12} {'img->motion':>11} "
        f"{'img->motion (10 draws)':>22} {'train s':>8}"
    )
    saved = {"test_index": np.flatnonzero(test), "xm_true": xm[test]}
    for name, lam in (("association (l=8)", 8.0), ("no association (l=0)", 0.0)):
        m = AssociativeVAE(assoc_weight=lam, threads=args.threads, seed=args.seed)
        t1 = time.perf_counter()
        m.fit(xv[train], xm[train], validation=(xv[val], xm[val]), epochs=args.epochs, progress=False, seed=args.seed)
        dt = time.perf_counter() - t1
        rv, rm, i2m, i2m_s = evaluate(m, xv[test], xm[test])
        print(f"{name:<22} {rv:15.4f} {rm:12.3f} {i2m:11.3f} {i2m_s:22.3f} {dt:8.1f}")
        saved[f"xm_pred_lambda{lam:g}"] = m.image_to_motion(xv[test])
    print(f"{'training-mean motion':<22} {'':>15} {'':>12} {base:11.3f}")
    if args.save_predictions:
        np.savez(args.save_predictions, **saved)


if __name__ == "__main__":
    main()
