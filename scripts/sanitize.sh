#!/usr/bin/env bash
# Build the C++ unit tests with AddressSanitizer + UndefinedBehaviorSanitizer
# (CMake option ASSOCVAE_SANITIZE) and run them. Any report fails the run.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1  # ccache hits for any clone path
# -Og and line tables only (-g1): the reports keep file:line stacks, and the
# build costs a fifth less CPU than at -O1 (gmm/pca_gmr.cpp: 29.9 s against
# 37.3 s of compiler time on an AMD EPYC; the whole build 385 CPU-s
# uncached) for tests that take 22 CPU-s instead of about 13.
cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-Og -g1 -DNDEBUG" \
      -DASSOCVAE_PYTHON=OFF -DASSOCVAE_TESTS=ON -DASSOCVAE_SANITIZE=ON >/dev/null
cmake --build build/sanitize -j "$(nproc)"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
./build/sanitize/cpp/tests/assocvae_cpp_tests "$@"
