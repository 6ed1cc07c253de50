"""dexforge: dexterous manipulation environments on MuJoCo, with a Rust core.

Importing the package registers Gymnasium environments ``dexforge/<Task>-v0`` for every task
(``Door``, ``Hammer``, ``Pen``, ``Relocate``)::

    import gymnasium, dexforge
    env = gymnasium.make("dexforge/Door-v0", obs_mode="pixels", cameras=["view_1"])

``dexforge.VectorEnv`` is the native vectorised environment (a Rust batch stepped on all cores).
"""
from ._native import Batch, Encoder, Env, task_names, task_spec
from .env import DexforgeEnv
from .vector import VectorEnv

__all__ = ["Batch", "Encoder", "Env", "DexforgeEnv", "VectorEnv", "task_names", "task_spec", "env_id"]


def env_id(task: str) -> str:
    """The Gymnasium id of a task: ``door`` -> ``dexforge/Door-v0``."""
    return f"dexforge/{task.capitalize()}-v0"


def _register() -> None:
    import gymnasium

    for task in task_names():
        if env_id(task) in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id(task),
            entry_point="dexforge.env:DexforgeEnv",
            vector_entry_point="dexforge.vector:VectorEnv",
            max_episode_steps=task_spec(task)["horizon"],
            kwargs={"task": task},
        )


_register()
