"""What ``dexforge record`` does to a finished hand recording before it replays it into a task,
for recordings of your own::

    import dexforge.record as rec

    names = rec.hand_joints("orca-bottle")          # the columns a trajectory needs
    joints, wrists = rec.resample(joints, fps=30, rate=10, wrists=wrists)
    note = rec.check_targets("orca-bottle", joints)  # None, or how many are a little outside
    pose = rec.flange_targets("orca-bottle", wrists, seed=0)

``resample`` is ``--fps``: linear in the joints and wrist positions, slerp in the wrist
rotations, the last frame ending it. ``flange_targets`` is the twin's (``orca-*``) wrist-to-flange
mapping: the end effector moves as the wrist has moved since the first frame, from where the
reset with ``seed`` put it; its rows are the first 7 values (x, y, z, qw, qx, qy, qz) of the
actions ``dexforge record`` gives the task, the rest being the joints in ``hand_joints`` order.
Wrist poses are rows of (x, y, z, qw, qx, qy, qz), as ``dexforge retarget`` writes them.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from . import _native

__all__ = ["hand_joints", "joint_ranges", "resample", "check_targets", "flange_targets"]


def hand_joints(task: str) -> list[str]:
    """The joints of the hand ``task`` simulates, in the column order ``dexforge record``
    takes a trajectory in."""
    return [name for name, _, _ in _native.record_hand(task)]


def joint_ranges(task: str) -> np.ndarray:
    """The ranges (rad) of :func:`hand_joints`, (joints, 2): lower, upper."""
    return np.array([[lo, hi] for _, lo, hi in _native.record_hand(task)], dtype=np.float64)


def _rows(a, width: Optional[int] = None) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 2 or (width is not None and a.shape[1] != width):
        want = f"(frames, {width})" if width else "(frames, columns)"
        raise ValueError(f"expected an array of shape {want}, got {a.shape}")
    return a


def resample(joints, fps: float, rate: float, wrists=None) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """``joints`` (frames, joints) and ``wrists`` ((frames, 7) or None) recorded at ``fps``,
    resampled to ``rate`` frames per second (a task's control rate is ``1 / env.dt()``)."""
    w = None if wrists is None else _rows(wrists, 7)
    return _native.record_resample(_rows(joints), float(fps), float(rate), w)


def check_targets(task: str, joints) -> Optional[str]:
    """A note on the joint targets a little outside their ranges (they stop at their limits),
    or None; raises ``ValueError`` for one far outside (degrees given, another hand's joints)."""
    return _native.record_check_targets(task, _rows(joints))


def flange_targets(task: str, wrists, seed: int = 0) -> np.ndarray:
    """The twin task's end-effector (flange) targets, (frames, 7), for ``wrists`` (frames, 7),
    the first frame the origin, from the reset with ``seed``."""
    return _native.record_flange_targets(task, _rows(wrists, 7), int(seed))
