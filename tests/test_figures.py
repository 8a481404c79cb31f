"""The figures' helpers: the served user in the multi-user render, hover points, curve labels, the flight GIF."""

import gymnasium as gym
import numpy as np
import pytest

import ris_uav_env  # noqa: F401  (registers the ids)

pytest.importorskip("matplotlib")


def _ring_pixels(frame: np.ndarray) -> np.ndarray:
    """(row, column) of the pixels drawn in the served user's colour (the ring alone)."""
    from matplotlib.colors import to_rgb

    from ris_uav_env.rendering import SERVED_COLOUR

    colour = np.round(255 * np.array(to_rgb(SERVED_COLOUR))).astype(np.uint8)
    return np.argwhere(np.all(frame == colour, axis=-1))


def test_multiuser_render_rings_the_served_user() -> None:
    env = gym.make("RisUavMultiUser-v0", T=100, render_mode="rgb_array")
    users = env.unwrapped.users
    env.reset(seed=0)
    # Before the first slot no user has been served: no ring.
    assert len(_ring_pixels(env.render())) == 0
    frames, centres = [], []
    for k in range(len(users)):
        env.reset(seed=0)
        action = np.zeros(6, dtype=np.float32)
        action[0], action[2 + k] = 1.0, 1.0  # the same moves along +x, user k's score highest
        for _ in range(5):
            _, _, _, _, info = env.step(action)
        assert info["served"] == k
        frames.append(env.render())
        ring = _ring_pixels(frames[-1])
        assert len(ring) > 50
        centres.append(ring.mean(axis=0))
    # The same flight serving another user draws another frame, the ring where that user is.
    assert all(not np.array_equal(frames[0], f) for f in frames[1:])
    centres = np.array(centres)
    west, east = np.argmin(users[:, 0]), np.argmax(users[:, 0])
    south, north = np.argmin(users[:, 1]), np.argmax(users[:, 1])
    assert centres[west, 1] < centres[east, 1] and centres[south, 0] > centres[north, 0]


def test_single_user_render_has_no_ring() -> None:
    env = gym.make("RisUav-v0", T=40, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert len(_ring_pixels(env.render())) == 0


def test_hover_points_sum_the_time_per_served_user() -> None:
    from agents.figures import hover_points

    D, delta_t = 25.0, 1.0
    # 4 moves at full speed, 10 slots near (100, 0) (5 serving user 0, 5 user 1), 3 moves on,
    # 6 slots 1 m from a point 10 m away from the first hover (merged into it), 3 moves on.
    q = [(25.0 * n, 0.0) for n in range(4)]
    q += [(100.0 + 0.1 * n, 0.0) for n in range(10)]
    q += [(125.0, 0.0), (150.0, 0.0), (125.0, 0.0)]
    q += [(110.0, 1.0 * (n % 2)) for n in range(6)]
    q += [(135.0, 0.0), (160.0, 0.0), (185.0, 0.0)]
    schedule = [0] * 4 + [0] * 5 + [1] * 5 + [0] * 3 + [2] * 6 + [0] * 3
    points = hover_points(np.array(q), np.array(schedule), D, delta_t, 3)
    assert len(points) == 1
    centre, seconds = points[0]
    np.testing.assert_allclose(seconds, [5.0, 5.0, 6.0])
    assert 100.0 < centre[0] < 110.0
    # A flight at full speed never hovers.
    assert hover_points(np.array(q[:4]), np.zeros(4, dtype=int), D, delta_t, 3) == []


def test_curve_labels_read_params_not_a_dict() -> None:
    from agents.curves import curve_label

    params = "gamma=0.9 \"normalize={'norm_obs': True, 'norm_reward': False}\""
    command = f"ris-uav train --algo sac --seed 0 --params {params}"
    assert curve_label({"seed": 0, "command": command}) == "seed 0 (gamma=0.9; normalize: norm_obs)"
    assert curve_label({"seed": 2, "command": "ris-uav train --seed 2"}) == "seed 2"


def test_kept_slots_are_even_and_hold_both_ends() -> None:
    from agents.animate import kept_slots

    slots = kept_slots(740, 100)
    assert len(slots) == 100 and slots[0] == 0 and slots[-1] == 740
    assert max(np.diff(slots)) - min(np.diff(slots)) <= 1
    assert kept_slots(5, 100) == [0, 1, 2, 3, 4, 5]


@pytest.mark.slow  # seconds of rendering frames: the slow tier
def test_animate_writes_a_gif_and_its_record_and_keeps_an_existing_one(tmp_path, capsys) -> None:
    pytest.importorskip("stable_baselines3")
    import json

    from PIL import Image

    from agents.cli import main

    out = tmp_path / "flight.gif"
    argv = ["animate", "--env-kwargs", "T=40", "--frames", "12", "--out", str(out)]
    assert main(argv) == 0
    record = json.loads((tmp_path / "flight.gif.json").read_text())
    assert record["command"].startswith("ris-uav animate") and record["env_kwargs"] == {"T": 40.0}
    assert record["N"] == 40 and record["frames"] == 12 and record["slots_kept"][-1] == 40
    assert record["score"]["name"] == "R-bar (eq. 8)" and 0 < record["score"]["bps_hz"] < 10
    with Image.open(out) as gif:
        assert gif.n_frames == 12 and gif.size == tuple(record["frame_size_px"])
    before = out.read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_bytes() == before
    assert main([*argv, "--overwrite"]) == 0
    assert main(["animate", "--frames", "1", "--out", str(tmp_path / "x.gif")]) == 2
