"""One protocol evaluation with pixels, dexforge against the serial loop of the R3M harness.

The reference loop is the harness's: one gymnasium-robotics environment, and per control step
one reference-look render, torchvision's preprocessing (resize 256, centre crop 224, ImageNet
normalisation), the timm ViT-B/16 on that one frame, the torch MLP (the R3M harness's: BatchNorm,
256-256 tanh) on its features and the proprioception, and `env.step`. dexforge runs the same
evaluation with `dexforge eval run`: all rollouts in one batch, their frames rendered and
encoded together per control step. Both use the same ViT-B/16 weights (random, written here by
timm itself), the same camera, frame size and number of rollout steps, in this one run.

    .dexforge/refvenv/bin/python scripts/bench_eval_reference.py [--rollouts 8] [--steps 25] [--device cuda]

With `--device cuda` both sides put the encoder and the policy on the GPU (torch there, and
dexforge's spec `device = "cuda"`, for which dexforge must be built with `--features cuda`);
rendering and physics stay on the CPU on both sides.

(.dexforge/refvenv, built by scripts/refvenv.sh: torch, timm, torchvision, mujoco 3.17.0, gymnasium-robotics 1.4.2.) Prints a
JSON line per side and the ratio; BENCHMARKS.md, section Protocol, records it.
"""
import argparse
import json
import os

# Headless rendering for gymnasium's MuJoCo renderer, as dexforge renders (EGL).
os.environ.setdefault("MUJOCO_GL", "egl")
import subprocess
import sys
import tempfile
import time

import gymnasium
import gymnasium_robotics  # noqa: F401 (registers the Adroit environments)
import numpy as np
import timm
import torch
from torchvision import transforms

from bench_timing import serial_rollouts


def reference_loop(weights, rollouts, steps, size, camera, threads, device):
    torch.set_num_threads(threads)
    dev = torch.device(device)
    vit = timm.create_model("vit_base_patch16_224", pretrained=False, num_classes=0)
    vit.load_state_dict(torch.load(weights))
    vit.eval().to(dev)
    env = gymnasium.make("AdroitHandRelocate-v1", render_mode="rgb_array", width=size, height=size,
                         camera_name=camera, max_episode_steps=steps)
    proprio = 30
    mlp = torch.nn.Sequential(
        torch.nn.BatchNorm1d(768 + proprio), torch.nn.Linear(768 + proprio, 256), torch.nn.Tanh(),
        torch.nn.Linear(256, 256), torch.nn.Tanh(), torch.nn.Linear(256, 30)).eval().to(dev)
    prep = transforms.Compose([transforms.ToPILImage(), transforms.Resize(256), transforms.CenterCrop(224),
                               transforms.ToTensor(),
                               transforms.Normalize([0.485, 0.456, 0.406], [0.229, 0.224, 0.225])])
    def act(obs):
        frame = env.render()
        feat = vit(prep(frame.copy()).unsqueeze(0).to(dev))
        x = torch.cat([feat, torch.as_tensor(obs[:proprio], dtype=torch.float32, device=dev)[None]], 1)
        return mlp(x)[0].cpu().numpy()

    t0 = time.perf_counter()
    with torch.no_grad():
        n = serial_rollouts(env, rollouts, steps, act)
    secs = time.perf_counter() - t0
    return {"side": "reference serial loop (torch, gymnasium-robotics)", "steps": n, "seconds": secs,
            "steps_per_second": n / secs}


def dexforge_eval(dexforge, weights, rollouts, steps, size, camera, device, out):
    spec = os.path.join(out, "spec.toml")
    with open(spec, "w") as f:
        f.write(f"""tasks = ["relocate"]
views = ["{camera}"]
seeds = [0]
train_steps = 1
eval_every = 1
rollouts = {rollouts}
horizon = {steps}
device = "{device}"
[demos]
n = 1
[render]
quality = "reference"
size = {size}
[[encoders]]
name = "dino-vitb16"
weights = "{weights}"
""")
    run = os.path.join(out, "run")
    done = subprocess.run([dexforge, "eval", "run", spec, "--out", run], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"dexforge eval run failed (exit {done.returncode}): {done.stderr.strip()}")
    with open(os.path.join(run, "evaluations.jsonl")) as f:
        e = json.loads(f.readline())
    n = int(round(e["mean_steps"] * e["rollouts"]))
    return {"side": "dexforge eval (batched)", "steps": n, "seconds": e["seconds"],
            "steps_per_second": n / e["seconds"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rollouts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--camera", default="vil_camera")
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--dexforge", default="target/release/dexforge")
    ap.add_argument("--device", default="cpu",
                    help="cpu, or cuda / cuda:N for both sides (dexforge built with --features cuda)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        torch.manual_seed(0)
        vit = timm.create_model("vit_base_patch16_224", pretrained=False, num_classes=0)
        weights = os.path.join(out, "vit_b16.pth")
        torch.save(vit.state_dict(), weights)
        ours = dexforge_eval(a.dexforge, weights, a.rollouts, a.steps, a.size, a.camera, a.device, out)
        ref = reference_loop(weights, a.rollouts, a.steps, a.size, a.camera, a.threads, a.device)
    for r in (ref, ours):
        print(json.dumps(r))
    print(json.dumps({"speedup": ours["steps_per_second"] / ref["steps_per_second"]}))


if __name__ == "__main__":
    sys.exit(main())
