"""The Gymnasium environment of a dexforge task."""
from __future__ import annotations

from typing import Any, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from ._native import Env


def observation_space(spec: dict, obs_mode: str, cameras: Sequence[str], width: int, height: int) -> spaces.Space:
    """The observation space of a task in `state` or `pixels` mode."""
    if obs_mode == "state":
        return spaces.Box(-np.inf, np.inf, shape=(spec["obs_dim"],), dtype=np.float64)
    parts: dict[str, spaces.Space] = {
        "proprio": spaces.Box(-np.inf, np.inf, shape=(spec["proprio_dim"],), dtype=np.float64)
    }
    for cam in cameras:
        parts[cam] = spaces.Box(0, 255, shape=(height, width, 3), dtype=np.uint8)
    return spaces.Dict(parts)


MAX_IMAGE_SIDE = 8192
"""The largest width or height of a rendered image, as ``dexforge render --size`` takes."""


def check_options(spec: dict, obs_mode: str, cameras: Sequence[str] | None, width: int, height: int) -> list[str]:
    """Validates the keyword arguments shared by the single and vector environments."""
    if obs_mode not in ("state", "pixels"):
        raise ValueError(f"obs_mode must be 'state' or 'pixels', got {obs_mode!r}")
    cams = list(cameras) if cameras is not None else ([spec["cameras"][0]] if obs_mode == "pixels" else [])
    for cam in cams:
        if cam not in spec["cameras"]:
            raise ValueError(f"task '{spec['name']}' has no camera '{cam}'; its cameras: {', '.join(spec['cameras'])}")
    for name, value in (("width", width), ("height", height)):
        # Bounded before gymnasium's Box allocates its (height, width, 3) bounds.
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_IMAGE_SIDE:
            raise ValueError(f"{name} must be an integer from 1 to {MAX_IMAGE_SIDE} (pixels), got {value!r}")
    return cams


