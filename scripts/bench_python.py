"""Python-side speed of the dexforge package against gymnasium-robotics, in one run.

    .dexforge/venv/bin/python scripts/bench_python.py [--rounds 5]

Prints the Markdown tables of BENCHMARKS.md ("Python package"). Each figure is the median of
ROUNDS timed rounds after a warm-up; the two sides of a row alternate round by round.
"""
import argparse
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import gymnasium_robotics  # noqa: E402,F401
import numpy as np  # noqa: E402

import dexforge  # noqa: E402
from bench_timing import interleaved, single_loop, vector_loop  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--pixels", choices=["ours", "ref"], help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.pixels:
        return pixels(args.pixels)
    rng = np.random.default_rng(0)

    print("| env (door, state observations) | dexforge steps/s | gymnasium-robotics steps/s | ratio |")
    print("|---|---|---|---|")
    acts = rng.uniform(-1, 1, (args.steps, 28)).astype(np.float32)
    ours = gymnasium.make("dexforge/Door-v0")
    ref = gymnasium.make("AdroitHandDoor-v1")
    a, b = interleaved(args.rounds, args.steps, single_loop(ours, acts), single_loop(ref, acts))
    print(f"| single env | {a:.0f} | {b:.0f} | {a / b:.2f}x |")
    for n in (8, 32):
        steps = max(20, args.steps // n * 2)
        acts = rng.uniform(-1, 1, (steps, n, 28)).astype(np.float32)
        ours = dexforge.VectorEnv("door", num_envs=n)
        ref = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make("AdroitHandDoor-v1") for _ in range(n)])
        a, b = interleaved(args.rounds, steps * n, vector_loop(ours, acts), vector_loop(ref, acts))
        ref.close()
        print(f"| vector, N = {n} (dexforge.VectorEnv vs AsyncVectorEnv) | {a:.0f} | {b:.0f} | {a / b:.2f}x |")

    print()
    print("| pixels (door, camera `fixed`, one 224x224 frame per step) | dexforge frames/s | gymnasium-robotics frames/s | ratio |")
    print("|---|---|---|---|")
    # Each side renders in a process of its own: two GL contexts in one process interfere.
    runs = {"ours": [], "ref": []}
    for _ in range(args.rounds):
        for side in runs:
            out = subprocess.run([sys.executable, __file__, "--pixels", side], check=True, capture_output=True, text=True)
            runs[side].append(float(out.stdout.strip().splitlines()[-1]))
    a, b = statistics.median(runs["ours"]), statistics.median(runs["ref"])
    print(f"| step + frame to the caller (ours: fast preset; reference: render_mode='rgb_array') | {a:.0f} | {b:.0f} | {a / b:.2f}x |")


def pixels(side, frames=60):
    acts = np.random.default_rng(1).uniform(-1, 1, (frames, 28)).astype(np.float32)
    if side == "ours":
        env = gymnasium.make("dexforge/Door-v0", obs_mode="pixels", cameras=["fixed"], width=224, height=224)
        grab = lambda: None  # noqa: E731  (the frame is in the observation)
    else:
        env = gymnasium.make("AdroitHandDoor-v1", render_mode="rgb_array", width=224, height=224, camera_name="fixed")
        grab = env.render
    env.reset(seed=0)
    env.step(acts[0]); grab()
    t = time.perf_counter()
    for a in acts:
        env.step(a)
        grab()
    print(frames / (time.perf_counter() - t))

if __name__ == "__main__":
    main()
