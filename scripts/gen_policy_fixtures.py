"""Writes the torch/diffusers fixtures that sdk/policies/tests check against.

Run with the reference virtualenv (torch, diffusers, safetensors):
    .dexforge/refvenv/bin/python scripts/gen_policy_fixtures.py

- ddim.json: diffusers' DDIMScheduler as Diffusion Policy configures it (100 training steps,
  squaredcos_cap_v2, clip_sample, set_alpha_to_one, steps_offset 0), set to 8 inference steps:
  betas, alphas_cumprod, timesteps, add_noise and step() on random inputs; and the multipliers
  of diffusers' get_scheduler("cosine") with warm-up.
- dit_tiny/: a tiny DiT (scripts/dit_torch.py) with random weights as a dexforge checkpoint
  (config.json + model.safetensors), and io.safetensors with inputs, one denoiser output and one
  full 8-step DDIM sample from fixed noise.
"""

import json
import pathlib
import sys

import numpy as np
import torch
from diffusers.optimization import get_scheduler
from safetensors.torch import save_file

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from dit_torch import DiT, ddim_scheduler, sample  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parent.parent / "sdk" / "policies" / "tests" / "fixtures"
DDIM = dict(
    num_train_timesteps=100,
    num_inference_steps=8,
    clip_sample=True,
    clip_sample_range=1.0,
    set_alpha_to_one=True,
    steps_offset=0,
)


def f32(t):
    return [float(x) for x in t.reshape(-1).tolist()]


def ddim_fixture():
    g = torch.Generator().manual_seed(0)
    sched = ddim_scheduler(DDIM)
    sched.set_timesteps(DDIM["num_inference_steps"])
    steps = []
    for t in sched.timesteps:
        sample_ = torch.randn(3, 4, generator=g) * 1.5
        eps = torch.randn(3, 4, generator=g)
        out = sched.step(eps, t, sample_)
        steps.append(
            dict(
                t=int(t),
                sample=f32(sample_),
                eps=f32(eps),
                prev_sample=f32(out.prev_sample),
                pred_original_sample=f32(out.pred_original_sample),
            )
        )
    x0 = torch.randn(3, 4, generator=g)
    noise = torch.randn(3, 4, generator=g)
    ts = torch.tensor([0, 50, 99])
    noisy = sched.add_noise(x0, noise, ts)
    # The learning-rate multipliers of get_scheduler("cosine"): read after each optimizer step.
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.Adam([p], lr=1.0)
    lr = get_scheduler("cosine", optimizer=opt, num_warmup_steps=10, num_training_steps=50)
    mults = []
    for _ in range(60):
        mults.append(opt.param_groups[0]["lr"])
        opt.step()
        lr.step()
    return dict(
        config=DDIM,
        betas=f32(sched.betas),
        alphas_cumprod=f32(sched.alphas_cumprod),
        timesteps=[int(t) for t in sched.timesteps],
        steps=steps,
        shape=[3, 4],
        add_noise=dict(x0=f32(x0), noise=f32(noise), t=ts.tolist(), noisy=f32(noisy)),
        cosine=dict(warmup=10, total=50, multipliers=mults),
    )


TINY = dict(
    obs_dim=7,
    action_dim=3,
    obs_window=2,
    chunk=4,
    hidden=16,
    heads=2,
    blocks=2,
    ff=32,
    dropout=0.1,
    time_dim=8,
    ddim=DDIM,
)


def dit_fixture(out):
    torch.manual_seed(0)
    model = DiT(TINY).eval()
    # Random weights everywhere (gates included, which the policy zero-initialises) so that
    # every path of the network shapes the output.
    with torch.no_grad():
        for p in model.parameters():
            p.copy_(torch.randn_like(p) * 0.3)
    state = {k: v.contiguous() for k, v in model.state_dict().items()}
    out.mkdir(parents=True, exist_ok=True)
    save_file(state, str(out / "model.safetensors"))
    (out / "config.json").write_text(json.dumps(dict(kind="dit", format=1, config=TINY), indent=2))
    g = torch.Generator().manual_seed(1)
    b = 2
    obs = torch.randn(b, TINY["obs_window"], TINY["obs_dim"], generator=g)
    x = torch.randn(b, TINY["chunk"], TINY["action_dim"], generator=g)
    t = torch.tensor([37, 5])
    noise = torch.randn(b, TINY["chunk"], TINY["action_dim"], generator=g)
    with torch.no_grad():
        eps = model(obs, x, t)
    chunk = sample(model, ddim_scheduler(DDIM), obs, noise, DDIM["num_inference_steps"])
    save_file(
        dict(obs=obs, x=x, t=t.to(torch.int64), eps=eps, noise=noise, chunk=chunk),
        str(out / "io.safetensors"),
    )


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "ddim.json").write_text(json.dumps(ddim_fixture()))
    dit_fixture(OUT / "dit_tiny")
    print(f"wrote fixtures under {OUT}")


if __name__ == "__main__":
    np.random.seed(0)
    main()
