"""The native vectorised environment: N dexforge environments in one Rust batch."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv as GymVectorEnv
from gymnasium.vector.utils import batch_space

from ._native import Batch, env_seed
from .env import as_actions, check_options, observation_space


class VectorEnv(GymVectorEnv):
    """N environments of one task, stepped in parallel on all cores with the GIL released.

    Follows Gymnasium's ``VectorEnv`` API with ``AutoresetMode.NEXT_STEP``: the step after an
    episode ends resets that environment (its action is ignored) and returns its first
    observation with reward 0. Environment ``i`` of ``reset(seed=s)`` is seeded
    ``dexforge.env_seed(s, i)`` (``s + i``, like a ``SyncVectorEnv`` of single environments).
    Seeds, action noise (default: the task's spec), the action rule and truncation (the task's
    horizon, or ``max_episode_steps``) all come from the Rust episode core.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        obs_mode: str = "state",
        cameras: Sequence[str] | None = None,
        width: int = 224,
        height: int = 224,
        action_noise: float | None = None,
        max_episode_steps: int | None = None,
        threads: int | None = None,
        quality: str = "fast",
        render_mode: str | None = None,
        reward_type: str = "dense",
        **_ignored,
    ):
        from . import spec

        self.spec_dict = spec(task)
        self.obs_mode = obs_mode
        self.cameras = check_options(self.spec_dict, obs_mode, cameras, width, height)
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        self.num_envs = num_envs
        self.width, self.height, self.quality = width, height, quality
        self.render_mode = render_mode
        self._batch = Batch(task, num_envs, threads)
        if action_noise is not None:
            self._batch.set_action_noise(float(action_noise))
        if max_episode_steps is not None:
            self._batch.set_horizon(int(max_episode_steps))
        self._batch.set_reward(reward_type)
        low, high = self._batch.action_bounds()
        self.single_action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.single_observation_space = observation_space(self.spec_dict, obs_mode, self.cameras, width, height)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._rng = np.random.default_rng()
        # Gymnasium's contract: no step before the first reset.
        self._was_reset = False

    def _obs(self, obs: np.ndarray):
        if self.obs_mode == "state":
            return obs
        out = {"proprio": obs[:, : self.spec_dict["proprio_dim"]].copy()}
        for cam in self.cameras:
            out[cam] = np.stack([self._batch.render(i, cam, self.width, self.height, self.quality) for i in range(self.num_envs)])
        return out

    def _seed(self) -> int:
        return int(self._rng.integers(0, 2**63 - 1))

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        if seed is None:
            seeds = [self._seed() for _ in range(self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            self._rng = np.random.default_rng(int(seed))
            seeds = [env_seed(int(seed), i) for i in range(self.num_envs)]
        else:
            seeds = [int(s) if s is not None else self._seed() for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
        for i, s in enumerate(seeds):
            self._batch.reset_env(i, s)
        self._autoreset[:] = False
        self._was_reset = True
        # The conditions at reset, under the keys a step's info has (no goal step counted).
        infos = [self._batch.info(i) for i in range(self.num_envs)]
        return self._obs(self._batch.observations()), self._info(infos, np.ones(self.num_envs, dtype=bool))

    def step(self, actions):
        if not self._was_reset:
            raise RuntimeError(f"{self.spec_dict['name']}: VectorEnv.step before reset; call reset() first")
        a = as_actions(actions, self.action_space.shape, "actions")
        resetting = self._autoreset.copy()
        for i in np.flatnonzero(resetting):
            self._batch.reset_env(int(i), self._seed())
        # Environments about to reset are not stepped, so their actions are not checked.
        obs, reward, terminated, truncated, goal, success, infos = self._batch.step(a, list(~resetting))
        reward = np.where(resetting, 0.0, reward)
        terminated = terminated & ~resetting
        truncated = truncated & ~resetting & ~terminated
        self._autoreset = terminated | truncated
        info = self._info(infos, ~resetting)
        return self._obs(obs), reward, terminated, truncated, info

    def _info(self, infos: list, stepped: np.ndarray) -> dict:
        """Gymnasium's vector info: for every key a single env reports (the goal, each
        sub-condition, success, diverged, ...), an array over the environments plus a ``_key``
        mask of the environments that reported it (those that stepped)."""
        out: dict = {}
        keys = dict.fromkeys(k for i in infos for k in i)
        for key in keys:
            values = [i.get(key) for i in infos]
            sample = next(v for v in values if v is not None)
            dtype = bool if isinstance(sample, bool) else (object if isinstance(sample, str) else type(sample))
            fill = False if dtype is bool else (None if dtype is object else 0)
            out[key] = np.array([v if (v is not None and on) else fill for v, on in zip(values, stepped)], dtype=dtype)
            out["_" + key] = np.array([v is not None for v in values]) & stepped
        return out

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        cam = self.cameras[0] if self.cameras else self.spec_dict["cameras"][0]
        return tuple(self._batch.render(i, cam, self.width, self.height, self.quality) for i in range(self.num_envs))


def task_file_vector_env(path, **kwargs) -> "VectorEnv":
    """The vector environment of a task file (``gymnasium.make_vec("dexforge/Task-v0",
    path=..., num_envs=N)``); the other keyword arguments are :class:`VectorEnv`'s."""
    from .env import _task_file

    return VectorEnv(task=_task_file(path), **kwargs)
