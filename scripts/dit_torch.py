"""The DiT diffusion policy of `dexforge-policies` (sdk/policies/src/dit.rs), written in PyTorch.

Same architecture, parameter names and shapes as the Rust model, so one safetensors file of
weights runs in both. Used by gen_policy_fixtures.py (parity fixtures) and bench_dit_torch.py
(inference latency and, in training mode, the training step). Dropout acts where the Rust
model's does (after the attention output, after the feed-forward's GELU and after the
feed-forward); in evaluation mode it is the identity, as there.
"""

import math

import torch
import torch.nn.functional as F
from torch import nn


class Attention(nn.Module):
    def __init__(self, d, heads):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(d, 3 * d)
        self.out = nn.Linear(d, d)

    def forward(self, x):
        b, t, d = x.shape
        h = self.heads
        qkv = self.qkv(x).reshape(b, t, 3, h, d // h).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(qkv[0], qkv[1], qkv[2])
        return self.out(y.transpose(1, 2).reshape(b, t, d))


class FeedForward(nn.Module):
    def __init__(self, d, ff, p=0.0):
        super().__init__()
        self.fc1 = nn.Linear(d, ff)
        self.fc2 = nn.Linear(ff, d)
        self.drop = nn.Dropout(p)

    def forward(self, x):
        return self.fc2(self.drop(F.gelu(self.fc1(x))))


class EncoderBlock(nn.Module):
    def __init__(self, d, heads, ff, p=0.0):
        super().__init__()
        self.ln1 = nn.LayerNorm(d)
        self.attn = Attention(d, heads)
        self.ln2 = nn.LayerNorm(d)
        self.ff = FeedForward(d, ff, p)
        self.drop = nn.Dropout(p)

    def forward(self, x):
        x = x + self.drop(self.attn(self.ln1(x)))
        return x + self.drop(self.ff(self.ln2(x)))


def modulate(x, shift, scale):
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


class DecoderBlock(nn.Module):
    def __init__(self, d, heads, ff, p=0.0):
        super().__init__()
        self.mod = nn.Linear(d, 4 * d)
        self.gate = nn.Linear(d, 2 * d)
        self.attn = Attention(d, heads)
        self.ff = FeedForward(d, ff, p)
        self.drop = nn.Dropout(p)
        self.d = d

    def forward(self, h, c):
        s1, k1, s2, k2 = self.mod(c).chunk(4, dim=-1)
        g1, g2 = self.gate(c).chunk(2, dim=-1)
        ln = lambda x: F.layer_norm(x, (self.d,))
        h = h + g1.unsqueeze(1) * self.drop(self.attn(modulate(ln(h), s1, k1)))
        return h + g2.unsqueeze(1) * self.drop(self.ff(modulate(ln(h), s2, k2)))


class Time(nn.Module):
    def __init__(self, time_dim, d):
        super().__init__()
        self.fc1 = nn.Linear(time_dim, d)
        self.fc2 = nn.Linear(d, d)
        self.time_dim = time_dim

    def forward(self, t):
        half = self.time_dim // 2
        k = torch.arange(half, dtype=torch.float32)
        freqs = torch.exp(-math.log(10000.0) * k / half)
        args = t.float()[:, None] * freqs[None]
        e = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
        return self.fc2(F.silu(self.fc1(e)))


class Final(nn.Module):
    def __init__(self, d, action_dim):
        super().__init__()
        self.mod = nn.Linear(d, 2 * d)
        self.out = nn.Linear(d, action_dim)
        self.d = d

    def forward(self, h, c):
        shift, scale = self.mod(c).chunk(2, dim=-1)
        return self.out(modulate(F.layer_norm(h, (self.d,)), shift, scale))


class DiT(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        d = cfg["hidden"]
        self.obs_proj = nn.Linear(cfg["obs_dim"], d)
        self.obs_pos = nn.Parameter(torch.zeros(cfg["obs_window"], d))
        self.time = Time(cfg["time_dim"], d)
        self.act_proj = nn.Linear(cfg["action_dim"], d)
        self.act_pos = nn.Parameter(torch.zeros(cfg["chunk"], d))
        p = cfg.get("dropout", 0.0)
        self.enc = nn.ModuleList(EncoderBlock(d, cfg["heads"], cfg["ff"], p) for _ in range(cfg["blocks"]))
        self.dec = nn.ModuleList(DecoderBlock(d, cfg["heads"], cfg["ff"], p) for _ in range(cfg["blocks"]))
        setattr(self, "final", Final(d, cfg["action_dim"]))

    def encode(self, obs):
        x = self.obs_proj(obs) + self.obs_pos
        conds = []
        for blk in self.enc:
            x = blk(x)
            conds.append(x.mean(dim=1))
        return conds

    def denoise(self, x, t, conds):
        temb = self.time(t)
        h = self.act_proj(x) + self.act_pos
        for blk, cond in zip(self.dec, conds):
            h = blk(h, F.silu(temb + cond))
        return getattr(self, "final")(h, F.silu(temb + conds[-1]))

    def forward(self, obs, x, t):
        return self.denoise(x, t, self.encode(obs))


def ddim_scheduler(ddim):
    """diffusers' DDIMScheduler configured as the Rust DdimConfig is (Diffusion Policy's settings)."""
    from diffusers import DDIMScheduler

    return DDIMScheduler(
        num_train_timesteps=ddim["num_train_timesteps"],
        beta_schedule="squaredcos_cap_v2",
        clip_sample=ddim["clip_sample"],
        clip_sample_range=ddim["clip_sample_range"],
        set_alpha_to_one=ddim["set_alpha_to_one"],
        steps_offset=ddim["steps_offset"],
        prediction_type="epsilon",
    )


@torch.no_grad()
def sample(model, sched, obs, noise, steps):
    """DDIM sampling as Diffusion Policy runs it: the observation encoded once, `steps` denoising steps."""
    conds = model.encode(obs)
    sched.set_timesteps(steps)
    x = noise
    for t in sched.timesteps:
        eps = model.denoise(x, t.repeat(x.shape[0]), conds)
        x = sched.step(eps, t, x).prev_sample
    return x
