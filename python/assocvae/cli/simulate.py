"""``assocvae simulate``: the arm writes the letter in MuJoCo and the ink is read back.

    assocvae simulate IMAGE... --model report/models/vae.npz --out sim/
    assocvae simulate --pairs report/pairs.npz --index 0 5 --out sim/

The motion (derived from each image by the model, or the iLQR motion of a
pairs file) is executed at 1 kHz with inverse-dynamics feed-forward torques
and joint PD feedback (``assocvae.sim``); the pen inks where it touches the
table. Per letter it writes the ink image, a planned-vs-executed plot, a GIF
of the arm writing and the simulated arrays; ``summary.json`` holds the
tracking errors, torques against the URDF limits and the ink's scores. Needs
the optional extra ``sim`` (MuJoCo).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .infer import add_ink_match_argument, add_trace_argument

__all__ = ["register", "simulate"]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="execute letter motions on the arm in MuJoCo and read the ink back (needs the 'sim' extra)",
        description=__doc__.split("\n\n")[2] if __doc__ else None,
    )
    p.add_argument("images", nargs="*", help="letter images (PNG/JPEG), with --model")
    p.add_argument("--model", help="a trained model (e.g. report/models/vae.npz): derive the motion from the images")
    p.add_argument(
        "--pairs", help="a motion-pairs file (assocvae motions generate, report/pairs.npz): its iLQR motions"
    )
    p.add_argument("--index", type=int, nargs="+", help="rows of --pairs to execute")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--labels", help="true letters of the images (one character each, or comma separated), for coherence"
    )
    p.add_argument(
        "--classifier-data",
        help="pairs file whose images train the letter reader (default: the pairs file itself with --pairs, "
        "other writers only; with --model the report's pairs.npz beside models/ when there is one)",
    )
    p.add_argument("--frequency", type=float, default=20.0, help="PD natural frequency in Hz (default 20)")
    p.add_argument("--press-depth-mm", type=float, default=0.1, help="how far the plan presses into the paper")
    p.add_argument("--settle", type=float, default=0.2, help="seconds holding the first sample before the motion")
    p.add_argument("--friction", type=float, default=0.1, help="pen-paper sliding friction coefficient")
    p.add_argument("--no-video", action="store_true", help="skip the GIF")
    p.add_argument("--ink", choices=("auto", "dark", "light"), default="auto", help="ink of the image files")
    add_ink_match_argument(p)
    add_trace_argument(p)
    p.add_argument("--threads", type=int, default=0)
    from ._robot import add_robot_argument

    add_robot_argument(p, "the arm that writes (the model or pairs file must have been made for it)")
    p.set_defaults(func=simulate)


def _labels(spec: str | None, n: int) -> list:
    if spec is None:
        return [None] * n
    parts = spec.split(",") if "," in spec else list(spec)
    if len(parts) != n:
        raise ValueError(f"--labels: {len(parts)} labels for {n} images")
    return parts


def _classifier(path: Path, exclude_writers: np.ndarray | None = None) -> Any:
    from ..motions_gen import MotionPairs
    from ..reader import LetterReader

    if not path.is_file():
        raise FileNotFoundError(f"--classifier-data: file not found: {path}")
    P = MotionPairs.load(path)
    keep = np.ones(len(P), dtype=bool)
    if exclude_writers is not None:
        keep &= ~np.isin(P.writers, exclude_writers)
    if keep.sum() < 2 or len(np.unique(P.labels[keep])) < 2:
        return None
    return LetterReader(seed=0).fit(P.images[keep], P.labels[keep])


def simulate(args: argparse.Namespace) -> int:
    from ..sim import _mujoco

    if (args.model is None) == (args.pairs is None):
        raise ValueError("give either IMAGE... --model PATH or --pairs FILE --index N (not both, not neither)")
    try:
        _mujoco.require()
    except ImportError as exc:
        print(f"assocvae simulate: {exc}", file=sys.stderr)
        return 1
    from ..sim import Controller, SceneSpec, WritingSimulator, simulate_letters
    from ._robot import arm_from_args

    arm = arm_from_args(args)
    spec = SceneSpec.for_arm(arm, press_depth=args.press_depth_mm * 1e-3, friction=args.friction)
    if not 0 <= spec.press_depth < spec.tip_radius:
        raise ValueError(
            f"--press-depth-mm: expected a value in [0, {1000 * spec.tip_radius:g}), got {args.press_depth_mm}"
        )
    if not 0 <= spec.friction <= 5:
        raise ValueError(f"--friction: expected a coefficient in [0, 5], got {args.friction}")
    controller = Controller(frequency=args.frequency, settle=args.settle)
    classifier = None
    if args.pairs is not None:
        from ..motions_gen import MotionPairs

        if args.images:
            raise ValueError("--pairs takes no image files (the images are in the pairs file)")
        if not args.index:
            raise ValueError("--pairs needs --index N [N ...]: which motions to execute")
        path = Path(args.pairs)
        if not path.is_file():
            raise FileNotFoundError(f"--pairs: file not found: {path}")
        P = MotionPairs.load(path)
        bad = [i for i in args.index if not 0 <= i < len(P)]
        if bad:
            raise ValueError(f"--index: {bad} out of range: {path} holds {len(P)} motions (0..{len(P) - 1})")
        P.check_arm(arm, str(path))
        idx = np.asarray(args.index)
        q, images = P.q[idx], P.images[idx]
        labels = [str(v) for v in P.labels[idx]] if args.labels is None else _labels(args.labels, len(idx))
        names = [f"pair{i:05d}_{P.labels[i]}" for i in idx]
        dt = float((P.meta.get("cost") or {}).get("dt", 0.01))
        cpath = Path(args.classifier_data) if args.classifier_data else path
        classifier = _classifier(cpath, exclude_writers=P.writers[idx] if cpath == path else None)
    else:
        from ..imageio import load_letter_images
        from ..pipeline import image_to_motion

        if not args.images:
            raise ValueError("--model needs image files: assocvae simulate IMAGE... --model PATH --out DIR")
        if args.index:
            raise ValueError("--index goes with --pairs")
        paths = [Path(p) for p in args.images]
        for p in paths:
            if not p.is_file():
                raise FileNotFoundError(f"image file not found: {p}")
        if not Path(args.model).is_file():
            raise FileNotFoundError(f"--model: file not found: {args.model}")
        x = load_letter_images(paths, ink=args.ink)
        motion = image_to_motion(
            x,
            args.model,
            arm=arm,
            ink_match=args.ink_match,
            trace=args.trace,
            ilqr_iterations=args.ilqr_iterations,
            threads=args.threads,
        )
        q, images = motion.q, motion.images
        labels = _labels(args.labels, len(paths))
        names = [p.stem for p in paths]
        if len(set(names)) != len(names):
            names = [f"{i:03d}_{n}" for i, n in enumerate(names)]
        dt = 0.01
        if args.classifier_data:
            classifier = _classifier(Path(args.classifier_data))
        else:
            default = Path(args.model).resolve().parent.parent / "pairs.npz"
            classifier = _classifier(default) if default.is_file() else None
    if classifier is None:
        print(
            "[simulate] no letter classifier (no --classifier-data, or too few labelled images): coherence not scored"
        )
    sim = WritingSimulator(arm, spec, controller)
    letters, summary = simulate_letters(
        q,
        args.out,
        names=names,
        input_images=images,
        labels=labels,
        classifier=classifier,
        sim=sim,
        dt=dt,
        video=not args.no_video,
    )
    mean = summary["mean"]
    iou = mean.get("ink_iou_input")
    coh = summary.get("coherence")
    print(
        f"{len(letters)} letters: pen error mean {mean['pen_error_mean_mm']:.3f} mm"
        + (f", ink IoU with the input {iou:.3f}" if iou is not None else "")
        + (f", coherence {100 * coh:.0f} %" if coh is not None else "")
        + f"; video: {summary['video']}; wrote {args.out}/summary.json"
    )
    return 0
