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

if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
has_extra() { [[ ",$extras," == *",$1,"* ]]; }
# apt_install WHAT-FOR-IF-IT-FAILS PACKAGE...: Debian packages, quietly; a failure is reported, not fatal
apt_install() {
  local why="$1"
  shift
  echo "[setup] installing Debian's $*"
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@"; } \
    >/dev/null 2>&1 || echo "[setup] could not install $*; $why"
}

# Eigen 3.4 headers: the engine does not build without them
if [ ! -f /usr/include/eigen3/Eigen/Core ]; then
  apt_install "the build will fail" libeigen3-dev
fi
# headless Chromium for the web app's end-to-end test (tests/test_app_browser.py skips without it)
if has_extra test && ! { command -v chromium >/dev/null && command -v chromedriver >/dev/null; }; then
  apt_install "the browser test will be skipped" chromium chromium-driver
fi
# the C++ style check of scripts/lint.sh
if has_extra test && ! command -v clang-format >/dev/null; then
  apt_install "scripts/lint.sh will fail" clang-format
fi
# compilation cache: the wheel build and the sanitizer build of a fresh clone reuse earlier objects
if has_extra test && ! command -v ccache >/dev/null; then
  apt_install "builds will not be cached" ccache
fi
# ccache keys relative to the checkout (any clone's path hits the same entries)
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
# EGL for MuJoCo's offscreen renderer (assocvae simulate's video; tests/test_sim.py skips rendering without it)
if { has_extra test || has_extra sim; } && ! ldconfig -p | grep -q 'libEGL_mesa.so.0'; then
  apt_install "assocvae simulate will write no video" libegl1 libegl-mesa0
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
  if has_extra bench; then
    # torch first and pinned, so nothing pulls a CUDA build
    python -m pip install -q "torch==2.13.0"
  fi
fi
echo "[setup] building and installing assocvae${extras:+[$extras]}"
# With the test extra the C++ unit tests are built in the same (incremental)
# build tree as the wheel, unless ASSOCVAE_WHEEL_CPP_TESTS=0 (scripts/test.sh
# builds them under the sanitizers instead). Always said, since the tree's
# CMake cache would keep an earlier ON.
wheel_tests=OFF
if has_extra test && [ "${ASSOCVAE_WHEEL_CPP_TESTS:-1}" = 1 ]; then wheel_tests=ON; fi
build_args=(--config-settings=cmake.define.ASSOCVAE_TESTS=$wheel_tests)
python -m pip install -q --no-build-isolation "${build_args[@]}" ".${extras:+[$extras]}"
echo "$want" > "$stamp"
