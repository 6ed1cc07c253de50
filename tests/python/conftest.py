"""Shared paths for the Python tests (run by scripts/test.sh inside .dexforge/venv)."""
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
ADROIT = ROOT / ".dexforge" / "gymnasium-robotics-1.4.2" / "adroit_hand"


@pytest.fixture(scope="session")
def dexforge_bin() -> str:
    path = os.environ.get("DEXFORGE_BIN", str(ROOT / "target" / "release" / "dexforge"))
    assert os.path.exists(path), f"build the CLI first (cargo build --release): {path}"
    return path
