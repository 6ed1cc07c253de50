#!/usr/bin/env bash
# Creates the zarr-python 2 test virtualenv (.dexforge/venv-zarr2: the zarr Diffusion Policy's
# ReplayBuffer runs on) from tests/python/requirements-zarr2.txt, the way scripts/test-env.sh
# creates the main one. Idempotent.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
DEXFORGE_VENV="$ROOT/.dexforge/venv-zarr2" \
  DEXFORGE_VENV_REQUIREMENTS="$ROOT/tests/python/requirements-zarr2.txt" \
  exec bash "$ROOT/scripts/test-env.sh"
