"""``ris-uav evaluate`` on random multi-user layouts (``RisUavMultiUserRandom-v0``): the
baselines solve the very layout and channels that the policy flies on each draw."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_close

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.evaluate import evaluate_schedule, solve_draw
from baselines.settings import family_of, setting_of

ENV_ID = "RisUavMultiUserRandom-v0"
KWARGS = {"T": 40.0}
SEEDS = [10000, 10001]


class ServeInTurn:
    """A real deterministic policy: stay put and serve the users in turn (slot n serves n mod U)."""

    def __init__(self, U: int) -> None:
        self.U = U
        self.n = 0

    def predict(self, obs, deterministic: bool = True):
        actions = np.zeros((len(obs), 2 + self.U), dtype=np.float32)
        actions[:, 2 + self.n % self.U] = 1.0
        self.n += 1
        return actions, None


def test_the_random_layout_setting_has_an_evaluation():
    assert family_of(setting_of(ENV_ID, KWARGS), "evaluation") == "schedule"


def test_baselines_and_policy_meet_the_same_draws():
    env = gym.make(ENV_ID, **KWARGS).unwrapped
    envs = gym.make_vec(ENV_ID, num_envs=len(SEEDS), **KWARGS)
    envs.reset(seed=SEEDS)
    layouts = []
    for i, seed in enumerate(SEEDS):
        env.reset(seed=seed)
        layouts.append(env.users.copy())
        assert_close(envs.unwrapped.users[i], env.users)
    assert not np.array_equal(layouts[0], layouts[1])
    # The baselines of a draw solve the layout that the seed's reset installs (flight_of).
    solved = solve_draw(ENV_ID, KWARGS, SEEDS[0])
    design = solved["BCD-SCA"]
    assert design["min_rate"] <= solved["upper_bound"] * (1 + 1e-9)
    env.reset(seed=SEEDS[0])
    U = len(env.users)
    policy = ServeInTurn(U)
    record, text, first = evaluate_schedule(
        setting_of(ENV_ID, KWARGS), [policy], ["in turn"], KWARGS, SEEDS, jobs=1, progress=False
    )
    summary = record["summary"]
    assert set(summary) == {"in turn", "BCD-SCA", "heuristic"}
    assert summary["BCD-SCA"]["ratio_to_bcd_mean"] == pytest.approx(1.0)
    # Staying at q0 earns less than BCD-SCA on every draw, and no method passes the bound.
    assert summary["in turn"]["ratio_to_bcd_worst"] < 1.0
    assert all(s["at_most_bound"] for s in summary.values())
    assert record["per_draw"]["BCD-SCA"]["min_rate"][0] == pytest.approx(design["min_rate"], rel=1e-12)
    assert "| in turn |" in text and list(first) == ["BCD-SCA", "in turn", "heuristic"]
