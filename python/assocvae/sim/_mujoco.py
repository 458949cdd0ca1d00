"""Importing MuJoCo, an optional dependency (the extra ``sim``)."""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["require", "available", "INSTALL_HINT"]

INSTALL_HINT = (
    "MuJoCo is not installed: the simulation needs the optional extra 'sim' "
    "(pip install 'assocvae[sim]'; from a checkout: pip install '.[sim]', or just pip install mujoco)"
)


def require() -> ModuleType:
    """The ``mujoco`` module, or ImportError saying how to install it.

    Offscreen rendering uses EGL unless ``MUJOCO_GL`` says otherwise (it is
    read when MuJoCo is first imported).
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from None
    return mujoco


def available() -> bool:
    """Whether MuJoCo can be imported."""
    try:
        require()
    except ImportError:
        return False
    return True
