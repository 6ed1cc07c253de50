#!/usr/bin/env bash
# The reference environment for BENCHMARKS.md and for regenerating the committed fixtures:
# .dexforge/refvenv with the test environment's pins plus PyTorch, torchvision, timm,
# open_clip and diffusers (the DiT comparison) at the pins of
# tests/python/requirements-ref.txt, and the dexforge package built from this checkout.
# Idempotent; prints the interpreter's path at the end.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
bash scripts/setup.sh
VENV="$ROOT/.dexforge/refvenv"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q -r tests/python/requirements.txt -r tests/python/requirements-ref.txt
PATH="$VENV/bin:$PATH" "$VENV/bin/python" -m pip install -q --no-build-isolation ./sdk/python
echo "$VENV/bin/python"
