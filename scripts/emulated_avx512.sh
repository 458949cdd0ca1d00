#!/usr/bin/env bash
# Runs the engine's C++ tests with the AVX-512 paths taken on a CPU that has no AVX-512
# (or checks them again on one that has): every x86 intrinsic comes from SIMDe (Debian's
# libsimde-dev; scripts/simd_equivalence/shim/immintrin.h), the files with vector kernels
# are compiled without their target pragmas and attributes, and the CPU probe reports
# AVX-512 (ASSOCVAE_EMULATED_AVX512). The tests that skip on an AVX2 machine ("this CPU has
# no AVX-512F") then run: the AVX-512 kernels' determinism, edge tiles, bit-identity across
# thread counts and agreement with the portable code. Emulated, so slow, and rcp14 /
# rsqrt14 are exact stand-ins rather than the hardware's approximations: a check of the
# code, not of its speed.
#   bash scripts/emulated_avx512.sh [OUT_DIR]     (default /tmp/assocvae_emulated_avx512)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
here="$PWD"
out="${1:-/tmp/assocvae_emulated_avx512}"
[ -f /usr/include/simde/x86/avx512.h ] || {
  echo "emulated_avx512: SIMDe is needed: apt-get install libsimde-dev" >&2
  exit 2
}
rm -rf "$out/src" && mkdir -p "$out/obj" && cp -r cpp "$out/src"
# the vector kernels without their target regions (SIMDe's functions are plain C++)
while IFS= read -r f; do
  sed -i -e '/#pragma GCC \(push_options\|pop_options\|target\)/d' \
    -e 's/__attribute__((target("[^"]*")))//g' "$f"
done < <(grep -rlE "#pragma GCC target|target\(\"" "$out/src")
flags=(-std=c++17 -O2 -w -DNDEBUG -DASSOCVAE_SOURCE_DIR="\"$here\"" -DEIGEN_MPL2_ONLY -DEIGEN_DONT_VECTORIZE -DASSOCVAE_EMULATED_AVX512
  -I"$here/scripts/simd_equivalence/shim" -I"$out/src" -isystem /usr/include/eigen3)
mapfile -t srcs < <(cd "$out/src" && ls ./*/*.cpp tests/*.cpp | grep -v "^./fuzz/\|^fuzz/" | sed 's|^\./||')
jobs="${JOBS:-$(nproc)}"
printf '%s\n' "${srcs[@]}" | xargs -P "$jobs" -I{} sh -c \
  'd="$1" f="$2"; shift 2; o="$d/obj/$(echo "$f" | tr / _).o"; g++ "$@" -c "$d/src/$f" -o "$o"' \
  _ "$out" {} "${flags[@]}"
g++ "$out"/obj/*.o -o "$out/assocvae_cpp_tests_emulated_avx512" -pthread
echo "[emulated_avx512] built $out/assocvae_cpp_tests_emulated_avx512"
"$out/assocvae_cpp_tests_emulated_avx512"
