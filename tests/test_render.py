import os

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("matplotlib")


def test_rgb_array_frame():
    env = gym.make("RisUav-v0", T=40, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(np.array([1.0, 0.5], dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape == first.shape and not np.array_equal(frame, first)


def test_render_needs_reset():
    env = gym.make("RisUav-v0", T=40, render_mode="rgb_array").unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


@pytest.mark.slow
def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(
        gym.make("RisUav-v0", T=40, render_mode="rgb_array"), str(tmp_path), disable_logger=True
    )
    env.reset(seed=0)
    terminated = False
    while not terminated:
        _, _, terminated, _, _ = env.step(np.array([1.0, 0.0], dtype=np.float32))
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_human_mode_goes_through_gymnasium_wrapper(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setitem(os.environ, "SDL_VIDEODRIVER", "dummy")
    env = gym.make("RisUav-v0", T=40, render_mode="human")
    assert isinstance(env, gym.wrappers.HumanRendering) or any(
        isinstance(w, gym.wrappers.HumanRendering) for w in _wrappers(env)
    )
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    env.close()


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_frames_have_one_view_and_no_warnings():
    import warnings

    from ris_uav_env.rendering import frame

    env = gym.make("RisUav-v0", T=60, render_mode="rgb_array")
    env.reset(seed=0)
    x_lim, y_lim, size = frame(env.unwrapped.scenario)
    # The paper's scene is 1000 m wide and 70 m tall: the view is wide, not a square box.
    assert x_lim[1] - x_lim[0] > 2 * (y_lim[1] - y_lim[0])
    shapes = set()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for action in ([1.0, 0.6], [-1.0, -1.0], [1.0, 0.0]):
            for _ in range(10):
                env.step(np.array(action, dtype=np.float32))
            shapes.add(env.render().shape)
    assert shapes == {(size[1], size[0], 3)}
