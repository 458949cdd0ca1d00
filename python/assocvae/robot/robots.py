"""The arms the pipeline knows by name, and the record a file keeps of the arm it was made for.

``--robot baxter|panda`` on the command line and ``robot=`` in the Python API
(:class:`assocvae.pipeline.RunConfig`) name one of :data:`ROBOTS`;
:func:`arm_for` builds it. Every trained model (``vae.npz``, the GMM and
trivial baselines) and every motion-pairs file records its arm as
:func:`arm_record` (``{"name", "fingerprint", "plane"}``, the fingerprint
being :meth:`Arm.fingerprint`); :func:`check_arm` refuses another arm with
:class:`ArmMismatchError` naming both. A file written before arms were
recorded holds Baxter's motions (the only arm there was): :func:`recorded_arm`
reads it as Baxter's.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

from .arm import Arm

__all__ = [
    "ROBOTS",
    "DEFAULT_ROBOT",
    "ArmMismatchError",
    "arm_for",
    "arm_record",
    "recorded_arm",
    "check_arm",
    "legacy_record",
    "robot_name_of",
]

#: The arms known by name: ``baxter`` (the paper's right arm with the 39 mm pen) and
#: ``panda`` (the Franka Panda of example-robot-data, the optional extra ``panda``).
ROBOTS = ("baxter", "panda")
#: What ``--robot`` and ``RunConfig.robot`` default to.
DEFAULT_ROBOT = "baxter"

# What older files call the Baxter arm (pipeline.save_skill wrote "arm": "baxter_right").
_ALIASES = {"baxter_right": "baxter"}


class ArmMismatchError(ValueError):
    """A model or motion file made for one arm is used with another."""

    def __init__(self, message: str, recorded: Mapping[str, Any], used: Mapping[str, Any]) -> None:
        super().__init__(message)
        self.recorded = dict(recorded)
        self.used = dict(used)


def _check_name(name: object) -> str:
    if not isinstance(name, str):
        raise TypeError(f"robot: expected one of {', '.join(ROBOTS)} (str), got {type(name).__name__}")
    name = _ALIASES.get(name, name)
    if name not in ROBOTS:
        raise ValueError(f"robot: unknown arm {name!r}; known: {', '.join(ROBOTS)}")
    return name


@functools.lru_cache(maxsize=len(ROBOTS))
def _cached(name: str) -> Arm:
    return Arm.baxter_right() if name == "baxter" else Arm.panda()


def arm_for(name: str) -> Arm:
    """The arm called ``name`` (one of :data:`ROBOTS`; one shared instance per name)."""
    return _cached(_check_name(name))


def arm_record(arm: Arm) -> dict[str, Any]:
    """What a file records of ``arm``: its name, :meth:`Arm.fingerprint` and writing plane."""
    if not isinstance(arm, Arm):
        raise TypeError(f"arm: expected an assocvae.robot.Arm, got {type(arm).__name__}")
    return {"name": arm.name, "fingerprint": arm.fingerprint(), "plane": arm.writing_plane.to_dict()}


@functools.lru_cache(maxsize=1)
def legacy_record() -> dict[str, Any]:
    """The record of a file written before arms were recorded: Baxter's right arm."""
    return arm_record(Arm.baxter_right())


def recorded_arm(meta: Mapping[str, Any] | None) -> dict[str, Any]:
    """The arm record in a file's metadata ``meta`` (its ``"robot"`` entry).

    Without one (files from before arms were recorded, or a plain
    ``"arm": "baxter_right"``) the arm is Baxter's: :func:`legacy_record`; a
    motion-pairs file of that time whose settings name another arm's
    fingerprint gives that fingerprint under the name ``"unnamed arm"``, and
    one that describes the arm by its URDF and joint names (the files of
    before fingerprints) is Baxter's when the joints are Baxter's (refused
    otherwise).
    """
    rec = (meta or {}).get("robot")
    if rec is None:
        old = (meta or {}).get("arm")
        if isinstance(old, Mapping) and isinstance(old.get("model"), str):
            # a motion-pairs file's settings: the arm's fingerprint without a name
            base = legacy_record()
            if old["model"] == base["fingerprint"]:
                return dict(base)
            return {"name": "unnamed arm", "fingerprint": old["model"]}
        if isinstance(old, Mapping) and isinstance(old.get("joints"), (list, tuple)):
            # a motion-pairs file's description of the arm before fingerprints: its URDF and joints
            base = legacy_record()
            if list(old["joints"]) == list(Arm.baxter_right().joint_names) and not any(old.get("tip") or ()):
                return dict(base)
            raise ValueError(
                f"arm record: an arm of joints {list(old['joints'])} from {old.get('source')!r}, "
                "written before arms were recorded by name; only Baxter's right arm can be recognised"
            )
        if old is not None and not isinstance(old, str):
            raise ValueError(f"arm record: expected a name, got {old!r}")
        if isinstance(old, str) and _ALIASES.get(old, old) != "baxter":
            raise ValueError(f"arm record: unknown arm {old!r}; known: {', '.join(ROBOTS)}")
        return dict(legacy_record())
    if (
        not isinstance(rec, Mapping)
        or not isinstance(rec.get("name"), str)
        or not isinstance(rec.get("fingerprint"), str)
    ):
        raise ValueError(f"arm record: expected a mapping with 'name' and 'fingerprint', got {rec!r}")
    return dict(rec)


def _describe(rec: Mapping[str, Any]) -> str:
    return f"{rec.get('name')!r} (fingerprint {rec.get('fingerprint')})"


def check_arm(recorded: Mapping[str, Any], arm: Arm, what: str) -> None:
    """Refuse ``arm`` when it is not the arm of the record: :class:`ArmMismatchError` naming both.

    ``what`` names the file or object in the message. The name and the
    fingerprint must both agree (and the writing plane where both record one).
    """
    used = arm_record(arm)
    same = recorded.get("name") == used["name"] and recorded.get("fingerprint") == used["fingerprint"]
    if same and recorded.get("plane") is not None and recorded.get("plane") != used["plane"]:
        same = False
        detail = "; the arms agree, their writing planes differ"
    else:
        detail = ""
    if not same:
        raise ArmMismatchError(
            f"{what} was made for the arm {_describe(recorded)}, not for the arm {_describe(used)}{detail}: "
            f"use it with the arm it was made for (--robot {recorded.get('name')}) or retrain for this one",
            recorded,
            used,
        )


def robot_name_of(meta: Mapping[str, Any] | None) -> str:
    """The known robot name a file's metadata records (Baxter for files without a record)."""
    return _check_name(recorded_arm(meta)["name"])
