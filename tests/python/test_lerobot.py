"""LeRobot itself (0.7.1) on `dexforge dataset export --lerobot`: `LeRobotDataset` loads the
export with and without video and every frame it returns is the recorded one, `delete_episodes`
keeps the statistics of the episodes it keeps, and `lerobot-train` trains on it.

Those run in the reference environment (docs/reference/datasets.md, LeRobot: the command
there) and are skipped where lerobot is not installed, as in CI (torch alone is larger than
the suite's install budget). The export's `meta/info.json` is compared everywhere with the one
LeRobot wrote in that environment, committed as fixtures/lerobot_info_reference.json by
reference_lerobot.py."""
import importlib.util
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

zarr = pytest.importorskip("zarr")
HAVE_LEROBOT = importlib.util.find_spec("lerobot") is not None
needs_lerobot = pytest.mark.skipif(not HAVE_LEROBOT, reason="LeRobot is in the reference environment only "
                                   "(docs/reference/datasets.md)")
if HAVE_LEROBOT:
    from lerobot.datasets.dataset_tools import delete_episodes
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
REFERENCE = pathlib.Path(__file__).resolve().parent / "fixtures" / "lerobot_info_reference.json"

# 64 x 64: the smallest frames LeRobot's own encoder (SVT-AV1) takes.
STEPS, EPISODES, SIZE = 12, 3, 64
N = STEPS * EPISODES


@pytest.fixture(scope="module")
def store(dexforge_bin, tmp_path_factory):
    """Three door episodes with the top camera, recorded by `dexforge record`."""
    tmp = tmp_path_factory.mktemp("door")
    traj = np.zeros((STEPS, 24))
    traj[:, 2:] = np.linspace(0.0, 0.3, STEPS)[:, None]
    np.save(tmp / "traj.npy", traj)
    ds = tmp / "demo.zarr"
    for seed in range(EPISODES):
        subprocess.run([dexforge_bin, "record", "door", str(tmp / "traj.npy"), "--out", str(ds), "--cameras", "top",
                        "--size", str(SIZE), "--seed", str(seed)], check=True, capture_output=True)
    return ds


@pytest.fixture(scope="module", params=[False, True], ids=["images", "video"])
def export(request, dexforge_bin, store, tmp_path_factory):
    """The store exported with PNG images (`images`) or AV1 video (`video`); (root, video)."""
    out = tmp_path_factory.mktemp("export") / "lerobot"
    args = [dexforge_bin, "dataset", "export", str(store), "--lerobot", str(out)]
    subprocess.run(args + (["--video"] if request.param else []), check=True, capture_output=True)
    return out, request.param


def values(store, key):
    return zarr.open(str(store), mode="r")[f"data/{key}"][:]


