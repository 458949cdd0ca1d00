"""The data commands."""

from __future__ import annotations

import numpy as np
from assocvae import data
from assocvae.cli import main


def test_prepare_and_show(tmp_path, capsys):
    out = tmp_path / "s.npz"
    assert (
        main(
            [
                "data",
                "prepare",
                "--source",
                "synthetic",
                "--per-class",
                "4",
                "--classes",
                "0a",
                "--seed",
                "5",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    h = data.HandwritingSet.load(out)
    assert h.class_counts() == {"0": 4, "a": 4}
    assert h.meta["settings"]["seed"] == 5
    assert main(["data", "show", str(out), "--out", str(tmp_path / "g.png")]) == 0
    import cv2

    g = cv2.imread(str(tmp_path / "g.png"), cv2.IMREAD_GRAYSCALE)
    assert g is not None and g.shape[0] > 2 * 56 and np.any(g < 128)


def test_prepare_errors(tmp_path, capsys):
    assert main(["data", "prepare", "--source", "uji", "--out", str(tmp_path / "x.npz")]) == 1
    assert "--path" in capsys.readouterr().err
    assert (
        main(["data", "prepare", "--source", "unipen", "--root", str(tmp_path), "--out", str(tmp_path / "x.npz")]) == 1
    )
    assert (
        main(["data", "prepare", "--source", "synthetic", "--augment-per-class", "3", "--out", str(tmp_path / "x.npz")])
        == 1
    )
    assert main(["data", "show", str(tmp_path / "none.npz"), "--out", str(tmp_path / "g.png")]) == 1


def test_prepare_uji_with_augmentation(tmp_path):
    lines = []
    rng = np.random.default_rng(0)
    for w in range(3):
        for label in "12":
            pts = np.cumsum(rng.integers(-20, 21, size=(30, 2)), axis=0) + 500
            lines += [
                f"WORD {label} trn_UJI_W{w:02d}-01",
                "NUMSTROKES 1",
                f"POINTS 30 # {' '.join(map(str, pts.ravel()))}",
            ]
    (tmp_path / "u.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "u.npz"
    assert (
        main(
            [
                "data",
                "prepare",
                "--source",
                "uji",
                "--path",
                str(tmp_path / "u.txt"),
                "--augment-per-class",
                "5",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert data.HandwritingSet.load(out).class_counts() == {"1": 5, "2": 5}


def test_prepare_unipen_real(unipen_root, tmp_path):
    out = tmp_path / "u.npz"
    assert (
        main(
            [
                "data",
                "prepare",
                "--source",
                "unipen",
                "--root",
                str(unipen_root),
                "--categories",
                "1a",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    h = data.HandwritingSet.load(out)
    assert set(h.classes) == set("0123456789") and len(h) > 10_000


def test_example_quickstart(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "data_quickstart.py"
    spec = importlib.util.spec_from_file_location("data_quickstart", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(str(tmp_path)) == 0
    assert (tmp_path / "quickstart.npz").exists() and (tmp_path / "quickstart.png").exists()
