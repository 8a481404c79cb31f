"""The comparison path: identical draws for every method, R-bar through average_rate, policies."""

import numpy as np
import pytest
from conftest import assert_close

from baselines import heuristic
from baselines.compare import (
    HeuristicMethod,
    Method,
    MethodResult,
    NpbMethod,
    PolicyMethod,
    ScaMethod,
    compare,
    compare_seed,
    paper_methods,
)
from ris_uav_env import RisUavEnv, Scenario, average_rate, draw_flight


class _Steer:
    """A stand-in for an SB3 model: a fixed action, SB3's predict signature."""

    def __init__(self, action: tuple[float, float]) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        self.calls = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=False):  # type: ignore[no-untyped-def]
        assert deterministic
        assert obs.shape == (6,)
        self.calls += 1
        return self.action, state


def test_paper_methods_on_one_draw() -> None:
    sc = Scenario(T=60)
    channel, theta = draw_flight(sc, 3, "random")
    methods = paper_methods()
    assert [m.name for m in methods] == ["JT&PB", "T/NPB", "HT/PB", "HT/NPB"]
    assert all(isinstance(m, Method) for m in methods)
    results = compare(sc, channel, methods, theta=theta)
    assert list(results) == ["JT&PB", "T/NPB", "HT/PB", "HT/NPB"]
    for method in methods:
        r = results[method.name]
        assert isinstance(r, MethodResult) and r.phase_mode == method.phase_mode
        phases = theta if method.phase_mode == "random" else None
        assert r.average_rate == average_rate(sc, channel, r.trajectory, method.phase_mode, phases)
        assert r.wall_time_s >= 0
    np.testing.assert_array_equal(results["HT/PB"].trajectory, heuristic.trajectory(sc))
    assert results["JT&PB"].average_rate > results["HT/PB"].average_rate > results["HT/NPB"].average_rate
    assert methods[0].last_result.status == "converged"


def test_compare_seed_uses_the_draw_of_reset() -> None:
    sc = Scenario(T=60)
    seed = 12
    env = RisUavEnv(scenario=sc, phase_mode="random")
    env.reset(seed=seed)
    channel, theta = draw_flight(sc, seed, "random")
    assert env.channel == channel
    np.testing.assert_array_equal(env.theta, theta)
    optimal_env = RisUavEnv(scenario=sc)
    optimal_env.reset(seed=seed)
    assert optimal_env.channel == channel
    results, bound = compare_seed(sc, seed, [HeuristicMethod("HT/NPB", "random")])
    q = heuristic.trajectory(sc)
    assert results["HT/NPB"].average_rate == average_rate(sc, channel, q, "random", theta)
    assert bound >= average_rate(sc, channel, q)


def test_policy_method_flies_the_env() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 4)
    policy = _Steer((1.0, 0.0))
    method = PolicyMethod(policy, name="east")
    assert isinstance(method, Method) and method.phase_mode == "optimal"
    results = compare(sc, channel, [method, HeuristicMethod()])
    assert policy.calls == sc.N
    env = RisUavEnv(scenario=sc)
    env.reset(options={"channel": channel})
    for _ in range(sc.N):
        *_, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert terminated
    np.testing.assert_array_equal(results["east"].trajectory, info["trajectory"])
    assert results["east"].average_rate == pytest.approx(info["average_rate"], rel=1e-12)
    assert results["HT/PB"].average_rate > 0


def test_bad_inputs_raise() -> None:
    sc = Scenario(T=60)
    channel, theta = draw_flight(sc, 5, "random")
    with pytest.raises(ValueError, match="theta"):
        compare(sc, channel, [NpbMethod()])
    with pytest.raises(ValueError, match="two methods"):
        compare(sc, channel, [HeuristicMethod(), HeuristicMethod()])
    with pytest.raises(ValueError, match="predict"):
        PolicyMethod(object())
    with pytest.raises(ValueError, match="phase_mode"):
        compare(sc, channel, [HeuristicMethod("odd", "sideways")], theta=theta)
    with pytest.raises(ValueError, match="M = 10"):
        compare(sc.replace(M=10), channel, [ScaMethod()])


def test_compare_serves_the_random_instances_and_the_random_multiuser_layouts(tmp_path, capsys) -> None:
    """``ris-uav compare`` of the two random-instance settings: each draw is the instance its
    reset installs, scored by the setting's baselines."""
    import json

    import gymnasium as gym

    from agents.cli import main
    from baselines.composition import flight_of
    from baselines.settings import setting_of

    argv = ["compare", "--env", "RisUavRandom-v0", "--env-kwargs", "T_range=(50,60)", "--draws", "2"]
    assert main([*argv, "--seed-range", "validation", "--out", str(tmp_path / "one")]) == 0
    record = json.loads((tmp_path / "one" / "instances.json").read_text())
    env = gym.make("RisUavRandom-v0", T_range=(50, 60))
    draw = record["draws"][1]
    env.reset(seed=draw["seed"])
    sc = env.unwrapped.scenario
    assert_close([draw["T"], *draw["w_G"]], [sc.T, *sc.w_G])
    results = compare(sc, env.unwrapped.channel, setting_of("RisUavRandom-v0").baselines({}, {}))
    assert draw["methods"]["JT&PB"]["average_rate"] == pytest.approx(results["JT&PB"].average_rate, rel=1e-9)
    assert (tmp_path / "one" / "instances.png").read_bytes()[:4] == b"\x89PNG"
    argv = ["compare", "--env", "RisUavMultiUserRandom-v0", "--draws", "2", "--T", "45", "--jobs", "1"]
    assert main([*argv, "--out", str(tmp_path / "mu")]) == 0
    record = json.loads((tmp_path / "mu" / "baselines.json").read_text())
    assert record["env_id"] == "RisUavMultiUserRandom-v0"
    draws = record["draws_records"]
    assert draws[0]["users"] != draws[1]["users"]
    flight = flight_of(gym.make("RisUavMultiUserRandom-v0", T=45.0), draws[1]["seed"])
    assert_close(draws[1]["users"], flight.users)
    capsys.readouterr()
    assert main(["compare", "--env", "RisUavRandom-v0", "--draws", "1", "--out", str(tmp_path / "bad")]) == 2
    assert "at least 2 draws" in capsys.readouterr().err and not (tmp_path / "bad").exists()
