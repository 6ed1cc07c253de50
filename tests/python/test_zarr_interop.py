"""Replay buffers as Diffusion Policy's tools write and read them: a store written by
zarr-python 2 with ReplayBuffer's conventions (Blosc lz4) is read by dexforge, appended to by
`dexforge record`, and read back by zarr 2 and zarr 3 with every earlier value intact; so is
a zarr v2 store that zarr 3 writes with zstd and gzip, and a zarr v3 store that zarr 3 writes
in its default format. A store dexforge makes (float32 reals, bool flags) loads in zarr 2 as
ReplayBuffer loads it. zarr 2 runs in its own virtualenv (scripts/test-env-zarr2.sh); this
file runs in the main one (zarr 3)."""
import json
import pathlib
import subprocess

import numcodecs
import numpy as np
import pytest
import zarr

ROOT = pathlib.Path(__file__).resolve().parents[2]
ZARR2 = ROOT / ".dexforge" / "venv-zarr2" / "bin" / "python"
CLIENT = pathlib.Path(__file__).with_name("zarr2_client.py")
FLAGS = ("goal_achieved", "success")


def zarr2(*args):
    assert ZARR2.exists(), f"{ZARR2} is missing: run bash scripts/test-env-zarr2.sh"
    r = subprocess.run([str(ZARR2), str(CLIENT), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def run(*args):
    return subprocess.run([*map(str, args)], capture_output=True, text=True)


@pytest.fixture
def traj(tmp_path):
    steps = 12
    t = np.zeros((steps, 24))
    t[:, 2:] = np.linspace(0.0, 0.3, steps)[:, None]
    path = tmp_path / "traj.npy"
    np.save(path, t)
    return path, steps


def record(dexforge_bin, traj, store, *extra):
    r = run(dexforge_bin, "record", "door", traj, "--out", store, "--cameras", "top", "--size", "16", *extra)
    assert r.returncode == 0, r.stderr
    return r


def recorded_tails(dexforge_bin, traj, tmp_path):
    """The keys and per-step shapes `dexforge record door --cameras top` writes."""
    scratch = tmp_path / "scratch.zarr"
    record(dexforge_bin, traj, scratch)
    g = zarr.open_group(str(scratch), mode="r")
    return {k: list(a.shape[1:]) for k, a in g["data"].arrays()}


@pytest.mark.parametrize("reals,flags", [("float64", "float64"), ("float32", "bool")])
def test_record_appends_to_a_zarr2_replay_buffer_that_zarr2_and_zarr3_read_back(
        dexforge_bin, tmp_path, traj, reals, flags):
    traj, steps = traj
    tails = recorded_tails(dexforge_bin, traj, tmp_path)
    dtypes = {k: "uint8" if k.startswith("img_") else flags if k in FLAGS else reals for k in tails}
    # Chunks that cut across episodes (action), one step (images) and the whole array.
    chunks = {k: 7 if k == "action" else 1 if k.startswith("img_") else 13 for k in tails}
    spec = {"ends": [5, 13], "arrays": {k: [dtypes[k], tails[k], chunks[k]] for k in tails}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    store = tmp_path / "dp.zarr"
    zarr2("write", store, tmp_path / "spec.json")
    before = np.load(str(store) + ".npz")

    info = run(dexforge_bin, "dataset", "info", store)
    assert info.returncode == 0, info.stderr
    assert "2 episodes, 13 steps" in info.stdout, info.stdout
    record(dexforge_bin, traj, store)

    report = json.loads(zarr2("check", store, str(store) + ".npz", 2))
    assert report["episode_ends"] == [5, 13, 13 + steps]
    for k, a in report["arrays"].items():
        assert a["dtype"] == dtypes[k], (k, a)
        assert a["shape"][0] == 13 + steps
        assert a["chunks"][0] == chunks[k], (k, a)
        assert a["compressor"]["id"] == "blosc" and a["compressor"]["cname"] == "lz4", (k, a)
    # The appended door episode is the recording, not fill values: its actions move.
    assert report["arrays"]["action"]["new_mean"] != 0.0

    g = zarr.open_group(str(store), mode="r", zarr_format=2)
    assert list(g["meta/episode_ends"][:]) == [5, 13, 13 + steps]
    for k in tails:
        np.testing.assert_array_equal(g["data"][k][:13], before[k], err_msg=k)


def test_a_zarr2_store_written_by_zarr3_with_zstd_and_gzip_is_appended_to(dexforge_bin, tmp_path, traj):
    traj, steps = traj
    tails = recorded_tails(dexforge_bin, traj, tmp_path)
    store = tmp_path / "z3.zarr"
    root = zarr.open_group(str(store), mode="w", zarr_format=2)
    data = root.create_group("data")
    rng = np.random.default_rng(3)
    values = {}
    for i, (k, tail) in enumerate(sorted(tails.items())):
        dtype = np.uint8 if k.startswith("img_") else np.float64
        v = (rng.integers(0, 256, (9, *tail)) if dtype == np.uint8 else rng.normal(size=(9, *tail))).astype(dtype)
        codec = numcodecs.Zstd(level=3) if i % 2 else numcodecs.GZip(level=5)
        a = data.create_array(k, shape=v.shape, chunks=(4, *tail), dtype=dtype, compressors=codec)
        a[:] = v
        values[k] = v
    ends = root.create_group("meta").create_array("episode_ends", shape=(2,), chunks=(2,), dtype=np.int64)
    ends[:] = [4, 9]
    record(dexforge_bin, traj, store)
    g = zarr.open_group(str(store), mode="r", zarr_format=2)
    assert list(g["meta/episode_ends"][:]) == [4, 9, 9 + steps]
    for k, v in values.items():
        np.testing.assert_array_equal(g["data"][k][:9], v, err_msg=k)
        assert g["data"][k].shape[0] == 9 + steps


def test_a_zarr3_store_in_its_default_v3_format_is_read_appended_to_and_read_back(dexforge_bin, tmp_path, traj):
    traj, steps = traj
    tails = recorded_tails(dexforge_bin, traj, tmp_path)
    store = tmp_path / "v3.zarr"
    # zarr 3's defaults: zarr v3, zstd; the dtypes Diffusion Policy and LeRobot store.
    root = zarr.open_group(str(store), mode="w")
    data = root.create_group("data")
    rng = np.random.default_rng(5)
    values = {}
    for k, tail in sorted(tails.items()):
        if k.startswith("img_"):
            v = rng.integers(0, 256, (9, *tail)).astype(np.uint8)
        elif k in FLAGS:
            v = rng.random((9, *tail)) > 0.5
        else:
            v = rng.normal(size=(9, *tail)).astype(np.float64 if k == "state" else np.float32)
        a = data.create_array(k, shape=v.shape, chunks=(4, *tail), dtype=v.dtype)
        a[:] = v
        values[k] = v
    ends = root.create_group("meta").create_array("episode_ends", shape=(2,), chunks=(2,), dtype=np.int64)
    ends[:] = [4, 9]
    root.attrs["owner"] = "zarr-python"
    assert (store / "zarr.json").is_file() and not (store / ".zgroup").exists()

    info = run(dexforge_bin, "dataset", "info", store)
    assert info.returncode == 0, info.stderr
    assert "2 episodes, 9 steps" in info.stdout and "zarr v3" in info.stdout, info.stdout
    # Asked for float64 in zarr v2, the store keeps its own format and dtypes.
    record(dexforge_bin, traj, store, "--zarr-format", "2", "--dtype", "float64")
    assert not (store / ".zgroup").exists()

    g = zarr.open_group(str(store), mode="r")
    assert g.metadata.zarr_format == 3
    assert list(g["meta/episode_ends"][:]) == [4, 9, 9 + steps]
    assert g.attrs["owner"] == "zarr-python" and g.attrs["task"] == "door"
    for k, v in values.items():
        a = g["data"][k]
        assert a.metadata.zarr_format == 3 and a.dtype == v.dtype, (k, a.dtype)
        assert a.shape[0] == 9 + steps, (k, a.shape)
        np.testing.assert_array_equal(a[:9], v, err_msg=k)
    # The appended episode is the recording: its actions move, its state is the door's.
    assert np.abs(g["data/action"][9:]).max() > 0.0
    assert np.isfinite(g["data/state"][9:]).all()


def test_a_default_store_holds_float32_and_bool_that_replay_buffer_loads_and_episodes_replay(
        dexforge_bin, tmp_path, traj):
    traj, steps = traj
    store = tmp_path / "new.zarr"
    record(dexforge_bin, traj, store)
    record(dexforge_bin, traj, store, "--seed", "3")
    out = tmp_path / "loaded.npz"
    dtypes = json.loads(zarr2("load", store, out))
    assert dtypes == {
        "action": "float32", "proprio": "float32", "reward": "float32",
        "goal_achieved": "bool", "success": "bool", "state": "float64", "img_top": "uint8",
    }, dtypes
    loaded = np.load(out)
    assert list(loaded["episode_ends"]) == [steps, 2 * steps]
    g = zarr.open_group(str(store), mode="r", zarr_format=2)
    for k in dtypes:
        np.testing.assert_array_equal(loaded[k], g["data"][k][:], err_msg=k)
    # The float32 actions are the ones executed: each episode replays to its stored outcome.
    for k in (0, 1):
        r = run(dexforge_bin, "replay", "door", store, "--episode", k)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["reproduced"] is True, r.stdout


def test_a_v3_store_dexforge_makes_is_read_by_zarr3(dexforge_bin, tmp_path, traj):
    traj, steps = traj
    store = tmp_path / "made.zarr"
    record(dexforge_bin, traj, store, "--zarr-format", "3")
    record(dexforge_bin, traj, store)
    assert not (store / ".zgroup").exists()
    g = zarr.open_group(str(store), mode="r")
    assert g.metadata.zarr_format == 3 and g.attrs["task"] == "door"
    assert list(g["meta/episode_ends"][:]) == [steps, 2 * steps]
    dtypes = {k: str(a.dtype) for k, a in g["data"].arrays()}
    assert dtypes["action"] == "float32" and dtypes["success"] == "bool" and dtypes["state"] == "float64", dtypes
    # Both recordings replay the same trajectory from the same seed: the same values.
    for k, a in g["data"].arrays():
        np.testing.assert_array_equal(a[:steps], a[steps:], err_msg=k)
