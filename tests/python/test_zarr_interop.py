"""Replay buffers as Diffusion Policy's tools write and read them: a store written by
zarr-python 2 with ReplayBuffer's conventions (Blosc lz4) is read by dexforge, appended to by
`dexforge record`, and read back by zarr 2 and zarr 3 with every earlier value intact; so is
a zarr v2 store that zarr 3 writes with zstd and gzip. zarr 2 runs in its own virtualenv
(scripts/test-env-zarr2.sh); this file runs in the main one (zarr 3)."""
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


def record(dexforge_bin, traj, store):
    r = run(dexforge_bin, "record", "door", traj, "--out", store, "--cameras", "top", "--size", "16")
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