@needs_lerobot
def test_lerobot_dataset_loads_the_export_and_returns_every_recorded_frame(store, export):
    root, video = export
    ds = LeRobotDataset("local/door", root=root)
    assert (len(ds), ds.num_episodes, ds.fps) == (N, EPISODES, 100)
    feats = ds.meta.features
    assert feats["observation.state"]["names"][:2] == ["ARRx", "ARRy"]
    assert len(feats["observation.state"]["names"]) == feats["observation.state"]["shape"][0] == 30
    assert len(feats["action"]["names"]) == 28
    action, proprio, img = values(store, "action"), values(store, "proprio"), values(store, "img_top")
    for i in range(N):
        item = ds[i]
        ep, t = divmod(i, STEPS)
        assert (int(item["episode_index"]), int(item["frame_index"]), int(item["index"])) == (ep, t, i)
        assert item["task"] == "door"
        assert float(item["timestamp"]) == pytest.approx(t / 100, abs=1e-6)
        assert bool(item["next.done"]) == (t == STEPS - 1)
        np.testing.assert_array_equal(item["action"].numpy(), action[i].astype(np.float32))
        np.testing.assert_array_equal(item["observation.state"].numpy(), proprio[i].astype(np.float32))
        frame = item["observation.images.top"].numpy()
        assert frame.shape == (3, SIZE, SIZE) and frame.dtype == np.float32
        want = img[i].transpose(2, 0, 1) / 255.0
        if video:  # AV1 at CRF 30: lossy, but the frame is this step's
            assert np.abs(frame - want).mean() < 8 / 255, f"frame {i}"
        else:
            np.testing.assert_allclose(frame, want, atol=1e-6)
    # Neighbouring steps by time, as policies ask for them (padded at episode ends).
    ds = LeRobotDataset("local/door", root=root, delta_timestamps={"action": [-0.01, 0.0, 0.01]})
    item = ds[STEPS]  # first step of episode 1
    assert item["action"].shape == (3, 28)
    assert item["action_is_pad"].tolist() == [True, False, False]
    np.testing.assert_array_equal(item["action"][1:].numpy(), action[STEPS:STEPS + 2].astype(np.float32))
    # The statistics LeRobot normalises with are those of the recorded values.
    a = action.astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(ds.meta.stats["action"]["mean"], a.mean(0), atol=1e-6)
    np.testing.assert_allclose(ds.meta.stats["action"]["std"], a.std(0), atol=1e-6)


@needs_lerobot
def test_delete_episodes_keeps_the_statistics_of_the_kept_episodes(store, export, tmp_path):
    root, video = export
    ds = LeRobotDataset("local/door", root=root)
    kept = delete_episodes(ds, [1], output_dir=tmp_path / "kept", repo_id="local/door_kept")
    assert (kept.meta.total_episodes, kept.meta.total_frames) == (2, 2 * STEPS)
    # Statistics recomputed from the episode table: present for every feature, and equal to
    # those of the kept episodes' values.
    stats = json.loads((tmp_path / "kept" / "meta" / "stats.json").read_text())
    assert set(stats) >= {"action", "observation.state", "observation.environment_state",
                          "observation.images.top", "next.reward"}
    rows = np.r_[0:STEPS, 2 * STEPS:3 * STEPS]
    a = values(store, "action")[rows].astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(stats["action"]["mean"], a.mean(0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], a.std(0), atol=1e-6)
    assert stats["action"]["count"] == [2 * STEPS]
    img = values(store, "img_top")[rows] / 255.0
    np.testing.assert_allclose(np.array(stats["observation.images.top"]["mean"]).ravel(),
                               img.mean(axis=(0, 1, 2)), atol=1e-6)
    again = LeRobotDataset("local/door_kept", root=tmp_path / "kept")
    assert len(again) == 2 * STEPS and int(again[STEPS]["episode_index"]) == 1
    np.testing.assert_array_equal(again[STEPS]["action"].numpy(), values(store, "action")[2 * STEPS].astype(np.float32))
    if video:
        frame = again[STEPS]["observation.images.top"].numpy()
        want = values(store, "img_top")[2 * STEPS].transpose(2, 0, 1) / 255.0
        assert np.abs(frame - want).mean() < 8 / 255


@needs_lerobot
def test_lerobot_train_runs_on_the_export(export, tmp_path):
    root, video = export
    train = pathlib.Path(sys.executable).parent / "lerobot-train"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "home")}
    r = subprocess.run([
        str(train), "--dataset.repo_id=local/door", f"--dataset.root={root}", "--policy.type=act",
        "--policy.device=cpu", "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
        "--policy.chunk_size=4", "--policy.n_action_steps=4", "--steps=3", "--batch_size=2", "--num_workers=0",
        "--log_freq=1", "--save_checkpoint=false", "--trackio.enable=false", f"--output_dir={tmp_path / 'train'}",
    ], capture_output=True, text=True, timeout=900, env=env)
    log = r.stdout + r.stderr
    assert r.returncode == 0, log[-4000:]
    assert "step:3" in log.replace(" ", "") or "step:3" in log, log[-2000:]


