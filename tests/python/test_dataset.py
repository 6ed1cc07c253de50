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
    # Exactly the fields LeRobot v3.0 writes, fps a whole number.
    assert set(info) == {"codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks",
                         "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits",
                         "data_path", "video_path", "features"}
    assert info["codebase_version"] == "v3.0"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, n, 1)
    assert info["fps"] == 100 and isinstance(info["fps"], int)  # hammer: 2 ms physics step x frame skip 5
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [g["data/proprio"].shape[1]]
    assert feats["observation.images.top"]["dtype"] == "image"
    # The actuators name the action, the joints the simulator state.
    assert feats["action"]["names"][:2] == ["A_ARRx", "A_ARRy"] and len(feats["action"]["names"]) == 26
    env_names = feats["observation.environment_state"]["names"]
    assert len(env_names) == g["data/state"].shape[1] and env_names[:2] == ["ARRx", "ARRy"]
    assert "ARRx_vel" in env_names and "OBJTx" in env_names
    # The proprioception is named by what each value is: hammer's is the hand's joints, the
    # hammer's first joint and three of its clipped velocities (qpos[:-6], clip(qvel[-6:])).
    state_names = feats["observation.state"]["names"]
    assert len(state_names) == g["data/proprio"].shape[1] == 30
    assert state_names[:2] == ["ARRx", "ARRy"] and state_names[:27] == env_names[:27]
    assert all(n.endswith("_vel") for n in state_names[27:])
    assert feats["next.reward"] == {"dtype": "float32", "shape": [1], "names": None}
    assert feats["next.done"]["dtype"] == "bool" and feats["next.success"]["dtype"] == "bool"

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
    np.testing.assert_array_equal(data["next.reward"], g["data/reward"][:].astype(np.float32))
    assert list(data["next.done"]) == [i == steps - 1 for _ in range(3) for i in range(steps)]
    assert list(data["next.success"]) == list(g["data/success"][:] != 0)

    tasks = pd.read_parquet(out / "meta" / "tasks.parquet")
    assert list(tasks.index) == ["hammer"] and list(tasks["task_index"]) == [0]
    eps = pd.read_parquet(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert list(eps["length"]) == [steps] * 3
    assert list(eps["dataset_from_index"]) == [0, steps, 2 * steps]
    assert list(eps["dataset_to_index"]) == [steps, 2 * steps, n]
    assert [list(t) for t in eps["tasks"]] == [["hammer"]] * 3

    # Per-episode statistics of the values as stored (float32), as LeRobot computes them.
    a = g["data/action"][:].astype(np.float32).astype(np.float64)
    img = g["data/img_top"][:] / 255.0
    for e in range(3):
        rows = slice(e * steps, (e + 1) * steps)
        np.testing.assert_allclose(eps["stats/action/mean"][e], a[rows].mean(0), atol=1e-12)
        np.testing.assert_allclose(eps["stats/action/std"][e], a[rows].std(0), atol=1e-12)
        np.testing.assert_allclose(eps["stats/action/q90"][e], np.quantile(a[rows], 0.9, axis=0), atol=1e-12)
        assert list(eps["stats/action/count"][e]) == [steps]
        means = np.array([list(c[0]) for c in eps["stats/observation.images.top/mean"][e]])
        assert means.shape == (3, 1)
        np.testing.assert_allclose(means[:, 0], img[rows].mean(axis=(0, 1, 2)), atol=1e-12)
        np.testing.assert_allclose(list(eps["stats/observation.images.top/q50"][e][1][0]),
                                   [np.quantile(img[rows][..., 1], 0.5)], atol=1e-12)
        assert list(eps["stats/frame_index/max"][e]) == [steps - 1]
    # The dataset's statistics, aggregated from the episodes', are those of all frames.
    stats = json.loads((out / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action"]["mean"], a.mean(0), atol=1e-12)
    np.testing.assert_allclose(stats["action"]["std"], a.std(0), atol=1e-12)
    np.testing.assert_allclose(stats["action"]["min"], a.min(0), atol=0)
    assert stats["action"]["count"] == [n]
    assert np.array(stats["observation.images.top"]["std"]).shape == (3, 1, 1)
    assert stats["observation.images.top"]["mean"][0][0][0] == pytest.approx(img[..., 0].mean(), abs=1e-12)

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


def test_lerobot_export_with_video_writes_av1_mp4_that_ffmpeg_decodes(dexforge_bin, tmp_path):
    """`dataset export --video`: camera frames become LeRobot video features, one AV1 MP4 per
    camera that ffprobe reads, with every episode's frames where the episode table says."""
    import json
    import shutil

    import pandas as pd
    import pyarrow.parquet as pq

    if shutil.which("ffprobe") is None:
        pytest.fail("ffprobe is missing: scripts/setup.sh installs Debian's ffmpeg")
    steps, size = 10, 32
    traj = np.zeros((steps, 24))
    traj[:, 2:] = np.linspace(0.0, 0.3, steps)[:, None]
    np.save(tmp_path / "traj.npy", traj)
    ds = tmp_path / "demo.zarr"
    for seed in ("0", "1"):
        subprocess.run([dexforge_bin, "record", "door", str(tmp_path / "traj.npy"), "--out", str(ds),
                        "--cameras", "top,view_1", "--size", str(size), "--seed", seed], check=True,
                       capture_output=True)
    out = tmp_path / "lerobot"
    subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(out), "--video"], check=True,
                   capture_output=True)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    ft = info["features"]["observation.images.top"]
    assert ft["dtype"] == "video" and ft["shape"] == [size, size, 3]
    assert ft["info"]["video.codec"] == "av1" and ft["info"]["video.fps"] == 100
    # LeRobot 0.7's keys: the depth flag as `is_depth_map` (the older `video.is_depth_map` is
    # migrated with a warning), the encoder settings LeRobot re-encodes with.
    assert ft["info"]["is_depth_map"] is False and "video.is_depth_map" not in ft["info"]
    assert (ft["info"]["video.g"], ft["info"]["video.crf"]) == (2, 30)
    # LeRobot's own defaults: decoded with PyAV, no extra encoder options; 32 x 32 frames go
    # through libaom, which has no SVT-AV1 preset to record.
    assert ft["info"]["video.video_backend"] == "pyav" and ft["info"]["video.extra_options"] == {}
    assert "video.preset" not in ft["info"]
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert not any(c.startswith("observation.images") for c in data.column_names)
    eps = pd.read_parquet(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    np.testing.assert_allclose(eps["videos/observation.images.top/from_timestamp"], [0.0, steps / 100])
    np.testing.assert_allclose(eps["videos/observation.images.top/to_timestamp"], [steps / 100, 2 * steps / 100])
    g = zarr.open(str(ds), mode="r")
    for cam in ("top", "view_1"):
        mp4 = out / "videos" / f"observation.images.{cam}" / "chunk-000" / "file-000.mp4"
        probe = json.loads(subprocess.run(
            ["ffprobe", "-v", "error", "-count_frames", "-show_streams", "-of", "json", str(mp4)],
            check=True, capture_output=True, text=True).stdout)["streams"][0]
        assert (probe["codec_name"], probe["width"], probe["height"]) == ("av1", size, size)
        assert int(probe["nb_read_frames"]) == 2 * steps and probe["r_frame_rate"] == "100/1"
        raw = subprocess.run(["ffmpeg", "-v", "error", "-i", str(mp4), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
                             check=True, capture_output=True).stdout
        decoded = np.frombuffer(raw, np.uint8).reshape(2 * steps, size, size, 3).astype(float)
        # Lossy (CRF 30), but every frame in its place and close to what was recorded.
        want = g[f"data/img_{cam}"][:].astype(float)
        assert np.abs(decoded - want).mean() < 8


def _record_door(dexforge_bin, tmp_path, steps=10, seeds=("0",), extra=()):
    traj = np.zeros((steps, 24))
    traj[:, 2:] = np.linspace(0.0, 0.3, steps)[:, None]
    np.save(tmp_path / "traj.npy", traj)
    ds = tmp_path / "demo.zarr"
    for seed in seeds:
        subprocess.run([dexforge_bin, "record", "door", str(tmp_path / "traj.npy"), "--out", str(ds),
                        "--seed", seed, *extra], check=True, capture_output=True)
    return ds


def test_lerobot_export_writes_snappy_parquet(dexforge_bin, tmp_path):
    """Every parquet file of an export is snappy-compressed, as LeRobot writes its own."""
    import pyarrow.parquet as pq

    ds = _record_door(dexforge_bin, tmp_path)
    out = tmp_path / "lerobot"
    subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(out)], check=True,
                   capture_output=True)
    files = sorted(out.rglob("*.parquet"))
    assert len(files) == 3  # data, episodes, tasks
    for f in files:
        meta = pq.ParquetFile(f).metadata
        codecs = {meta.row_group(0).column(c).compression for c in range(meta.num_columns)}
        assert codecs == {"SNAPPY"}, f


def test_lerobot_export_renames_keys_and_refuses_clashes(dexforge_bin, tmp_path):
    """`--rename KEY=NAME` maps a store's keys onto LeRobot's names; a rename onto another
    feature's name, onto LeRobot's own columns or of a key the store lacks is refused."""
    import json

    import pyarrow.parquet as pq

    ds = _record_door(dexforge_bin, tmp_path)
    out = tmp_path / "lerobot"
    subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(out),
                    "--rename", "state=observation.sim_state"], check=True, capture_output=True)
    feats = json.loads((out / "meta" / "info.json").read_text())["features"]
    assert "observation.sim_state" in feats and "observation.environment_state" not in feats
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    g = zarr.open(str(ds), mode="r")
    # LeRobot's features are float32.
    np.testing.assert_array_equal(np.stack(data["observation.sim_state"].to_numpy(zero_copy_only=False)),
                                  g["data/state"][:].astype(np.float32))
    for rename, says in [("state=observation.state", "would both be exported as 'observation.state'"),
                         ("state=index", "a column LeRobot's layout keeps for itself"),
                         ("img=observation.images.top", "cannot rename 'img': the dataset has no such key"),
                         ("state", "is not KEY=NAME")]:
        r = subprocess.run([dexforge_bin, "dataset", "export", str(ds), "--lerobot", str(tmp_path / "x"),
                            "--rename", rename], capture_output=True, text=True)
        assert r.returncode != 0 and says in r.stderr, (rename, r.stderr)
        assert not (tmp_path / "x" / "meta" / "info.json").exists()


