"""Generates the benchmark's hand-motion sequence: 21 keypoints (MediaPipe/OpenPose order) of
a human-sized hand doing slow, natural open/close, pinch and spread motions, 1,200 frames at
30 fps, saved as retarget/bench/hand_motion.npy in the wrist frame that dex-retargeting's robot
hands are built for (fingers along +z, palm facing +x, thumb side +y), so that the vectors are
ones the robot can reach. Deterministic (fixed seed): rerunning it gives the same file.

    python3 scripts/gen_hand_motion.py
"""
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
T, FPS = 1200, 30.0
rng = np.random.default_rng(7)

# Finger bases (MCP; thumb CMC) in the wrist frame (m), and phalanx lengths.
BASES = {
    "thumb": np.array([0.025, -0.015, 0.025]),
    "index": np.array([0.022, 0.0, 0.085]),
    "middle": np.array([0.0, 0.0, 0.09]),
    "ring": np.array([-0.02, 0.0, 0.085]),
    "little": np.array([-0.038, 0.0, 0.075]),
}
LENGTHS = {
    "thumb": [0.04, 0.032, 0.028],
    "index": [0.042, 0.025, 0.022],
    "middle": [0.046, 0.028, 0.024],
    "ring": [0.043, 0.027, 0.023],
    "little": [0.034, 0.02, 0.019],
}


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def finger(base, lengths, spread, flex, thumb=False):
    """Joint positions of one finger: base, then each phalanx end."""
    pts = [base]
    # Fingers curl about x (towards +y, the palm side); the thumb is tilted across the palm.
    r = rot_y(spread)
    if thumb:
        r = rot_y(0.9 + spread) @ rot_x(-0.4)
    direction = np.array([0.0, 0.0, 1.0])
    angle = 0.0
    p = base
    for k, length in enumerate(lengths):
        angle += flex[k]
        d = r @ rot_x(angle) @ direction
        p = p + length * d
        pts.append(p)
    return pts


frames = np.zeros((T, 21, 3))
t = np.arange(T) / FPS
phase = rng.uniform(0, 2 * np.pi, size=5)
for i in range(T):
    # A slow grasp cycle (about 4 s), a pinch now and then, and small tremor.
    grasp = 0.5 - 0.5 * np.cos(2 * np.pi * t[i] / 4.0)
    pinch = max(0.0, np.sin(2 * np.pi * t[i] / 9.0)) ** 2
    kp = [np.zeros(3)]
    for f, name in enumerate(["thumb", "index", "middle", "ring", "little"]):
        curl = grasp * (0.9 + 0.1 * np.sin(phase[f] + t[i]))
        if name in ("thumb", "index"):
            curl = max(curl, 0.6 * pinch)
        flex = -np.array([0.9, 1.1, 0.7]) * curl  # rot_x of a negative angle turns +z towards +y, the palm
        spread = (0.12 * (2 - f)) * (1 - grasp) * (0 if name == "thumb" else 1)
        pts = finger(BASES[name], LENGTHS[name], spread, flex, thumb=(name == "thumb"))
        kp.extend(pts)
    frames[i] = np.array(kp) + rng.normal(0, 0.0005, size=(21, 3))

# Built with the fingers curling towards +y and the thumb side +x; swapping x and y gives
# the saved frame (and makes it a right hand there).
frames = np.stack([frames[..., 1], frames[..., 0], frames[..., 2]], axis=-1)

out = ROOT / "retarget" / "bench" / "hand_motion.npy"
out.parent.mkdir(parents=True, exist_ok=True)
np.save(out, frames)
print(f"wrote {out}: {frames.shape}")
