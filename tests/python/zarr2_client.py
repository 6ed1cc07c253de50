"""Run by the zarr-python 2 virtualenv (.dexforge/venv-zarr2): writes and reads replay buffers
the way Diffusion Policy's ReplayBuffer does on zarr 2 (`save_to_path` of an in-memory buffer:
data arrays Blosc lz4 level 5 without shuffle, chunked on time only; meta/episode_ends one
chunk with zarr's default compressor).

    python zarr2_client.py write STORE SPEC.json   # SPEC: {"ends": [...], "arrays": {key: [dtype, tail, chunk]}}
    python zarr2_client.py check STORE VALUES.npz OLD_EPISODES
    python zarr2_client.py load STORE OUT.npz       # ReplayBuffer.copy_from_path's reads
"""
import json
import sys

import numcodecs
import numpy as np
import zarr

# ReplayBuffer.resolve_compressor('default').
COMPRESSOR = numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.NOSHUFFLE)


def write(store, spec_path):
    spec = json.loads(open(spec_path).read())
    ends = np.array(spec["ends"], dtype=np.int64)
    steps = int(ends[-1])
    rng = np.random.default_rng(7)
    root = zarr.group(zarr.DirectoryStore(store))
    meta = root.create_group("meta", overwrite=True)
    meta.array(name="episode_ends", data=ends, shape=ends.shape, chunks=ends.shape)
    data = root.create_group("data", overwrite=True)
    values = {}
    for key, (dtype, tail, chunk) in spec["arrays"].items():
        shape = (steps, *tail)
        if dtype == "bool":
            v = rng.random(shape) > 0.5
        elif dtype == "uint8":
            v = rng.integers(0, 256, shape, dtype=np.uint8)
        else:
            v = rng.uniform(-1.0, 1.0, shape).astype(dtype)
        data.array(name=key, data=v, chunks=(chunk, *tail), compressor=COMPRESSOR)
        values[key] = v
    np.savez(store + ".npz", episode_ends=ends, **values)


def check(store, values_path, old_episodes):
    old = np.load(values_path)
    root = zarr.open(store, mode="r")
    ends = root["meta"]["episode_ends"][:]
    # ReplayBuffer.__init__'s own check: every array covers the last episode end.
    for key, arr in root["data"].items():
        assert arr[: ends[-1]].shape[0] == ends[-1], key
    assert list(ends[:old_episodes]) == list(old["episode_ends"]), (ends, old["episode_ends"])
    n_old = int(old["episode_ends"][-1])
    report = {"episode_ends": [int(e) for e in ends], "arrays": {}}
    for key, arr in root["data"].items():
        v = arr[:]
        if key in old.files:
            np.testing.assert_array_equal(v[:n_old], old[key], err_msg=f"data/{key}: earlier values")
        new = v[n_old : ends[-1]]
        assert np.isfinite(new.astype(np.float64)).all(), key
        report["arrays"][key] = {
            "dtype": str(arr.dtype),
            "shape": list(arr.shape),
            "chunks": list(arr.chunks),
            "compressor": arr.compressor.get_config() if arr.compressor else None,
            "new_mean": float(new.astype(np.float64).mean()),
        }
    print(json.dumps(report))


def load(store, out):
    """What ReplayBuffer.copy_from_path(store) reads on zarr 2: every meta and data array whole
    into memory (numpy arrays of the stored dtypes), its checks on episode_ends; the arrays are
    saved to OUT and their dtypes printed."""
    src = zarr.group(zarr.DirectoryStore(store))
    meta = {k: v[:] for k, v in src["meta"].items()}
    data = {k: v[:] for k, v in src["data"].items()}
    ends = meta["episode_ends"]
    assert ends.dtype == np.int64 and (np.diff(ends) > 0).all(), ends
    for key, v in data.items():
        assert v.shape[0] == ends[-1], (key, v.shape, ends[-1])
    np.savez(out, episode_ends=ends, **data)
    print(json.dumps({k: str(v.dtype) for k, v in data.items()}))


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "load":
        load(sys.argv[2], sys.argv[3])
    else:
        check(sys.argv[2], sys.argv[3], int(sys.argv[4]))
