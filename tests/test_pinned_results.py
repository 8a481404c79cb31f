"""A few committed numbers, recomputed: what the refactors must not change.

Each value is read from the committed results file it appears in (the published ones: Fig. 3
and the test-range scores of ``results/test-range``) and recomputed through the public path
that made it (``compare``, the shipped policies, ``draw_instance``).

Tolerances follow what each computation is. A learned policy's rollout is compared at
``LEARNED_REL``: its float32 matmuls (``agents.policy.NumpyActor``, in OpenBLAS) round
differently under another CPU's kernels, and an action that differs in its last bits moves the
whole trajectory. ``python results/test-range/pin_spread.py`` measures the spread
(``results/test-range/pin_spread.md``, ``pin_spread_all.md``): between the machine that made
the older records and an AMD EPYC with AVX2, up to 2.8e-8 on the first draws these tests pinned
there, 1.3e-7 over the first 10 draws of every record and 5.2e-7 on the worst of all draws (a
multi-user schedule or a 1-bit phase that flips); OpenBLAS's Sandybridge and Nehalem kernels
move the test-range rollouts by up to 8.2e-8; ``ATEN_CPU_CAPABILITY=default`` and
``OPENBLAS_CORETYPE=Haswell`` change nothing on that machine (torch is not on the rollout path,
Haswell is its own kernel). 1e-6 is 35 times the spread on the pinned draws and twice the worst
over all draws. SCA keeps its solver's reproducibility (rel 1e-9); NumPy physics of fixed
trajectories (the generalist's expert) stays tight (rel 1e-11).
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
TEST_RANGE = RESULTS / "test-range"
PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
LEARNED_REL = 1e-6
"""Relative tolerance of a learned policy's R-bar across CPUs (the module's docstring says why)."""


def _json(name: str, folder: Path = TEST_RANGE) -> dict:
    return json.loads((folder / name).read_text())


def test_fig3_first_draw_at_T_60():
    record = _json("fig3.json", RESULTS)["draws"][0]
    assert (record["T"], record["seed"]) == (60, 0)
    methods = paper_methods(dpp=True)
    methods.append(generalist_method(str(PRETRAINED / "ppo-RisUavRandom-v0.zip"), "learned (generalist)"))
    results, bound = compare_seed(Scenario(T=60.0), 0, methods)
    # The bound's reachable sets now grow by the feasibility tolerance (1 nm a slot), so that
    # it holds at the shortest T too: a 5e-11 relative change from the committed value.
    assert bound == pytest.approx(record["upper bound"], rel=1e-9)
    for name, result in results.items():
        rel = LEARNED_REL if name == "learned (generalist)" else 1e-9
        assert result.average_rate == pytest.approx(record[name], rel=rel), name


def test_evaluate_first_test_draw():
    doc = _json("paper/evaluation.json")
    seed = doc["seeds"][0]
    sc = Scenario()
    channel, _ = draw_flight(sc, seed)
    methods = [PolicyMethod(load_policy(PRETRAINED / "ppo-RisUav-v0.zip"), "PPO"), ScaMethod()]
    results = compare(sc, channel, methods)
    assert results["PPO"].average_rate == pytest.approx(doc["average_rate"]["PPO"][0], rel=LEARNED_REL)
    assert results["JT&PB"].average_rate == pytest.approx(doc["average_rate"]["JT&PB"][0], rel=1e-9)


def test_generalist_first_test_instance():
    record = _json("generalist/evaluation.json")["instances"][0]
    scenario, channel = draw_instance(record["seed"])
    assert (scenario.T, list(scenario.w_G), scenario.z_R) == (record["T"], record["w_G"], record["z_R"])
    method = generalist_method(str(PRETRAINED / "ppo-RisUavRandom-v0.zip"), "generalist")
    rate = compare(scenario, channel, [method])["generalist"].average_rate
    assert rate == pytest.approx(record["generalist_rate"], rel=LEARNED_REL)


def test_generalist_teacher_on_every_test_instance():
    """``fly_expert`` reads ``slots`` and ``positions`` while ``fly`` runs (the bug this pins:
    a ``fly`` that left them at the reset changed the rates of the instances where the expert
    switches hover point by 3e-10). NumPy physics only, so the tolerance stays tight."""
    from agents.instances import fly_expert

    records = _json("generalist/evaluation.json")["instances"]
    seeds = [r["seed"] for r in records]
    for record, rate in zip(records, fly_expert(seeds, {}), strict=True):
        assert rate == pytest.approx(record["expert_rate"], rel=1e-11), record["seed"]


@pytest.mark.parametrize("name", ["agent-bits1.json", "agent-bits2.json", "agent-csi0.1.json"])
def test_shipped_variant_agents_first_test_draw(name: str) -> None:
    """Each shipped realistic-RIS policy on the first test draw of its committed evaluation."""
    from agents.evaluate import EstimatePolicy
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
        assert rate == pytest.approx(doc["average_rate"][label][0], rel=LEARNED_REL), label
