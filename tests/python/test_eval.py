"""The scoring protocol from Python: a spec given as a dict runs into the same report the CLI
writes, and a Python policy (any callable) is scored in the protocol's batched rollouts, its
mistakes named."""
import numpy as np
import pytest

import dexforge
import dexforge.eval
from conftest import outcome, short_run


def test_run_from_a_dict_writes_the_report(tmp_path):
    spec = {"tasks": ["relocate"], "encoders": [{"name": "state"}], **short_run()}
    report = dexforge.eval.run(spec, tmp_path / "out")
    assert [e["step"] for e in report["evaluations"]] == [10, 20]
    assert report["cells"][0]["task"] == "relocate" and report["cells"][0]["runs"] == 1
    assert (tmp_path / "out" / "table.md").read_text().startswith("| Encoder | relocate |")
    # Run again: everything is logged already, so the same report comes back.
    again = dexforge.eval.run(spec, tmp_path / "out")
    assert [e["train_loss"] for e in again["evaluations"]] == [e["train_loss"] for e in report["evaluations"]]
    with pytest.raises(ValueError, match="rolouts"):
        dexforge.eval.run({**spec, "rolouts": 3}, tmp_path / "bad")


def test_a_python_policy_is_scored_in_batched_rollouts():
    spec = dexforge.spec("door")
    calls = []

    def policy(features, proprio):
        calls.append(features.shape[0])
        assert features.dtype == np.float32 and proprio.shape[1] == spec["proprio_dim"]
        assert features.shape[1] == spec["obs_dim"] - spec["proprio_dim"]
        return np.zeros((features.shape[0], spec["action_dim"]), np.float32)

    out = dexforge.eval.rollouts("door", policy, n=3, horizon=7)
    assert out["steps"] == [7, 7, 7] and out["success"] == [False] * 3
    assert calls == [3] * 7, "one call per control step with every running rollout"
    # The same seeds give the same episodes: a deterministic policy scores the same.
    assert dexforge.eval.rollouts("door", policy, n=3, horizon=7) == out

    with pytest.raises(RuntimeError, match=r"returned shape \(3, 2\), expected \(3, 28\)"):
        dexforge.eval.rollouts("door", lambda f, p: np.zeros((f.shape[0], 2)), n=3, horizon=2)
    with pytest.raises(RuntimeError, match="boom"):
        dexforge.eval.rollouts("door", lambda f, p: (_ for _ in ()).throw(KeyError("boom")), n=1, horizon=2)


def test_sweep_on_a_local_ray_cluster_equals_the_local_run(tmp_path, monkeypatch):
    """A Ray head on 127.0.0.1 with two worker slots runs the spec's runs as separate tasks;
    the merged report equals the one-process run's (all but wall times)."""
    import secrets
    import socket
    import subprocess
    import sys

    spec = {"tasks": ["relocate"], "encoders": [{"name": "state"}], **short_run(), "seeds": [0, 1]}
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Ray's clusters require a shared token; the head, its workers and this driver read it.
    token = tmp_path / "ray_token"
    token.write_text(secrets.token_hex(32))
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    ray_cli = [sys.executable, "-m", "ray.scripts.scripts"]
    subprocess.run(
        ray_cli + ["start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                   "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"],
        check=True, capture_output=True, timeout=120,
    )
    try:
        swept = dexforge.eval.sweep(spec, tmp_path / "sweep", address=f"127.0.0.1:{port}")
    finally:
        subprocess.run(ray_cli + ["stop", "--force"], capture_output=True, timeout=120)
    local = dexforge.eval.run(spec, tmp_path / "local")
    assert len(outcome(swept)) == 4
    assert outcome(swept) == outcome(local)
    assert swept["cells"] == local["cells"]
    assert (tmp_path / "sweep" / "table.md").read_text() == (tmp_path / "local" / "table.md").read_text()
