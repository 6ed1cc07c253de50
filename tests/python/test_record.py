"""``dexforge.record`` is what ``dexforge record`` does to a finished recording: the CLI's
recorded actions on a twin task are the Python package's resampled joints and flange targets."""
import subprocess

import numpy as np
import pytest
import zarr

import dexforge.record as rec

TASK = "orca-bottle"


def recording(n: int):
    """``n`` frames: the hand's joints swinging inside their ranges, the wrist drifting 2 cm and
    turning 0.2 rad about its z axis."""
    ranges = rec.joint_ranges(TASK)
    mid, half = ranges.mean(axis=1), 0.5 * (ranges[:, 1] - ranges[:, 0])
    s = np.linspace(0.0, 1.0, n)[:, None]
    joints = mid + 0.3 * half * np.sin(2 * np.pi * s)
    a = 0.2 * s[:, 0]
    wrists = np.zeros((n, 7))
    wrists[:, 0] = 0.02 * s[:, 0]
    wrists[:, 2] = 0.01 * s[:, 0]
    wrists[:, 3], wrists[:, 6] = np.cos(a / 2), np.sin(a / 2)
    return joints, wrists


def test_the_cli_records_the_resampled_joints_and_flange_targets(dexforge_bin, tmp_path):
    fps, rate = 30.0, 10.0  # the twin's control rate
    joints, wrists = recording(31)
    np.save(tmp_path / "traj.npy", joints)
    np.save(tmp_path / "traj.wrist.npy", wrists)
    ds = tmp_path / "rec.zarr"
    # float64 storage, so that the stored actions are the computed ones to the last bit (a
    # default store keeps them as float32, executed rounded).
    r = subprocess.run([dexforge_bin, "record", TASK, str(tmp_path / "traj.npy"), "--out", str(ds), "--fps", str(fps),
                        "--dtype", "float64"], check=True, capture_output=True, text=True)
    j, w = rec.resample(joints, fps, rate, wrists=wrists)
    assert j.shape == (11, joints.shape[1]) and w.shape == (11, 7)
    assert f"resampled to {len(j)} control steps" in r.stderr, r.stderr
    assert rec.check_targets(TASK, j) is None
    actions = zarr.open(str(ds), mode="r")["data/action"][:]
    # The twin's action: the flange target, then the hand joints in hand_joints order.
    assert actions.shape == (len(j), 7 + j.shape[1])
    np.testing.assert_array_equal(actions[:, 7:], j)
    # The wrist rows' quaternions round-trip through (w, x, y, z): equal to the last bits or so.
    np.testing.assert_allclose(actions[:, :7], rec.flange_targets(TASK, w, seed=0), rtol=0, atol=1e-12)


def test_resampling_is_linear_between_frames_and_ends_on_the_last():
    joints, wrists = recording(7)
    j, w = rec.resample(joints, 3.0, 10.0, wrists=wrists)
    # 7 frames at 3 fps span 2 s: 21 frames at 10 Hz, frame k at input time 0.3 k.
    assert j.shape[0] == 21
    t = np.arange(21) * 0.3
    for c in range(joints.shape[1]):
        np.testing.assert_allclose(j[:, c], np.interp(t, np.arange(7), joints[:, c]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, :3], np.stack([np.interp(t, np.arange(7), wrists[:, k]) for k in range(3)], 1),
                               rtol=0, atol=1e-12)
    # The turn about z grows evenly (slerp): angle 2 atan2(qz, qw) against time.
    angle = 2 * np.arctan2(w[:, 6], w[:, 3])
    np.testing.assert_allclose(angle, 0.2 * t / 6.0, rtol=0, atol=1e-9)
    # At the same rate every frame but the last is its own (the last is the step from the one
    # before taken whole, x + (y - x) * 1, equal to the last bit or so).
    same, none = rec.resample(joints, 10.0, 10.0)
    np.testing.assert_array_equal(same[:-1], joints[:-1])
    np.testing.assert_allclose(same[-1], joints[-1], rtol=0, atol=1e-15)
    assert none is None


def test_bad_input_is_refused_with_the_reason():
    joints, wrists = recording(5)
    with pytest.raises(ValueError, match="rate must be positive"):
        rec.resample(joints, 0.0, 10.0)
    with pytest.raises(ValueError, match="4 wrist poses for 5 frames"):
        rec.resample(joints, 30.0, 10.0, wrists=wrists[:4])
    with pytest.raises(ValueError, match="shape"):
        rec.flange_targets(TASK, wrists[:, :6])
    with pytest.raises(ValueError, match="degrees given"):
        rec.check_targets(TASK, np.degrees(joints) + 90.0)
    with pytest.raises(ValueError, match="not a twin"):
        rec.flange_targets("door", wrists)
    # A little outside is a note (the joint stops at its limit), not an error.
    near = joints.copy()
    near[2, 0] = rec.joint_ranges(TASK)[0, 1] + 0.01
    note = rec.check_targets(TASK, near)
    assert note.startswith("1 joint targets are outside") and "frame 2" in note, note
