#!/usr/bin/env bash
# The main job end to end on the built-in synthetic data (no download).
# Extra arguments go to `assocvae run` (see `assocvae run --help`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
source .venv/bin/activate
assocvae run "$@"
