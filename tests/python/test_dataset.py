"""`dexforge record` datasets read back with Python zarr, in Diffusion Policy's layout."""
import subprocess

import numpy as np
import zarr


def test_recorded_episodes_append_and_read_back_with_zarr(dexforge_bin, tmp_path):
    steps = 25
    traj = np.zeros((steps, 24))
    traj[:, 2:] = np.linspace(0.0, 0.4, steps)[:, None]  # fingers curl; wrist still
    np.save(tmp_path / "traj.npy", traj)
    ds = tmp_path / "demo.zarr"
    for seed in ("0", "1"):
        subprocess.run([dexforge_bin, "record", "door", str(tmp_path / "traj.npy"), "--out", str(ds),
                        "--cameras", "view_1,top", "--size", "24", "--seed", seed], check=True, capture_output=True)
    g = zarr.open(str(ds), mode="r")
    assert list(g["meta/episode_ends"][:]) == [steps, 2 * steps]
    assert g["data/action"].shape == (2 * steps, 28)
    assert g["data/proprio"].shape == (2 * steps, 30)
    assert g["data/state"].shape == (2 * steps, 60)
    assert g["data/img_view_1"].shape == (2 * steps, 24, 24, 3) and g["data/img_view_1"].dtype == np.uint8
    actions = g["data/action"][:]
    assert np.isfinite(actions).all() and np.abs(actions).max() <= 1.0
    # The fingers follow the trajectory: flexion joints end higher than they start.
    state = g["data/state"][:]
    assert state[steps - 1, 8] > state[0, 8]
    img = g["data/img_top"][:]
    assert img[0].std() > 5 and not np.array_equal(img[0], img[steps])  # two seeds, two doors
