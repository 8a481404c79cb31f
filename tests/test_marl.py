"""``agents.marl``: RLlib's multi-agent PPO on the PettingZoo env of several UAVs, end to end on the real engine,
and its committed record (``results/multi_uav/learners``).

A tiny run per variant (K = 2, T = 40 s, one PPO iteration of two flights) on a private local Ray:
it trains, and the trained modules act in a fresh env for a whole flight. Slow tier: Ray and torch
take some tens of seconds to start on a shared 2-CPU machine. The record's checks are fast.
"""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from agents import marl
from baselines import multi_uav_bcd as mb
from ris_uav_env.multi_uav_pettingzoo import parallel_env
from ris_uav_env.seeds import TEST, TRAINING, VALIDATION, test_seeds

RECORD = Path(__file__).resolve().parents[1] / "results" / "multi_uav" / "learners"
needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs the ray extra")
pytestmark = [
    pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning"),
    # RLlib registers its multi-agent wrapper with gymnasium once per algorithm built.
    pytest.mark.filterwarnings("ignore:.*Overriding environment rllib-multi-agent-env-v0:UserWarning"),
]

ENV = {"K": 2, "T": 40.0}


@pytest.fixture(scope="module")
def session() -> Iterator[None]:
    pytest.importorskip("ray.rllib")
    with marl.ray_session(num_cpus=2):
        yield


@pytest.mark.slow
@needs_ray
@pytest.mark.parametrize("variant", marl.VARIANTS)
def test_a_tiny_training_run_gives_a_policy_that_flies_the_env(session: None, variant: str) -> None:
    trained = marl.train(variant, 1, ENV, seed=3, episodes_per_batch=2, num_envs=2)
    try:
        modules = set(trained.algo.get_config().policies)
        assert modules == ({"uav_0", "uav_1"} if variant == "ippo" else {marl.SHARED_MODULE})
        (row,) = trained.rows
        N = parallel_env(**ENV).fleet.scenario.N
        assert row["env_steps"] >= 2 * N
        assert row["objective_mean"] is not None and row["objective_mean"] >= 0.0

        env = marl.flight_env(variant, ENV)
        obs, _ = env.reset(seed=10_000)
        actions = marl.act(trained, obs)
        assert set(actions) == {"uav_0", "uav_1"}
        for agent, a in actions.items():
            assert a.shape == env.action_space(agent).shape and np.all(np.isfinite(a))
        info = marl.fly_policy(trained, 10_000)
        assert len(info["trajectory"][0]) == N
        assert info["objective"] == pytest.approx(min(info["user_rates"]), rel=1e-12)
        with pytest.raises(ValueError, match="test seeds"):
            marl.fly_policy(trained, test_seeds(1)[0])
    finally:
        trained.stop()


@pytest.mark.slow
@needs_ray
def test_training_envs_fly_training_draws_only() -> None:
    """RLlib seeds an env once (s); its flights are then the training draws 1000 s, 1000 s + 1, ..."""
    env = marl.env_creator(ENV)
    plain = parallel_env(**ENV)
    for seed, draw in ((7, 7000), (None, 7001), (None, 7002)):
        env.reset(seed=seed)
        plain.reset(seed=draw)
        assert draw in TRAINING
        np.testing.assert_array_equal(env.par_env.flight.h_tilde, plain.flight.h_tilde)
        np.testing.assert_array_equal(env.par_env.flight.h_rg, plain.flight.h_rg)


def test_mappo_agents_observe_their_own_observation_then_the_global_state() -> None:
    env, plain = marl.flight_env("mappo", ENV), parallel_env(**ENV)
    obs, _ = env.reset(seed=10_000)
    local, _ = plain.reset(seed=10_000)
    rng = np.random.default_rng(0)
    while env.agents:
        for agent, o in obs.items():
            assert env.observation_space(agent).contains(o)
            np.testing.assert_array_equal(o[: env.local_size], local[agent])
            np.testing.assert_array_equal(o[env.local_size :], plain.state())
        actions = {a: rng.uniform(-1, 1, size=env.action_space(a).shape).astype(np.float32) for a in env.agents}
        obs, *_ = env.step(actions)
        local, *_ = plain.step(actions)


