"""The API reference documents the whole public surface (the build itself runs in scripts/docs.sh)."""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _documented_modules() -> list[str]:
    return sorted(p.stem for p in (DOCS / "api").glob("*.rst"))


def test_every_package_module_has_an_api_page():
    import assocvae

    public = {m for m in assocvae._SUBMODULES if not m.startswith("_") and m != "cli"}
    assert public <= set(_documented_modules()), public - set(_documented_modules())


@pytest.mark.parametrize("module", _documented_modules())
def test_every_public_name_has_a_docstring(module):
    if module == "app":
        pytest.importorskip("fastapi")
    mod = importlib.import_module(f"assocvae.{module}")
    assert (mod.__doc__ or "").strip(), f"assocvae.{module} has no module docstring"
    missing = []
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj):
            for attr, value in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if (inspect.isfunction(value) or isinstance(value, (property, classmethod, staticmethod))) and not (
                    getattr(value, "__doc__", None) or ""
                ).strip():
                    missing.append(f"{name}.{attr}")
    assert not missing, f"assocvae.{module}: no docstring for {missing}"


def test_the_reference_lists_the_notebooks_and_the_design():
    index = (DOCS / "index.rst").read_text()
    for nb in (DOCS.parent / "notebooks").glob("*.ipynb"):
        assert f"notebooks/{nb.stem}" in index
    assert "design" in index and (DOCS / "design.md").is_file()


def test_the_codes_design_references_point_at_sections_that_exist():
    import re

    root = DOCS.parent
    sections = set(re.findall(r"^### §(\d+)", (DOCS / "design.md").read_text(), flags=re.M))
    cited = {}
    for folder in ("python", "cpp", "benchmarks"):
        for path in (root / folder).rglob("*"):
            if path.suffix in (".py", ".cpp", ".hpp") and path.is_file():
                for n in re.findall(r"docs/design\.md §(\d+)", path.read_text(errors="replace")):
                    cited.setdefault(n, path.relative_to(root))
    for n in re.findall(r"docs/design\.md §(\d+)", (root / "README.md").read_text()):
        cited.setdefault(n, "README.md")
    assert cited, "the code cites docs/design.md"
    missing = {n: str(p) for n, p in cited.items() if n not in sections}
    assert not missing, f"docs/design.md has no section for {missing}"
    assert "DESIGN.md" not in (root / "README.md").read_text()
