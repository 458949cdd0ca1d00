"""Inference: from a letter image to the arm motion that writes it.

- :mod:`~assocvae.inference.image`: :func:`image_to_motion`, the package's default inference;
- :mod:`~assocvae.inference.follow`: motions whose pen path follows the ink, from a prior motion;
- :mod:`~assocvae.inference.trace`: the pen-path fit to the ink of a 28x28 image.
"""

from . import follow, trace
from .follow import InkTrace, follow_ink, trace_without_model
from .image import MotionFromImage, image_to_motion

__all__ = ["trace", "follow", "InkTrace", "follow_ink", "trace_without_model", "MotionFromImage", "image_to_motion"]
