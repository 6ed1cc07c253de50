"""dexforge.RokokoReceiver: Rokoko Studio's live stream on 127.0.0.1, fed by this test."""
import json
import socket

import numpy as np
import pytest

import dexforge

FINGERS = ["Thumb", "Index", "Middle", "Ring", "Little"]


def packet(x: float) -> bytes:
    """A Studio v3 packet of a flat right hand (y up), its wrist at ``x``."""
    def bone(p):
        return {"position": {"x": p[0], "y": p[1], "z": p[2]}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    body = {"rightHand": bone([x, 0.0, 0.0])}
    for i, finger in enumerate(FINGERS):
        for k, seg in enumerate(["Proximal", "Medial", "Distal"]):
            body[f"right{finger}{seg}"] = bone([x - 0.04 + 0.02 * i, 0.01, 0.09 + 0.03 * k])
    actor = {"name": "a", "meta": {"hasGloves": True}, "body": body}
    return json.dumps({"version": 3, "fps": 30, "scene": {"timestamp": 0, "actors": [actor]}}).encode()


def test_poll_gives_the_frames_received_and_counts_bad_packets():
    rx = dexforge.RokokoReceiver(port=0, host="127.0.0.1", capacity=8)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for data in [packet(0.1), b"garbage", packet(0.2)]:
        tx.sendto(data, ("127.0.0.1", rx.port))
    frames = np.zeros((0, 21, 3))
    for _ in range(100):
        frames = np.concatenate([frames, rx.poll(0.05)])
        if rx.packets == 3:
            break
    assert frames.shape == (2, 21, 3)
    # Wrists at x = 0.1 and 0.2; Studio's y up becomes z up: the index base (y-up
    # (x - 0.02, 0.01, 0.09)) is at (x - 0.02, 0.09, 0.01).
    np.testing.assert_allclose(frames[:, 0, 0], [0.1, 0.2])
    np.testing.assert_allclose(frames[0, 5], [0.08, 0.09, 0.01])
    assert rx.errors["bad json"] == 1 and sum(rx.errors.values()) == 1
    assert rx.last_errors[0].startswith("packet 2 from 127.0.0.1:")
    assert rx.poll(0.0).shape == (0, 21, 3)
    with pytest.raises(ValueError, match="timeout"):
        rx.poll(float("nan"))
    with pytest.raises(ValueError, match="hand"):
        dexforge.RokokoReceiver(port=0, hand="both")
