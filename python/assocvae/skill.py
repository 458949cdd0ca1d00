"""A trained skill on disk: the model, the basis that turns its motions into joint
trajectories, and the arm it was trained for (:func:`save_skill`, :func:`load_skill`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from ._io import refuse_malformed

if TYPE_CHECKING:
    from .motion import BasisFeatures
    from .robot import Arm
    from .vae import AssociativeVAE

__all__ = ["load_skill", "save_skill", "skill_meta"]


def _arm_arg(arm: Arm | str | None) -> Arm:
    from .robot import Arm, arm_for

    if arm is None:
        return arm_for("baxter")
    if isinstance(arm, str):
        return arm_for(arm)
    if not isinstance(arm, Arm):
        raise TypeError(f"arm: expected an assocvae.robot.Arm or a robot name, got {type(arm).__name__}")
    return arm


def skill_meta(basis: dict, arm: Arm | str | None = None) -> dict:
    """The metadata :func:`save_skill` stores: the basis settings and the arm's record.

    ``robot`` is :func:`assocvae.robot.arm_record`; ``arm`` is the arm's name
    (``"baxter_right"`` for Baxter, as before arms were recorded, so older
    versions still read Baxter's models and refuse the others).
    """
    from .robot import arm_record

    a = _arm_arg(arm)
    return {"basis": dict(basis), "arm": "baxter_right" if a.name == "baxter" else a.name, "robot": arm_record(a)}


def save_skill(
    model: AssociativeVAE,
    path: str | os.PathLike,
    *,
    basis: dict,
    arm: Arm | str | None = None,
    extra: dict | None = None,
) -> Path:
    """Save a trained model together with what turns its motions into joint trajectories.

    ``arm``: the arm the model was trained for (an :class:`~assocvae.robot.Arm`
    or a name of :data:`assocvae.robot.ROBOTS`; default Baxter's); its record
    (name, fingerprint, writing plane) is saved, and :func:`load_skill` refuses
    another arm.
    """
    model.save(path, meta={**skill_meta(basis, arm), **(extra or {})})
    return Path(path)


def _skill_arm(meta: dict, what: str, arm: Arm | None) -> Arm:
    """The arm a model's ``meta`` records (Baxter's without a record), checked against ``arm`` when given."""
    from .robot import ROBOTS, arm_for, check_arm, recorded_arm

    rec = recorded_arm(meta)
    if arm is None:
        if rec.get("name") not in ROBOTS:
            raise ValueError(f"{what}: made for the arm {rec.get('name')!r}, not one of {', '.join(ROBOTS)}: pass arm=")
        arm = arm_for(str(rec["name"]))
    check_arm(rec, arm, what)
    return arm


@refuse_malformed
def load_skill(path: str | os.PathLike, arm: Arm | str | None = None) -> tuple[AssociativeVAE, BasisFeatures, Arm]:
    """Load a model saved by :func:`save_skill` -> ``(model, features, arm)``.

    The arm is the one the model records (a model saved before arms were
    recorded: Baxter's). With ``arm`` (an :class:`~assocvae.robot.Arm` or a
    robot name), a model made for another arm is refused with
    :class:`assocvae.robot.ArmMismatchError` naming both.
    """
    from .motion import BasisFeatures
    from .vae import AssociativeVAE

    given = None if arm is None else _arm_arg(arm)
    model = AssociativeVAE.load(path)
    meta = dict(getattr(model, "meta", {}) or {})
    basis = meta.get("basis", {"kind": "sigmoid", "n_basis": 20, "n_steps": 100})
    a = _skill_arm(meta, str(path), given)
    n_joints = a.n_joints
    if model.config["motion_dim"] != n_joints * (int(basis["n_basis"]) + 1):
        raise ValueError(
            f"{path}: motion dimension {model.config['motion_dim']} does not fit "
            f"{n_joints} joints x {basis['n_basis']} + 1 basis weights"
        )
    return model, BasisFeatures.from_config(basis), a
