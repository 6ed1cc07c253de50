"""The full-size DiT policy in dexforge (candle) against the same model with the same weights
in PyTorch (scripts/dit_torch.py + diffusers' DDIMScheduler), side by side, rounds alternating:
the inference latency of one 8-step DDIM chunk, or with `--train` the wall time of one
training step at batch 64 (random timesteps, noise, forward with dropout, MSE, backward, Adam).

    .dexforge/refvenv/bin/python scripts/bench_dit_torch.py [--train] [--rounds 5] [--iters 10] [--threads N]

Builds and runs `cargo run --release -p dexforge-policies --example bench_dit` (with `--train`
passed on), which writes the weights and inputs it uses; each round times
`iters` chunks (or steps) in each implementation after one warm-up; prints the per-round
medians, the median of the rounds, and for inference the largest difference between the two
chunks, for training the two first losses.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import torch
import torch.nn.functional as F
from safetensors.torch import load_file

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from dit_torch import DiT, ddim_scheduler, sample  # noqa: E402

THREADS = 0
ROOT = pathlib.Path(__file__).resolve().parent.parent


def rust(args):
    cmd = ["cargo", "run", "-q", "--release", "-p", "dexforge-policies", "--example", "bench_dit", "--"]
    env = dict(os.environ)
    if THREADS:
        env["RAYON_NUM_THREADS"] = str(THREADS)
    out = subprocess.run(cmd + args, cwd=ROOT, check=True, capture_output=True, text=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def train(a):
    """Training steps side by side; the same weights and minibatch, each side's own generator."""
    with tempfile.TemporaryDirectory() as tmp:
        first = rust(["--train", "--save", tmp, "--iters", "1"])
        cfg = json.loads((pathlib.Path(tmp) / "config.json").read_text())["config"]
        model = DiT(cfg).train()
        model.load_state_dict(load_file(str(pathlib.Path(tmp) / "model.safetensors")))
        batch = load_file(str(pathlib.Path(tmp) / "batch.safetensors"))
        obs, actions = batch["obs"], batch["actions"]
        ac = ddim_scheduler(cfg["ddim"]).alphas_cumprod
        n_t = cfg["ddim"]["num_train_timesteps"]
        # As DitTrainConfig's defaults: Adam (AdamW without decay), lr 1e-4, betas 0.9 / 0.999.
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.0)
        torch.manual_seed(0)

        def step():
            t = torch.randint(0, n_t, (obs.shape[0],))
            eps = torch.randn_like(actions)
            al = ac[t].view(-1, 1, 1)
            noisy = al.sqrt() * actions + (1 - al).sqrt() * eps
            loss = F.mse_loss(model(obs, noisy, t), eps)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            return loss.item()

        losses = [step()]
        rows = []
        for r in range(a.rounds):
            rs = rust(["--train", "--iters", str(a.iters)])["median_ms"]
            ms = []
            for _ in range(a.iters):
                t0 = time.perf_counter()
                losses.append(step())
                ms.append((time.perf_counter() - t0) * 1e3)
            pt = statistics.median(ms)
            rows.append((rs, pt))
            print(f"round {r + 1}: dexforge {rs:.1f} ms, PyTorch {pt:.1f} ms", flush=True)
    rs = statistics.median(r[0] for r in rows)
    pt = statistics.median(r[1] for r in rows)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}; first losses: dexforge "
          f"{first['loss'][0]:.4f}, PyTorch {losses[0]:.4f}")
    print(f"median over rounds: dexforge {rs:.1f} ms, PyTorch {pt:.1f} ms, PyTorch / dexforge {pt / rs:.2f}x")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", action="store_true", help="time training steps (batch 64) instead of chunks")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--threads", type=int, default=0, help="threads for both (0: each library's default)")
    a = ap.parse_args()
    global THREADS
    THREADS = a.threads
    if a.threads:
        torch.set_num_threads(a.threads)
    if a.train:
        return train(a)
    with tempfile.TemporaryDirectory() as tmp:
        first = rust(["--save", tmp, "--iters", "1"])
        cfg = json.loads((pathlib.Path(tmp) / "config.json").read_text())["config"]
        model = DiT(cfg).eval()
        model.load_state_dict(load_file(str(pathlib.Path(tmp) / "model.safetensors")))
        io = load_file(str(pathlib.Path(tmp) / "inputs.safetensors"))
        sched = ddim_scheduler(cfg["ddim"])
        steps = cfg["ddim"]["num_inference_steps"]
        chunk = sample(model, sched, io["obs"], io["noise"], steps)
        diff = (chunk.flatten() - torch.tensor(first["chunk"])).abs().max().item()
        rows = []
        for r in range(a.rounds):
            rs = rust(["--load", tmp, "--iters", str(a.iters)])["median_ms"]
            ms = []
            for _ in range(a.iters + 1):
                t = time.perf_counter()
                sample(model, sched, io["obs"], io["noise"], steps)
                ms.append((time.perf_counter() - t) * 1e3)
            pt = statistics.median(ms[1:])
            rows.append((rs, pt))
            print(f"round {r + 1}: dexforge {rs:.1f} ms, PyTorch {pt:.1f} ms", flush=True)
    rs = statistics.median(r[0] for r in rows)
    pt = statistics.median(r[1] for r in rows)
    print(f"torch threads {torch.get_num_threads()}; max |dexforge - PyTorch| chunk difference {diff:.2e}")
    print(f"median over rounds: dexforge {rs:.1f} ms, PyTorch {pt:.1f} ms, PyTorch / dexforge {pt / rs:.2f}x")


if __name__ == "__main__":
    main()