@pytest.mark.slow
@needs_ray
def test_the_central_critic_acts_on_the_local_part_and_values_the_whole() -> None:
    import gymnasium as gym
    import torch

    env = marl.flight_env("mappo", ENV)
    space = env.observation_space("uav_0")
    module = marl.central_critic_class()(
        observation_space=space, action_space=env.action_space("uav_0"), model_config={"local_size": env.local_size}
    )
    assert isinstance(space, gym.spaces.Box)
    obs = torch.as_tensor(np.stack([space.sample() for _ in range(4)]))
    moved = obs.clone()
    moved[:, env.local_size :] += 0.5
    with torch.no_grad():
        a, b = (module.forward_inference({"obs": o})["action_dist_inputs"] for o in (obs, moved))
        v, w = (module.compute_values({"obs": o}) for o in (obs, moved))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert v.shape == (4,) and not torch.allclose(v, w)


def test_an_unknown_variant_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match="variant = 'qmix'"):
        marl.ppo_config("qmix", ENV)


# ------------------------------------------------------------------ the committed record
def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("learners_record", RECORD / "learners.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _record(folder: Path = RECORD) -> dict[str, Any]:
    return json.loads((folder / "learners.json").read_text())


@pytest.mark.parametrize(
    "folder",
    [RECORD, RECORD / "seed1", RECORD / "mappo", RECORD / "mappo" / "seed1"],
    ids=["seed0", "seed1", "mappo", "mappo-seed1"],
)
def test_the_committed_markdown_is_the_records(folder: Path) -> None:
    if not (folder / "learners.json").exists():
        pytest.skip(f"no record in {folder}")
    assert (folder / "learners.md").read_text() == _script().markdown(_record(folder))


@pytest.mark.parametrize("folder", [RECORD, RECORD / "mappo"], ids=["first", "mappo"])
def test_the_choice_is_made_on_validation_and_scored_once_on_test(folder: Path) -> None:
    record = _record(folder)
    validation, test = record["validation"], record["test"]
    assert all(s in VALIDATION for s in validation["seeds"]) and all(s in TEST for s in test["seeds"])
    learners = {name: v for name, v in validation["scores"].items() if name not in ("heuristic", "BCD-SCA")}
    assert len(learners) == 2 * len(record["training"])
    assert record["choice"] == max(learners, key=lambda name: np.mean(learners[name]))
    assert set(test["scores"]) == {record["choice"], "heuristic", "BCD-SCA"}


@pytest.mark.parametrize(
    ("folder", "bcd_record"),
    [(RECORD, RECORD.parent / "bcd.json"), (RECORD / "mappo", RECORD.parent / "bound_groups" / "bcd.json")],
    ids=["first", "mappo"],
)
def test_the_record_baselines_agree_with_the_bcd_record_and_recompute(folder: Path, bcd_record: Path) -> None:
    # Same draws as the BCD-SCA record's K = 2 rows (the first learners' record came before the bound's
    # groups, the MAPPO one after): the heuristic is NumPy physics of a fixed plan (rel 1e-9); BCD-SCA's LPs
    # come from HiGHS, whose last bits may differ on another CPU (rel 1e-6).
    record = _record(folder)
    bcd = json.loads(bcd_record.read_text())["records"]
    rows = {r["seed"]: r for r in bcd if r["K"] == 2 and r["U"] == 4}
    test = record["test"]
    for j, seed in enumerate(test["seeds"]):
        assert test["scores"]["heuristic"][j] == pytest.approx(rows[seed]["heuristic"]["min_rate"], rel=1e-9)
        assert test["scores"]["BCD-SCA"][j] == pytest.approx(rows[seed]["BCD-SCA"]["min_rate"], rel=1e-6)
    first = record["validation"]["seeds"][0]
    d = mb.draw(first, **record["env_kwargs"])
    assert mb.heuristic(d).min_rate == pytest.approx(record["validation"]["scores"]["heuristic"][0], rel=1e-9)
