import subprocess
import sys

import assocvae
from assocvae import _core


def test_core_loads_and_reports_threads():
    assert assocvae.__version__ == _core.__version__
    assert _core.hardware_threads() >= 1


def test_cli_help_runs():
    out = subprocess.run([sys.executable, "-m", "assocvae", "--help"], capture_output=True, text=True, check=True)
    assert "usage: assocvae" in out.stdout
