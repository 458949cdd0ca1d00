#!/usr/bin/env bash
# Checks that a change to the engine's vector kernels leaves their results bit for bit
# as they were at a git revision, on BOTH x86 paths, on any x86-64 machine:
#   - AVX2: compiled natively and run (every x86-64 machine here has AVX2);
#   - AVX-512: compiled against SIMDe (Debian's libsimde-dev; scripts/simd_equivalence/
#     shim/immintrin.h), i.e. every intrinsic as a portable function, so the AVX-512
#     kernels run where the CPU has no AVX-512. This checks that the two versions apply
#     the same operations in the same order per lane; it does not model the hardware's
#     rcp14 / rsqrt14 approximations (both versions get the same stand-in).
# Kernels: cpp/vae/simd.cpp (Adam, bias + sigmoid, BCE), cpp/gmm/kernel.cpp (E-step row
# epilogue), cpp/vae/gemm.cpp (products, Adam-epilogue products).
#   bash scripts/simd_equivalence.sh [REV]     (default HEAD; compares the working tree)
# Exit status 0 when every output matches; it prints one line per kernel and path.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
rev="${1:-HEAD}"
here="$PWD"
h="$here/scripts/simd_equivalence"
[ -f /usr/include/simde/x86/avx512.h ] || {
  echo "simd_equivalence: SIMDe is needed: apt-get install libsimde-dev" >&2
  exit 2
}
w="$(mktemp -d)"
trap 'rm -rf "$w"' EXIT
files=(cpp/vae/simd.cpp cpp/vae/adam_simd.hpp cpp/vae/gemm.cpp cpp/vae/gemm.hpp cpp/vae/simd.hpp
  cpp/gmm/kernel.cpp cpp/gmm/kernel.hpp cpp/common/cpu.hpp cpp/common/lanes.hpp
  cpp/common/lanes_each_isa.hpp cpp/vae/simd_lanes.inc cpp/vae/tile_store_lanes.inc
  cpp/gmm/estep_lanes.inc)
# the trees: old (REV) and new (working tree), each as written and with the target
# pragmas and attributes removed (for SIMDe, whose functions must not be compiled as AVX-512)
for side in old new; do
  for f in "${files[@]}"; do
    mkdir -p "$w/$side/$(dirname "$f")" "$w/$side-se/$(dirname "$f")"
    if [ "$side" = old ]; then
      git show "$rev:$f" > "$w/$side/$f" 2> /dev/null || rm -f "$w/$side/$f"
    else
      [ -f "$f" ] && cp "$f" "$w/$side/$f"
    fi
    [ -f "$w/$side/$f" ] && sed -e '/#pragma GCC \(push_options\|pop_options\|target\)/d' \
      -e 's/__attribute__((target("[^"]*")))//g' "$w/$side/$f" > "$w/$side-se/$f"
  done
done
# the kernels' names at each side (before the lane bodies each path had its own names)
names() {
  if grep -q "adam_avx512(" "$1/cpp/vae/simd.cpp"; then
    echo "adam_$2 bias_sigmoid_$2 bce_$2 estep_row_$2"
  else
    echo "$2::adam $2::bias_sigmoid $2::bce $2::estep_row"
  fi
}
eigen="-isystem /usr/include/eigen3 -DEIGEN_DONT_VECTORIZE"
build() {  # side flavour isa(avx2|avx512) -> binaries in $w/bin-side-isa-*
  local side=$1 tree=$2 isa=$3 flags
  read -r adam sigm bce estep <<< "$(names "$w/$side" "$isa")"
  if [ "$tree" = se ]; then flags="-O2 -w -Wno-psabi -I$h/shim -I$w/$side-se/cpp"; else flags="-O3 -w -I$w/$side/cpp"; fi
  flags="$flags -I$here/cpp"  # headers the kernels do not define come from the working tree
  local lvl=1
  [ "$isa" = avx512 ] && lvl=2
  local src="$w/$side${tree:+-$tree}"
  g++ -std=c++17 $flags -DSRC="\"$src/cpp/vae/simd.cpp\"" -DADAM="$adam" -DSIGM="$sigm" \
    -DBCE="$bce" "$h/simd.cpp" -o "$w/bin-$side-$isa-simd" &
  g++ -std=c++17 $flags $eigen -DSRC="\"$src/cpp/gmm/kernel.cpp\"" -DFN="$estep" \
    "$h/estep.cpp" -o "$w/bin-$side-$isa-estep" &
  g++ -std=c++17 $flags -DSRC="\"$src/cpp/vae/gemm.cpp\"" -DMAXLEVEL=$lvl -DISA=$lvl \
    "$h/gemm.cpp" -o "$w/bin-$side-$isa-gemm" &
  wait
}
build old "" avx2
build new "" avx2
build old se avx512
build new se avx512
status=0
for isa in avx2 avx512; do
  for k in simd estep gemm; do
    "$w/bin-old-$isa-$k" > "$w/old.bin"
    "$w/bin-new-$isa-$k" > "$w/new.bin"
    if cmp -s "$w/old.bin" "$w/new.bin"; then
      echo "[simd_equivalence] $isa $k: the same bits as $rev ($(stat -c %s "$w/new.bin") bytes)"
    else
      echo "[simd_equivalence] $isa $k: DIFFERS from $rev ($(cmp "$w/old.bin" "$w/new.bin" | head -1))"
      status=1
    fi
  done
done
exit $status
