"""``assocvae run``: the main job end to end (see :mod:`assocvae.pipeline`).

With no options it runs on the built-in synthetic letters (no download) and
writes the report folder ``./report``; ``--source unipen --root DIR`` and
``--source uji --path FILE`` run the same on real handwriting.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..pipeline import RunConfig

__all__ = ["register", "run_pipeline", "config_from_args"]


def _ints(text: str) -> tuple:
    try:
        return tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..pipeline import RunConfig

    d = RunConfig()
    p = subparsers.add_parser(
        "run",
        help="run the main job end to end (default: built-in synthetic letters)",
        description="Handwriting -> images -> iLQR arm motions -> associative VAE and GMM baselines -> "
        "writer-independent evaluation -> report folder (report.md, figures, models, data).",
    )
    p.add_argument("--out", default="report", help="report folder (default ./report)")
    p.add_argument("--quick", action="store_true", help="small settings: a one-minute smoke run")
    p.add_argument(
        "--preset",
        choices=("paper",),
        help="paper: the paper's experiment on UniPen at full scale (RunConfig.paper(); "
        "--root defaults to ../shared/data/unipen); other options override it",
    )
    p.add_argument("--source", choices=("synthetic", "unipen", "uji"), help=f"default {d.source}")
    p.add_argument("--root", help="UniPen copy (holding data/ and include/) for --source unipen")
    p.add_argument("--path", help="UJI file (ujipenchars2.txt) for --source uji")
    p.add_argument("--categories", default=",".join(d.categories), help="UniPen categories (default 1a,1b,1c)")
    p.add_argument("--classes", help="keep only these labels, e.g. 0123abc")
    p.add_argument("--per-class", type=int, help=f"synthetic samples per class (default {d.per_class})")
    p.add_argument("--max-per-class", type=int, help="cap real samples per class (default: all)")
    p.add_argument("--augment-per-class", type=int, help="balance real data to N per class by augmentation")
    p.add_argument("--epochs", type=int, help=f"VAE epochs (default {d.epochs}; paper 1000)")
    p.add_argument("--early-stopping", type=int, help=f"patience in epochs, 0 = off (default {d.early_stopping})")
    p.add_argument("--latent-dim", type=int, help=f"latent size z (default {d.latent_dim}; paper 4)")
    p.add_argument("--assoc-weight", type=float, help=f"lambda of L_assoc (default {d.assoc_weight:g}, paper)")
    p.add_argument("--w-v", type=float, help=f"image loss weight (default {d.w_v:g})")
    p.add_argument("--w-m", type=float, help=f"motion loss weight (default {d.w_m:g})")
    p.add_argument("--lr", type=float, help=f"Adam learning rate (default {d.lr:g}; paper text 1e-4)")
    p.add_argument("--batch-size", type=int, help=f"minibatch size (default {d.batch_size})")
    p.add_argument("--no-assoc-comparison", action="store_true", help="do not also train lambda = 0")
    p.add_argument("--no-gmm", action="store_true", help="skip the GMM baselines")
    p.add_argument(
        "--gmm-full",
        type=_ints,
        help="BIC candidates, full covariance (default "
        + ",".join(map(str, d.gmm_full_candidates))
        + "; paper best 10)",
    )
    p.add_argument(
        "--gmm-diag",
        type=_ints,
        help="BIC candidates, diagonal (default " + ",".join(map(str, d.gmm_diag_candidates)) + "; paper best 350)",
    )
    p.add_argument("--seeds", type=_ints, help="seeds for error bars, e.g. 0,1,2 (default 0)")
    p.add_argument("--cem-images", type=int, help=f"occluded test images to complete (default {d.cem_images})")
    p.add_argument(
        "--ink-match",
        type=int,
        metavar="N",
        help=f"iterations of ink matching for the row 'associative VAE, ink-matched' "
        f"(default {d.ink_match}; 0: no row)",
    )
    p.add_argument(
        "--trace",
        type=int,
        metavar="N",
        help=f"iterations of ink tracing for the rows 'associative VAE, ink traced (default)' and "
        f"'ink traced, no learning' (default {d.trace}; 0: no rows)",
    )
    p.add_argument("--nn-k", type=int, help=f"neighbours of the nearest-neighbour baseline (default {d.nn_k})")
    p.add_argument(
        "--no-resume",
        action="store_true",
        help="ignore and do not write checkpoints (default: continue a stopped run in --out)",
    )
    p.add_argument("--threads", type=int, default=0, help="0: all cores")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    from .motions import add_ray_arguments

    add_ray_arguments(p, per_task=False)
    from ._robot import add_robot_argument

    add_robot_argument(p)
    p.set_defaults(func=run_pipeline)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The :class:`~assocvae.pipeline.RunConfig` that ``args`` ask for."""
    from ..pipeline import RunConfig

    given = {
        "source": args.source,
        "root": args.root,
        "path": args.path,
        "categories": tuple(c for c in args.categories.split(",") if c),
        "classes": args.classes,
        "per_class": args.per_class,
        "max_per_class": args.max_per_class,
        "augment_per_class": args.augment_per_class,
        "epochs": args.epochs,
        "latent_dim": args.latent_dim,
        "assoc_weight": args.assoc_weight,
        "w_v": args.w_v,
        "w_m": args.w_m,
        "lr": args.lr,
        "batch_size": args.batch_size,
        "gmm_full_candidates": args.gmm_full,
        "gmm_diag_candidates": args.gmm_diag,
        "seeds": args.seeds,
        "cem_images": args.cem_images,
        "ink_match": args.ink_match,
        "trace": args.trace,
        "threads": args.threads,
        "nn_k": args.nn_k,
        "ray": args.ray,
        "ray_cpus": args.ray_cpus,
        "robot": args.robot,
    }
    if args.early_stopping is not None:
        given["early_stopping"] = args.early_stopping or None
    given = {k: v for k, v in given.items() if v is not None}
    given["progress"] = not args.no_progress
    if args.no_assoc_comparison:
        given["compare_without_assoc"] = False
    if args.no_gmm:
        given["gmm"] = False
    if args.no_resume:
        given["resume"] = False
    if args.preset == "paper":
        if args.quick:
            raise ValueError("--quick and --preset paper: choose one")
        return RunConfig.paper(**given)
    return RunConfig.quick(**given) if args.quick else RunConfig(**given)


def run_pipeline(args: argparse.Namespace) -> int:
    """Run every stage in order, writing into ``args.out``; returns 0."""
    from ..pipeline import run_main_job

    t0 = time.perf_counter()
    result = run_main_job(config_from_args(args), Path(args.out))
    print(f"report: {result.report}")
    print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {result.out.resolve()}")
    return 0
