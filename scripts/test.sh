#!/usr/bin/env bash
# The whole test suite: set-up, C++ unit tests (CTest), then pytest.
# Extra arguments go to pytest (e.g. --runslow, -k name).
# ASSOCVAE_SKIP_SANITIZE=1 skips the sanitizer build of the C++ tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
t0=$SECONDS
sanitize=1
[ "${ASSOCVAE_SKIP_SANITIZE:-0}" = 1 ] && sanitize=0
# The C++ unit tests are compiled once: under the sanitizers when they run
# (the wheel's build tree then builds the package only), else in the wheel's tree.
ASSOCVAE_WHEEL_CPP_TESTS=$((1 - sanitize)) bash scripts/setup.sh test
echo "[test] set-up and build: $((SECONDS - t0)) s"
source .venv/bin/activate

echo "[test] style and types (ruff, clang-format, cmake-format, mypy)"
bash scripts/lint.sh

if [ "$sanitize" = 0 ]; then
  echo "[test] C++ unit tests (at $((SECONDS - t0)) s)"
  # built by setup.sh in the wheel's build tree (build/<wheel tag>)
  tree="$(python -c 'import sys,sysconfig; v="".join(map(str,sys.version_info[:2])); print(f"build/cp{v}-cp{v}-" + sysconfig.get_platform().replace("-","_").replace(".","_"))')"
  ctest --test-dir "$tree" --output-on-failure
fi

san_pid=""
san_log=build/sanitize.log
if [ "$sanitize" = 1 ]; then
  # A build of the engine and the C++ tests with ASan+UBSan (ccache keeps
  # it), then the tests under it, beside the Python tests and the docs; its
  # output is printed when it ends. (The whole run is bound by CPU time, so
  # this saves only what the Python tests leave idle: 13 s on a fresh clone.)
  # At nice 10: with two compilers at the Python tests' priority, the local Ray
  # instance's workers starved (one 300-letter test took 135-167 s instead of
  # 9 s on 2 cores), so the compilers take the idle time instead.
  echo "[test] C++ unit tests under AddressSanitizer + UndefinedBehaviorSanitizer: built and run beside the Python tests (at $((SECONDS - t0)) s)"
  mkdir -p build
  nice -n 10 bash scripts/sanitize.sh > "$san_log" 2>&1 &
  san_pid=$!
  trap '[ -n "$san_pid" ] && kill "$san_pid" 2>/dev/null || true' EXIT
fi

echo "[test] Python tests (at $((SECONDS - t0)) s)"
python -m pytest --durations=15 "$@"

echo "[test] API reference (Sphinx, warnings are errors; the notebooks executed on quick settings) (at $((SECONDS - t0)) s)"
PYTHON=python bash scripts/docs.sh

if [ -n "$san_pid" ]; then
  echo "[test] waiting for the sanitizer run (at $((SECONDS - t0)) s)"
  if wait "$san_pid"; then
    san_pid=""
    grep -E "passed|failed" "$san_log" | tail -n 1
  else
    san_pid=""
    cat "$san_log"
    echo "[test] the C++ tests under the sanitizers FAILED (log above, also in $san_log)"
    exit 1
  fi
fi
echo "[test] all passed in $((SECONDS - t0)) s"
