"""The browser demonstration: draw a letter, watch the arm write it (``assocvae serve``).

The paper's Figure 4 letters are "drawn by hand on a canvas or a user interface
... fed to the model to obtain the writing motion in real-time". This package
serves that loop as a local web app:

* :mod:`assocvae.app.service` -- :class:`MotionService`: uploaded PNG/JPEG
  bytes -> the 28x28 input (the preprocessing of ``assocvae infer``) -> the
  joint motion, pen path and every link of the arm; and the same after CEM
  completion of a masked part of the input. numpy only.
* :mod:`assocvae.app.server` -- :func:`create_app`: the FastAPI app (the page,
  the JSON API, limits, one log line per request). Needs the ``app`` extra:
  ``pip install 'assocvae[app]'``.
* ``static/`` -- the page (HTML, a script and a style sheet, no third-party code).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from .service import (
    CEM_LIMITS,
    MAX_IMAGE_SIDE,
    EmptyDrawingError,
    MotionService,
    image_from_upload,
    parse_mask,
)

if TYPE_CHECKING:
    from fastapi import FastAPI

__all__ = [
    "MotionService",
    "EmptyDrawingError",
    "image_from_upload",
    "parse_mask",
    "create_app",
    "MAX_IMAGE_SIDE",
    "CEM_LIMITS",
]


def create_app(service: MotionService | str | Path, **kw: Any) -> FastAPI:
    """The FastAPI app (see :func:`assocvae.app.server.create_app`); needs ``pip install 'assocvae[app]'``."""
    from .server import create_app as _create

    return _create(service, **kw)
