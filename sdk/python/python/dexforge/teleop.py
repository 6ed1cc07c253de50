"""Teleoperation from Python: a hand source of your own (a webcam hand tracker, a headset's
hand joints, a synthetic trajectory) drives a task's hand in the simulation, as the glove
does in ``dexforge teleop``, and the episodes are recorded as ``dexforge demos`` records them::

    import dexforge.teleop

    def source():
        return keypoints, None          # 21 x 3 keypoints (metres); or None for no new sample

    s = dexforge.teleop.Session("door", source, out="door_teleop.zarr")
    s.start()
    for _ in range(200):
        s.step()
    s.stop()                            # the episode's index in the store

The frames become actions exactly as ``dexforge record`` and ``dexforge teleop`` make them
(vector retargeting of the fingers, the wrist pose moving the base); a stored episode replays
from its initial state with ``dexforge replay``.
"""
from __future__ import annotations

from ._native import TeleopSession

__all__ = ["Session"]


class Session(TeleopSession):
    """A teleoperation session on ``task`` (a name or task file), its samples from
    ``source()`` once per control step: ``None`` or ``(keypoints, wrist)``, ``wrist`` the
    tracker's pose as ``(x, y, z, qw, qx, qy, qz)`` or ``None``. Keywords: ``out`` (the store),
    ``seed``, ``scale`` (wrist translation), ``dropout`` (seconds without a sample before a
    recording pauses), ``cameras`` and ``size`` (frames recorded), ``hold_base``. Methods:
    ``step()``, ``run(steps)``, ``start()``, ``stop()``, ``discard()``, ``reset()``,
    ``set_origin()``, ``status()``, ``observation()``; ``paused`` pauses it."""

    def run(self, steps: int) -> dict:
        """Takes ``steps`` control steps; how many ended each way (``stepped``, ``waiting``,
        ``dropout``, ``paused``)."""
        counts: dict = {}
        for _ in range(int(steps)):
            r = self.step()
            counts[r] = counts.get(r, 0) + 1
        return counts
