#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser for a bounded time.
#   bash scripts/fuzz.sh [seconds-per-target (default 60)] [target ...]
# C++ targets (libFuzzer + ASan/UBSan, built with clang in build/fuzz):
#   unipen, unipen_include          (cpp/fuzz/fuzz_<name>.cpp)
# Python targets (atheris, tests/fuzz/targets.py):
#   uji, unipen_py, urdf, bundle, model_header, model_arrays, png
# Seeds come from tests/fuzz/corpus/<target>/ (never modified); new inputs and
# crash-* files go to build/fuzz-work/<target>/. Prints one line per target:
# executions, coverage (libFuzzer's cov/ft) and whether it found a crash.
# Exits non-zero if any target crashed.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
SECONDS_PER="${1:-60}"
shift || true
PY="${PYTHON:-.venv/bin/python}"
[ -x "$PY" ] || PY=python
CXX_TARGETS=(unipen unipen_include)
PY_TARGETS=(uji unipen_py urdf bundle model_header model_arrays png)
want=("$@")
selected() { [ ${#want[@]} -eq 0 ] && return 0; for w in "${want[@]}"; do [ "$w" = "$1" ] && return 0; done; return 1; }

need_cxx=0
for t in "${CXX_TARGETS[@]}"; do selected "$t" && need_cxx=1; done
if [ $need_cxx = 1 ]; then
  cmake -S . -B build/fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
        -DASSOCVAE_FUZZ=ON -DASSOCVAE_PYTHON=OFF >/dev/null || exit 2
  cmake --build build/fuzz --target assocvae_fuzz_targets -j "$(nproc)" >/dev/null || exit 2
fi

status=0
printf '%-16s %8s %12s %10s %8s %8s  %s\n' target seconds executions exec/s cov ft result
report() {  # name log rc
  local execs cov ft rate res
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$2" | tail -1 | awk '{print $2}')
  cov=$(grep -Eo 'cov: [0-9]+' "$2" | tail -1 | awk '{print $2}')
  ft=$(grep -Eo 'ft: [0-9]+' "$2" | tail -1 | awk '{print $2}')
  rate=$(( ${execs:-0} / (SECONDS_PER > 0 ? SECONDS_PER : 1) ))
  if [ "$3" = 0 ]; then res=ok; else res="CRASH (rc $3, see $2)"; status=1; fi
  printf '%-16s %8s %12s %10s %8s %8s  %s\n' "$1" "$SECONDS_PER" "${execs:-?}" "$rate" "${cov:-?}" "${ft:-?}" "$res"
}
for t in "${CXX_TARGETS[@]}"; do
  selected "$t" || continue
  work="build/fuzz-work/$t"; mkdir -p "$work"
  ./build/fuzz/cpp/fuzz/fuzz_$t -max_total_time="$SECONDS_PER" -print_final_stats=1 -rss_limit_mb=4096 \
      -artifact_prefix="$work/" "$work" "tests/fuzz/corpus/$t" >"$work.log" 2>&1
  report "$t" "$work.log" $?
done
for t in "${PY_TARGETS[@]}"; do
  selected "$t" || continue
  name="$t"; [ "$t" = unipen_py ] && name=unipen
  work="build/fuzz-work/$t"; mkdir -p "$work"
  PYTHONPATH="$PWD/python${PYTHONPATH:+:$PYTHONPATH}" "$PY" tests/fuzz/run_atheris.py "$name" "$SECONDS_PER" "$work" \
      >"$work.log" 2>&1
  report "$t" "$work.log" $?
done
exit $status
