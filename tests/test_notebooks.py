"""Every notebook runs top to bottom on small settings (so they cannot rot)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def _execute(path: Path, cwd: Path, env: dict) -> nbformat.NotebookNode:
    nb = nbformat.read(path, as_version=4)
    old = dict(os.environ)
    os.environ.update(env)
    try:
        client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(cwd)}})
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    return nb


def _images(nb) -> int:
    return sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
               if "image/png" in o.get("data", {}))


@pytest.mark.parametrize("name", ["fig4_motion_from_images", "fig6_occluded_images", "latent_space"])
def test_notebook_runs_on_a_quick_report(name, quick_report, tmp_path):
    nb = _execute(NOTEBOOKS / f"{name}.ipynb", tmp_path,
                  {"ASSOCVAE_NOTEBOOK_QUICK": "1", "ASSOCVAE_REPORT": str(quick_report)})
    assert _images(nb) >= 2, "the notebook should draw its figures"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors


def test_fig5_notebook_runs_its_own_seeds(tmp_path):
    nb = _execute(NOTEBOOKS / "fig5_model_comparison.ipynb", tmp_path, {"ASSOCVAE_NOTEBOOK_QUICK": "1"})
    assert _images(nb) >= 2
    text = "".join(o.get("data", {}).get("text/markdown", "") for c in nb.cells for o in c.get("outputs", []))
    assert "| associative VAE |" in text


def test_notebooks_are_committed_without_outputs():
    for path in NOTEBOOKS.glob("*.ipynb"):
        nb = nbformat.read(path, as_version=4)
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), path.name
