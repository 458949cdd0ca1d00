#!/usr/bin/env bash
# The whole test suite: set-up, C++ unit tests (CTest), then pytest.
# Extra arguments go to pytest (e.g. --runslow, -k name).
# ASSOCVAE_SKIP_SANITIZE=1 skips the sanitizer build of the C++ tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
t0=$SECONDS
bash scripts/setup.sh test
echo "[test] set-up and build: $((SECONDS - t0)) s"
source .venv/bin/activate

echo "[test] style and types (ruff, clang-format, cmake-format, mypy)"
bash scripts/lint.sh

echo "[test] C++ unit tests (at $((SECONDS - t0)) s)"
# built by setup.sh in the wheel's build tree (build/<wheel tag>)
tree="$(python -c 'import sys,sysconfig; v="".join(map(str,sys.version_info[:2])); print(f"build/cp{v}-cp{v}-" + sysconfig.get_platform().replace("-","_").replace(".","_"))')"
ctest --test-dir "$tree" --output-on-failure

if [ "${ASSOCVAE_SKIP_SANITIZE:-0}" != 1 ]; then
  # second build of the engine with ASan+UBSan (~9 CPU-minutes uncached; ccache keeps it), then the C++ tests under it
  echo "[test] C++ unit tests under AddressSanitizer + UndefinedBehaviorSanitizer (at $((SECONDS - t0)) s)"
  bash scripts/sanitize.sh
fi

echo "[test] Python tests (at $((SECONDS - t0)) s)"
python -m pytest --durations=15 "$@"

echo "[test] API reference (Sphinx, warnings are errors; the notebooks executed on quick settings) (at $((SECONDS - t0)) s)"
PYTHON=python bash scripts/docs.sh
echo "[test] all passed in $((SECONDS - t0)) s"
