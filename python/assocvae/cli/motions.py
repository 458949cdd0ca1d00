"""``assocvae motions``: generate the arm motions of a handwriting set.

assocvae motions generate set.npz --out pairs.npz [--robot baxter|panda] [--threads 0] [--chunk-size 256]
assocvae motions info pairs.npz
"""

from __future__ import annotations

import argparse
import functools
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..motions_gen import MotionPairs

__all__ = ["register", "add_ray_arguments"]


def add_ray_arguments(
    p: argparse.ArgumentParser,
    *,
    per_task: bool = True,
    what: str = "solve the letters as Ray tasks",
    note: str = "; same output as without",
) -> None:
    """``--ray [ADDRESS]``, ``--ray-cpus`` and, with ``per_task``, ``--cpus-per-task`` (the optional extra
    ``cluster``); ``what`` and ``note`` open and close the help of ``--ray``."""
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help=f"{what}: alone, a local Ray instance; 'auto' or HOST:PORT joins a running "
        f"cluster (needs the extra: pip install 'assocvae[cluster]'){note}",
    )
    p.add_argument("--ray-cpus", type=int, default=None, help="CPUs of the local Ray instance (default all)")
    if per_task:
        p.add_argument("--cpus-per-task", type=int, default=1, help="CPUs (solver threads) per Ray task (default 1)")


def _generate(args: argparse.Namespace) -> int:
    from .. import ilqr
    from ..motions_gen import generate_motions
    from ._robot import arm_from_args

    cost = ilqr.WritingCost(position_scale=args.position_scale)
    options = ilqr.SolverOptions(max_iterations=args.iterations)
    run: Callable[..., MotionPairs]
    if args.ray is not None:
        from ..cluster import generate_motions_ray

        run = functools.partial(
            generate_motions_ray, ray=args.ray, ray_cpus=args.ray_cpus, cpus_per_task=args.cpus_per_task
        )
    else:
        run = generate_motions
    pairs = run(
        args.dataset,
        arm=arm_from_args(args),
        out=args.out,
        cost=cost,
        options=options,
        basis=args.basis,
        n_basis=args.n_basis,
        chunk_size=args.chunk_size,
        threads=args.threads,
        progress=not args.no_progress,
        resume=not args.restart,
        max_mean_error_mm=args.max_mean_error_mm,
        max_max_error_mm=args.max_max_error_mm,
    )
    print(f"wrote {args.out}: {pairs.summary()}")
    for i, why in list(zip(pairs.failed_index, pairs.failed_reason))[:10]:
        print(f"  failed sample {int(i)}: {why}")
    if len(pairs.failed_index) > 10:
        print(f"  ... and {len(pairs.failed_index) - 10} more failed samples")
    return 0


def _info(args: argparse.Namespace) -> int:
    from ..motions_gen import MotionPairs

    pairs = MotionPairs.load(args.pairs)
    rec = pairs.robot
    print(f"{args.pairs}: {pairs!r}")
    print(f"arm: {rec['name']} (fingerprint {rec['fingerprint']})")
    print(pairs.summary())
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from ._robot import add_robot_argument

    p = subparsers.add_parser("motions", help="generate arm motions (IK + iLQR + basis weights) for letters")
    sub = p.add_subparsers(dest="motions_command", metavar="ACTION")
    g = sub.add_parser("generate", help="handwriting set -> motion pairs (resumable, all cores)")
    g.add_argument("dataset", help="handwriting set file (.npz)")
    g.add_argument("--out", required=True, help="output motion-pairs file (.npz)")
    g.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    g.add_argument("--chunk-size", type=int, default=256, help="samples per saved chunk")
    g.add_argument("--iterations", type=int, default=25, help="iLQR iterations (paper: 25)")
    g.add_argument(
        "--position-scale", type=float, default=1000.0, help="tracking residual units per metre (1000: mm, the default)"
    )
    g.add_argument("--basis", choices=("sigmoid", "gaussian"), default="sigmoid")
    g.add_argument("--n-basis", type=int, default=20)
    g.add_argument(
        "--max-mean-error-mm",
        type=float,
        default=None,
        help="list letters whose mean tracking error exceeds this as failed",
    )
    g.add_argument(
        "--max-max-error-mm",
        type=float,
        default=None,
        help="list letters whose worst tracking error exceeds this as failed",
    )
    add_ray_arguments(g)
    add_robot_argument(g)
    g.add_argument("--restart", action="store_true", help="ignore finished chunks of an earlier run")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.set_defaults(func=_generate)
    i = sub.add_parser("info", help="summarise a motion-pairs file")
    i.add_argument("pairs")
    i.set_defaults(func=_info)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
