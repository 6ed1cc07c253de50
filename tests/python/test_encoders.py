"""dexforge.Encoder: the native encoders from Python, numpy in and out, against the reference
libraries' features in sdk/encoders/tests/fixtures (scripts/gen_encoder_fixtures.py)."""
import json
import pathlib
import sys

import numpy as np
import pytest

import dexforge

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "scripts"))
from encoder_frames import frames  # noqa: E402

FIX = pathlib.Path(__file__).resolve().parents[2] / "sdk" / "encoders" / "tests" / "fixtures"


def test_encoders_match_the_reference_features():
    m = json.loads((FIX / "manifest.json").read_text())
    f = m["frames"]
    px = frames(f["n"], f["height"], f["width"])
    for case in m["cases"]:
        feature = case["feature"] if case["feature"] != "pool" else None
        enc = dexforge.Encoder(case["encoder"], str(FIX / case["checkpoint"]), heads=case.get("heads"), feature=feature)
        if "pos_resize" in case:
            continue  # the position-resize override is a Rust-side option
        got = enc.encode(px)
        assert got.dtype == np.float32 and got.shape == (f["n"], enc.dim)
        want = np.asarray(case["features"], dtype=np.float32).reshape(got.shape)
        assert np.abs(got - want).max() <= 1e-4, case["name"]
        assert enc.id.startswith(case["encoder"])


def test_bad_frames_and_files_raise_value_error():
    enc = dexforge.Encoder("r3m-resnet50", str(FIX / "r3m.pt"))
    with pytest.raises(ValueError, match="RGB"):
        enc.encode(np.zeros((1, 8, 8, 4), np.uint8))
    with pytest.raises(ValueError, match="vit_dino.pth"):
        dexforge.Encoder("r3m-resnet50", str(FIX / "vit_dino.pth"))
