"""MuJoCo is optional: the package and its command line work without it, and simulate says how to get it."""

from __future__ import annotations

import subprocess
import sys

_BLOCK = "import sys; sys.modules['mujoco'] = None\n"


def test_package_imports_and_simulate_explains_without_mujoco(tmp_path):
    code = _BLOCK + (
        "import assocvae.sim, assocvae.cli\n"
        "from assocvae.sim import available\n"
        "assert not available()\n"
        "from assocvae.cli import main\n"
        f"rc = main(['simulate', '--pairs', 'p.npz', '--index', '0', '--out', {str(tmp_path / 'o')!r}])\n"
        "sys.exit(rc)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert "pip install 'assocvae[sim]'" in p.stderr
    assert not (tmp_path / "o").exists()


def test_simulator_raises_import_error_with_the_hint_without_mujoco():
    code = _BLOCK + (
        "from assocvae.sim import WritingSimulator\n"
        "try:\n"
        "    WritingSimulator()\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "optional extra 'sim'" in p.stdout
