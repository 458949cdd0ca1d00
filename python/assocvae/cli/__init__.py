"""The ``assocvae`` command line.

Every module in this package that defines ``register(subparsers)`` adds its
sub-commands (``assocvae data ...``, ``assocvae motions ...``, ...).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from ..cluster import ClusterError
from ..robot import MissingRobotDataError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="assocvae",
        description="Associative VAE: learn arm motions from handwriting images and derive them back.",
    )
    parser.add_argument("--version", action="version", version=f"assocvae {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "register"):
            mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, TypeError, ClusterError, MissingRobotDataError) as exc:
        print(f"assocvae {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
