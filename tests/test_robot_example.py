"""The robot example runs and does what it says."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_robot_letter_example(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("robot_letter", ROOT / "examples" / "robot_letter.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--plot", str(tmp_path / "letter.png")])
    assert out["ik_ok"]
    assert out["mean_error_mm"] < 0.5
    assert out["x_m"].shape == (147,)
    assert (tmp_path / "letter.png").stat().st_size > 1000
    assert "round-trip Cartesian error" in capsys.readouterr().out
