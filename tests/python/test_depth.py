"""render_mode="depth_array": float32 depth in metres from the render camera."""
import gymnasium
import numpy as np

import dexforge  # noqa: F401  (registers the environments)


def depth(camera):
    env = gymnasium.make("dexforge/Door-v0", render_mode="depth_array", width=64, height=48,
                         render_camera=camera)
    env.reset(seed=0)
    return env, env.render()


def test_depth_array_is_metres_from_the_render_camera():
    env, d = depth("fixed")
    assert "depth_array" in env.metadata["render_modes"]
    assert d.dtype == np.float32 and d.shape == (48, 64) and np.isfinite(d).all()
    # The door and hand are within a metre or two of the camera; pixels that see nothing get
    # the far plane, and they are the minority.
    assert 0.05 < d.min() < np.median(d) < 3.0
    assert (d > 0.9 * d.max()).mean() < 0.5
    # Another camera, another depth image.
    _, top = depth("top")
    assert np.abs(top - d).mean() > 0.05
