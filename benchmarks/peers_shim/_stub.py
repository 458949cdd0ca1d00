"""IMPORT SHIM for benchmarks/peers_multivae.py only -- not part of the assocvae package.

MultiVae 1.0.3 imports torchvision (data sets, transforms, ``make_grid``) and nltk when it is
imported, although the vector modalities of the benchmark use neither, and the torchvision the
package index serves does not load against torch 2.13 CPU. These stand-in modules satisfy the
imports. Calling a stand-in name (``ToTensor()`` in a default argument, evaluated when MultiVae's
MNIST data-set classes are defined) gives an inert placeholder; using that placeholder (calling it,
reading an attribute) raises, so no result of the benchmark can depend on the stand-ins.
"""

from __future__ import annotations

import sys
import types


class _Unavailable:
    """A name of a stand-in module: importable, not usable."""

    def __init__(self, name: str, made: bool = False):
        self._name = name
        self._made = made

    def _refuse(self):
        raise RuntimeError(f"{self._name}: not available (benchmarks/peers_shim stands in for it)")

    def __call__(self, *args, **kwargs):
        if self._made:
            self._refuse()
        return _Unavailable(f"{self._name}()", made=True)

    def __getattr__(self, attr):
        if attr.startswith("_"):
            raise AttributeError(attr)
        if self._made:
            self._refuse()
        return _Unavailable(f"{self._name}.{attr}")

    def __mro_entries__(self, bases):  # `class X(torchvision.datasets.MNIST)` still defines a class
        return (object,)


def stub_module(name: str) -> types.ModuleType:
    """A module ``name`` whose every attribute is an unusable placeholder (registered in sys.modules)."""
    mod = types.ModuleType(name)
    mod.__path__ = []  # a package: submodules import
    mod.__shim__ = True

    def __getattr__(attr):
        if attr.startswith("__"):
            raise AttributeError(attr)
        return _Unavailable(f"{name}.{attr}")

    mod.__getattr__ = __getattr__
    sys.modules[name] = mod
    return mod
