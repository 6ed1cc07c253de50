"""The native policies from Python: behaviour cloning lowers the loss, the DiT trains and
samples chunks of the right shape, checkpoints round-trip, bad shapes are ValueErrors."""
import numpy as np
import pytest

from dexforge.policies import DitPolicy, MlpPolicy


def synthetic(n, seed):
    r = np.random.default_rng(seed)
    f = r.uniform(-2, 2, (n, 6)).astype(np.float32)
    p = r.uniform(-1, 1, (n, 4)).astype(np.float32)
    a = np.stack([np.tanh(0.5 * f[:, 0] + p[:, 0]), np.sin(f[:, 1] * p[:, 1]), 0.3 * f[:, 2]], 1)
    return f, p, a.astype(np.float32)


def test_mlp_fit_lowers_loss_and_round_trips(tmp_path):
    f, p, a = synthetic(256, 0)
    pol = MlpPolicy(6, 2, 3, seed=1)
    losses = pol.fit(f, p, a, 600)
    assert pol.steps == 600
    assert losses[-50:].mean() < 0.2 * losses[:50].mean()
    pol.save(str(tmp_path / "mlp"))
    back = MlpPolicy.load(str(tmp_path / "mlp"))
    np.testing.assert_array_equal(pol.act(f[:5], p[:5]), back.act(f[:5], p[:5]))
    with pytest.raises(ValueError, match="proprio has shape"):
        pol.act(f[:5], p[:5, :1])


def test_dit_trains_and_samples(tmp_path):
    pol = DitPolicy(5, 3, seed=0, chunk=4, hidden=32, heads=4, blocks=2, ff=64, warmup_steps=5, total_steps=50)
    r = np.random.default_rng(0)
    obs = r.standard_normal((8, 2, 5)).astype(np.float32)
    act = np.clip(r.standard_normal((8, 4, 3)), -1, 1).astype(np.float32)
    for _ in range(5):
        loss = pol.train_step(obs, act)
    assert np.isfinite(loss) and pol.steps == 5
    chunk = pol.act(obs[:2])
    assert chunk.shape == (2, 4, 3) and np.all(np.abs(chunk) <= 1.0 + 1e-5)
    noise = r.standard_normal((2, 4, 3)).astype(np.float32)
    pol.save(str(tmp_path / "dit"))
    back = DitPolicy.load(str(tmp_path / "dit"))
    np.testing.assert_array_equal(pol.sample(obs[:2], noise), back.sample(obs[:2], noise))
    with pytest.raises(ValueError, match="observation window has shape"):
        pol.act(obs[:, :1])
    with pytest.raises(OSError, match="config.json"):
        DitPolicy.load(str(tmp_path / "missing"))


def test_mlp_save_load_continues_training_exactly(tmp_path):
    f, p, a = synthetic(64, 1)
    whole = MlpPolicy(6, 2, 3, seed=3)
    all_losses = whole.fit(f, p, a, 30)
    part = MlpPolicy(6, 2, 3, seed=3)
    first = part.fit(f, p, a, 20)
    part.save(str(tmp_path / "run"))
    rest = MlpPolicy.load(str(tmp_path / "run")).fit(f, p, a, 10)
    np.testing.assert_array_equal(np.concatenate([first, rest]), all_losses)
