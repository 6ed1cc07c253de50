"""`dexforge.teleop.Session` with a synthetic hand source: episodes recorded from Python replay
from their stored initial state to the same outcome, a silent source pauses the recording, the
same samples give the same episode, and a bad sample is an error naming the step."""
import json
import pathlib
import subprocess

import numpy as np
import pytest
import zarr

import dexforge
import dexforge.teleop

KEYPOINTS = np.load(pathlib.Path(__file__).resolve().parents[2] / "examples" / "data" / "keypoints.npy")


def frames(gap=()):
    """The shipped keypoint recording as a source, one frame per call; `None` at the calls in
    `gap` (the glove gone)."""
    state = {"k": 0}

    def source():
        k = state["k"]
        state["k"] += 1
        if k in gap:
            return None
        return KEYPOINTS[min(k, len(KEYPOINTS) - 1)], None

    return source


def test_a_python_source_records_episodes_that_replay(dexforge_bin, tmp_path):
    out = tmp_path / "door.zarr"
    s = dexforge.teleop.Session("door", frames(), out=str(out), seed=3)
    assert s.step() == "stepped"
    s.start()
    assert s.run(60) == {"stepped": 60}
    assert s.status()["recording"] == 60 and "door_open" in s.status()["conditions"]
    assert s.stop() == 0
    s.start()
    s.run(5)
    assert s.discard() and s.status()["stored"] == 1
    g = zarr.open_group(str(out), mode="r", zarr_format=2)
    assert list(g["meta/episode_ends"][:]) == [60]
    r = subprocess.run([dexforge_bin, "replay", "door", str(out), "--episode", "0"], check=True,
                       capture_output=True, text=True)
    assert json.loads(r.stdout.strip().splitlines()[-1])["reproduced"] is True
    # The same samples give the same stored actions.
    out2 = tmp_path / "again.zarr"
    s2 = dexforge.teleop.Session("door", frames(), out=str(out2), seed=3)
    s2.step()
    s2.start()
    s2.run(60)
    s2.stop()
    np.testing.assert_array_equal(zarr.open_group(str(out2), mode="r", zarr_format=2)["data/action"][:],
                                  g["data/action"][:])


def test_a_silent_source_waits_then_pauses_the_recording(tmp_path):
    s = dexforge.teleop.Session("door", frames(gap=range(10, 60)), out=str(tmp_path / "d.zarr"), dropout=0.105)
    s.start()
    counts = s.run(80)
    # 10 steps, then the last targets are held for the dropout time (10 more control steps of
    # 0.01 s)
    # and the recording waits until samples come back.
    assert counts["stepped"] == 10 + 10 + 20 and counts["dropout"] == 40, counts
    assert s.stop() == 0


def test_no_sample_yet_waits_and_bad_samples_name_the_step(tmp_path):
    s = dexforge.teleop.Session("door", lambda: None)
    assert s.step() == "waiting"
    with pytest.raises(ValueError, match="no hand sample yet"):
        s.set_origin()
    with pytest.raises(ValueError, match="store"):
        s.start()  # nothing to record into
    bad = dexforge.teleop.Session("door", lambda: (np.zeros((20, 3)), None))
    with pytest.raises(ValueError, match=r"source\(\) at step 0: keypoints must be 21 rows"):
        bad.step()
    wrist = dexforge.teleop.Session("door", lambda: (KEYPOINTS[0], (0, 0, 0, 0, 0, 0, 0)))
    with pytest.raises(ValueError, match="step 0: the wrist quaternion"):
        wrist.step()
    # A non-finite sample is counted, never fatal.
    nan = dexforge.teleop.Session("door", lambda: (np.full((21, 3), np.nan), None))
    assert nan.step() == "waiting" and nan.status()["malformed"] == 1
    with pytest.raises(ValueError, match="unknown task|no task|not a task"):
        dexforge.teleop.Session("no-such-task", lambda: None)
