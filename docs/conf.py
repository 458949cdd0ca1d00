"""Sphinx configuration of the assocvae docs: the user guide, the notebooks, the API reference
(built by scripts/docs.sh; warnings are errors)."""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# The checkout's sources when they hold a built engine (scripts/dev.sh), else the installed package.
SOURCES = HERE.parent / "python"
IN_PLACE = any((SOURCES / "assocvae").glob("_core*.so"))
if IN_PLACE:
    sys.path.insert(0, str(SOURCES))

import assocvae  # noqa: E402

project = "assocvae"
author = "the assocvae developers"
release = version = assocvae.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_nb"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "notebooks/notebook_report*", "notebooks/handdrawn", "**/.ipynb_checkpoints"]
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
# the type hints are strings (from __future__ import annotations): show numpy's aliases by name, not expanded
autodoc_type_aliases = {"ArrayLike": "numpy.typing.ArrayLike", "DTypeLike": "numpy.typing.DTypeLike"}
napoleon_numpy_docstring = True
napoleon_google_docstring = True  # cem.py is written in Google style
html_theme = "furo"
html_title = f"assocvae {release}"
html_static_path = ["_static"]
# "page.md#a-heading" links in the guide (and the README, which links into it)
myst_heading_anchors = 3

# The four notebooks are executed on quick settings (the tests' settings), into a report folder of
# the build, so a reader sees Figures 4-6 without running anything.
nb_execution_mode = "force"
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_in_temp = True
_build_report = Path(os.environ.get("ASSOCVAE_DOCS_WORK", HERE.parent / "build" / "docs-work"))
_build_report.mkdir(parents=True, exist_ok=True)
os.environ.setdefault("ASSOCVAE_NOTEBOOK_QUICK", "1")
os.environ.setdefault("ASSOCVAE_REPORT", str(_build_report / "report"))
os.environ.setdefault("ASSOCVAE_IMAGES", str(_build_report / "handdrawn"))
# the kernels import the same package as this build
if IN_PLACE:
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SOURCES), os.environ.get("PYTHONPATH")]))
