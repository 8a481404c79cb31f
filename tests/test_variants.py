"""A variant defined here, outside the package, gets every surface of the project: gym.make,
the native gym.make_vec, both env checkers, vector/single equivalence and ``compare``."""

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from tutorials import tutorial_ring

from baselines.compare import HeuristicMethod, PolicyMethod, compare
from ris_uav_env import VARIANTS, FixedInstance, RisUavEnv, RisUavVectorEnv, Scenario, average_rate
from ris_uav_env.variants import draw_instance

EXAMPLE = tutorial_ring()
"""The "Adding a variant" tutorial's block, run as a user would paste it."""


def _setting_example() -> dict[str, Any]:
    """Run the tutorial's second block (the ring's setting) after the first, as a user would."""
    tutorial = (Path(__file__).resolve().parents[1] / "docs" / "tutorials" / "variant.md").read_text()
    section = tutorial[tutorial.index("## Its setting") :]
    start = section.index("```python") + len("```python")
    namespace = dict(EXAMPLE)
    exec(compile(section[start : section.index("```", start)], "docs/tutorials/variant.md", "exec"), namespace)
    return namespace


TOY = VARIANTS["ring"]
KW = {"T": 45, "radius": 60.0}


def _fly(env: Any, actions: np.ndarray) -> list[Any]:
    out = []
    for a in actions:
        out.append(env.step(a))
        if out[-1][2]:
            break
    return out


def test_make_builds_the_variant_with_its_arguments_and_phase_model():
    env = gym.make("Ring-v0", **KW)
    u = env.unwrapped
    assert isinstance(u, RisUavEnv) and u.variant is TOY and u.phase_mode == "sign"
    assert u.sampler.radius == 60.0 and u.scenario.N == 45
    assert EXAMPLE["env"].unwrapped.scenario.N == 100
    env.reset(seed=1)
    assert np.hypot(*np.subtract(u.scenario.w_G, Scenario().w_G)) == pytest.approx(60.0)
    with pytest.raises(ValueError, match="unknown Scenario field"):
        gym.make("Ring-v0", radiu=3)


def test_both_checkers_pass():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make("Ring-v0", **KW).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make("Ring-v0", **KW).unwrapped, warn=True)


def test_return_is_average_rate_under_the_toy_phases():
    env = gym.make("Ring-v0", **KW).unwrapped
    env.reset(seed=4)
    steps = _fly(env, np.random.default_rng(0).uniform(-1, 1, (45, 2)).astype(np.float32))
    info = steps[-1][4]
    rewards = [s[1] for s in steps]
    assert np.mean(rewards) == pytest.approx(info["average_rate"], rel=1e-12)
    assert info["average_rate"] == pytest.approx(
        average_rate(env.scenario, env.channel, info["trajectory"], "sign"), rel=1e-12
    )
    aligned = average_rate(env.scenario, env.channel, info["trajectory"], "optimal")
    assert info["average_rate"] < aligned


def test_make_vec_is_native_and_matches_k_single_envs():
    K = 3
    envs = gym.make_vec("Ring-v0", num_envs=K, **KW)
    assert isinstance(envs, RisUavVectorEnv)
    singles = [gym.make("Ring-v0", **KW).unwrapped for _ in range(K)]
    obs, _ = envs.reset(seed=10)
    np.testing.assert_allclose(obs, np.stack([e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]), rtol=1e-6)
    for i, env in enumerate(singles):
        assert envs.flight(i)[0] == env.scenario and envs.flight(i)[1] == env.channel
    rng = np.random.default_rng(1)
    for _ in range(45):
        actions = rng.uniform(-1, 1, (K, 2)).astype(np.float32)
        obs, reward, terminated, _, info = envs.step(actions)
        results = [env.step(actions[i]) for i, env in enumerate(singles)]
        np.testing.assert_allclose(reward, [r[1] for r in results], rtol=1e-10)
        np.testing.assert_allclose(obs, np.stack([r[0] for r in results]), rtol=1e-5, atol=1e-6)
    assert terminated.all()
    for i, r in enumerate(results):
        assert info["average_rate"][i] == pytest.approx(r[4]["average_rate"], rel=1e-10)


class _East:
    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        return np.array([1.0, 0.0], dtype=np.float32), state


def test_compare_scores_methods_on_a_toy_instance():
    sc, channel = draw_instance(3, variant="ring", **KW)
    assert sc.w_G != Scenario().w_G
    methods = [
        HeuristicMethod("HT/sign", "sign"),
        PolicyMethod(_East(), "east", env_id="Ring-v0", env_kwargs=KW, phase_mode="sign"),
    ]
    results = compare(sc, channel, methods)
    assert results["HT/sign"].phase_mode == "sign"
    for r in results.values():
        assert r.average_rate == pytest.approx(average_rate(sc, channel, r.trajectory, "sign"))
    assert results["east"].trajectory.shape == (sc.N, 2)


def test_paper_variant_is_one_fixed_instance():
    env = gym.make("RisUav-v0").unwrapped
    assert isinstance(env.sampler, FixedInstance) and env.variant.name == "paper"


@pytest.mark.parametrize(
    "make",
    [
        lambda: RisUavEnv(phase_mode="best"),
        lambda: RisUavVectorEnv(num_envs=2, phase_mode="best"),
        lambda: gym.make("RisUavRandom-v0", phase_mode="best"),
        lambda: gym.make_vec("RisUavRandom-v0", num_envs=2, phase_mode="best"),
        lambda: average_rate(Scenario(T=40), draw_instance(0, "paper")[1], np.zeros((40, 2)), "best"),
    ],
)
def test_an_unknown_phase_mode_raises_everywhere(make):
    with pytest.raises(ValueError, match="phase_mode = 'best'"):
        make()


def test_the_tutorials_setting_is_one_entry_that_compare_scores():
    from baselines.settings import SETTINGS, setting_of

    try:
        example = _setting_example()
        ring = setting_of("Ring-v0", {"radius": 60.0})
        assert ring is SETTINGS["ring"] and ring.reference == ("JT&PB",)
        assert set(example["rates"]) == {"JT&PB", "HT"} and all(r > 0 for r in example["rates"].values())
        scenario, channel = example["scenario"], example["channel"]
        heuristic = HeuristicMethod("HT", "sign")
        expected = compare(scenario, channel, [heuristic])["HT"].average_rate
        assert example["rates"]["HT"] == expected
    finally:
        SETTINGS.pop("ring", None)
