#!/usr/bin/env bash
# A virtual environment for benchmarks/peers_multivae.py (torch + MultiVae), apart from .venv:
#   scripts/setup_peers.sh [VENV]        (default: .venv-peers)
# Installs the package's own dependencies and the `peers` extra of pyproject.toml (torch 2.13.0 CPU
# first), then multivae==1.0.3 and pythae==0.1.2 with --no-deps (MultiVae declares torchvision, whose
# served build does not load against torch 2.13; benchmarks/peers_shim stands in for the torchvision
# and nltk names it imports), and checks that the five models import. The package itself is not
# built here: run the benchmark with PYTHONPATH=python after scripts/dev.sh (or `pip install .` into
# the venv). See docs/peers.md.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
venv="${1:-.venv-peers}"
export PIP_DISABLE_PIP_VERSION_CHECK=1
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
py="$venv/bin/python"
mapfile -t reqs < <("$py" - <<'PY'
import tomllib
p = tomllib.load(open("pyproject.toml", "rb"))["project"]
print("\n".join(p["dependencies"] + p["optional-dependencies"]["peers"]))
PY
)
"$py" -m pip install -q torch==2.13.0      # the CPU build first (other versions pull CUDA builds)
"$py" -m pip install -q "${reqs[@]}"
"$py" -m pip install -q --no-deps multivae==1.0.3 pythae==0.1.2
PYTHONPATH=benchmarks "$py" - <<'PY'
import peers_shim
shimmed = peers_shim.install()
import torch
from multivae.models import JMVAE, MMVAE, MVAE, MMVAEPlus, MoPoE  # noqa: F401
print(f"[setup_peers] torch {torch.__version__}, MultiVae models import (shim for: {shimmed or 'none'})")
PY
echo "[setup_peers] run: PYTHONPATH=python $venv/bin/python benchmarks/peers_multivae.py"
