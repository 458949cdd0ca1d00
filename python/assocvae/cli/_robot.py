"""``--robot baxter|panda``: the arm a command works with (shared by the sub-commands)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..robot import Arm

__all__ = ["add_robot_argument", "arm_from_args"]


def add_robot_argument(p: argparse.ArgumentParser, what: str = "the arm that writes") -> None:
    """Add ``--robot`` (choices :data:`assocvae.robot.ROBOTS`, default ``baxter``)."""
    from ..robot import DEFAULT_ROBOT, ROBOTS

    p.add_argument(
        "--robot",
        choices=ROBOTS,
        default=DEFAULT_ROBOT,
        help=f"{what}: baxter (the paper's right arm, default) or panda (the Franka Panda of "
        "example-robot-data: pip install 'assocvae[panda]')",
    )


def arm_from_args(args: argparse.Namespace) -> Arm:
    """The :class:`~assocvae.robot.Arm` that ``--robot`` names."""
    from ..robot import arm_for

    return arm_for(args.robot)
