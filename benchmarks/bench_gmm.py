"""EM for Gaussian mixtures: assocvae.gmm against scikit-learn, side by side.

Three cases from the paper's baselines (Figure 5):
  full: N = 20,000, D = 240 + 37 = 277 (PCA codes of letter images and of
        their motions), K = 10;
  diag: N = 70,000, D = 784 + 147 = 931 (raw images and motions), K = 350;
  full-joint: N = 20,000, D = 931 (raw images and motions), K = 5, full
        covariances (the paper preset's smallest full candidate; not part of
        --case both).
The data are rendered letter-like images (strokes of 26 templates under random
affine jitter, splatted and blurred on a 28 x 28 canvas) paired with smooth
7-joint x 21-step "motion" vectors derived from the same strokes.

With --init given (default) both implementations start EM from the same
parameters (k-means++ on a subsample, then every row labelled by its nearest
centre) and run at the same tol, reg_covar and max_iter; with --init own each
makes its own default start (init_params="kmeans", random_state=--seed) and
the time is that of the whole fit, initialisation included. Each runs in its own subprocess so that its peak
resident memory (getrusage maxrss) is its own; the resident size just before
fitting (data loaded) is printed too. Reported: EM seconds total and per
iteration, iterations, converged, lower bound, final mean log-likelihood
(score(X) after fitting), and the ratio of sklearn's time to ours.

  python benchmarks/bench_gmm.py            # full sizes (minutes on 2 cores)
  python benchmarks/bench_gmm.py --quick    # small smoke run
  python benchmarks/bench_gmm.py --case diag --max-iter 10

A third case, --case separated, is a well-separated synthetic mixture fitted
from each implementation's own default initialisation: K = 100 spherical
clusters in D = 931, N = 20,000 rows, centre coordinates drawn from
N(0, (3 sigma)^2) with unit noise (sigma = 1), labels uniform;
covariance_type="diag", max_iter=30, tol=0, one data set and random_state
per seed (--seeds, default 20). Printed per seed and on average: clusters
found (true clusters whose majority component is distinct), final mean
log-likelihood, their relative difference, and whole-fit seconds and ratio.

  python benchmarks/bench_gmm.py --case separated --seeds 20
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import machine  # benchmarks/machine.py: processor, load, ISA path, BLAS peaks
import numpy as np

SIDE = 28


def _templates(n_letters: int, n_points: int, rng) -> np.ndarray:
    """Smooth random strokes: (n_letters, n_points, 2) in [-1, 1]^2."""
    t = np.linspace(0, 1, n_points)
    out = np.empty((n_letters, n_points, 2))
    for k in range(n_letters):
        ctrl = rng.uniform(-0.8, 0.8, size=(5, 2))
        tc = np.linspace(0, 1, 5)
        out[k, :, 0] = np.interp(t, tc, ctrl[:, 0])
        out[k, :, 1] = np.interp(t, tc, ctrl[:, 1])
        # smooth the polyline corners
        for _ in range(3):
            out[k, 1:-1] = 0.25 * out[k, :-2] + 0.5 * out[k, 1:-1] + 0.25 * out[k, 2:]
    return out


def letter_data(n: int, seed: int = 0):
    """(images (n, 784) in [0, 1], motions (n, 147)) from jittered strokes."""
    rng = np.random.default_rng(seed)
    P = 60
    tmpl = _templates(26, P, np.random.default_rng(1234))
    cls = rng.integers(0, 26, size=n)
    ang = rng.normal(scale=0.12, size=n)
    sc = 1.0 + rng.normal(scale=0.08, size=(n, 2))
    shear = rng.normal(scale=0.1, size=n)
    shift = rng.normal(scale=0.06, size=(n, 2))
    c, s = np.cos(ang), np.sin(ang)
    A = np.empty((n, 2, 2))
    A[:, 0, 0] = c * sc[:, 0]
    A[:, 0, 1] = -s * sc[:, 1] + shear
    A[:, 1, 0] = s * sc[:, 0]
    A[:, 1, 1] = c * sc[:, 1]
    pts = np.einsum("nij,npj->npi", A, tmpl[cls]) + shift[:, None, :]
    pts += np.cumsum(rng.normal(scale=0.01, size=pts.shape), axis=1)  # wobble
    # images: splat the stroke points bilinearly, then blur
    u = (pts[..., 0] + 1) * 0.5 * (SIDE - 1)
    v = (1 - (pts[..., 1] + 1) * 0.5) * (SIDE - 1)
    u = np.clip(u, 0, SIDE - 1.001)
    v = np.clip(v, 0, SIDE - 1.001)
    iu, iv = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - iu, v - iv
    img = np.zeros((n, SIDE, SIDE))
    rows = np.repeat(np.arange(n), P)
    for du, dv, w in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)), (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
        np.add.at(img, (rows, (iv + dv).ravel(), (iu + du).ravel()), w.ravel())
    k = np.exp(-0.5 * (np.arange(-2, 3) / 0.9) ** 2)
    k /= k.sum()
    for axis in (1, 2):
        img = sum(w * np.roll(img, sh, axis=axis) for sh, w in zip(range(-2, 3), k))
    img = np.clip(img * 1.5, 0, 1).reshape(n, -1)
    # motions: 7 joint trajectories sampled at 21 steps, smooth maps of the stroke
    idx = np.linspace(0, P - 1, 21).astype(int)
    xy = pts[:, idx, :]
    W = np.random.default_rng(99).normal(size=(7, 3))
    feats = np.concatenate([xy, np.ones((n, 21, 1))], axis=2)
    q = np.tanh(np.einsum("jc,ntc->njt", W, feats)) + rng.normal(scale=0.005, size=(n, 7, 21))
    return img, q.reshape(n, 147)


def _pca_codes(X: np.ndarray, k: int) -> np.ndarray:
    Xc = X - X.mean(0)
    C = Xc.T @ Xc / (len(X) - 1)
    w, V = np.linalg.eigh(C)
    return Xc @ V[:, ::-1][:, :k]


def covariance_type(case: str) -> str:
    return "full" if case in ("full", "full-joint") else "diag"


def make_case(case: str, quick: bool, seed: int):
    if case == "full-joint":
        N, K = (3000, 3) if quick else (20000, 5)
        img, mot = letter_data(N, seed)
        X = np.hstack([img, mot])
    elif case == "full":
        N, K = (3000, 5) if quick else (20000, 10)
        img, mot = letter_data(N, seed)
        X = np.hstack([_pca_codes(img, 240 if not quick else 60), _pca_codes(mot, 37 if not quick else 12)])
    else:
        N, K = (5000, 40) if quick else (70000, 350)
        img, mot = letter_data(N, seed)
        X = np.hstack([img, mot])
    return np.ascontiguousarray(X), K


def initial_params(X: np.ndarray, K: int, ct: str, reg: float, seed: int):
    """Same start for both: k-means++ (+2 Lloyd steps) on a subsample, nearest-centre labels."""
    from assocvae import _core

    rng = np.random.default_rng(seed)
    sub = X[rng.choice(len(X), size=min(len(X), max(20 * K, 5000)), replace=False)]
    lab = _core.gmm.kmeans_labels(sub, K, 2, seed, 0)
    C = np.stack([sub[lab == k].mean(0) if np.any(lab == k) else sub[k] for k in range(K)])
    d = (X**2).sum(1)[:, None] - 2 * X @ C.T + (C**2).sum(1)[None]
    labels = np.argmin(d, axis=1)
    D = X.shape[1]
    w = np.bincount(labels, minlength=K).astype(float) + 1.0
    w /= w.sum()
    means = np.empty((K, D))
    covs = np.empty((K, D, D)) if ct == "full" else np.empty((K, D))
    for k in range(K):
        pts = X[labels == k]
        if len(pts) < 2:
            pts = np.vstack([pts, C[k : k + 1], X[rng.integers(0, len(X), 2)]])
        means[k] = pts.mean(0)
        if ct == "full":
            covs[k] = np.cov(pts, rowvar=False) + (reg + 1e-3) * np.eye(D)
        else:
            covs[k] = pts.var(0) + reg + 1e-3
    return w, means, covs


def worker(args) -> None:
    z = np.load(args.data)
    X, w, mu, cov = z["X"], z["w"], z["mu"], z["cov"]
    ct = covariance_type(args.case)
    if args.init == "own":
        if args.impl == "ours":
            from assocvae.gmm import GaussianMixture
        else:
            from sklearn.mixture import GaussianMixture
        g = GaussianMixture(
            len(w), covariance_type=ct, tol=args.tol, reg_covar=args.reg, max_iter=args.max_iter, random_state=args.seed
        )
    elif args.impl == "ours":
        from assocvae.gmm import GaussianMixture

        g = GaussianMixture(
            len(w),
            covariance_type=ct,
            tol=args.tol,
            reg_covar=args.reg,
            max_iter=args.max_iter,
            weights_init=w,
            means_init=mu,
            covariances_init=cov,
        )
    else:
        from sklearn.mixture import GaussianMixture

        prec = 1.0 / cov if ct == "diag" else np.linalg.inv(cov)
        g = GaussianMixture(
            len(w),
            covariance_type=ct,
            tol=args.tol,
            reg_covar=args.reg,
            max_iter=args.max_iter,
            weights_init=w,
            means_init=mu,
            precisions_init=prec,
        )
    rss_before = _rss_now_mb()  # data loaded, libraries imported
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        g.fit(X)
        t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    score = float(g.score(X))
    t_score = time.perf_counter() - t0
    peak = _peak_rss_mb()
    print(
        json.dumps(
            {
                "impl": args.impl,
                "fit_s": t_fit,
                "n_iter": int(g.n_iter_),
                "per_iter_s": t_fit / max(int(g.n_iter_), 1),
                "converged": bool(g.converged_),
                "lower_bound": float(g.lower_bound_),
                "score": score,
                "score_s": t_score,
                "peak_rss_mb": peak,
                "rss_before_fit_mb": rss_before,
            }
        )
    )


def _peak_rss_mb() -> float:
    """Peak resident memory of this process: VmHWM of its own address space.

    getrusage's ru_maxrss survives execve on Linux, so in a child started by
    the parent it may report the parent's (data-holding) peak; VmHWM belongs
    to the new address space. The larger of the two is taken only when VmHWM
    is unavailable.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _rss_now_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def separated_data(seed: int, N: int = 20000, D: int = 931, K: int = 100, sep: float = 3.0):
    """K spherical unit-variance clusters, centre coordinates N(0, sep^2)."""
    rng = np.random.default_rng(seed)
    C = sep * rng.standard_normal((K, D))
    y = rng.integers(0, K, size=N)
    X = C[y] + rng.standard_normal((N, D))
    return X, y