def as_actions(action: Any, shape: tuple, what: str = "action") -> np.ndarray:
    """The action(s) as a contiguous float64 array of `shape`, or a ValueError. The values
    themselves (finite, one per action dimension) are checked by the Rust episode core, the
    one action rule of every dexforge environment."""
    a = np.asarray(action)
    if a.shape != shape:
        raise ValueError(f"{what} has shape {a.shape}, expected {shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"{what} has dtype {a.dtype}, expected a floating-point dtype (float32)")
    return np.ascontiguousarray(a, dtype=np.float64)


class DexforgeEnv(gymnasium.Env):
    """A dexforge task as a Gymnasium environment.

    Args:
        task: task name (see ``dexforge.task_names()``).
        obs_mode: ``"state"`` (the task's observation vector) or ``"pixels"`` (a dict with
            ``proprio`` and one uint8 HxWx3 image per camera).
        cameras: cameras rendered in pixels mode (default: the task's first camera).
        width, height: image size.
        action_noise: standard deviation of Gaussian noise added to actions (normalised units);
            default: the task's spec (0.05 for the tool tasks, 0 for the DAPG tasks).
        render_mode: ``None``, ``"rgb_array"`` (uint8 HxWx3 from ``render_camera``),
            ``"depth_array"`` (float32 HxW, metres from the camera) or ``"human"``: the
            ``dexforge view`` window (X11; ``$DISPLAY`` must name a display), width x height,
            drawn at every reset and step and paced to ``render_fps``. In it, C cycles the
            cameras (the task's, then a free camera: drag to orbit, wheel to zoom) and Esc/Q
            closes it; the episode stays driven from Python.
        render_camera: camera for ``render()`` (default: the first of ``cameras``, else the
            task's first camera); ``camera_name`` is accepted for it, as gymnasium-robotics
            names it.
        quality: ``"fast"`` or ``"reference"`` rendering preset.
        reward_type: ``"dense"`` (default, as gymnasium-robotics: for the DAPG tasks its dense
            reward exactly; for the tool tasks a shaped reward from the sub-conditions'
            distances) or ``"sparse"`` (10 when the goal holds, else -0.1).

    ``metadata["render_fps"]`` and ``dt`` are the control rate (100 Hz for 5 x 2 ms), so a
    ``RecordVideo`` of an episode plays at real speed.

    ``info`` holds ``goal_achieved``, the task's sub-conditions, ``success`` (the episode
    success rule, final at the episode's end), ``goal_steps`` and ``diverged``. Episodes are
    truncated at the task's horizon, which each id registers as its ``max_episode_steps``.
    Made by ``gymnasium.make``, Gymnasium's ``TimeLimit`` is the one rule that truncates
    (``max_episode_steps=N`` at make sets another limit, shorter or longer; ``-1`` none), and
    the Rust core's horizon is off (``core_horizon=False``, as the registry passes it);
    constructed directly, the core truncates at the horizon.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 20}

    def __init__(
        self,
        task: str,
        obs_mode: str = "state",
        cameras: Sequence[str] | None = None,
        width: int = 224,
        height: int = 224,
        action_noise: float | None = None,
        render_mode: str | None = None,
        render_camera: str | None = None,
        quality: str = "fast",
        reward_type: str = "dense",
        camera_name: str | None = None,
        core_horizon: bool = True,
    ):
        from . import spec

        self.spec_dict = spec(task)
        render_camera = render_camera or camera_name
        self.obs_mode = obs_mode
        self.cameras = check_options(self.spec_dict, obs_mode, cameras, width, height)
        if render_mode not in (None, "human", "rgb_array", "depth_array"):
            raise ValueError(f"render_mode must be None, 'human', 'rgb_array' or 'depth_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.render_camera = render_camera or (self.cameras[0] if self.cameras else self.spec_dict["cameras"][0])
        check_options(self.spec_dict, "state", [self.render_camera], width, height)
        self.width, self.height, self.quality = width, height, quality
        self._env = Env(task)
        if action_noise is not None:
            self._env.set_action_noise(float(action_noise))
        self._env.set_reward(reward_type)
        if not core_horizon:
            # Gymnasium's TimeLimit truncates; the core's step count never reaches this.
            self._env.set_horizon(2**63)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self._env.dt()))}
        low, high = self._env.action_bounds()
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.observation_space = observation_space(self.spec_dict, obs_mode, self.cameras, width, height)

    @property
    def dt(self) -> float:
        """Seconds of simulated time per step (the control period)."""
        return self._env.dt()

    def _obs(self, obs: np.ndarray):
        if self.obs_mode == "state":
            return obs
        out = {"proprio": obs[: self.spec_dict["proprio_dim"]].copy()}
        for cam in self.cameras:
            out[cam] = self._env.render(cam, self.width, self.height, self.quality)
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        obs = self._env.reset(episode_seed)
        if options and "initial_state_dict" in options:
            self._env.set_state(dict(options["initial_state_dict"]))
            obs = self._env.observation()
        if self.render_mode == "human":
            self.render()
        # The conditions at reset, under the keys a step's info has.
        return self._obs(obs), self._env.info()

    def step(self, action):
        a = as_actions(action, self.action_space.shape)
        obs, reward, terminated, truncated, info = self._env.step(a)
        if self.render_mode == "human":
            self.render()
        return self._obs(obs), reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "human":
            self._env.show(self.render_camera, self.width, self.height, self.quality)
            return None
        if self.render_mode == "depth_array":
            return self._env.render_depth(self.render_camera, self.width, self.height, self.quality)
        if self.render_mode != "rgb_array":
            return None
        return self._env.render(self.render_camera, self.width, self.height, self.quality)

    def close(self):
        self._env.close_window()
        super().close()

    def get_state(self) -> dict:
        """The episode state (qpos, qvel and the task's scene keys), for exact replay."""
        return self._env.get_state()

    def set_state(self, state: dict) -> None:
        """Restores an episode state returned by :meth:`get_state`."""
        self._env.set_state(dict(state))


def task_file_env(path, **kwargs) -> DexforgeEnv:
    """The environment of a task file (``gymnasium.make("dexforge/Task-v0", path=...)``): the
    file is loaded and registered by the Rust core on first use, then made like a built-in
    task; the other keyword arguments are :class:`DexforgeEnv`'s."""
    return DexforgeEnv(task=_task_file(path), **kwargs)


def _task_file(path) -> str:
    import os

    path = os.fspath(path)
    if not path.endswith(".toml"):
        raise ValueError(f"path must be a task file ending in .toml, got {path!r}")
    return path
