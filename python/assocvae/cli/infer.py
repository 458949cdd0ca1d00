"""``assocvae infer IMAGE... --model MODEL --out DIR``: the joint motion that writes a letter image.

Reads photos or scans (PNG, JPEG, ...), thresholds them, crops to the ink and
reduces them to 28x28 like the training images, derives the arm motion with a
trained model (``models/vae.npz`` of an ``assocvae run`` report), and writes
per image the joint trajectory (CSV and ``.npy``), the Cartesian pen path
(CSV) and a plot. ``--occluded-mask`` completes hidden pixels by the
cross-entropy method first. By default the motion is then chosen by ink
matching (``--ink-match N`` iterations, :mod:`assocvae.inkmatch`): the
latent whose written letter, rendered, best matches the image; ``--ink-match
0`` decodes the latent mean as the paper's eq. (6).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

__all__ = ["register", "infer", "add_ink_match_argument", "add_trace_argument"]


def add_ink_match_argument(p: argparse.ArgumentParser) -> None:
    """``--ink-match N``: iterations of ink matching after the image is encoded (0: eq. 6 as the paper)."""
    from ..inkmatch import DEFAULT_ITERATIONS

    p.add_argument(
        "--ink-match",
        type=int,
        default=DEFAULT_ITERATIONS,
        metavar="N",
        help=f"iterations of ink matching: choose the motion whose written letter matches the image "
        f"(default {DEFAULT_ITERATIONS}; 0: decode the latent mean, the paper's eq. 6)",
    )


def add_trace_argument(p: argparse.ArgumentParser) -> None:
    """``--trace N``: iterations of the ink tracing after the model's prediction (0: none), and
    ``--ilqr-iterations N`` for the arm's writing of the traced path."""
    from ..inference.follow import DEFAULT_ITERATIONS

    p.add_argument(
        "--trace",
        type=int,
        default=None,
        metavar="N",
        help=f"iterations of ink tracing: move the predicted pen path onto the image's ink and have the "
        f"arm write it (default {DEFAULT_ITERATIONS}; with --ink-match 0 the default is 0, the paper's eq. 6; "
        f"0: no tracing)",
    )
    p.add_argument(
        "--ilqr-iterations",
        type=int,
        default=None,
        metavar="N",
        help="iLQR iterations when the arm writes the traced path (default 15; the training motions had 25; "
        "fewer is faster at a higher torque effort: the web app uses 5)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("infer", help="derive the arm motion from letter images")
    p.add_argument("images", nargs="+", help="image files (PNG/JPEG photos or scans of one letter each)")
    p.add_argument("--model", required=True, help="a trained model (e.g. report/models/vae.npz)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--occluded-mask",
        help="mask image (white = visible, black = hidden) of the 28x28 "
        "input, or 'q0'..'q3' for a hidden quarter; runs CEM completion first",
    )
    p.add_argument("--ink", choices=("auto", "dark", "light"), default="auto")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    add_ink_match_argument(p)
    add_trace_argument(p)
    p.add_argument("--threads", type=int, default=0)
    from ._robot import add_robot_argument

    add_robot_argument(p, "the arm that writes (the model must have been trained for it)")
    p.set_defaults(func=infer)


def _mask(spec: str, n: int) -> np.ndarray:
    from ..imageio import load_image

    if spec in ("q0", "q1", "q2", "q3"):
        from ..cem import quarter_mask

        m = quarter_mask(int(spec[1])).reshape(-1)
    else:
        import cv2

        img = load_image(spec)
        m = (cv2.resize(img, (28, 28), interpolation=cv2.INTER_AREA) > 0.5).astype(np.float32).reshape(-1)
        if m.sum() == 0:
            raise ValueError(f"{spec}: the mask hides every pixel")
    return np.repeat(m[None], n, axis=0)


def infer(args: argparse.Namespace) -> int:
    from ..imageio import load_letter_images
    from ..pipeline import image_to_motion
    from ._robot import arm_from_args

    arm = arm_from_args(args)
    paths = [Path(p) for p in args.images]
    x = load_letter_images(paths, ink=args.ink)
    masks = _mask(args.occluded_mask, len(x)) if args.occluded_mask else None
    if masks is not None:
        x = x * masks
    res = image_to_motion(
        x,
        args.model,
        arm=arm,
        masks=masks,
        ink_match=args.ink_match,
        trace=args.trace,
        ilqr_iterations=args.ilqr_iterations,
        threads=args.threads,
    )
    if res.traced is not None and (res.traced.fallback > 0).any():
        from ..inference.follow import FALLBACKS

        for p, f in zip(paths, res.traced.fallback):
            if f:
                print(f"{p}: not traced ({FALLBACKS[int(f)]})")
    names = [p.stem for p in paths]
    if len(set(names)) != len(names):
        names = [f"{i:03d}_{n}" for i, n in enumerate(names)]
    written = res.save(args.out, names, plot=not args.no_plot)
    np.save(Path(args.out) / "inputs_28x28.npy", res.images.reshape(-1, 28, 28))
    for name, path in zip(names, res.path):
        span = 1000 * (path.max(axis=0) - path.min(axis=0))
        print(f"{name}: {res.q.shape[1]} steps, pen path spans {span[0]:.1f} x {span[1]:.1f} mm")
    print(f"wrote {len(written) + 1} files to {args.out}")
    return 0
