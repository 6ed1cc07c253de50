#!/usr/bin/env bash
# The test suite: set-up (idempotent), the Rust tests, then the Python tests that compare
# dexforge with the reference implementations.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
bash scripts/setup.sh
bash scripts/test-env.sh
cargo build --release --workspace --bins
cargo test --release --workspace
DEXFORGE_BIN="$ROOT/target/release/dexforge" .dexforge/venv/bin/python -m pytest -q tests/python
