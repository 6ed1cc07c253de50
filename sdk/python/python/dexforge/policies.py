"""Native policies (Rust, candle, CPU): train and run them on NumPy float32 arrays.

``MlpPolicy(feature_dim, proprio_dim, action_dim, seed=0)``: behaviour cloning with the R3M
harness's MLP. ``fit(features, proprio, actions, steps)`` draws minibatches of 32 with
replacement; ``train_step(features, proprio, actions)`` takes one Adam step on a given
minibatch; ``act(features, proprio)`` returns actions [B, action_dim]. Proprio arrays may hold
the task's whole proprio vector; the policy uses its first ``proprio_dim`` values.

``DitPolicy(obs_dim, action_dim, seed=0, ...)``: the DiT diffusion policy (window 2, chunk 10,
width 512, 8 heads, 6 + 6 blocks by default). ``train_step(obs, actions)`` with observation
windows [B, 2, obs_dim] and expert chunks [B, 10, action_dim]; ``act(obs)`` samples chunks by
8-step DDIM; ``sample(obs, noise)`` from given initial noise.

Both: ``save(path)`` writes a checkpoint directory (safetensors weights, JSON configuration,
trainer state); ``load(path)`` reads it and continues training exactly where it stopped.
"""
from ._native import DitPolicy, MlpPolicy

__all__ = ["DitPolicy", "MlpPolicy"]
