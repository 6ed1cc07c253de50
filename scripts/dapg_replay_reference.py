"""The DAPG door demonstrations replayed in gymnasium-robotics' AdroitHandDoor-v1, the reference
for `dexforge dataset import-dapg`: per episode, the goal-step count within the 200-step horizon
and over all steps (BENCHMARKS.md, "DAPG human demonstrations replayed").

.dexforge/venv/bin/python scripts/dapg_replay_reference.py ../shared/datasets/dapg/door-v0_demos.pickle
"""
import pickle
import sys

import gymnasium as gym
import gymnasium_robotics
import numpy as np

gym.register_envs(gymnasium_robotics)
with open(sys.argv[1], "rb") as f:
    demos = pickle.load(f, encoding="latin1")  # the reference's own loader; trusted file
env = gym.make("AdroitHandDoor-v1").unwrapped
in_horizon = over_all = 0
for k, d in enumerate(demos):
    env.reset(seed=0)
    env.set_env_state(d["init_state_dict"])
    goal = goal_h = 0
    for t, a in enumerate(d["actions"]):
        info = env.step(np.clip(a, -1.0, 1.0))[4]
        goal += bool(info["success"])
        if t < 200:
            goal_h = goal
    in_horizon += goal_h > 25
    over_all += goal > 25
    print(f"episode {k}: {len(d['actions'])} steps, goal on {goal} (within the horizon {goal_h})")
print(f"{in_horizon} of {len(demos)} succeed within the horizon, {over_all} over all steps")
