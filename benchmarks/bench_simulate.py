"""Speed and quality of executing letter motions on the MuJoCo arm (``assocvae.sim``, issue 17).

For every motion of a pairs file (the iLQR motions of ``assocvae motions
generate`` or a report's ``pairs.npz``; ``--rows`` limits them), on the arm the
file was made for (Baxter or, from ``--robot panda``, the Panda), and with
``--model`` also for the motions a trained model derives from the same images:

* the simulation speed (simulated seconds per wall second, one letter at a
  time, settling included; the wall and the process CPU time are both given,
  as the machine is shared);
* the joint and pen-tip tracking errors against the plan, the peak commanded
  torques against the URDF effort limits (and how often the motors clamp);
* the ink image (training renderer) against the input image (IoU), against the
  plan's own render, and the letter classifier's verdict on the ink (trained on
  the pairs file's images of the other writers).

Usage::

    PYTHONPATH=python python benchmarks/bench_simulate.py --pairs report/pairs.npz \
        [--model report/models/vae.npz] [--rows 0:40] [--test-split] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import machine  # benchmarks/machine.py: processor, load, ISA path, BLAS peaks
import numpy as np
from assocvae.motions_gen import MotionPairs
from assocvae.reader import LetterReader
from assocvae.robot import arm_for
from assocvae.sim import WritingSimulator, score_execution


def _rows(spec: str | None, n: int) -> np.ndarray:
    if not spec:
        return np.arange(n)
    a, _, b = spec.partition(":")
    return np.arange(int(a or 0), min(n, int(b)) if b else n)


def _run(sim: WritingSimulator, q: np.ndarray, images: np.ndarray, labels: np.ndarray, clfs: dict) -> dict[str, Any]:
    per: list[dict] = []
    cpu = wall = simulated = 0.0
    for i in range(len(q)):
        c0, w0 = time.process_time(), time.perf_counter()
        ex = sim.execute(q[i])
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
        simulated += ex.simulated_seconds
        _, _, s = score_execution(ex, images[i], label=str(labels[i]), classifier=clfs.get(i))
        per.append(s)

    def col(key: str) -> np.ndarray:
        return np.array([p[key] for p in per if key in p], dtype=float)

    peak = np.array([p["peak_torque_over_limit"] for p in per])
    return {
        "letters": len(per),
        "real_time_factor_wall": simulated / wall,
        "real_time_factor_cpu": simulated / cpu,
        "pen_error_mean_mm": float(col("pen_error_mean_mm").mean()),
        "pen_error_mean_mm_worst_letter": float(col("pen_error_mean_mm").max()),
        "pen_error_max_mm": float(col("pen_error_max_mm").max()),
        "pen_error_plane_mean_mm": float(col("pen_error_plane_mean_mm").mean()),
        "joint_error_max_rad": float(np.max([max(p["joint_error_max_rad"]) for p in per])),
        "ink_iou_input_mean": float(col("ink_iou_input").mean()),
        "plan_iou_input_mean": float(col("plan_iou_input").mean()),
        "ink_iou_plan_mean": float(col("ink_iou_plan").mean()),
        "ink_shape_error_mm_mean": float(np.nanmean(col("ink_shape_error_mm"))),
        "contact_fraction_mean": float(col("contact_fraction").mean()),
        "coherence": float(col("coherent").mean()) if len(col("coherent")) else None,
        "peak_torque_over_limit_per_joint_max": peak.max(axis=0).round(3).tolist(),
        "letters_over_a_limit": int((peak.max(axis=1) > 1).sum()),
        "clamped_steps_mean": float(col("clamped_steps").mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", required=True)
    ap.add_argument("--model")
    ap.add_argument("--rows", help="a range of rows, e.g. 0:40 (default: all)")
    ap.add_argument(
        "--test-split", action="store_true", help="only the writer-independent test split (80/10/10, seed 0)"
    )
    ap.add_argument("--json", help="write the results here")
    ap.add_argument(
        "--ink-match",
        type=int,
        default=0,
        metavar="N",
        help="derive the model's motions with N iterations of ink matching (default 0: eq. 6)",
    )
    args = ap.parse_args()
    P = MotionPairs.load(args.pairs)
    rows = _rows(args.rows, len(P))
    if args.test_split:
        from assocvae.data import writer_split_indices

        rows = np.intersect1d(rows, writer_split_indices(P.writers, (0.8, 0.1, 0.1), seed=0)[2])
    by_writer: dict[str, Any] = {}
    for w in np.unique(P.writers[rows]):  # a classifier of the other writers' images for each writer's letters
        keep = P.writers != w
        if len(np.unique(P.labels[keep])) > 1:
            by_writer[str(w)] = LetterReader(seed=0).fit(P.images[keep], P.labels[keep])
    clfs = {k: by_writer[str(P.writers[i])] for k, i in enumerate(rows) if str(P.writers[i]) in by_writer}
    arm = arm_for(str(P.robot["name"]))  # the arm the pairs were made for (Baxter for files without a record)
    P.check_arm(arm, args.pairs)
    sim = WritingSimulator(arm)
    out: dict[str, Any] = {
        "pairs": args.pairs,
        "robot": P.robot,
        "rows": [int(rows[0]), int(rows[-1])],
        "machine": machine.collect((1,)),
        "spec": dataclasses.asdict(sim.spec),
        "controller": sim.controller.__dict__,
    }
    out["ilqr"] = _run(sim, P.q[rows], P.images[rows], P.labels[rows], clfs)
    if args.model:
        from assocvae.pipeline import image_to_motion

        motion = image_to_motion(P.images[rows], args.model, arm=arm, ink_match=args.ink_match)
        out["model_ink_match_iterations"] = args.ink_match
        out["model"] = _run(sim, motion.q, P.images[rows], P.labels[rows], clfs)
    text = json.dumps(out, indent=1, default=str)
    print(text)
    if args.json:
        from assocvae._io import atomic_write

        def write(f: Any) -> None:
            f.write(text.encode())

        atomic_write(args.json, write)


if __name__ == "__main__":
    main()
