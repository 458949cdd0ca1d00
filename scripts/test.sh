#!/usr/bin/env bash
# The whole test suite: set-up, C++ unit tests (CTest), then pytest.
# Extra arguments go to pytest (e.g. --runslow, -k name).
# ASSOCVAE_SKIP_SANITIZE=1 skips the sanitizer build of the C++ tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh test
source .venv/bin/activate

echo "[test] style (ruff, clang-format, cmake-format)"
bash scripts/lint.sh

echo "[test] C++ unit tests"
# built by setup.sh in the wheel's build tree (build/<wheel tag>)
tree="$(python -c 'import sys,sysconfig; v="".join(map(str,sys.version_info[:2])); print(f"build/cp{v}-cp{v}-" + sysconfig.get_platform().replace("-","_").replace(".","_"))')"
ctest --test-dir "$tree" --output-on-failure

if [ "${ASSOCVAE_SKIP_SANITIZE:-0}" != 1 ]; then
  # second build of the engine with ASan+UBSan (~9 CPU-minutes), then the C++ tests under it
  echo "[test] C++ unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
  bash scripts/sanitize.sh
fi

echo "[test] Python tests"
python -m pytest "$@"

echo "[test] API reference (Sphinx, warnings are errors; the notebooks executed on quick settings)"
PYTHON=python bash scripts/docs.sh
