#!/usr/bin/env bash
# The API reference: Sphinx (autodoc + napoleon) over the package's docstrings, the README's quick
# start, docs/design.md and the four notebooks executed on quick settings (myst-nb). Warnings are
# errors. Output: build/docs/html/index.html.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY="${PYTHON:-.venv/bin/python}"
rm -rf build/docs-work
"$PY" -m sphinx -E -a -W --keep-going -q -b html docs build/docs/html
echo "[docs] build/docs/html/index.html"
