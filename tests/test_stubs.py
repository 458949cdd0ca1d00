"""The committed type stubs of the compiled module are what pybind11-stubgen makes of it now."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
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


def test_core_stubs_are_current(tmp_path):
    """Regenerate with `pybind11-stubgen assocvae._core -o python` (from the built tree) when this fails."""
    beside = Path(sys.executable).parent / "pybind11-stubgen"
    exe = str(beside) if beside.exists() else shutil.which("pybind11-stubgen")
    if exe is None:
        pytest.skip("pybind11-stubgen is not installed (the test extra has it)")
    import assocvae._core as core

    # the module this test imports, whichever tree it comes from
    root = Path(core.__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [exe, "assocvae._core", "-o", str(tmp_path)], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ERROR" not in proc.stderr, proc.stderr[-2000:]
    for made in sorted((tmp_path / "assocvae" / "_core").glob("*.pyi")):
        committed = PKG / "_core" / made.name
        assert committed.is_file(), f"no committed stub {committed.name}"
        assert _body(committed.read_text()) == _body(made.read_text()), f"{committed.name} is out of date"


def _body(text: str) -> str:
    """The stub without the version line (pyproject's version in a wheel, "dev" in place)."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("__version__"))
