#!/usr/bin/env bash
# The main job: set-up (idempotent), then `dexforge demo`, which builds, steps and reports
# the dexforge scenes (extra arguments go to it), then the whole scoring loop at small scale
# (`dexforge eval run examples/eval/quick.toml`): expert demonstrations of one task, their
# embedding, short training runs and batched evaluations, ending with the paper-style table.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
bash scripts/setup.sh
cargo run --release --quiet -p dexforge -- demo "$@"
cargo run --release --quiet -p dexforge -- eval run examples/eval/quick.toml --out out/eval/quick
