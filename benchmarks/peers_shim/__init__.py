"""IMPORT SHIM for benchmarks/peers_multivae.py only (see _stub.py): install() puts stand-ins for
torchvision and nltk into sys.modules when the real ones do not import."""

from __future__ import annotations

import importlib

from ._stub import stub_module

SHIMMED = ("torchvision", "nltk")
SUBMODULES = {
    "torchvision": ("datasets", "datasets.utils", "transforms", "utils", "models", "io"),
    "nltk": ("tokenize",),
}


def install() -> list[str]:
    """Stand-ins for those of torchvision and nltk that do not import; returns the names shimmed."""
    done = []
    for top in SHIMMED:
        try:
            importlib.import_module(top)
            continue
        except Exception:  # absent, or (torchvision) built against another torch
            pass
        parent = stub_module(top)
        for sub in SUBMODULES[top]:
            mod = stub_module(f"{top}.{sub}")
            head, _, leaf = f"{top}.{sub}".rpartition(".")
            setattr(importlib.import_module(head) if head != top else parent, leaf, mod)
        done.append(top)
    return done
