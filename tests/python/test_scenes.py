"""Scenes written by `dexforge scene` load standalone in Python's MuJoCo, wherever the folder
is moved, and are the benchmark models (same sizes as the reference XMLs)."""
import shutil
import subprocess

import mujoco
import numpy as np
import pytest

from conftest import reference_scene, tasks_of


@pytest.mark.parametrize("task", tasks_of("dapg"))
def test_scene_folder_loads_standalone(task, dexforge_bin, tmp_path):
    out = tmp_path / "written"
    subprocess.run([dexforge_bin, "scene", task, "--out", str(out), "--seed", "2"], check=True, capture_output=True)
    moved = tmp_path / "moved" / "elsewhere"
    shutil.move(str(out), str(moved))
    m = mujoco.MjModel.from_xml_path(str(moved / f"{task}.xml"))
    ref = mujoco.MjModel.from_xml_path(str(reference_scene(task)))
    assert (m.nq, m.nv, m.nu, m.nbody) == (ref.nq, ref.nv, ref.nu, ref.nbody)
    # The run-time gain overrides of the reference environments are in the file itself.
    wrist = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "A_WRJ1")
    finger = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "A_FFJ3")
    assert m.actuator_gainprm[wrist, 0] == 10 and m.actuator_biasprm[wrist, 1] == -10
    assert m.actuator_gainprm[finger, 0] == 1 and m.actuator_biasprm[finger, 1] == -1
    for name in ["fixed", "vil_camera", "view_1", "view_4", "top"]:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, name) >= 0, name
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=50)
    assert abs(d.time - 0.1) < 1e-9


@pytest.mark.parametrize("task", tasks_of("tool"))
def test_tool_scene_folder_loads_standalone(task, dexforge_bin, tmp_path):
    out = tmp_path / "tool"
    subprocess.run([dexforge_bin, "scene", task, "--out", str(out), "--seed", "1"], check=True, capture_output=True)
    moved = tmp_path / "moved"
    shutil.move(str(out), str(moved))
    m = mujoco.MjModel.from_xml_path(str(moved / f"{task}.xml"))
    assert m.nu == 30 and m.nq >= 37  # 6 base + 24 hand joints, then the tool's free joint
    for name in ["left", "right", "top"]:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, name) >= 0, name
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=100)
    assert np.isfinite(d.qpos).all()
