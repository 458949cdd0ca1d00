"""Shared fixtures: the real-data folder and the slow tier.

Slow checks are marked ``@pytest.mark.slow`` and run with ``--runslow`` (or
``ASSOCVAE_SLOW=1``). Tests that need ``../shared/data`` use the
``shared_data`` fixture and skip with a message where it is absent.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("ASSOCVAE_SHARED_DATA", ROOT.parent / "shared" / "data"))


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run slow tests")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow") or os.environ.get("ASSOCVAE_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow or ASSOCVAE_SLOW=1")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data not found at {SHARED_DATA} (set ASSOCVAE_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def unipen_root(shared_data) -> Path:
    root = shared_data / "unipen"
    if not (root / "data").is_dir():
        pytest.skip(f"UniPen copy not found at {root}")
    return root


@pytest.fixture(scope="session")
def baxter_urdf(shared_data) -> Path:
    path = shared_data / "baxter" / "baxter.urdf"
    if not path.is_file():
        pytest.skip(f"Baxter URDF not found at {path}")
    return path


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory) -> Path:
    """The report folder of a real ``assocvae run --quick`` (run once per test session)."""
    out = tmp_path_factory.mktemp("run") / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "assocvae", "run", "--quick", "--out", str(out), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "report:" in proc.stdout
    return out
