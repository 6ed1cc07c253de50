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
    if dexforge.spec(task)["family"] == "twin":
        # The twin's actions are physical: an end-effector pose and the hand's joint targets.
        assert env.action_space.shape == (dexforge.spec(task)["action_dim"],)
        assert (env.action_space.low[3:7] == -1).all() and (env.action_space.high[2] > 0.5)
    else:
        assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (dexforge.task_spec(task)["action_dim"],), np.float32)


@pytest.mark.parametrize("task", TASKS)
def test_check_env_pixels_mode(task, x_display):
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


def test_reset_info_gives_the_conditions_at_reset_without_counting_a_step():
    env = gymnasium.make("dexforge/Pen-v0")
    _, info = env.reset(seed=3)
    state = env.unwrapped.get_state()
    _, _, _, _, step_info = env.step(np.zeros(24, np.float32))
    assert set(info) == set(step_info), (info, step_info)
    assert info["goal_steps"] == 0 and not info["success"] and not info["diverged"]
    assert isinstance(info["pen_in_place"], bool) and isinstance(info["goal_achieved"], bool)
    # A state set through the options is the one the info describes.
    _, again = env.reset(seed=5, options={"initial_state_dict": state})
    assert again == info


def test_vector_reset_info_gives_each_envs_conditions_at_reset():
    venv = dexforge.VectorEnv("pen", num_envs=3)
    _, info = venv.reset(seed=3)
    _, _, _, _, step_info = venv.step(np.zeros((3, 24), np.float32))
    assert set(info) == set(step_info), (info, step_info)
    assert info["goal_steps"].tolist() == [0, 0, 0] and info["_goal_steps"].all()
    assert info["pen_in_place"].dtype == bool and info["pen_in_place"].shape == (3,)
    # Each environment's own: the same as a single env reset with that env's seed.
    single = gymnasium.make("dexforge/Pen-v0").unwrapped
    for i in range(3):
        _, one = single.reset(seed=int(dexforge.env_seed(3, i)))
        assert one["pen_in_place"] == info["pen_in_place"][i]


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
    with pytest.raises(ValueError, match="action value 7 is NaN"):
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
    with pytest.raises(ValueError, match="env 1: action value 7 is NaN"):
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


def test_spec_is_the_registry_record_the_cli_prints():
    import json
    import os

    out = subprocess.run([os.environ["DEXFORGE_BIN"], "tasks", "--json"], check=True, capture_output=True, text=True)
    records = json.loads(out.stdout)
    assert [r["name"] for r in records] == dexforge.task_names()
    for r in records:
        assert dexforge.spec(r["name"]) == r


@pytest.mark.parametrize("task", ["pan", "door"])
def test_gymnasium_make_runs_with_the_spec_action_noise(task):
    sigma = dexforge.spec(task)["action_noise"]
    env = gymnasium.make(dexforge.env_id(task)).unwrapped
    assert env._env.action_noise() == sigma
    env.reset(seed=0)
    env.step(np.zeros(dexforge.spec(task)["action_dim"], np.float32))
    applied = env._env.last_action()
    # A zero action comes out perturbed exactly when the task's spec has noise.
    assert bool(np.any(applied != 0)) == (sigma > 0)
    quiet = gymnasium.make(dexforge.env_id(task), action_noise=0.0).unwrapped
    assert quiet._env.action_noise() == 0.0


def test_vector_env_i_is_a_single_env_reset_with_the_derived_seed():
    n, seed = 2, 11
    venv = dexforge.VectorEnv("pan", num_envs=n)
    vobs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (5, n, 30)).astype(np.float32)
    for i in range(n):
        single = gymnasium.make("dexforge/Pan-v0")
        obs, _ = single.reset(seed=dexforge.env_seed(seed, i))
        np.testing.assert_array_equal(vobs[i], obs)
    singles = [gymnasium.make("dexforge/Pan-v0") for _ in range(n)]
    for i, e in enumerate(singles):
        e.reset(seed=dexforge.env_seed(seed, i))
    for a in acts:
        vobs, vrew, _, _, _ = venv.step(a)
        for i, e in enumerate(singles):
            obs, rew, _, _, _ = e.step(a[i])
            # Same seed, same noise stream: identical, noise included.
            np.testing.assert_array_equal(vobs[i], obs)
            assert vrew[i] == rew


def test_truncation_comes_from_the_episode_core():
    env = gymnasium.make("dexforge/Pen-v0")
    env.reset(seed=0)
    horizon = dexforge.spec("pen")["horizon"]
    for t in range(1, horizon + 1):
        _, _, term, trunc, _ = env.step(np.zeros(24, np.float32))
        assert trunc == (t == horizon) and not term


