"""``assocvae train``: fit an associative VAE on image/motion pairs.

The model records the arm it is trained for (``--robot``, default baxter) and
the basis settings, so that ``assocvae infer`` and ``simulate`` turn its
motions into joint trajectories of that arm and refuse another. A
motion-pairs file (``assocvae motions generate``) made for another arm than
``--robot`` is refused.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

__all__ = ["register", "run"]

_IMAGE_KEYS = ("images", "x_v", "xv")
_MOTION_KEYS = ("xm", "x_m", "motions")


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..pipeline import RUN_LATENT_DIM

    p = subparsers.add_parser(
        "train",
        help="train an associative VAE on image/motion pairs",
        description="Train an associative VAE on an .npz of pairs: images (N, 784) in [0, 1] under "
        "'images' and motion features (N, 147) under 'xm' (or 'motions'); either may be absent for "
        "a single-modality VAE. A random validation split is held out for the loss report and "
        "early stopping. The model records the arm (--robot) and, from a motion-pairs file, its basis settings.",
    )
    p.add_argument("pairs", help="input .npz with 'images' and/or 'xm'")
    p.add_argument("--out", required=True, help="output model file (.npz)")
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (paper: 1e-4; default 1e-3)")
    p.add_argument(
        "--latent-dim", type=int, default=RUN_LATENT_DIM, help=f"latent size z (default {RUN_LATENT_DIM}; paper 4)"
    )
    p.add_argument("--assoc-weight", type=float, default=8.0, help="lambda (0: no association)")
    p.add_argument("--assoc", choices=("symmetric", "forward"), default="symmetric")
    p.add_argument("--w-v", type=float, default=50.0)
    p.add_argument("--w-m", type=float, default=1.0)
    p.add_argument("--val-fraction", type=float, default=0.1, help="held-out fraction (0: none)")
    p.add_argument("--early-stopping", type=int, default=None, help="patience in epochs")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--history", default=None, help="write the loss history as JSON here")
    p.add_argument(
        "--checkpoint", default=None, help="training checkpoint file (default: <out>.ckpt.npz when checkpointing)"
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=0,
        help="write the checkpoint every N epochs (0: only with --resume, then every epoch)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run saved in the checkpoint, if there is one (same data and settings)",
    )
    p.add_argument("--no-progress", action="store_true")
    from ._robot import add_robot_argument

    add_robot_argument(p, "the arm whose motions these are")
    p.set_defaults(func=run)


def _pick(z: np.lib.npyio.NpzFile, keys: Iterable[str]) -> np.ndarray | None:
    for k in keys:
        if k in z.files:
            return z[k]
    return None


def _bundle_meta(z: np.lib.npyio.NpzFile, name: str) -> dict | None:
    """The metadata of an assocvae bundle (a motion-pairs file ...), None for a plain .npz."""
    if "__header__" not in z.files:
        return None
    try:
        header = json.loads(bytes(z["__header__"]).decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{name}: unreadable header ({exc})") from None
    meta = header.get("meta", {}) if isinstance(header, dict) else None
    if not isinstance(meta, dict):
        raise ValueError(f"{name}: the header's meta is not a mapping")
    return meta


def run(args: argparse.Namespace) -> int:
    import io

    from .._io import atomic_write, check_archive_sizes
    from .._validate import check_float
    from ..pipeline import skill_meta
    from ..robot import check_arm, recorded_arm
    from ..vae import AssociativeVAE
    from ._robot import arm_from_args

    check_float(args.val_fraction, "--val-fraction", min_value=0.0, max_value=0.9)
    arm = arm_from_args(args)
    try:
        data = Path(args.pairs).read_bytes()
        if data[:2] == b"PK":  # .npz: refuse zip bombs before inflating anything
            check_archive_sizes(data, args.pairs)
        z = np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{args.pairs}: cannot read ({exc})") from None
    with z:
        images, motions = _pick(z, _IMAGE_KEYS), _pick(z, _MOTION_KEYS)
        meta = _bundle_meta(z, args.pairs)
    basis = {"kind": "sigmoid", "n_basis": 20, "n_steps": 100}
    if meta is not None and "basis" in meta:  # a motion-pairs file: its arm must be --robot's
        check_arm(recorded_arm(meta), arm, args.pairs)
        basis = dict(meta["basis"])
    if images is None and motions is None:
        raise ValueError(
            f"{args.pairs}: holds neither images ({'/'.join(_IMAGE_KEYS)}) nor motions ({'/'.join(_MOTION_KEYS)})"
        )
    if images is not None and images.ndim == 3:  # (N, 28, 28)
        images = images.reshape(len(images), -1)
    present = images if images is not None else motions
    assert present is not None  # refused above
    n = len(present)
    model = AssociativeVAE(
        image_dim=images.shape[1] if images is not None and images.ndim == 2 else 784,
        motion_dim=motions.shape[1] if motions is not None and motions.ndim == 2 else 147,
        latent_dim=args.latent_dim,
        w_v=args.w_v,
        w_m=args.w_m,
        assoc_weight=args.assoc_weight,
        assoc=args.assoc,
        lr=args.lr,
        threads=args.threads,
        seed=args.seed,
    )
    order = np.random.default_rng(args.seed).permutation(n)
    n_val = int(round(args.val_fraction * n))
    val_idx, tr_idx = order[:n_val], order[n_val:]

    def take(a: np.ndarray | None, idx: np.ndarray) -> np.ndarray | None:
        return None if a is None else a[idx]

    validation = (take(images, val_idx), take(motions, val_idx)) if n_val > 0 else None
    every = args.checkpoint_every or (1 if args.resume else 0)
    if every < 0:
        raise ValueError(f"--checkpoint-every: must be >= 0, got {every}")
    ckpt = (args.checkpoint or f"{args.out}.ckpt.npz") if every else None
    resume_from = ckpt if args.resume and ckpt and Path(ckpt).exists() else None
    if resume_from:
        print(f"resuming from {resume_from}")
    hist = model.fit(
        take(images, tr_idx),
        take(motions, tr_idx),
        validation=validation,
        epochs=args.epochs,
        batch_size=args.batch_size,
        seed=args.seed,
        early_stopping=args.early_stopping,
        progress=not args.no_progress,
        checkpoint=ckpt,
        checkpoint_every=every or 1,
        resume_from=resume_from,
    )
    model.save(args.out, meta=skill_meta(basis, arm))
    last = {k: v[-1] for k, v in hist["train"].items()}
    msg = f"trained {hist['epochs']} epochs on {len(tr_idx)} pairs; final train loss {last['total']:.4g}"
    if hist["validation"] is not None:
        msg += f", validation {hist['validation']['total'][-1]:.4g} (best epoch {hist['best_epoch']})"
    print(msg)
    print(f"model written to {args.out}")
    if args.history:
        atomic_write(args.history, lambda f: f.write(json.dumps(hist, indent=1).encode()))
    return 0
