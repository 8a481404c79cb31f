"""A few committed numbers, recomputed: what the refactors must not change.

Each value is read from the committed results file it appears in and recomputed through
the public path that made it (``compare``, the shipped policies, ``draw_instance``).
"""

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents.policy import generalist_method, load_policy
from baselines.compare import PolicyMethod, ScaMethod, compare, compare_seed, paper_methods
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.variants import draw_instance

RESULTS = Path(__file__).resolve().parents[1] / "results"
PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"


def _json(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def test_fig3_first_draw_at_T_60():
    record = _json("fig3.json")["draws"][0]
    assert (record["T"], record["seed"]) == (60, 0)
    methods = paper_methods(dpp=True)
    methods.append(generalist_method(str(PRETRAINED / "ppo-RisUavRandom-v0.zip"), "learned (generalist)"))
    results, bound = compare_seed(Scenario(T=60.0), 0, methods)
    # The bound's reachable sets now grow by the feasibility tolerance (1 nm a slot), so that
    # it holds at the shortest T too: a 5e-11 relative change from the committed value.
    assert bound == pytest.approx(record["upper bound"], rel=1e-9)
    for name, result in results.items():
        assert result.average_rate == pytest.approx(record[name], rel=1e-9), name


def test_evaluate_first_held_out_draw():
    doc = _json("agents/evaluation.json")
    seed = doc["seeds"][0]
    sc = Scenario()
    channel, _ = draw_flight(sc, seed)
    methods = [PolicyMethod(load_policy(PRETRAINED / "ppo-RisUav-v0.zip"), "PPO"), ScaMethod()]
    results = compare(sc, channel, methods)
    assert results["PPO"].average_rate == pytest.approx(doc["average_rate"]["PPO"][0], rel=1e-12)
    assert results["JT&PB"].average_rate == pytest.approx(doc["average_rate"]["JT&PB"][0], rel=1e-9)


def test_generalist_first_held_out_instance():
    record = _json("generalist/evaluation.json")["instances"][0]
    scenario, channel = draw_instance(record["seed"])
    assert (scenario.T, list(scenario.w_G), scenario.z_R) == (record["T"], record["w_G"], record["z_R"])
    method = generalist_method(str(PRETRAINED / "ppo-RisUavRandom-v0.zip"), "generalist")
    rate = compare(scenario, channel, [method])["generalist"].average_rate
    assert rate == pytest.approx(record["generalist_rate"], rel=1e-12)


def test_generalist_teacher_on_the_instances_where_it_switches_hover_point():
    """``fly_expert`` reads ``slots`` and ``positions`` while ``fly`` runs (the bug this pins:
    a ``fly`` that left them at the reset changed these three rates by 3e-10)."""
    from agents.generalist_eval import fly_expert

    records = {r["seed"]: r for r in _json("generalist/evaluation.json")["instances"]}
    seeds = [20018, 20058, 20072]
    for seed, rate in zip(seeds, fly_expert(seeds, {}), strict=True):
        assert rate == pytest.approx(records[seed]["expert_rate"], rel=1e-11), seed


@pytest.mark.parametrize("name", ["agent-bits1.json", "agent-bits2.json", "agent-csi0.1.json"])
def test_shipped_variant_agents_first_held_out_draw(name: str) -> None:
    """Each shipped realistic-RIS policy on the first held-out draw of its committed evaluation."""
    from agents.variants_eval import EstimatePolicy
    from ris_uav_env.phases import make_phase_model

    doc = _json(f"variants/{name}")
    csi = doc["csi_error"] is not None
    model = make_phase_model(csi_error=doc["csi_error"]) if csi else make_phase_model(phase_bits=doc["phase_bits"])
    sc = Scenario(T=doc["T"])
    channel, state = draw_flight(sc, doc["seeds"][0], model)
    shipped = {k: v for k, v in doc["models"].items() if v.startswith("agents/pretrained/")}
    assert shipped, f"{name} evaluates no shipped model"
    for label, path in shipped.items():
        policy = load_policy(PRETRAINED.parent.parent / path)
        if csi:
            method = EstimatePolicy(PolicyMethod(policy, label), label, model.name)
        else:
            method = PolicyMethod(policy, label, phase_mode=model.name)
        rate = compare(sc, channel, [method], theta=state)[label].average_rate
        assert rate == pytest.approx(doc["average_rate"][label][0], rel=1e-12), label
