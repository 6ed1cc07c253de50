"""Reference side of `dexforge bench`: times gymnasium-robotics and Python MuJoCo the same
way dexforge times itself (one warm-up round, then the median rate of ROUNDS rounds), and
prints that one number.

    bench_reference.py step TASK STEPS ROUNDS
    bench_reference.py vector TASK N STEPS ROUNDS
    bench_reference.py render TASK CAMERA FRAMES ROUNDS
"""
import sys

import numpy as np

from bench_timing import median_rate, single_loop, vector_loop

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


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "step":
        r = step(args[0], int(args[1]), int(args[2]))
    elif mode == "vector":
        r = vector(args[0], int(args[1]), int(args[2]), int(args[3]))
    elif mode == "render":
        import os
        os.environ.setdefault("MUJOCO_GL", "egl")
        r = render(args[0], args[1], int(args[2]), int(args[3]))
    else:
        sys.exit(f"unknown mode {mode}")
    print(f"{r:.3f}")
