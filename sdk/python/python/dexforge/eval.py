"""The scoring protocol from Python.

``run(spec, out)`` runs (or resumes) an evaluation spec into the folder ``out`` and returns its
report (a dict: ``tasks``, ``encoders``, ``runs``, ``cells``, ``evaluations``); ``spec`` is a
TOML file's path or a dict of the same fields (``{"tasks": ["door"], "encoders": [{"name":
"state"}], ...}``; every field left out is the published protocol's). The output folder holds
the same files as ``dexforge eval run`` writes (``table.md``, ``results.csv``, ...).

``rollouts(task, policy, ...)`` scores any policy in the protocol's batched rollouts: a callable
``policy(features, proprio) -> actions`` on float32 arrays ``(k, dim)`` and ``(k, proprio)``,
returning ``(k, action_dim)`` actions for the ``k`` rollouts still running (a user's torch module
wrapped in a function, for example). Features are the observation after its proprioceptive part,
or a native encoder's, ``encoder=(name, weights, heads)``, of the ``view`` camera's frame.
"""
from __future__ import annotations

import json
import os
from typing import Any, Callable

from ._native import eval_rollouts, eval_run

__all__ = ["run", "rollouts"]


def run(spec: "str | os.PathLike | dict", out: "str | os.PathLike") -> dict:
    """Runs ``spec`` into ``out`` and returns the report."""
    if isinstance(spec, dict):
        return json.loads(eval_run(json.dumps(spec), os.fspath(out), True))
    return json.loads(eval_run(os.fspath(spec), os.fspath(out)))


def rollouts(
    task: str,
    policy: Callable[[Any, Any], Any],
    n: int = 50,
    eval_seed: int = 1_000_000,
    encoder: "tuple | None" = None,
    view: "str | None" = None,
    size: int = 256,
    quality: str = "reference",
    horizon: "int | None" = None,
    action_noise: "float | None" = None,
) -> dict:
    """Runs ``n`` rollouts of ``policy`` together (rollout i resets with seed ``eval_seed + i``)
    and returns ``{"success": [...], "steps": [...], "success_rate": float}``."""
    if encoder is not None and len(encoder) == 2:
        encoder = (encoder[0], os.fspath(encoder[1]), None)
    success, steps = eval_rollouts(
        task, policy, n, eval_seed, encoder, view, size, quality, horizon, action_noise
    )
    return {"success": success, "steps": steps, "success_rate": sum(success) / max(len(success), 1)}