def clusters_found(pred: np.ndarray, y: np.ndarray, K: int) -> int:
    """True clusters whose majority component is not another cluster's majority."""
    tab = np.zeros((K, int(pred.max()) + 1), dtype=np.int64)
    np.add.at(tab, (y, pred), 1)
    return len(set(np.argmax(tab, axis=1).tolist()))


def separated_worker(args) -> None:
    X, y = separated_data(args.seed)
    K = 100
    if args.impl == "ours":
        from assocvae.gmm import GaussianMixture
    else:
        from sklearn.mixture import GaussianMixture
    g = GaussianMixture(K, covariance_type="diag", max_iter=30, tol=0.0, random_state=args.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        g.fit(X)
        t_fit = time.perf_counter() - t0
    print(json.dumps({"fit_s": t_fit, "score": float(g.score(X)), "found": clusters_found(g.predict(X), y, K)}))


def run_separated(args) -> None:
    print(f"\n== separated: N=20000 D=931 K=100 diag max_iter=30 tol=0, seeds 0..{args.seeds - 1}", flush=True)
    print(
        f"{'seed':>4s}{'found ours':>11s}{'found sk':>9s}{'loglik ours':>13s}{'loglik sk':>12s}"
        f"{'rel diff':>10s}{'fit s ours':>11s}{'fit s sk':>10s}{'ratio':>7s}",
        flush=True,
    )
    rows = []
    for seed in range(args.seeds):
        res = {}
        for impl in ("ours", "sklearn"):
            cmd = [sys.executable, __file__, "--impl", impl, "--case", "separated", "--seed", str(seed)]
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                print(out.stderr)
                raise SystemExit(f"{impl} worker failed")
            res[impl] = json.loads(out.stdout.strip().splitlines()[-1])
        o, s = res["ours"], res["sklearn"]
        rel = (o["score"] - s["score"]) / abs(s["score"])
        rows.append((o["found"], s["found"], o["score"], s["score"], rel, o["fit_s"], s["fit_s"]))
        print(
            f"{seed:4d}{o['found']:11d}{s['found']:9d}{o['score']:13.3f}{s['score']:12.3f}"
            f"{rel:+10.2e}{o['fit_s']:11.2f}{s['fit_s']:10.2f}{s['fit_s'] / o['fit_s']:7.2f}",
            flush=True,
        )
    a = np.array(rows)
    m = a.mean(0)
    print(
        f"{'mean':>4s}{m[0]:11.2f}{m[1]:9.2f}{m[2]:13.3f}{m[3]:12.3f}{m[4]:+10.2e}"
        f"{m[5]:11.2f}{m[6]:10.2f}{m[6] / m[5]:7.2f}"
    )
    print(
        f"all {100} clusters found: ours {int((a[:, 0] == 100).sum())}/{len(a)} seeds, "
        f"sklearn {int((a[:, 1] == 100).sum())}/{len(a)}; ours found fewer than sklearn on "
        f"{int((a[:, 0] < a[:, 1]).sum())} seed(s); whole-fit speed-up (total time) "
        f"{a[:, 6].sum() / a[:, 5].sum():.2f}x",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    ap.add_argument("--case", choices=["full", "diag", "both", "separated", "full-joint"], default="both")
    ap.add_argument(
        "--init",
        choices=["given", "own"],
        default="given",
        help="given: both start from the same parameters (EM only); own: each "
        "its default initialisation (whole fit timed)",
    )
    ap.add_argument("--seeds", type=int, default=20, help="data sets of --case separated")
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--reg", type=float, default=1e-6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="also write the figures of the full/diag cases here")
    ap.add_argument("--impl", choices=["ours", "sklearn"], help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.impl:
        if args.case == "separated":
            separated_worker(args)
            return
        args.case = args.case if args.case != "both" else "full"
        worker(args)
        return
    cases = ["full", "diag"] if args.case == "both" else [args.case]
    import sklearn
    from assocvae import _core

    print(f"date {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; command: python " + " ".join(sys.argv))
    info = machine.collect()
    print(machine.header(info=info))
    report: dict = {"machine": info, "command": sys.argv, "cases": {}}
    print(
        f"assocvae engine build: {_core.gmm.build_info()}; threads {_core.hardware_threads()}; "
        f"scikit-learn {sklearn.__version__}, numpy {np.__version__}"
    )
    if args.case == "separated":
        run_separated(args)
        print(machine.load_line())
        return
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases:
            t0 = time.perf_counter()
            X, K = make_case(case, args.quick, args.seed)
            w, mu, cov = initial_params(X, K, covariance_type(case), args.reg, args.seed)
            path = Path(tmp) / f"{case}.npz"
            N, D = X.shape
            np.savez(path, X=X, w=w, mu=mu, cov=cov)
            del X, w, mu, cov
            print(
                f"\n== {case}: N={N} D={D} K={K} tol={args.tol} "
                f"reg_covar={args.reg} max_iter={args.max_iter} init={args.init} "
                f"(data + start {time.perf_counter() - t0:.1f} s)",
                flush=True,
            )
            res = {}
            for impl in ("ours", "sklearn"):
                cmd = [
                    sys.executable,
                    __file__,
                    "--impl",
                    impl,
                    "--case",
                    case,
                    "--data",
                    str(path),
                    "--max-iter",
                    str(args.max_iter),
                    "--tol",
                    str(args.tol),
                    "--reg",
                    str(args.reg),
                    "--init",
                    args.init,
                    "--seed",
                    str(args.seed),
                ]
                out = subprocess.run(cmd, capture_output=True, text=True)
                if out.returncode != 0:
                    print(out.stderr)
                    raise SystemExit(f"{impl} worker failed")
                res[impl] = json.loads(out.stdout.strip().splitlines()[-1])
            hdr = (
                f"{'':10s}{'fit s' if args.init == 'own' else 'EM s':>9s}{'iters':>7s}{'s/iter':>9s}"
                f"{'conv':>6s}{'lower bound':>14s}"
                f"{'final loglik':>14s}{'peak MB':>9s}{'pre-fit MB':>11s}"
            )
            print(hdr)
            for impl in ("ours", "sklearn"):
                r = res[impl]
                print(
                    f"{impl:10s}{r['fit_s']:9.2f}{r['n_iter']:7d}{r['per_iter_s']:9.3f}"
                    f"{str(r['converged']):>6s}{r['lower_bound']:14.4f}{r['score']:14.4f}"
                    f"{r['peak_rss_mb']:9.0f}{r['rss_before_fit_mb']:11.0f}"
                )
            o, s = res["ours"], res["sklearn"]
            print(
                f"speed-up (sklearn / ours): total {s['fit_s'] / o['fit_s']:.2f}x, "
                f"per iteration {s['per_iter_s'] / o['per_iter_s']:.2f}x; "
                f"final loglik ours - sklearn = {o['score'] - s['score']:+.3e}; "
                f"extra peak memory ours {o['peak_rss_mb'] - o['rss_before_fit_mb']:.0f} MB, "
                f"sklearn {s['peak_rss_mb'] - s['rss_before_fit_mb']:.0f} MB",
                flush=True,
            )
            report["cases"][case] = {
                "N": N,
                "D": D,
                "K": K,
                "init": args.init,
                "max_iter": args.max_iter,
                "ours": o,
                "sklearn": s,
                "speedup": s["fit_s"] / o["fit_s"],
            }
    print(machine.load_line())
    report["load_after"] = list(os.getloadavg())
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
