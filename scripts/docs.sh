#!/usr/bin/env bash
# The docs: the user guide (docs/guide/, MyST; its code is run by tests/test_guide.py), the four
# notebooks executed on quick settings (myst-nb), docs/design.md, and the API reference (autodoc +
# napoleon over the package's docstrings), with the furo theme. Warnings are errors.
# Output: build/docs/html/index.html.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY="${PYTHON:-.venv/bin/python}"
rm -rf build/docs-work
"$PY" -m sphinx -E -a -W --keep-going -q -b html docs build/docs/html
echo "[docs] build/docs/html/index.html"
