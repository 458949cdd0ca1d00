"""The engine's settings structs seen from Python.

Every setting is defined once, in a C++ options struct (``ilqr::Options``,
``cem::Options``, ``vae::TrainOptions`` ...), bound with read/write fields;
its defaults and its checks (``validate()``, raising ``ValueError`` naming
the setting) live there. The Python layer takes its defaults from a default
instance of the bound class and only coerces what it is given to the field's
type before handing it to the engine, so that a wrong type is refused with a
message naming the setting.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import numpy as np

from ._validate import as_array, check_float, check_int

__all__ = ["coerce", "engine_of", "engine_settings", "freeze"]

_T = TypeVar("_T")


def coerce(default: Any, value: Any, name: str) -> Any:
    """``value`` as the Python type of the engine field whose default is ``default``.

    Integers refuse bools and floats, reals refuse bools, strings and NaN/Inf,
    strings refuse anything else, lists are coerced element-wise (a list of
    reals from any 1-D numeric array of the default's length). Ranges are the
    engine's business (``validate()``).
    """
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{name}: expected a bool, got {type(value).__name__}")
        return bool(value)
    if isinstance(default, int):
        return check_int(value, name)
    if isinstance(default, float):
        return check_float(value, name)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise TypeError(f"{name}: expected a string, got {type(value).__name__}")
        return value
    if isinstance(default, list) and default and isinstance(default[0], float):
        return [float(v) for v in as_array(value, name, shape=(len(default),))]
    if isinstance(default, list):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise TypeError(f"{name}: expected a sequence of integers, got {type(value).__name__}")
        return [check_int(v, f"{name}[{i}]") for i, v in enumerate(value)]
    return value


def engine_settings(cls: type[_T], **values: Any) -> _T:
    """An instance of the bound settings class ``cls`` with ``values`` coerced and set, validated."""
    defaults = cls()
    return cls(**{k: coerce(getattr(defaults, k), v, k) for k, v in values.items()})


def freeze(obj: Any, cls: type) -> None:
    """``__post_init__`` of a frozen dataclass mirroring the bound class ``cls``.

    Coerces every field in place (lists are kept as tuples) and validates the
    values by building the engine's struct from them (the dataclass itself
    stays a plain, picklable value; :func:`engine_of` builds the struct).
    """
    defaults = cls()
    for f in dataclasses.fields(obj):
        v = coerce(getattr(defaults, f.name), getattr(obj, f.name), f.name)
        object.__setattr__(obj, f.name, tuple(v) if isinstance(v, list) else v)
    engine_of(obj, cls)


def engine_of(obj: Any, cls: type[_T]) -> _T:
    """The engine's struct ``cls`` holding the fields of the dataclass ``obj`` (validated)."""
    return cls(
        **{
            f.name: (list(v) if isinstance(v, tuple) else v)
            for f in dataclasses.fields(obj)
            for v in (getattr(obj, f.name),)
        }
    )
