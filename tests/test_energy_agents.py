"""The shipped energy-efficiency policies and the committed energy records, recomputed.

Each policy is flown through the single env on the first draw of its committed test-range
record (``results/energy/agents_T740_test.json``, by ``ris-uav evaluate`` on the energy setting): its
zip carries the env kwargs (``objective="energy_efficiency"``), the flight meets constraint (1)
and the acceleration bound (the record says so too), the env's return is the
flight's EE, and that EE is the record's to ``LEARNED_REL`` (``tests/test_pinned_results.py``
says why 1e-6).
"""

import json
from pathlib import Path

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from agents.policy import load_policy
from baselines import energy
from baselines.energy.scores import DINKELBACH, score_draw
from baselines.feasibility import is_feasible
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.energy import acceleration_excess

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "energy"
LEARNED_REL = 1e-6
SHIPPED = {"PPO": "ppo-RisUav-v0-ee.zip"}


def _json(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_reproduces_its_first_test_draw(name: str) -> None:
    record = _json("agents_T740_test.json")
    path = ROOT / "agents" / "pretrained" / SHIPPED[name]
    assert Path(record["models"][name]["path"]).name == SHIPPED[name]
    policy = load_policy(path)
    kwargs = policy.metadata["env_kwargs"]
    assert kwargs == record["models"][name]["env_kwargs"] and kwargs["objective"] == "energy_efficiency"
    env = gym.make("RisUav-v0", **kwargs)
    seed = record["seeds"][0]
    obs, _ = env.reset(seed=seed)
    episode_return, done, violated = 0.0, False, []
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, done, _, info = env.step(action)
        episode_return += reward
        violated.append(info["accel_violated"])
    sc = env.unwrapped.scenario
    q = info["trajectory"]
    assert sc.T == record["T"] and sc.a_max == record["a_max"] == energy.acceleration_bound(Scenario())
    pinned = record["draws"][0]["methods"][name]
    # Constraint (1) and the bound: the env's reach keeps qF reachable under a_max
    # (motion.reach_disks), so no flight has to break it.
    assert is_feasible(sc, q)
    assert not any(violated)
    assert energy.is_flyable(sc, q, sc.a_max) and pinned["within_a_max"]
    assert acceleration_excess(q, sc.q_F, sc.delta_t, sc.a_max) == pytest.approx(
        pinned["acceleration_excess"], rel=LEARNED_REL, abs=1e-9
    )
    channel, _ = draw_flight(sc, seed)
    ee, rate, total = energy.efficiency(sc, channel, q)
    assert info["objective"] == pytest.approx(ee, rel=1e-9)
    assert episode_return == pytest.approx(ee, rel=1e-9)
    assert info["energy_total"] == pytest.approx(total, rel=1e-9)
    assert ee == pytest.approx(pinned["energy_efficiency"], rel=LEARNED_REL)
    assert rate == pytest.approx(pinned["average_rate"], rel=LEARNED_REL)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_dinkelbach_beats_every_heuristic_on_every_draw_of_the_figure() -> None:
    """The EE-against-T figure's check, from its committed record, and its first draw at the
    smallest T recomputed (the optimiser's numbers to rel 1e-9)."""
    figure = _json("ee_vs_T.json")
    assert figure["beats_all_every_draw"]
    assert all(row["beats_all"] == row["draws"] >= 3 for row in figure["table"])
    smallest = min(figure["table"], key=lambda row: row["T"])["T"]
    record = _json(f"scores_T{smallest:g}_validation.json")
    draw = record["draws"][0]
    fresh = score_draw(Scenario(T=record["T"]), draw["seed"])
    assert fresh["beats_all"] and draw["beats_all"]
    for name, values in draw["methods"].items():
        assert fresh["methods"][name]["energy_efficiency"] == pytest.approx(values["energy_efficiency"], rel=1e-9)
    assert fresh["methods"][DINKELBACH]["energy_efficiency"] > max(
        v["energy_efficiency"] for k, v in fresh["methods"].items() if k != DINKELBACH
    )
