"""assocvae: associative latent encodings for learning from multi-modal demonstrations.

The system of Yin, Melo, Billard and Paiva, "Associate Latent Encodings in
Learning from Demonstrations" (AAAI-17): a latent code per sensor modality (a
28x28 letter image, the 7-joint arm motion that writes it), tied together so
that the motion can be derived from an image, even an incomplete one.

Subpackages are imported on demand: ``assocvae.data``, ``assocvae.robot``,
``assocvae.ilqr``, ``assocvae.motion``, ``assocvae.vae``, ``assocvae.gmm``,
``assocvae.cem``, ``assocvae.inkmatch``, ``assocvae.pipeline``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from . import _core

__version__ = _core.__version__

_SUBMODULES = (
    "data",
    "robot",
    "ilqr",
    "motion",
    "vae",
    "gmm",
    "baselines",
    "cem",
    "inkmatch",
    "pipeline",
    "experiments",
    "pen_paths",
    "plots",
)

__all__ = ["__version__", *_SUBMODULES]


def __getattr__(name: str) -> ModuleType:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'assocvae' has no attribute {name!r}")
