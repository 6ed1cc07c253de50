"""The Python package: Gymnasium environments, the native vector env, errors, the example."""
import pathlib
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dexforge
from conftest import ROOT

TASKS = dexforge.task_names()


@pytest.mark.parametrize("task", TASKS)
def test_check_env_state_mode(task):
    env = gymnasium.make(dexforge.env_id(task)).unwrapped
    check_env(env, skip_render_check=True)
    assert env.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (dexforge.task_spec(task)["obs_dim"],), np.float64)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (dexforge.task_spec(task)["action_dim"],), np.float32)


@pytest.mark.parametrize("task", TASKS)
def test_check_env_pixels_mode(task):
    cams = dexforge.task_spec(task)["cameras"][:2]
    env = gymnasium.make(dexforge.env_id(task), obs_mode="pixels", cameras=cams, width=32, height=24,
                         render_mode="rgb_array").unwrapped
    check_env(env)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"proprio", *cams}
    assert obs[cams[0]].shape == (24, 32, 3) and obs[cams[0]].dtype == np.uint8
    assert obs["proprio"].shape == (dexforge.task_spec(task)["proprio_dim"],)
    assert env.render().shape == (24, 32, 3)


def test_info_carries_goal_subconditions_success_and_divergence():
    env = gymnasium.make("dexforge/Pen-v0")
    env.reset(seed=3)
    _, _, _, _, info = env.step(np.zeros(24, np.float32))
    for key in ["goal_achieved", "success", "diverged", "pen_in_place", "pen_aligned"]:
        assert key in info, key


def test_state_round_trip_replays_exactly():
    env = gymnasium.make("dexforge/Hammer-v0").unwrapped
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (20, 26)).astype(np.float32)
    for a in acts[:5]:
        env.step(a)
    state = env.get_state()
    first = [env.step(a)[0] for a in acts[5:]]
    env.reset(seed=99)
    env.set_state(state)
    second = [env.step(a)[0] for a in acts[5:]]
    np.testing.assert_array_equal(np.array(first), np.array(second))


def test_vector_env_matches_single_envs_and_autoresets_next_step():
    n, horizon = 3, 10
    venv = dexforge.VectorEnv("door", num_envs=n, max_episode_steps=horizon)
    singles = [gymnasium.make("dexforge/Door-v0", max_episode_steps=horizon) for _ in range(n)]
    vobs, _ = venv.reset(seed=5)
    for i, e in enumerate(singles):
        obs, _ = e.reset(seed=5 + i)
        np.testing.assert_array_equal(vobs[i], obs)
    rng = np.random.default_rng(1)
    for t in range(horizon):
        acts = rng.uniform(-1, 1, (n, 28)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, _ = venv.step(acts)
        for i, e in enumerate(singles):
            obs, rew, term, trunc, _ = e.step(acts[i])
            np.testing.assert_array_equal(vobs[i], obs)
            assert (vrew[i], vterm[i], vtrunc[i]) == (rew, term, trunc)
    assert vtrunc.all()
    # NEXT_STEP autoreset: the following step resets (reward 0, no flags), then steps resume.
    vobs, vrew, vterm, vtrunc, _ = venv.step(np.zeros((n, 28), np.float32))
    assert (vrew == 0).all() and not vterm.any() and not vtrunc.any()
    for _ in range(horizon - 1):
        _, _, _, vtrunc, _ = venv.step(np.zeros((n, 28), np.float32))
        assert not vtrunc.any()
    _, _, _, vtrunc, _ = venv.step(np.zeros((n, 28), np.float32))
    assert vtrunc.all()


def test_vector_env_via_gymnasium_make_vec_and_pixels():
    venv = gymnasium.make_vec("dexforge/Relocate-v0", num_envs=2, vectorization_mode="vector_entry_point",
                              obs_mode="pixels", cameras=["top"], width=16, height=16)
    obs, _ = venv.reset(seed=0)
    assert obs["top"].shape == (2, 16, 16, 3) and obs["proprio"].shape == (2, 30)
    assert venv.observation_space["top"].dtype == np.uint8


def test_bad_arguments_raise_clear_exceptions():
    with pytest.raises(ValueError, match="unknown task 'fly'"):
        dexforge.DexforgeEnv("fly")
    with pytest.raises(ValueError, match="no camera 'nope'"):
        gymnasium.make("dexforge/Door-v0", obs_mode="pixels", cameras=["nope"])
    with pytest.raises(ValueError, match="obs_mode"):
        gymnasium.make("dexforge/Door-v0", obs_mode="depth")
    env = gymnasium.make("dexforge/Door-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="dtype"):
        env.step(np.zeros(28, np.int64))
    bad = np.zeros(28, np.float32)
    bad[7] = np.nan
    with pytest.raises(ValueError, match="NaN at index 7"):
        env.step(bad)
    with pytest.raises(ValueError, match="missing key 'door_body_pos'"):
        env.unwrapped.set_state({"qpos": np.zeros(30), "qvel": np.zeros(30)})
    venv = dexforge.VectorEnv("door", num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 28), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        venv.step(np.full((2, 28), np.nan, np.float32))
    one = np.zeros((2, 28), np.float32)
    one[1, 7] = np.nan
    with pytest.raises(ValueError, match="env 1: action contains NaN at index 7"):
        venv.step(one)
    with pytest.raises(ValueError, match="dtype"):
        venv.step(np.zeros((2, 28), np.int64))


def test_quickstart_example_runs_and_saves_a_frame(tmp_path):
    out = tmp_path / "frame.png"
    script = ROOT / "examples" / "python" / "quickstart.py"
    subprocess.run([sys.executable, str(script), str(out)], check=True, capture_output=True)
    from PIL import Image
    img = np.asarray(Image.open(out))
    assert img.shape == (224, 224, 3) and img.std() > 10
