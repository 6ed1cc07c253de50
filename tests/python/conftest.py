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


def short_run() -> dict:
    """The shortest protocol run the evaluation tests make (2 evaluations of 2 short rollouts, on
    one demonstration): a spec adds its tasks and encoders, and may replace any of these. A new
    dict each call, so no test sees another's changes."""
    return {
        "seeds": [0],
        "train_steps": 20,
        "eval_every": 10,
        "rollouts": 2,
        "horizon": 10,
        "demos": {"n": 1},
    }


def outcome(report: dict) -> list[dict]:
    """A protocol report's evaluations without their wall times, which differ from run to run."""
    return [{k: v for k, v in e.items() if k != "seconds"} for e in report["evaluations"]]


@pytest.fixture(scope="session")
def dexforge_bin() -> str:
    path = os.environ.get("DEXFORGE_BIN", str(ROOT / "target" / "release" / "dexforge"))
    assert os.path.exists(path), f"build the CLI first (cargo build --release): {path}"
    return path


@pytest.fixture(scope="session")
def x_display():
    """A private X server (Xvfb) for the whole session, set as $DISPLAY: `render_mode="human"`
    opens the viewer window on it (and gymnasium's check_env tries every render mode). Skipped
    where Xvfb is not installed (scripts/setup.sh installs it)."""
    import shutil
    import subprocess

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (scripts/setup.sh installs xvfb)")
    server = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    # Xvfb writes its display number once it accepts connections.
    number = server.stdout.readline().decode().strip()
    server.stdout.close()
    assert number, "Xvfb printed no display number"
    before = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{number}"
    yield f":{number}"
    # Every window is closed by now (Xlib ends a process whose display goes away).
    if before is None:
        del os.environ["DISPLAY"]
    else:
        os.environ["DISPLAY"] = before
    server.kill()
    server.wait()
