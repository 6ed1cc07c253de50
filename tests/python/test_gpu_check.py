"""The GPU check's table (scripts/gpu_check.py) on canned results: its rows, tolerances, targets
and the rows of the parts that could not run. The check itself needs a GPU (docs/howto/gpu.md)."""

import pathlib
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "gpu_check.py"


def test_the_table_code_passes_its_selftest():
    done = subprocess.run([sys.executable, str(SCRIPT), "--selftest"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == "| check | dexforge | reference | result |"
    assert done.stdout.strip().endswith("selftest: ok")


def test_without_its_programs_it_says_what_it_needs():
    done = subprocess.run([sys.executable, str(SCRIPT)], capture_output=True, text=True)
    assert done.returncode != 0 and "--example and --dexforge" in done.stderr
