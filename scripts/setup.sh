#!/usr/bin/env bash
# Set up .venv with assocvae built and installed from this checkout.
#   scripts/setup.sh [EXTRAS]   e.g. "test", "test,bench"
# Installs Debian's Eigen headers (libeigen3-dev) with apt-get when missing, and with
# the test extra Debian's chromium and chromium-driver (the web app's browser test), with the
# test or sim extra Debian's EGL libraries (MuJoCo's offscreen renderer).
# Safe to run again: the C++ build is incremental (build/{wheel_tag}).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
extras="${1:-}"

if [ ! -f /usr/include/eigen3/Eigen/Core ]; then
  echo "[setup] installing libeigen3-dev (Eigen 3.4 headers)"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libeigen3-dev >/dev/null
fi

if [[ ",$extras," == *",test,"* ]] && ! { command -v chromium >/dev/null && command -v chromedriver >/dev/null; }; then
  # headless Chromium for the web app's end-to-end test (tests/test_app_browser.py skips without it)
  echo "[setup] installing Debian's chromium and chromium-driver"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver; } \
    >/dev/null 2>&1 || echo "[setup] could not install chromium / chromium-driver; the browser test will be skipped"
fi

if [[ ",$extras," == *",test,"* ]] && ! command -v clang-format >/dev/null; then
  # the C++ style check of scripts/lint.sh
  echo "[setup] installing Debian's clang-format"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq clang-format; } \
    >/dev/null 2>&1 || echo "[setup] could not install clang-format; scripts/lint.sh will fail"
fi

if [[ ",$extras," == *",test,"* || ",$extras," == *",sim,"* ]] && ! ldconfig -p | grep -q 'libEGL_mesa.so.0'; then
  # EGL for MuJoCo's offscreen renderer (assocvae simulate's video; tests/test_sim.py skips rendering without it)
  echo "[setup] installing Debian's libegl1 and libegl-mesa0"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libegl1 libegl-mesa0; } \
    >/dev/null 2>&1 || echo "[setup] could not install libegl1 / libegl-mesa0; assocvae simulate will write no video"
fi

if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv"
  python3 -m venv .venv
fi
# shellcheck disable=SC1091
source .venv/bin/activate
export PIP_DISABLE_PIP_VERSION_CHECK=1

stamp=.venv/.assocvae-deps
want="$(cat pyproject.toml | sha256sum | cut -c1-16)-$extras"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing build tools and dependencies"
  python -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" cmake ninja
  if [[ ",$extras," == *",bench,"* ]]; then
    # torch first and pinned, so nothing pulls a CUDA build
    python -m pip install -q "torch==2.13.0"
  fi
fi
echo "[setup] building and installing assocvae${extras:+[$extras]}"
build_args=()
if [[ ",$extras," == *",test,"* ]]; then
  # build the C++ unit tests in the same (incremental) build tree as the wheel
  build_args=(--config-settings=cmake.define.ASSOCVAE_TESTS=ON)
fi
python -m pip install -q --no-build-isolation "${build_args[@]}" ".${extras:+[$extras]}"
echo "$want" > "$stamp"
