#!/usr/bin/env bash
# The whole test suite: set-up, C++ unit tests (CTest), then pytest.
# Extra arguments go to pytest (e.g. --runslow, -k name).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh test
source .venv/bin/activate

echo "[test] C++ unit tests"
cmake -S . -B build/cpp-tests -G Ninja -DASSOCVAE_PYTHON=OFF -DASSOCVAE_TESTS=ON \
      -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/cpp-tests -j "$(nproc)"
ctest --test-dir build/cpp-tests --output-on-failure

echo "[test] Python tests"
python -m pytest "$@"
