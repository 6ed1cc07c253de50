#!/usr/bin/env bash
# The main job: set-up (idempotent), then `dexforge demo`, which builds, steps and reports
# the dexforge scenes. Extra arguments go to `dexforge demo`.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
bash scripts/setup.sh
cargo run --release --quiet -p dexforge -- demo "$@"
