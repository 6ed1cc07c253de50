#!/usr/bin/env bash
# Runs every dexforge benchmark with the reference side by side (the test virtualenv holds
# gymnasium-robotics and Python MuJoCo). Output is the Markdown tables of BENCHMARKS.md.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
bash scripts/setup.sh
bash scripts/test-env.sh
cargo build --release -q -p dexforge
PY="$ROOT/.dexforge/venv/bin/python"
for what in "$@"; do
  echo "### dexforge bench $what"
  ./target/release/dexforge bench "$what" --python "$PY"
  echo
done