@needs_lerobot
def test_the_export_has_the_layout_lerobot_writes(store, export, tmp_path):
    """LeRobot's own writer, given the export's features and one episode of the same frames,
    writes the same info fields, video info keys, episode-table and data-file columns."""
    import pyarrow.parquet as pq

    root, video = export
    ours = json.loads((root / "meta" / "info.json").read_text())
    own = {k: v for k, v in ours["features"].items()
           if k not in ("timestamp", "frame_index", "episode_index", "index", "task_index")}
    ref = LeRobotDataset.create("local/ref", fps=ours["fps"], root=tmp_path / "ref", features=own,
                                robot_type=ours["robot_type"], use_videos=video)
    src = LeRobotDataset("local/door", root=root)
    for i in range(STEPS):
        item = src[i]
        frame = {k: item[k].numpy() for k in own if k in item}
        frame["observation.images.top"] = (frame["observation.images.top"].transpose(1, 2, 0) * 255).round().astype(np.uint8)
        for k in ("next.reward", "next.done", "next.success", "goal_achieved"):
            frame[k] = frame[k].reshape(1)
        ref.add_frame({**frame, "task": item["task"]})
    ref.save_episode()
    ref.finalize()
    theirs = json.loads((tmp_path / "ref" / "meta" / "info.json").read_text())
    assert set(ours) == set(theirs)
    for k in ("codebase_version", "fps", "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb",
              "data_path", "video_path", "robot_type"):
        assert ours[k] == theirs[k], k
    for name, ft in theirs["features"].items():
        assert {k: v for k, v in ours["features"][name].items() if k != "info"} == \
            {k: v for k, v in ft.items() if k != "info"}, name
        if "info" in ft:
            # The export records LeRobot's encoder settings, backend and extra options included.
            assert set(ours["features"][name]["info"]) == set(ft["info"]), name
            for k in ("video.codec", "video.pix_fmt", "video.fps", "video.g", "video.crf", "is_depth_map"):
                assert ours["features"][name]["info"][k] == ft["info"][k], (name, k)
    episodes = "meta/episodes/chunk-000/file-000.parquet"
    assert pq.read_schema(root / episodes).names == pq.read_schema(tmp_path / "ref" / episodes).names
    data = "data/chunk-000/file-000.parquet"
    assert pq.read_schema(root / data).names == pq.read_schema(tmp_path / "ref" / data).names


def test_info_json_matches_the_one_lerobot_writes(export):
    """Key by key against LeRobot 0.7.1's own info.json for a dataset of the same features,
    fps and robot type (reference_lerobot.py). The counts differ by design (the reference holds
    2 episodes, the export 3): they are compared by type and by their agreement with `splits`."""
    root, video = export
    ref = json.loads(REFERENCE.read_text())
    assert ref["lerobot"] == "0.7.1"
    theirs = ref["video" if video else "images"]
    ours = json.loads((root / "meta" / "info.json").read_text())
    assert sorted(ours) == sorted(theirs)
    counts = ("total_episodes", "total_frames", "splits")
    for k in sorted(set(theirs) - set(counts) - {"features"}):
        assert ours[k] == theirs[k], k
    for info in (ours, theirs):
        assert all(type(info[k]) is int for k in counts[:2]), info
        assert info["splits"] == {"train": f"0:{info['total_episodes']}"}
    assert (ours["total_episodes"], ours["total_frames"]) == (EPISODES, N)
    # The features: the same names with the same dtype, shape, names and (video) encoder info,
    # LeRobot's own columns (timestamp, the indices) included.
    assert sorted(ours["features"]) == sorted(theirs["features"])
    for name, ft in theirs["features"].items():
        assert sorted(ours["features"][name]) == sorted(ft), name
        for k, v in ft.items():
            assert ours["features"][name][k] == v, (name, k)
