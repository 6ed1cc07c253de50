#!/usr/bin/env bash
# Creates the test-only virtualenv (.dexforge/venv) with the pinned reference packages
# (mujoco, gymnasium, gymnasium-robotics, pytest). Idempotent: reinstalls only when
# tests/python/requirements.txt changes.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="${DEXFORGE_VENV:-$ROOT/.dexforge/venv}"
REQ="${DEXFORGE_VENV_REQUIREMENTS:-$ROOT/tests/python/requirements.txt}"
STAMP="$VENV/.requirements.sha256"
want=$(sha256sum "$REQ" | cut -d' ' -f1)
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi
echo "test-env: creating $VENV" >&2
rm -rf "$VENV"
"${PYTHON:-python3}" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQ"
echo "$want" > "$STAMP"
