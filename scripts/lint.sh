#!/usr/bin/env bash
# Style and type checks (the test command runs them; they fail on any violation):
#   ruff check + ruff format --check  (python/, tests/, benchmarks/, docs/; settings in pyproject.toml)
#   mypy                              (the package python/assocvae with the _core stubs; [tool.mypy])
#   clang-format --dry-run -Werror    (cpp/, python/bindings/; .clang-format)
#   cmake-format --check              (every CMakeLists.txt; .cmake-format.yaml)
# scripts/lint.sh --fix rewrites the files instead (what the pre-commit hooks do); mypy only checks.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN="${VENV_BIN:-.venv/bin}"
fix=0
[ "${1:-}" = "--fix" ] && fix=1
py=(python tests benchmarks docs)
mapfile -t cxx < <(git ls-files 'cpp/*.cpp' 'cpp/*.hpp' 'cpp/*.inc' 'python/bindings/*.cpp' 'python/bindings/*.hpp')
mapfile -t cmk < <(git ls-files 'CMakeLists.txt' '*/CMakeLists.txt')
if [ "$fix" = 1 ]; then
  "$BIN/ruff" check --fix "${py[@]}"
  "$BIN/ruff" format "${py[@]}"
  clang-format -i "${cxx[@]}"
  "$BIN/cmake-format" -c .cmake-format.yaml -i "${cmk[@]}"
  "$BIN/mypy"
  exit 0
fi
"$BIN/ruff" check "${py[@]}"
"$BIN/ruff" format --check "${py[@]}"
clang-format --dry-run -Werror "${cxx[@]}"
"$BIN/cmake-format" -c .cmake-format.yaml --check "${cmk[@]}"
"$BIN/mypy"  # packages, paths and strictness: [tool.mypy] in pyproject.toml
echo "[lint] ruff, clang-format, cmake-format and mypy: clean"
