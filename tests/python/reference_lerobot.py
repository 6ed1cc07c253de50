"""The `meta/info.json` LeRobot itself writes for a dataset with a dexforge export's features;
the fixture tests/python/test_lerobot.py compares `dexforge dataset export --lerobot` with.

Runs in an environment with lerobot==0.7.1 (docs/reference/datasets.md, LeRobot: the command
there). It records two door episodes with `dexforge record` (top camera, 64 x 64), exports
them with and without `--video`, and for each export creates a `LeRobotDataset` with the
export's features, fps and robot type, adds two episodes of frames of those shapes and dtypes,
and keeps the `meta/info.json` LeRobot wrote. Both are written, with the LeRobot version, to
tests/python/fixtures/lerobot_info_reference.json (or the path given as the first argument).

    DEXFORGE_BIN=target/release/dexforge /tmp/lerobot/bin/python tests/python/reference_lerobot.py
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

ROOT = pathlib.Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "python" / "fixtures" / "lerobot_info_reference.json"
# LeRobot's own columns: it adds them to every dataset it creates.
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
STEPS, EPISODES, SIZE = 12, 2, 64


def export(dexforge: str, tmp: pathlib.Path, video: bool) -> pathlib.Path:
    """Two door episodes recorded and exported as LeRobot's layout; the export's folder."""
    store = tmp / "demo.zarr"
    if not store.exists():
        traj = np.zeros((STEPS, 24))
        traj[:, 2:] = np.linspace(0.0, 0.3, STEPS)[:, None]
        np.save(tmp / "traj.npy", traj)
        for seed in range(EPISODES):
            subprocess.run([dexforge, "record", "door", str(tmp / "traj.npy"), "--out", str(store),
                            "--cameras", "top", "--size", str(SIZE), "--seed", str(seed)],
                           check=True, capture_output=True)
    out = tmp / ("export-video" if video else "export-images")
    subprocess.run([dexforge, "dataset", "export", str(store), "--lerobot", str(out)]
                   + (["--video"] if video else []), check=True, capture_output=True)
    return out


def frame(features: dict, step: int) -> dict:
    """One frame of every feature, of its dtype and shape (deterministic values)."""
    rng = np.random.default_rng(step)
    out = {}
    for name, ft in features.items():
        shape = tuple(ft["shape"])
        if ft["dtype"] in ("image", "video"):
            out[name] = rng.integers(0, 256, size=shape, dtype=np.uint8)
        elif ft["dtype"] == "bool":
            out[name] = np.array([step % STEPS == STEPS - 1] * int(np.prod(shape))).reshape(shape)
        else:
            out[name] = rng.standard_normal(shape).astype(ft["dtype"])
    return out


def reference_info(ours: dict, root: pathlib.Path, video: bool) -> dict:
    """The info.json LeRobot writes for a dataset with `ours`' features, fps and robot type."""
    features = {k: v for k, v in ours["features"].items() if k not in DEFAULT_COLUMNS}
    ds = LeRobotDataset.create("local/reference", fps=ours["fps"], root=root, features=features,
                               robot_type=ours["robot_type"], use_videos=video)
    for episode in range(EPISODES):
        for t in range(STEPS):
            ds.add_frame({**frame(features, episode * STEPS + t), "task": "door"})
        ds.save_episode()
    ds.finalize()
    return json.loads((root / "meta" / "info.json").read_text())


def main() -> None:
    import lerobot

    dexforge = os.environ.get("DEXFORGE_BIN", str(ROOT / "target" / "release" / "dexforge"))
    path = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else FIXTURE
    result = {"lerobot": lerobot.__version__, "episodes": EPISODES, "steps": STEPS}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for video in (False, True):
            ours = json.loads((export(dexforge, tmp, video) / "meta" / "info.json").read_text())
            key = "video" if video else "images"
            result[key] = reference_info(ours, tmp / f"reference-{key}", video)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
