"""Handwriting data: UJI and UniPen loaders, preprocessing, rendering, synthesis.

Every source yields :class:`Sample` objects (label, writer, strokes with y
up); :func:`preprocess` turns them into ``(N, 100, 2)`` normalised,
arc-length-resampled strokes and :func:`render` into 28x28 thumbnails;
:class:`HandwritingSet` bundles the (stroke, image) pairs the model learns
from.
"""

from __future__ import annotations

from ._build import build_samples, build_set, timed
from ._lognormal import (
    ANGLE_RANGE,
    D_RANGE,
    SPAN_RANGE,
    augment,
    extract,
    lognormal_velocity,
    perturb,
    stroke_velocity,
    synthesize,
)
from ._render import render
from ._sample import Sample, normalize, preprocess, resample, single_stroke
from ._set import HandwritingSet, Item, writer_split_indices
from ._synthetic import SYNTHETIC_CLASSES, TEMPLATES, generate_synthetic, template_params
from ._uji import UJI_URL, download_uji, load_uji, parse_uji
from ._unipen import UNIPEN_CATEGORIES, load_unipen, parse_unipen

__all__ = [
    "Sample",
    "single_stroke",
    "preprocess",
    "resample",
    "normalize",
    "render",
    "load_uji",
    "parse_uji",
    "download_uji",
    "UJI_URL",
    "load_unipen",
    "parse_unipen",
    "UNIPEN_CATEGORIES",
    "HandwritingSet",
    "build_set",
    "build_samples",
    "timed",
    "Item",
    "writer_split_indices",
    "generate_synthetic",
    "template_params",
    "TEMPLATES",
    "SYNTHETIC_CLASSES",
    "synthesize",
    "extract",
    "perturb",
    "augment",
    "stroke_velocity",
    "lognormal_velocity",
    "D_RANGE",
    "ANGLE_RANGE",
    "SPAN_RANGE",
]