def test_rates_reward_kinds_and_camera_name_follow_gymnasium_robotics():
    env = gymnasium.make("dexforge/Door-v0", render_mode="rgb_array", camera_name="top", width=16, height=16)
    assert env.unwrapped.dt == pytest.approx(0.01) and env.metadata["render_fps"] == 100
    assert env.unwrapped.render_camera == "top"
    env.reset(seed=0)
    _, dense, _, _, _ = env.step(np.zeros(28, np.float32))
    sparse_env = gymnasium.make("dexforge/Door-v0", reward_type="sparse")
    sparse_env.reset(seed=0)
    _, sparse, _, _, info = sparse_env.step(np.zeros(28, np.float32))
    assert sparse == (10.0 if info["goal_achieved"] else -0.1)
    # The dense door reward starts with 0.1 x the palm-to-handle distance (the reference's sign).
    assert dense != sparse
    with pytest.raises(ValueError, match="reward_type"):
        gymnasium.make("dexforge/Door-v0", reward_type="shaped")


def test_vector_info_carries_subconditions_with_gymnasium_masks():
    venv = dexforge.VectorEnv("pen", num_envs=2, max_episode_steps=2)
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.zeros((2, 24), np.float32))
    for key in ["goal_achieved", "success", "diverged", "pen_in_place", "pen_aligned"]:
        assert info[key].shape == (2,) and info["_" + key].all(), key
    venv.step(np.zeros((2, 24), np.float32))
    # The step after truncation resets both: nothing is reported, masks are off.
    _, _, _, _, info = venv.step(np.zeros((2, 24), np.float32))
    assert not info["_goal_achieved"].any() and not info["goal_achieved"].any()


def test_hardening_refuses_what_would_end_or_mislead_the_process():
    # A vector env stepped before its first reset.
    venv = dexforge.VectorEnv("door", num_envs=2)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((2, 28), np.float32))
    # A batch larger than the machine's memory is refused up front, not killed part-way.
    with pytest.raises(ValueError, match="GB of memory"):
        dexforge.VectorEnv("door", num_envs=10**8)
    # A render size past the GL device's limit is refused before MuJoCo allocates it.
    env = dexforge.DexforgeEnv("door")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="render size 20000x20000"):
        env.unwrapped._env.render("top", 20000, 20000, "fast")
    # Absurd and inconsistent episode states are refused, naming what is wrong.
    state = env.unwrapped.get_state()
    for key, value, match in [
        ("door_body_pos", [1e300, 0.0, 0.0], "beyond"),
        ("qpos", [1e200] * 30, "beyond"),
        ("task_memory", [1.0] * 10**6, "task_memory"),
        ("task_memory", [float("nan")], "task_memory"),
    ]:
        bad = dict(state, **{key: value})
        with pytest.raises(ValueError, match=match):
            env.unwrapped.set_state(bad)


@pytest.mark.parametrize("task", TASKS)
def test_each_id_registers_its_horizon_and_wrappers_take_it(task):
    horizon = dexforge.spec(task)["horizon"]
    env = gymnasium.make(dexforge.env_id(task))
    assert env.spec.max_episode_steps == horizon
    # TimeAwareObservation reads the limit from the spec (it refused an id without one).
    timed = gymnasium.wrappers.TimeAwareObservation(env)
    obs, _ = timed.reset(seed=0)
    assert obs[-1] == 0
    if dexforge.spec(task)["family"] == "twin":
        return  # its actions are physical poses: no zero action to step with
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    assert timed.step(zero)[0][-1] == 1
    # A shorter limit at make truncates on its step, on the wrapper and the core alike.
    short = gymnasium.make(dexforge.env_id(task), max_episode_steps=3)
    short.reset(seed=0)
    assert [short.step(zero)[3] for _ in range(3)] == [False, False, True]
    # The wrapper is the one rule: the made env's core does not truncate at its horizon, and
    # a DexforgeEnv constructed directly does.
    assert short.unwrapped._env.step(zero.astype(np.float64))[3] is False
    direct = dexforge.DexforgeEnv(task)
    direct.reset(seed=0)
    direct._env.set_horizon(3)
    assert [direct.step(zero)[3] for _ in range(3)] == [False, False, True]


def test_a_longer_limit_than_the_horizon_is_the_one_that_truncates():
    horizon = dexforge.spec("door")["horizon"]
    env = gymnasium.make("dexforge/Door-v0", max_episode_steps=horizon + 3)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    truncated_at = next(i for i in range(1, horizon + 10) if env.step(zero)[3])
    assert truncated_at == horizon + 3


@pytest.mark.parametrize("size", [{"width": 10**12}, {"height": 10**12}, {"width": 0}, {"height": 2.5}])
def test_image_sizes_out_of_bounds_are_a_value_error_naming_the_argument(size):
    (name, value), = size.items()
    want = rf"^{name} must be an integer from 1 to 8192 \(pixels\), got {value!r}$"
    with pytest.raises(ValueError, match=want):
        gymnasium.make("dexforge/Door-v0", obs_mode="pixels", cameras=["top"], **size)
    with pytest.raises(ValueError, match=want):
        gymnasium.make_vec("dexforge/Door-v0", num_envs=2, vectorization_mode="vector_entry_point",
                           obs_mode="pixels", cameras=["top"], **size)
