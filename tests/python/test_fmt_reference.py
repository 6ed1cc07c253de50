"""`dexforge fmt` output, loaded by Python's MuJoCo (the independent reference), is the
same model as the original file."""
import subprocess

import mujoco
import numpy as np
import pytest

from conftest import reference_scene, tasks_of

COUNTS = ["nq", "nv", "nu", "nbody", "ngeom", "nsite", "njnt", "nmesh", "ntendon", "nsensor", "ncam"]
ARRAYS = ["body_pos", "body_quat", "body_mass", "body_inertia", "jnt_range", "geom_size", "geom_pos",
          "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange"]
OBJECTS = [mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM,
           mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_CAMERA, mujoco.mjtObj.mjOBJ_MESH,
           mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SENSOR]


def names(m, obj, n):
    return [mujoco.mj_id2name(m, obj, i) for i in range(n)]


@pytest.mark.parametrize("task", tasks_of("dapg"))
def test_fmt_output_is_the_same_model_in_python_mujoco(task, dexforge_bin, tmp_path):
    src = reference_scene(task)
    out = tmp_path / "elsewhere" / f"{task}.xml"
    subprocess.run([dexforge_bin, "fmt", str(src), "--out", str(out)], check=True, capture_output=True)
    a = mujoco.MjModel.from_xml_path(str(src))
    b = mujoco.MjModel.from_xml_path(str(out))
    for c in COUNTS:
        assert getattr(a, c) == getattr(b, c), c
    sizes = {mujoco.mjtObj.mjOBJ_BODY: a.nbody, mujoco.mjtObj.mjOBJ_JOINT: a.njnt,
             mujoco.mjtObj.mjOBJ_GEOM: a.ngeom, mujoco.mjtObj.mjOBJ_SITE: a.nsite,
             mujoco.mjtObj.mjOBJ_CAMERA: a.ncam, mujoco.mjtObj.mjOBJ_MESH: a.nmesh,
             mujoco.mjtObj.mjOBJ_TENDON: a.ntendon, mujoco.mjtObj.mjOBJ_ACTUATOR: a.nu,
             mujoco.mjtObj.mjOBJ_SENSOR: a.nsensor}
    for obj in OBJECTS:
        assert names(a, obj, sizes[obj]) == names(b, obj, sizes[obj]), obj
    for arr in ARRAYS:
        np.testing.assert_allclose(getattr(a, arr), getattr(b, arr), rtol=0, atol=1e-12, err_msg=arr)
