"""The scoring protocol from Python.

``run(spec, out)`` runs (or resumes) an evaluation spec into the folder ``out`` and returns its
report (a dict: ``tasks``, ``encoders``, ``runs``, ``cells``, ``evaluations``); ``spec`` is a
TOML file's path or a dict of the same fields (``{"tasks": ["door"], "encoders": [{"name":
"state"}], ...}``; every field left out is the published protocol's). The output folder holds
the same files as ``dexforge eval run`` writes (``table.md``, ``results.csv``, ...).

``sweep(spec, out, address=None)`` fans the runs out over a Ray cluster (``ray`` from PyPI): each
(task, encoder, view, seed) run is one Ray task; ``address`` is the cluster's (``"auto"`` or
``"HOST:PORT"``), ``None`` starts Ray on this machine. The demonstrations are generated once,
before the runs start, and every worker reads them and writes its run under ``out``: on a
cluster of several machines ``out`` must be a folder all of them see (a shared filesystem).
The result is the same report ``run`` gives for the same spec.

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

from ._native import eval_merge, eval_prepare, eval_rollouts, eval_run, eval_spec_file

__all__ = ["run", "rollouts", "sweep"]


def run(spec: "str | os.PathLike | dict", out: "str | os.PathLike") -> dict:
    """Runs ``spec`` into ``out`` and returns the report."""
    if isinstance(spec, dict):
        return json.loads(eval_run(json.dumps(spec), os.fspath(out), True))
    return json.loads(eval_run(os.fspath(spec), os.fspath(out)))


def _spec_json(spec: "str | os.PathLike | dict") -> str:
    if isinstance(spec, dict):
        return json.dumps(spec)
    # Read by the Rust side, as `run` and the CLI read it (relative paths from the file's folder).
    return eval_spec_file(os.fspath(spec))


def _one_run(spec_json: str, out: str) -> str:
    """A sweep's unit of work: one run, into its own folder."""
    eval_run(spec_json, out, True)
    return out


def sweep(spec: "str | os.PathLike | dict", out: "str | os.PathLike", address: "str | None" = None) -> dict:
    """Runs every (task, encoder, view, seed) run of ``spec`` as a Ray task and returns the
    report, the same as ``run(spec, out)`` would."""
    import ray

    out = os.path.abspath(os.fspath(out))
    shared, parts = eval_prepare(_spec_json(spec), out)
    started = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray.remote(_one_run)
        dirs = [os.path.join(out, "sweep", f"run-{i:04d}") for i in range(len(parts))]
        done = ray.get([task.remote(p, d) for p, d in zip(parts, dirs)])
    finally:
        if started:
            ray.shutdown()
    return json.loads(eval_merge(shared, out, done))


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
