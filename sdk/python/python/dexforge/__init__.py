"""dexforge: dexterous manipulation environments on MuJoCo, with a Rust core.

Importing the package registers a Gymnasium environment ``dexforge/<Task>-v0`` for every task
in dexforge's registry (``dexforge.task_names()``; ``dexforge.spec(name)`` gives a task's
record)::

    import gymnasium, dexforge
    env = gymnasium.make("dexforge/Door-v0", obs_mode="pixels", cameras=["view_1"])

A task file (``docs/task-files.md``) is made through the one id ``dexforge/Task-v0``::

    env = gymnasium.make("dexforge/Task-v0", path="my_task.toml")

``dexforge.RokokoReceiver(port)`` receives Rokoko Studio's live stream: ``poll(timeout)`` gives
the frames received as 21 keypoints each, ``errors`` counts the bad packets by kind.

``dexforge.VectorEnv`` is the native vectorised environment (a Rust batch stepped on all cores).
``dexforge.demos.dapg_policy(task)`` is a DAPG task's expert policy as a callable.
``dexforge.teleop.Session(task, source)`` records demonstrations from a hand source of your own.
``dexforge.record`` resamples a finished hand recording as ``dexforge record`` does, and maps its
wrist poses onto the twin's end effector.
``dexforge.eval`` runs the scoring protocol (``dexforge.eval.run(spec, out)``) and scores any
Python policy in its batched rollouts (``dexforge.eval.rollouts(task, policy)``).
"""
from __future__ import annotations

import json

from ._native import Batch, Encoder, Env, RokokoReceiver, embed, env_seed, task_names, task_spec_json
from .env import DexforgeEnv
from .vector import VectorEnv
from . import demos
from . import eval  # noqa: A004 (the submodule dexforge.eval; the builtin is untouched elsewhere)
from . import record
from . import teleop

__all__ = ["Batch", "Encoder", "Env", "RokokoReceiver", "embed", "DexforgeEnv", "VectorEnv", "task_names", "spec", "task_spec", "env_id",
           "env_seed", "demos", "eval", "record", "teleop", "TASK_FILE_ID"]


def spec(task: str) -> dict:
    """The registry record of a task, as ``dexforge tasks --json`` prints it: name, summary,
    family, action/obs/proprio dims, horizon, success rule, frame skip, cameras, action noise
    and the reference implementation's id."""
    return json.loads(task_spec_json(task))


# The name the package used first; kept so existing code keeps working.
task_spec = spec


def env_id(task: str) -> str:
    """The Gymnasium id of a task: ``door`` -> ``dexforge/Door-v0``, ``orca-pan`` ->
    ``dexforge/OrcaPan-v0``."""
    return "dexforge/" + "".join(part.capitalize() for part in task.replace("_", "-").split("-")) + "-v0"


def _register() -> None:
    import gymnasium

    for task in task_names():
        if env_id(task) in gymnasium.registry:
            continue
        # The task's horizon, as gymnasium-robotics registers its own: wrappers and tools that
        # read the spec see it. Its TimeLimit is then the one truncation rule of a made env
        # (the core's horizon off); the vector env is given the limit by make_vec.
        gymnasium.register(
            id=env_id(task),
            entry_point="dexforge.env:DexforgeEnv",
            vector_entry_point="dexforge.vector:VectorEnv",
            kwargs={"task": task, "core_horizon": False},
            max_episode_steps=spec(task)["horizon"],
        )
    if TASK_FILE_ID not in gymnasium.registry:
        gymnasium.register(
            id=TASK_FILE_ID,
            entry_point="dexforge.env:task_file_env",
            vector_entry_point="dexforge.vector:task_file_vector_env",
        )


# The Gymnasium id of a task described by a task file: ``gymnasium.make(TASK_FILE_ID, path=...)``.
TASK_FILE_ID = "dexforge/Task-v0"

_register()
__doc__ += "\nRegistered tasks: " + ", ".join(f"``{t}`` ({env_id(t)})" for t in task_names()) + ".\n"
