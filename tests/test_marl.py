"""``agents.marl``: RLlib's multi-agent PPO on the PettingZoo env of several UAVs, end to end on the real engine.

A tiny run per variant (K = 2, T = 40 s, one PPO iteration of two flights) on a private local Ray:
it trains, and the trained modules act in a fresh env for a whole flight. Slow tier: Ray and torch
take some tens of seconds to start on a shared 2-CPU machine.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("pettingzoo")

from agents import marl
from ris_uav_env.multi_uav_pettingzoo import parallel_env
from ris_uav_env.seeds import TRAINING, test_seeds

pytestmark = [
    pytest.mark.slow,
    pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning"),
    # RLlib registers its multi-agent wrapper with gymnasium once per algorithm built.
    pytest.mark.filterwarnings("ignore:.*Overriding environment rllib-multi-agent-env-v0:UserWarning"),
]

ENV = {"K": 2, "T": 40.0}


@pytest.fixture(scope="module")
def session() -> Iterator[None]:
    with marl.ray_session(num_cpus=2):
        yield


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

        env = parallel_env(**ENV)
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


def test_an_unknown_variant_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match="variant = 'mappo'"):
        marl.ppo_config("mappo", ENV)
