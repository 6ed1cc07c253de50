"""Shared paths for the Python tests (run by scripts/test.sh inside .dexforge/venv)."""
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
ADROIT = ROOT / ".dexforge" / "gymnasium-robotics-1.4.2" / "adroit_hand"


def tasks_of(family: str) -> list[str]:
    """The registered tasks of a family (``dapg``, ``tool``, ...), from dexforge's registry."""
    import dexforge

    return [t for t in dexforge.task_names() if dexforge.spec(t)["family"] == family]


def reference_scene(task: str) -> pathlib.Path:
    """The gymnasium-robotics scene file a task reproduces, as its registry record names it."""
    import dexforge

    return ADROIT / dexforge.spec(task)["reference"]["scene"]


@pytest.fixture(scope="session")
def dexforge_bin() -> str:
    path = os.environ.get("DEXFORGE_BIN", str(ROOT / "target" / "release" / "dexforge"))
    assert os.path.exists(path), f"build the CLI first (cargo build --release): {path}"
    return path
