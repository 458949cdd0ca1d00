#!/usr/bin/env bash
# In-place development build: compiles the engine, the C++ tests and the
# module into build/dev and copies _core into python/assocvae, so that
#   PYTHONPATH=python python -m pytest tests/...
# runs against this working tree. PYTHON selects the interpreter whose
# site-packages provide the dependencies (default: .venv/bin/python).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1  # ccache hits for any clone path
PY="${PYTHON:-.venv/bin/python}"
cmake -S . -B build/dev -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DASSOCVAE_INPLACE=ON -DASSOCVAE_TESTS=ON \
      -DPython_EXECUTABLE="$PY" -Dpybind11_DIR="$("$PY" -m pybind11 --cmakedir)" >/dev/null
cmake --build build/dev -j "$(nproc)"
