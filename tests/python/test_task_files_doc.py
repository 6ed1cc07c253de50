"""Runs the task-file tutorial (docs/task-files.md) as written: its shell commands with the
built `dexforge` CLI, its files written where it says, its Python with this package, in order,
in a fresh folder. A command that fails, fails the test."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "task-files.md"


def blocks(text: str):
    """The tutorial's runnable blocks, in order: (kind, body, file to write or None)."""
    pattern = re.compile(r"(?:<!-- file: (\S+) -->\n)?```(bash|toml|python)\n(.*?)```", re.S)
    for m in pattern.finditer(text):
        file, kind, body = m.group(1), m.group(2), m.group(3)
        if kind == "toml" and file is None:
            continue
        yield kind, body, file


def test_every_command_of_the_tutorial_runs(tmp_path, dexforge_bin):
    env = dict(os.environ)
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "dexforge").symlink_to(dexforge_bin)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    ran = {"bash": 0, "toml": 0, "python": 0}
    for kind, body, file in blocks(DOC.read_text()):
        ran[kind] += 1
        if kind == "toml":
            (tmp_path / file).write_text(body)
            continue
        for command in body.strip().splitlines() if kind == "bash" else [None]:
            args = ["bash", "-c", command] if kind == "bash" else [sys.executable, "-c", body]
            r = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True)
            assert r.returncode == 0, f"{command or 'python block'} failed:\n{r.stdout}\n{r.stderr}"
    assert ran == {"bash": 2, "toml": 1, "python": 1}, ran
    # What the tutorial says the commands leave behind.
    assert (tmp_path / "cup_saucer.png").stat().st_size > 0
    assert (tmp_path / "cup_saucer_sheet.png").stat().st_size > 0
    assert (tmp_path / "cup_saucer_view.png").stat().st_size > 0
    assert (tmp_path / "cup_saucer_scene" / "cup-saucer.xml").exists()


VECTOR_AND_ERRORS = r"""
import sys
import gymnasium
import numpy as np
import pytest
import dexforge

path, broken = sys.argv[1], sys.argv[2]
envs = gymnasium.make_vec(dexforge.TASK_FILE_ID, path=path, num_envs=2)
obs, _ = envs.reset(seed=0)
assert obs.shape == (2, 46)
obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 30), dtype=np.float32))
assert obs.shape == (2, 46) and reward.shape == (2,)
with pytest.raises(ValueError, match="ending in .toml"):
    gymnasium.make(dexforge.TASK_FILE_ID, path=path[:-5] + ".txt")
line = next(i for i, l in enumerate(open(broken).read().splitlines(), 1) if "saucer_centre" in l)
with pytest.raises(ValueError, match=rf"broken.toml:{line}:\d+: condition 'cup_over_saucer': distance.b: the scene has no site 'saucer_centre'"):
    gymnasium.make(dexforge.TASK_FILE_ID, path=broken)
"""


def test_task_files_make_vector_envs_and_refuse_broken_files(tmp_path, dexforge_bin):
    # In a process of its own, so that the tasks it registers stay out of this session's registry.
    path = tmp_path / "vec_task.toml"
    subprocess.run([dexforge_bin, "task", "new", "vec-task", "--out", str(path)], check=True, capture_output=True)
    broken = tmp_path / "broken.toml"
    broken.write_text(path.read_text().replace('b = "saucer_center", axes', 'b = "saucer_centre", axes'))
    r = subprocess.run([sys.executable, "-c", VECTOR_AND_ERRORS, str(path), str(broken)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


RELOAD = r"""
import sys
import gymnasium
import dexforge

path = sys.argv[1]
first = gymnasium.make(dexforge.TASK_FILE_ID, path=path)
text = open(path).read()
open(path, "w").write(text.replace("horizon = 400", "horizon = 77"))
# The edited file, in the same process: the new version, not the one loaded first.
again = gymnasium.make(dexforge.TASK_FILE_ID, path=path)
_, _ = again.reset(seed=0)
steps = 0
while True:
    steps += 1
    _, _, terminated, truncated, _ = again.step(again.action_space.sample() * 0)
    if terminated or truncated:
        break
assert steps == 77, steps
"""


def test_an_edited_task_file_is_made_anew_in_the_same_process(tmp_path, dexforge_bin):
    path = tmp_path / "reload_task.toml"
    subprocess.run([dexforge_bin, "task", "new", "reload-task", "--out", str(path)], check=True, capture_output=True)
    r = subprocess.run([sys.executable, "-c", RELOAD, str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
