"""The agents among moving users: the track expert that ``ris-uav imitate`` clones (the "track"
family of ``baselines.settings``) and the moving-users evaluation at user speed 0."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.imitation import TrackExpert
from baselines import mobility as bm
from baselines.settings import family_of, setting_of

SETTINGS = [
    ("RisUav-v0", {"T": 60, "user_speed": 3.0}),
    ("RisUavRandom-v0", {"T_range": (60, 60), "user_speed": 3.0}),
    ("RisUavMultiUser-v0", {"T": 60, "user_speed": 3.0}),
]


@pytest.mark.parametrize(("env_id", "kwargs"), SETTINGS)
def test_track_expert_flown_in_the_env_is_track(env_id: str, kwargs: dict) -> None:
    """The feedback expert flown from q0 in the vector env pays what ``mobility.track`` scores
    on the same draws (its actions are float32: the positions agree to rounding): R-bar for one
    user (the return over the single env's ``return_scale``, N), the min rate for several."""
    spec = gym.spec(env_id)
    vec = load_env_creator(spec.vector_entry_point)(num_envs=3, **spec.kwargs, **kwargs)
    vec.reset(seed=10000)
    expert = TrackExpert.of(vec)
    draws = [(*vec.flight(i), path) for i, path in enumerate(vec.user_paths)]
    total = np.zeros(3)
    terminated = np.zeros(3, dtype=bool)
    while not terminated.all():
        _, reward, terminated, _, _ = vec.step(expert.act(vec))
        total += reward
    expected = [bm.track(*draw).average_rate for draw in draws]
    single = gym.make(env_id, **kwargs).unwrapped
    single.reset(seed=10000)
    scale = single.return_scale
    np.testing.assert_allclose(total / scale, expected, rtol=1e-6)


def test_track_targets_read_no_future_slot() -> None:
    env = gym.make("RisUav-v0", T=60, user_speed=4.0)
    env.reset(seed=10001)
    u = env.unwrapped
    path = u.user_path.copy()
    n = 20
    other = path.copy()
    other[n:] += 30.0
    a, _ = bm.track_targets(u.scenario, u.channel, path)
    b, _ = bm.track_targets(u.scenario, u.channel, other)
    np.testing.assert_array_equal(a[:n], b[:n])
    assert not np.array_equal(a[n:], b[n:])


def test_moving_user_settings_clone_track() -> None:
    for env_id, kwargs in SETTINGS:
        assert family_of(setting_of(env_id, kwargs), "expert") == "track"
    # Without users that move, the same ids keep the fixed hover-point expert.
    assert family_of(setting_of("RisUavRandom-v0", {"T_range": (60, 60)}), "expert") == "hover"


@pytest.mark.slow
def test_imitate_track_then_evaluate_at_speed_zero(tmp_path: Path) -> None:
    """A tiny clone of track; its evaluation at speed 0 holds the users still, so the open loop
    there is SCA on today's env's draw of the same seed (instance and channel drawn first)."""
    from agents import load_policy
    from agents.cli import main
    from baselines import sca

    out = tmp_path / "run"
    args = ["imitate", "--env", "RisUav-v0", "--env-kwargs", "T=45", "user_speed=2.0", "--out", str(out)]
    assert main([*args, "--rounds", "2", "--steps", "40", "--n-envs", "3", "--epochs", "1", "--net", "16"]) == 0
    policy = load_policy(out / "model.zip")
    assert policy.metadata["env_kwargs"] == {"T": 45, "user_speed": 2.0}
    assert json.loads((out / "run.json").read_text())["expert"] == "TrackExpert"
    record_path = tmp_path / "agent.json"
    argv = ["evaluate", "--model", str(out / "model.zip"), "--speeds", "0", "2", "--episodes", "1"]
    assert main([*argv, "--seed-range", "validation", "--json", str(record_path), "--no-progress"]) == 0
    rows = {r["speed"]: r for r in json.loads(record_path.read_text())["rows"]}
    still = gym.make("RisUav-v0", T=45)
    still.reset(seed=rows[0]["seed"])
    u = still.unwrapped
    assert rows[0]["open loop"] == pytest.approx(sca.solve(u.scenario, u.channel).average_rate, rel=1e-9)
    assert rows[2]["open loop"] != pytest.approx(rows[0]["open loop"], rel=1e-6)
    assert "Speed 0: the drawn users held still" in record_path.with_suffix(".md").read_text()


@pytest.mark.parametrize("speed", [0.0, 3.0])
def test_shipped_clone_reproduces_its_first_test_draw(speed: float) -> None:
    """The shipped clone and track on the first test draw of the committed record, flown again."""
    from agents import load_policy
    from agents.evaluate import fly_moving

    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "results/mobility/agent-imitate/test/random.json").read_text())
    row = next(r for r in record["rows"] if r["speed"] == speed)
    policy = load_policy(root / record["model"])
    kwargs = {**policy.metadata["env_kwargs"], "user_speed": speed or policy.metadata["env_kwargs"]["user_speed"]}
    value, _, env = fly_moving(policy, gym.make(record["env_id"], **kwargs), row["seed"], still=speed == 0)
    assert value == pytest.approx(row["agent"], rel=1e-6)
    u = env.unwrapped
    assert bm.track(u.scenario, u.channel, u.user_path).average_rate == pytest.approx(row["track"], rel=1e-9)
