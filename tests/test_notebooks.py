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
        client = nbclient.NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}
        )
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    return nb


def _images(nb) -> int:
    return sum(
        1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if "image/png" in o.get("data", {})
    )


def _letter_files(folder: Path) -> list[Path]:
    """Two letter images as a user would save them (dark ink on white, larger than 28 x 28)."""
    import cv2
    import numpy as np
    from assocvae import data

    folder.mkdir()
    t = np.linspace(0, 1, 100)
    strokes = {
        "l": np.stack([0.2 * np.sin(3 * t), 1.4 - 2.8 * t], axis=1),
        "o": np.stack([np.cos(2 * np.pi * t), 1.3 * np.sin(2 * np.pi * t)], axis=1),
    }
    out = []
    for name, s in strokes.items():
        img = data.render(data.resample([s], 100), size=112)[0].reshape(112, 112)
        cv2.imwrite(str(folder / f"{name}.png"), ((1 - img) * 255).astype(np.uint8))
        out.append(folder / f"{name}.png")
    return out


@pytest.mark.parametrize("name", ["fig4_motion_from_images", "fig6_occluded_images", "latent_space"])
def test_notebook_runs_on_a_quick_report(name, quick_report, tmp_path):
    _letter_files(tmp_path / "letters")
    nb = _execute(
        NOTEBOOKS / f"{name}.ipynb",
        tmp_path,
        {
            "ASSOCVAE_NOTEBOOK_QUICK": "1",
            "ASSOCVAE_REPORT": str(quick_report),
            "ASSOCVAE_IMAGES": str(tmp_path / "letters"),
        },
    )
    assert _images(nb) >= 2, "the notebook should draw its figures"
    if name.startswith("fig"):  # the user's own image files are read and drawn
        cell = next(c for c in nb.cells if c.cell_type == "code" and "ASSOCVAE_IMAGES" in c.source)
        assert any("image/png" in o.get("data", {}) for o in cell.outputs), cell.outputs
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"
    ]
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


def test_jupyterlab_serves_the_four_notebooks(tmp_path):
    """What the README's `jupyter lab notebooks/` gives a user: the server starts and lists every notebook."""
    pytest.importorskip("jupyterlab")
    import json
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = "assocvae-test"
    env = dict(
        os.environ,
        JUPYTER_CONFIG_DIR=str(tmp_path / "cfg"),
        JUPYTER_DATA_DIR=str(tmp_path / "data"),
        JUPYTER_RUNTIME_DIR=str(tmp_path / "rt"),
    )
    log = tmp_path / "jupyter.log"
    with open(log, "wb") as sink:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "jupyterlab",
                "--no-browser",
                f"--port={port}",
                "--ServerApp.ip=127.0.0.1",
                f"--IdentityProvider.token={token}",
                "--allow-root",
                f"--ServerApp.root_dir={NOTEBOOKS}",
            ],
            env=env,
            stdout=sink,
            stderr=subprocess.STDOUT,
        )
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.time() + 90
        listing = None
        while time.time() < deadline and listing is None:
            if proc.poll() is not None:
                pytest.fail(f"jupyter lab exited: {log.read_text(errors='replace')[-2000:]}")
            try:
                req = urllib.request.Request(f"{url}/api/contents", headers={"Authorization": f"token {token}"})
                listing = json.loads(urllib.request.urlopen(req, timeout=5).read())
            except OSError:
                time.sleep(0.5)
        assert listing is not None, "jupyter lab did not answer within 90 s"
        names = {c["name"] for c in listing["content"] if c["type"] == "notebook"}
        assert names == {p.name for p in NOTEBOOKS.glob("*.ipynb")} and len(names) == 4
        req = urllib.request.Request(f"{url}/lab", headers={"Authorization": f"token {token}"})
        assert b"JupyterLab" in urllib.request.urlopen(req, timeout=10).read()
        kernels = json.loads(
            urllib.request.urlopen(
                urllib.request.Request(f"{url}/api/kernelspecs", headers={"Authorization": f"token {token}"}),
                timeout=10,
            ).read()
        )
        assert "python3" in kernels["kernelspecs"]
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
