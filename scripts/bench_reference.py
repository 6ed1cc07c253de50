"""Reference side of `dexforge bench`: times gymnasium-robotics and Python MuJoCo the same
way dexforge times itself (one warm-up round, then the median rate of ROUNDS rounds), and
prints that one number.

    bench_reference.py step TASK STEPS ROUNDS
    bench_reference.py vector TASK N STEPS ROUNDS
    bench_reference.py render TASK CAMERA FRAMES ROUNDS
    bench_reference.py eval TASK ROLLOUTS STEPS PROPRIO_DIM POLICY_SEED

`eval` is the serial loop of the R3M harness with a state policy, for `dexforge bench eval`:
it runs one evaluation per line read from stdin and prints its seconds and control steps, so
that its rounds alternate with dexforge's in one run; it needs torch besides gymnasium-robotics.
"""
import sys

import numpy as np

from bench_timing import median_rate, serial_rollouts, single_loop, vector_loop

IDS = {"door": "AdroitHandDoor-v1", "hammer": "AdroitHandHammer-v1",
       "pen": "AdroitHandPen-v1", "relocate": "AdroitHandRelocate-v1"}


def step(task, steps, rounds):
    import gymnasium
    import gymnasium_robotics  # noqa: F401
    env = gymnasium.make(IDS[task])
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(steps,) + env.action_space.shape).astype(np.float32)
    return median_rate(rounds, steps, single_loop(env, actions))


def vector(task, n, steps, rounds):
    import gymnasium
    import gymnasium_robotics  # noqa: F401
    envs = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make(IDS[task]) for _ in range(n)])
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, size=(steps,) + envs.action_space.shape).astype(np.float32)
    try:
        return median_rate(rounds, steps * n, vector_loop(envs, actions))
    finally:
        envs.close()


def render(task, camera, frames, rounds):
    import pathlib
    import mujoco
    import gymnasium_robotics
    xml = pathlib.Path(gymnasium_robotics.__file__).parent / "envs/assets/adroit_hand" / f"adroit_{task}.xml"
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, 224, 224)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam < 0:
        cam = 0  # the reference scene lacks this camera: use its first one

    def run():
        for _ in range(frames):
            renderer.update_scene(data, camera=cam)
            renderer.render()
    return median_rate(rounds, frames, run)


def evaluate(task, rollouts, steps, proprio, seed):
    """Serves `dexforge bench eval`: per request, `rollouts` episodes of `steps` control steps
    from seeds 0.. in one environment, a torch MLP of the protocol's shape (BatchNorm, 256-256
    tanh, the last layer scaled by 1e-2 as the harness initialises it, eval mode) acting on the
    observation after its first `proprio` values, then those, as dexforge's state encoder orders
    them."""
    import time
    import gymnasium
    import gymnasium_robotics  # noqa: F401
    import torch
    torch.manual_seed(seed)
    env = gymnasium.make(IDS[task], max_episode_steps=steps)
    obs_dim = env.observation_space.shape[0]
    act_dim = env.action_space.shape[0]
    mlp = torch.nn.Sequential(
        torch.nn.BatchNorm1d(obs_dim), torch.nn.Linear(obs_dim, 256), torch.nn.Tanh(),
        torch.nn.Linear(256, 256), torch.nn.Tanh(), torch.nn.Linear(256, act_dim))
    with torch.no_grad():
        mlp[-1].weight.mul_(1e-2)
        mlp[-1].bias.mul_(1e-2)
    mlp.eval()
    def act(obs):
        x = np.concatenate([obs[proprio:], obs[:proprio]])
        return mlp(torch.as_tensor(x, dtype=torch.float32)[None])[0].numpy()

    for _ in sys.stdin:
        t = time.perf_counter()
        with torch.no_grad():
            n = serial_rollouts(env, rollouts, steps, act)
        print(f"{time.perf_counter() - t:.6f} {n}", flush=True)


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "step":
        r = step(args[0], int(args[1]), int(args[2]))
    elif mode == "vector":
        r = vector(args[0], int(args[1]), int(args[2]), int(args[3]))
    elif mode == "eval":
        evaluate(args[0], int(args[1]), int(args[2]), int(args[3]), int(args[4]))
        sys.exit(0)
    elif mode == "render":
        import os
        os.environ.setdefault("MUJOCO_GL", "egl")
        r = render(args[0], args[1], int(args[2]), int(args[3]))
    else:
        sys.exit(f"unknown mode {mode}")
    print(f"{r:.3f}")
