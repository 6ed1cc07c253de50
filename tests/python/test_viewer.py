"""render_mode="human": the ``dexforge view`` window, on a private X server (Xvfb), checked by an
X screenshot of it (xwd) against the ``rgb_array`` render of the same state. Skipped only where
Xvfb is not installed (scripts/setup.sh installs it, xwd, xdotool and ffmpeg)."""
import subprocess

import gymnasium
import numpy as np
import pytest

import dexforge  # noqa: F401  (registers the environments)


def screenshot(task: str, folder) -> np.ndarray | None:
    """The viewer window of `task` as an HxWx3 uint8 array (xwd, decoded by ffmpeg), or None
    when no such window exists."""
    from PIL import Image

    xwd, png = folder / "window.xwd", folder / "window.png"
    grab = subprocess.run(["xwd", "-silent", "-name", f"dexforge view: {task}", "-out", str(xwd)], capture_output=True)
    if grab.returncode != 0:
        return None
    subprocess.run(["ffmpeg", "-v", "error", "-y", "-i", str(xwd), "-pix_fmt", "rgb24", str(png)], check=True)
    return np.asarray(Image.open(png).convert("RGB"))


@pytest.mark.parametrize("env_id, task", [("dexforge/Pan-v0", "pan"), ("dexforge/Relocate-v0", "relocate")])
def test_human_mode_window_shows_every_step(x_display, tmp_path, env_id, task):
    env = gymnasium.make(env_id, render_mode="human", width=160, height=120)
    # Closed before the X server stops: Xlib ends a process whose display goes away.
    try:
        assert "human" in env.metadata["render_modes"]
        native = env.unwrapped._env
        camera = env.unwrapped.render_camera
        env.reset(seed=2)
        at_reset = native.render(camera, 160, 120, "fast")
        window = screenshot(task, tmp_path)
        assert window is not None, "reset opened no window"
        assert np.abs(window.astype(int) - at_reset).max() <= 2
        rng = np.random.default_rng(0)
        for _ in range(6):
            env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        stepped = native.render(camera, 160, 120, "fast")
        assert not np.array_equal(stepped, at_reset), "the scene moved"
        # The window shows the state after the last step, not the reset.
        assert np.abs(screenshot(task, tmp_path).astype(int) - stepped).max() <= 2
        assert env.render() is None
    finally:
        env.close()
    assert screenshot(task, tmp_path) is None, "close() closes the window"


def test_q_in_the_window_closes_it_and_the_episode_goes_on(x_display, tmp_path):
    env = gymnasium.make("dexforge/Door-v0", render_mode="human", width=160, height=120)
    try:
        env.reset(seed=0)
        assert screenshot("door", tmp_path) is not None
        # Typed through XTEST; with no window manager the keyboard goes to the window under the
        # pointer, the screen's centre, where the window opens.
        subprocess.run(["xdotool", "key", "q"], check=True)
        # The window reads the key at its next frame (allowing a few, for the key's way
        # through the X server).
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape, np.float32))
            if screenshot("door", tmp_path) is None:
                break
        assert screenshot("door", tmp_path) is None, "Q closed the window"
        _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not (terminated or truncated) and env.render() is None
    finally:
        env.close()


def test_human_mode_without_a_display_says_why(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    env = gymnasium.make("dexforge/Pan-v0", render_mode="human", width=32, height=32)
    with pytest.raises(RuntimeError, match=r"no display: \$DISPLAY is not set"):
        env.reset(seed=0)