def test_lerobot_export_names_every_missing_setting_at_once(dexforge_bin, tmp_path):
    """A store that records neither fps nor task (written by zarr alone, as a Diffusion Policy
    store is) gets one error naming both flags."""
    root = zarr.open_group(str(tmp_path / "dp.zarr"), mode="w", zarr_format=2)
    for key, shape in [("action", (6, 2)), ("state", (6, 3))]:
        root.require_group("data").create_array(key, shape=shape, dtype=np.float64)[:] = 0.0
    root.require_group("meta").create_array("episode_ends", shape=(2,), dtype=np.int64)[:] = [3, 6]
    r = subprocess.run([dexforge_bin, "dataset", "export", str(tmp_path / "dp.zarr"), "--lerobot",
                        str(tmp_path / "x")], capture_output=True, text=True)
    assert r.returncode != 0
    assert "no fps and no task; pass --fps and --task" in r.stderr, r.stderr
    info = subprocess.run([dexforge_bin, "dataset", "info", str(tmp_path / "dp.zarr")], capture_output=True,
                          text=True, check=True).stdout
    # Its episodes carry no success entry: unknown, not unsuccessful.
    assert "success unknown" in info and "successful of" not in info, info


def test_rollout_videos_default_to_h264_and_take_av1(dexforge_bin, tmp_path):
    """`record --video` writes H.264 (yuv420p) unless `--codec av1`; ffprobe reads both."""
    import json
    import shutil

    if shutil.which("ffprobe") is None:
        pytest.fail("ffprobe is missing: scripts/setup.sh installs Debian's ffmpeg")
    for codec, extra in [("h264", []), ("av1", ["--codec", "av1"])]:
        mp4 = tmp_path / f"{codec}.mp4"
        d = tmp_path / codec
        d.mkdir()
        _record_door(dexforge_bin, d, extra=("--cameras", "top", "--size", "64", "--video", str(mp4), *extra))
        probe = json.loads(subprocess.run(
            ["ffprobe", "-v", "error", "-count_frames", "-show_streams", "-of", "json", str(mp4)],
            check=True, capture_output=True, text=True).stdout)["streams"][0]
        assert (probe["codec_name"], probe["pix_fmt"]) == (codec, "yuv420p")
        assert int(probe["nb_read_frames"]) == 10
