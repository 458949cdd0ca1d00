#!/usr/bin/env bash
# Build the C++ unit tests with AddressSanitizer + UndefinedBehaviorSanitizer
# (CMake option ASSOCVAE_SANITIZE) and run them. Any report fails the run.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1  # ccache hits for any clone path
# -O1 and line tables only (-g1): the reports keep file:line stacks, and the
# build takes about half the time of -O2 -g (246 s against 511 s uncached on
# a 2-core machine, the tests 13 s instead of a few).
cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
      -DASSOCVAE_PYTHON=OFF -DASSOCVAE_TESTS=ON -DASSOCVAE_SANITIZE=ON >/dev/null
cmake --build build/sanitize -j "$(nproc)"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
./build/sanitize/cpp/tests/assocvae_cpp_tests "$@"
