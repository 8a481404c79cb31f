"""The "adding a setting" tutorial's toy setting (``docs/tutorials/toy_setting.py``, one file
outside the package): a new action model and a new objective, registered through the
registries, run through ``gym.make``, ``gym.make_vec``, Gymnasium's env checker, the
rollouts (``ris_uav_env.rollout``) and ``baselines.compare``."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_close
from gymnasium.utils.env_checker import check_env
from tutorials import tutorial_toy

from ris_uav_env import RisUavEnv, RisUavVectorEnv, average_rate
from ris_uav_env.scenario import Scenario

TOY_FILE = Path(__file__).resolve().parents[1] / "docs" / "tutorials" / "toy_setting.py"
T = 60


toy = tutorial_toy()


def test_the_tutorial_shows_the_toy_file():
    """The tutorial's first block is this very file, so the checkout and the site show the code that is tested."""
    text = (TOY_FILE.parent / "variant.md").read_text()
    start = text.index("```python\n") + len("```python\n")
    assert text[start : text.index("\n```", start) + 1] == TOY_FILE.read_text()


def test_make_builds_the_toy_parts_and_the_checker_passes():
    env = gym.make("ToyPolar-v0", T=T)
    u = env.unwrapped
    assert isinstance(u, RisUavEnv) and u.action_model.name == "polar" and u.objective.name == "capped_rate"
    check_env(u, skip_render_check=True)
    # Heading pi a_0, speed (a_1 + 1) / 2: a_0 = 0.5, a_1 = 0 moves D / 2 along +y.
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0], dtype=np.float32))
    moved = u.trajectory[1] - u.trajectory[0]
    np.testing.assert_allclose(moved, [0.0, 0.5 * u.scenario.D], atol=1e-9)


def test_the_return_is_the_capped_rate_and_the_vector_env_equals_the_single_envs():
    K = 3
    actions = np.random.default_rng(1).uniform(-1.1, 1.1, (T, K, 2)).astype(np.float32)
    envs = gym.make_vec("ToyPolar-v0", num_envs=K, T=T)
    assert isinstance(envs, RisUavVectorEnv)
    singles = [gym.make("ToyPolar-v0", T=T) for _ in range(K)]
    obs, _ = envs.reset(seed=7)
    assert_close(obs, np.stack([e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]))
    returns = np.zeros(K)
    for n in range(T):
        obs, reward, terminated, _, info = envs.step(actions[n])
        for i, single in enumerate(singles):
            o, r, t, _, _ = single.step(actions[n, i])
            assert_close(obs[i], o)
            assert reward[i] == pytest.approx(r, rel=1e-12, abs=1e-15) and terminated[i] == t
            returns[i] += r
    assert terminated.all()
    for i, single in enumerate(singles):
        u = single.unwrapped
        R_bar = average_rate(u.scenario, u.channel, info["trajectory"][i])  # eq. (8)
        assert info["average_rate"][i] == pytest.approx(R_bar, rel=1e-12)
        assert returns[i] == pytest.approx(min(R_bar, toy.R_TARGET), rel=1e-12)


def test_the_evaluation_library_and_compare_score_the_toy_heuristic():
    from baselines.compare import HeuristicMethod, PolicyMethod, compare
    from ris_uav_env.phases import draw_flight
    from ris_uav_env.rollout import fly_batched

    scenario = Scenario(T=T)
    policy = toy.HoverPolicy(scenario)
    seeds = [3, 4]
    rates, _ = fly_batched(policy, scenario, seeds, env_id="ToyPolar-v0")
    for seed, flown in zip(seeds, rates, strict=True):
        channel, _ = draw_flight(scenario, seed)
        methods = [PolicyMethod(policy, "toy hover", env_id="ToyPolar-v0", env_kwargs={"T": T}), HeuristicMethod()]
        results = compare(scenario, channel, methods)
        assert results["toy hover"].average_rate == pytest.approx(flown, rel=1e-12)
        # Hovering above the user beats the straight line; HT/PB is scored on the same draw.
        straight = average_rate(scenario, channel, np.linspace(scenario.q_0, scenario.q_F, scenario.N))
        assert straight < flown and straight < results["HT/PB"].average_rate
