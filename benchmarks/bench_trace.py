"""Image -> motion time a letter, by stage, for the package's inference and today's ink matching.

On unseen-writer test letters of ``benchmarks/quality_real.py``'s split (its work folder and the
base associative VAE that ``benchmarks/quality_trace.py`` keeps there), in one run on the same
letters, best of ``--repeats`` per stage, on ``--threads`` threads:

- eq. (6) (the paper's decoding);
- ink matching, 5 iterations (the default before ink tracing), and with its default iterations
  (the prior of the default inference);
- the pen-path fit to the ink (``assocvae.inference.trace.fit_path``, the engine's loop) and its
  numpy reference (``tests/trace_reference.py``) on a tenth of the letters; the second start
  (``follow_ink``'s fit from the rule-based path, on whole images);
- the arm writing the fitted path (IK + iLQR + the basis fit, ``assocvae.ilqr.write_letters``) with
  25 iLQR iterations (the training motions'), the inference's default and the web app's,
  with the written paths' tracking and torque effort (against the true motions', solved the same
  way), and one letter alone on one thread (the web app's case);
- the fit's curvature weight: shape, DTW and effort with ``smooth`` 0.5 and the default 2.5;
  (every stage after the ink matching starts from its motions, the default inference's prior);
- the whole ``assocvae.inference.image_to_motion`` with ``ink_match=0`` (eq. 6, then traced) and
  with the default (ink-matched, then traced).

The target: at most 20 ms a letter on 2 cores for the default inference.

    PYTHONPATH=python .venv/bin/python benchmarks/bench_trace.py --work /work/qr --threads 2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "python"))
sys.path.insert(0, str(HERE.parent / "tests"))

from assocvae import data, experiments  # noqa: E402
from assocvae.app.service import APP_ILQR_ITERATIONS  # noqa: E402
from assocvae.data import HandwritingSet  # noqa: E402
from assocvae.experiments import motion_paths  # noqa: E402
from assocvae.ilqr import SolverOptions, write_letters  # noqa: E402
from assocvae.inference import image_to_motion, trace  # noqa: E402
from assocvae.inference.follow import DEFAULT_ILQR_ITERATIONS  # noqa: E402
from assocvae.inkmatch import DEFAULT_ITERATIONS as INK_ITERATIONS  # noqa: E402
from assocvae.inkmatch import match_ink  # noqa: E402
from assocvae.motion import BasisFeatures  # noqa: E402
from assocvae.motions_gen import MotionPairs  # noqa: E402
from assocvae.robot import Arm  # noqa: E402
from assocvae.vae import AssociativeVAE  # noqa: E402
from machine import header, load_line  # noqa: E402


def best(fn, repeats):
    out, t = None, float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        t = min(t, time.perf_counter() - t0)
    return out, t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default="/tmp/assocvae_quality_real", help="quality_trace.py's work folder")
    ap.add_argument("--letters", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args(argv)
    work = Path(args.work)
    if not (work / "pairs.npz").is_file() or not (work / "vae_z16.npz").is_file():
        print(f"{work}: run benchmarks/quality_trace.py --work {work} first (pairs.npz, vae_z16.npz)", file=sys.stderr)
        return 2
    print(header(threads=(args.threads,)), flush=True)
    pairs = MotionPairs.load(work / "pairs.npz")
    vae = AssociativeVAE.load(work / "vae_z16.npz")
    features, arm = BasisFeatures.from_config(pairs.meta["basis"]), Arm.baxter_right()
    _, _, te = data.writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    te = np.sort(te[np.random.default_rng(0).permutation(len(te))[: args.letters]])
    x = pairs.images[te]
    n, th, r = len(x), args.threads, args.repeats
    rows = []

    def row(name, secs, count=n):
        rows.append((name, 1000 * secs / count))
        print(f"{name:62s} {1000 * secs / count:8.2f} ms a letter", flush=True)

    xm6, t = best(lambda: vae.image_to_motion(x), r)
    row("eq. (6)", t)
    _, t = best(lambda: match_ink(vae, x, features, arm, iterations=5, threads=th), r)
    row("ink matching, 5 iterations (the default before tracing)", t)
    ink, t = best(lambda: match_ink(vae, x, features, arm, threads=th), r)
    row(f"ink matching, {INK_ITERATIONS} iterations (the default's prior)", t)
    # the stages below start from the default's prior
    start = trace.pixel_path(arm.writing_plane.letter_coordinates(motion_paths(ink.motions, features, arm, threads=th)))
    px, t = best(lambda: trace.fit_path(x, start, threads=th), r)
    row("  pen-path fit to the ink (engine)", t)
    from trace_reference import fit_path_reference

    k = max(1, n // 10)
    _, t_ref = best(lambda: fit_path_reference(x[:k], start[:k]), 1)
    row(f"  pen-path fit to the ink (numpy reference, {k} letters)", t_ref, k)
    _, t = best(lambda: trace.path_ink_cost(trace.fit_path(x, trace.rule_path(x), threads=th), x, threads=th), r)
    row("  the second start: rule-based path, its fit, its ink cost", t)
    letters = trace.letter_path(px)
    # the true motions' torque effort, solved the same way (25 iterations): what the effort is compared with
    hs = HandwritingSet.load(work / "handwriting.npz")
    true_effort = np.asarray(write_letters(hs.strokes[pairs.index[te]], arm, threads=th).effort_cost).mean()
    choices = {}

    def written(name, sol):
        ok = np.asarray(sol.ok, bool)
        choices[name] = {
            "tracking_mm": float(np.mean(np.asarray(sol.mean_error_mm)[ok])),
            "effort_over_true": float(np.mean(np.asarray(sol.effort_cost)[ok]) / true_effort),
        }
        c = choices[name]
        print(f"{'':62s} tracking {c['tracking_mm']:.4f} mm, effort / true {c['effort_over_true']:.2f}")

    for its in (25, DEFAULT_ILQR_ITERATIONS, APP_ILQR_ITERATIONS):
        opts = SolverOptions(max_iterations=its)
        sol, t = best(
            lambda o=opts: write_letters(
                letters, arm, basis=features.kind, n_basis=features.n_basis, options=o, threads=th
            ),
            r,
        )
        name = f"  the arm writes it (IK + {its} iLQR iterations + basis fit)"
        row(name, t)
        written(name, sol)
        # one letter at a time, one thread: the web app's case (a letter cannot be split across threads)
        one = [
            best(
                lambda i=i, o=opts: write_letters(
                    letters[i : i + 1], arm, basis=features.kind, n_basis=features.n_basis, options=o, threads=1
                ),
                1,
            )[1]
            for i in range(20)
        ]
        row(f"    one letter alone, 1 thread (median of 20), {its} iterations", float(np.median(one)), 1)
    # the curvature weight of the fit, for the arm's effort (the default 2.5 against 0.5)
    for smooth in (0.5, 2.5):
        lp = trace.letter_path(trace.fit_path(x, start, smooth=smooth, threads=th))
        sol = write_letters(
            lp,
            arm,
            basis=features.kind,
            n_basis=features.n_basis,
            options=SolverOptions(max_iterations=DEFAULT_ILQR_ITERATIONS),
            threads=th,
        )
        paths = motion_paths(np.asarray(sol.extra["xm"]), features, arm, threads=th)
        name = f"  fit with smooth = {smooth} ({DEFAULT_ILQR_ITERATIONS} iLQR iterations)"
        sh = float(experiments.shape_error_mm(paths, pairs.path[te]).mean())
        dtw = float(experiments.dtw_mm(paths, pairs.path[te]).mean())
        print(f"{name:62s} shape {sh:.2f} mm, DTW {dtw:.2f} mm")
        written(name, sol)
        choices[name].update(shape_mm=sh, dtw_mm=dtw)
    _, t = best(lambda: image_to_motion(x, vae, features=features, arm=arm, ink_match=0, trace=30, threads=th), r)
    row(f"image_to_motion, eq. (6) then traced ({DEFAULT_ILQR_ITERATIONS} iLQR iterations)", t)
    _, t = best(lambda: image_to_motion(x, vae, features=features, arm=arm, threads=th), r)
    row("image_to_motion, ink-matched then traced (the default)", t)
    fit_ms = dict(rows)["  pen-path fit to the ink (engine)"]
    ref_ms = dict(rows)[f"  pen-path fit to the ink (numpy reference, {k} letters)"]
    print(f"engine fit / numpy reference: {ref_ms / fit_ms:.1f}x faster", flush=True)
    print(load_line(), flush=True)
    if args.json:
        import json

        Path(args.json).write_text(
            json.dumps({"letters": n, "threads": th, "ms_a_letter": dict(rows), "writing": choices}, indent=1)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
