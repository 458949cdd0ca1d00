"""The committed type stubs of the compiled module are what pybind11-stubgen makes of it now."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "python" / "assocvae"


def test_the_package_is_typed():
    assert (PKG / "py.typed").is_file()
    assert sorted(p.stem for p in (PKG / "_core").glob("*.pyi")) == [
        "__init__",
        "cem",
        "data",
        "gmm",
        "ilqr",
        "motion",
        "robot",
        "vae",
    ]


def _stubs_script():
    """scripts/stubs.py as a module (it is not part of the package)."""
    spec = importlib.util.spec_from_file_location("stubs_script", PKG.parents[1] / "scripts" / "stubs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_core_stubs_are_current(tmp_path):
    """Regenerate with `PYTHONPATH=python python scripts/stubs.py` (from the built tree) when this fails."""
    stubs = _stubs_script()
    if stubs.stubgen() is None:
        pytest.skip("pybind11-stubgen is not installed (the test extra has it)")
    import assocvae._core as core

    # the module this test imports, whichever tree it comes from
    made = stubs.generate(tmp_path, Path(core.__file__).resolve().parents[1])
    assert made
    for path in made:
        committed = PKG / "_core" / path.name
        assert committed.is_file(), f"no committed stub {committed.name}"
        assert _body(committed.read_text()) == _body(path.read_text()), f"{committed.name} is out of date"


def test_condensed_property_pairs():
    """Only an undocumented getter/setter pair becomes an attribute; the rest is left as stubgen wrote it."""
    stubs = _stubs_script()
    pair = (
        "    @property\n    def eta(self) -> float:\n        ...\n"
        "    @eta.setter\n    def eta(self, arg0: typing.SupportsFloat) -> None:\n        ...\n"
    )
    documented = '    @property\n    def kind(self) -> str:\n        """\n        A or B.\n        """\n'
    read_only = "    @property\n    def size(self) -> int:\n        ...\n"
    text = "class O:\n" + pair + documented + read_only
    assert stubs.condense(text) == "class O:\n    eta: float\n" + documented + read_only


def _body(text: str) -> str:
    """The stub without the version line (pyproject's version in a wheel, "dev" in place)."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("__version__"))
