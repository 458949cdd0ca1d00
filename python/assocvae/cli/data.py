"""``assocvae data``: build and inspect handwriting sets.

``assocvae data prepare --source {synthetic,uji,unipen} ... --out set.npz``
builds a :class:`~assocvae.data.HandwritingSet` (single-stroke characters,
resampled to 100 points, rendered to 28x28); ``assocvae data show set.npz
--out grid.png`` draws a grid of its images.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..data import HandwritingSet

__all__ = ["register", "prepare", "show", "save_grid"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``assocvae data prepare`` and ``assocvae data show``."""
    p = subparsers.add_parser("data", help="build and inspect handwriting sets")
    sub = p.add_subparsers(dest="data_command", metavar="ACTION")

    pr = sub.add_parser("prepare", help="build a (stroke, image) set from a source")
    pr.add_argument("--source", choices=("synthetic", "uji", "unipen"), default="synthetic")
    pr.add_argument("--path", help="UJI text file (ujipenchars2.txt) for --source uji")
    pr.add_argument("--root", help="UniPen copy (holding data/ and include/) for --source unipen")
    pr.add_argument("--categories", default="1a,1b,1c", help="UniPen categories, comma separated")
    pr.add_argument("--out", required=True, help="output .npz")
    pr.add_argument(
        "--per-class", type=int, default=1000, help="synthetic samples per class (--source synthetic; default 1000)"
    )
    pr.add_argument(
        "--augment-per-class",
        type=int,
        default=0,
        help="balance real data to N samples per class by sigma-lognormal augmentation",
    )
    pr.add_argument("--classes", help="keep only these labels (a string such as 0123abc)")
    pr.add_argument("--seed", type=int, default=0)
    pr.add_argument("--threads", type=int, default=0, help="0: all cores")
    pr.add_argument("--no-progress", action="store_true", help="no progress bars")
    pr.set_defaults(func=prepare)

    sh = sub.add_parser("show", help="draw a grid of a set's images")
    sh.add_argument("set", help="a .npz written by 'data prepare'")
    sh.add_argument("--out", required=True, help="output .png")
    sh.add_argument("--per-class", type=int, default=8, help="images per class (one row each)")
    sh.add_argument("--max-classes", type=int, default=62)
    sh.set_defaults(func=show)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def save_grid(
    hset: HandwritingSet, out: str | os.PathLike, *, per_class: int = 8, max_classes: int = 62, scale: int = 2
) -> Path:
    """Write a PNG grid: one row per class (label on the left), ``per_class`` images each.

    Ink is drawn black on white; labels outside ASCII are shown as ``?``.
    """
    import cv2

    from .._io import atomic_write

    classes = hset.classes[:max_classes]
    if not classes:
        raise ValueError("the set is empty")
    side = int(round(np.sqrt(hset.images.shape[1])))
    cell = side * scale
    pad = 2
    label_w = 3 * cell // 2
    grid = np.full((len(classes) * (cell + pad) + pad, label_w + per_class * (cell + pad) + pad), 255, np.uint8)
    for r, c in enumerate(classes):
        y = pad + r * (cell + pad)
        idx = np.flatnonzero(hset.labels == c)[:per_class]
        for k, i in enumerate(idx):
            img = (255 * (1.0 - hset.images[i].reshape(side, side))).astype(np.uint8)
            x = label_w + pad + k * (cell + pad)
            grid[y : y + cell, x : x + cell] = cv2.resize(img, (cell, cell), interpolation=cv2.INTER_NEAREST)
        text = c if c.isascii() else "?"
        cv2.putText(
            grid, text, (4, y + int(cell * 0.75)), cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale / 2 + 0.2, 0, 1, cv2.LINE_AA
        )
    ok, buf = cv2.imencode(".png", grid)
    if not ok:
        raise ValueError("could not encode the PNG grid")
    return atomic_write(out, lambda f: f.write(buf.tobytes()))


def _categories(text: str) -> tuple:
    return tuple(c.strip() for c in text.split(",") if c.strip())


def prepare(args: argparse.Namespace) -> int:
    """``assocvae data prepare``: build a set and save it to ``--out``."""
    from ..data import build_set

    try:
        hset = build_set(
            args.source,
            path=args.path,
            root=args.root,
            categories=_categories(args.categories),
            per_class=args.per_class,
            augment_per_class=args.augment_per_class,
            classes=tuple(args.classes) if args.classes else None,
            seed=args.seed,
            threads=args.threads,
            progress=not args.no_progress,
        )
    except ConnectionError as exc:
        print(f"assocvae data prepare: error: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:  # build_set names its argument; say the option instead
        name, sep, rest = str(exc).partition(": ")
        if sep and name.isidentifier():
            raise ValueError(f"--{name.replace('_', '-')}: {rest}") from None
        raise
    path = hset.save(args.out)
    print(f"wrote {path}: {len(hset)} samples, {len(hset.classes)} classes, {len(np.unique(hset.writers))} writers")
    return 0


def show(args: argparse.Namespace) -> int:
    """``assocvae data show``: write a PNG grid of a saved set."""
    from ..data import HandwritingSet

    hset = HandwritingSet.load(args.set)
    path = save_grid(hset, args.out, per_class=args.per_class, max_classes=args.max_classes)
    print(f"wrote {path}")
    return 0
