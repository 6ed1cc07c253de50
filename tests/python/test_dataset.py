"""`dexforge record` datasets read back with Python zarr, in Diffusion Policy's layout."""
import subprocess

import numpy as np
import pytest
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


def test_lerobot_export_matches_the_zarr_store(dexforge_bin, tmp_path):
    """`dexforge dataset export --lerobot` writes LeRobot's v3.0 layout; pyarrow/pandas read it
    back and every value matches the zarr store it came from."""
    import io
    import json

    import pandas as pd
    import pyarrow.parquet as pq
    from PIL import Image

    steps = 15
    traj = np.zeros((steps, 24))
    traj[:, 2:] = np.linspace(0.0, 0.3, steps)[:, None]
    np.save(tmp_path / "traj.npy", traj)
    ds = tmp_path / "demo.zarr"
    for seed in ("0", "1", "2"):
        subprocess.run([dexforge_bin, "record", "hammer", str(tmp_path / "traj.npy"), "--out", str(ds),
                        "--cameras", "top", "--size", "20", "--seed", seed], check=True, capture_output=True)
    out = tmp_path / "lerobot"
    subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(out)], check=True,
                   capture_output=True)
    g = zarr.open(str(ds), mode="r")
    n = 3 * steps

    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, n, 1)
    assert info["fps"] == 100.0  # hammer: 2 ms physics step x frame skip 5
    assert info["features"]["observation.state"]["shape"] == [g["data/proprio"].shape[1]]
    assert info["features"]["observation.images.top"]["dtype"] == "image"

    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet").to_pandas()
    assert len(data) == n
    assert list(data["episode_index"]) == [e for e in range(3) for _ in range(steps)]
    assert list(data["frame_index"]) == list(range(steps)) * 3
    assert list(data["index"]) == list(range(n))
    np.testing.assert_allclose(data["timestamp"][:steps], np.arange(steps) / 100.0, rtol=1e-6)
    np.testing.assert_array_equal(np.stack(data["action"]), g["data/action"][:].astype(np.float32))
    np.testing.assert_array_equal(np.stack(data["observation.state"]), g["data/proprio"][:].astype(np.float32))
    np.testing.assert_array_equal(np.stack(data["observation.environment_state"]),
                                  g["data/state"][:].astype(np.float32))
    img = Image.open(io.BytesIO(data["observation.images.top"][steps]["bytes"]))
    np.testing.assert_array_equal(np.asarray(img), g["data/img_top"][steps])

    tasks = pd.read_parquet(out / "meta" / "tasks.parquet")
    assert list(tasks.index) == ["hammer"] and list(tasks["task_index"]) == [0]
    eps = pd.read_parquet(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert list(eps["length"]) == [steps] * 3
    assert list(eps["dataset_from_index"]) == [0, steps, 2 * steps]
    assert list(eps["dataset_to_index"]) == [steps, 2 * steps, n]
    assert [list(t) for t in eps["tasks"]] == [["hammer"]] * 3

    stats = json.loads((out / "meta" / "stats.json").read_text())
    a = g["data/action"][:]
    np.testing.assert_allclose(stats["action"]["mean"], a.mean(0), atol=1e-9)
    np.testing.assert_allclose(stats["action"]["std"], a.std(0), atol=1e-9)
    assert stats["observation.images.top"]["mean"][0][0][0] == pytest.approx(g["data/img_top"][:, ..., 0].mean() / 255)

    # A second export into the same folder is refused; nothing is overwritten.
    again = subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(out)],
                           capture_output=True, text=True)
    assert again.returncode != 0 and "already holds a LeRobot dataset" in again.stderr
    assert len(pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")) == n


def test_recording_another_task_into_a_dataset_is_refused(dexforge_bin, tmp_path):
    np.save(tmp_path / "traj.npy", np.zeros((5, 24)))
    ds = tmp_path / "demo.zarr"
    subprocess.run([dexforge_bin, "record", "door", str(tmp_path / "traj.npy"), "--out", str(ds)], check=True,
                   capture_output=True)
    r = subprocess.run([dexforge_bin, "record", "pen", str(tmp_path / "traj.npy"), "--out", str(ds)],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "records task 'door'" in r.stderr
    assert list(zarr.open(str(ds), mode="r")["meta/episode_ends"][:]) == [5]
