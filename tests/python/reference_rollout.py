"""Runs the reference gymnasium-robotics Adroit environments on given initial states and
action sequences; used by the Rust fidelity test (tests/fidelity.rs).

stdin:  [{"task": "door", "init_state": {...}, "actions": [[...], ...]}, ...]
stdout: [{"obs0": [...], "qpos": [[...]], "obs": [[...]], "goal": [bool, ...], "reward": [...]}, ...]
(rewards of the reference's default, reward_type="dense")
"""
import json
import sys

import gymnasium
import gymnasium_robotics  # noqa: F401  (registers the Adroit environments)
import numpy as np

IDS = {"door": "AdroitHandDoor-v1", "hammer": "AdroitHandHammer-v1",
       "pen": "AdroitHandPen-v1", "relocate": "AdroitHandRelocate-v1"}


def run(case):
    env = gymnasium.make(IDS[case["task"]]).unwrapped
    state = {k: np.asarray(v, dtype=np.float64) for k, v in case["init_state"].items()}
    obs0, _ = env.reset(seed=0, options={"initial_state_dict": state})
    out = {"obs0": obs0.tolist(), "qpos": [], "obs": [], "goal": [], "reward": []}
    for a in case["actions"]:
        obs, reward, _, _, info = env.step(np.asarray(a, dtype=np.float64))
        out["reward"].append(float(reward))
        out["qpos"].append(env.data.qpos.tolist())
        out["obs"].append(obs.tolist())
        out["goal"].append(bool(info["success"]))
    env.close()
    return out


if __name__ == "__main__":
    cases = json.load(sys.stdin)
    json.dump([run(c) for c in cases], sys.stdout)
