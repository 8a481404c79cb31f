"""The cyclic hover heuristic of several UAVs (``baselines.multi_uav``), flown through
``RisUavMultiUav-v0``: its constraints, its fixed rotations, and a check that it is not random."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_multi_uav import check_flight

from baselines import multi_uav
from ris_uav_env.multi_uav import ENV_ID, build


@pytest.mark.parametrize("K", [2, 3, 4])
def test_the_heuristic_flies_its_rotations_within_the_constraints(K: int) -> None:
    fleet, _ = build(K=K, T=100.0)
    heuristic = multi_uav.plan(fleet)
    assert sorted(u for group in heuristic.groups for u in group) == list(range(fleet.U))
    np.testing.assert_allclose(heuristic.hover_points, [fleet.users[list(g)].mean(axis=0) for g in heuristic.groups])
    info = multi_uav.fly(0, K=K, T=100.0)
    check_flight(fleet, info["trajectory"])
    n = np.arange(fleet.scenario.N)
    # The RIS link rotates over the UAVs; each UAV serves its users in turn.
    np.testing.assert_array_equal(info["ris_links"][:, 0], n % K)
    np.testing.assert_array_equal(info["ris_links"][:, 1], info["schedule"][n, n % K])
    for k, group in enumerate(heuristic.groups):
        np.testing.assert_array_equal(info["schedule"][:, k], np.array(group)[n % len(group)])
    assert np.all(info["user_rates"] > 0)


def test_the_default_assignment_keeps_the_lanes_apart() -> None:
    # K = 2 on the default layout: the upper lane (y = 45 m) takes the northern users' centroid, so
    # the UAVs' paths do not cross and no slot needs the separation's projection.
    fleet, _ = build(K=2, T=100.0)
    heuristic = multi_uav.plan(fleet)
    assert heuristic.hover_points[1, 1] > heuristic.hover_points[0, 1]
    assert set(multi_uav.fly(0, K=2, T=100.0)["separations"]) == {"commanded", ""}


@pytest.mark.parametrize("K", [2, 3])
def test_the_heuristic_beats_random_actions_on_every_draw(K: int) -> None:
    env = gym.make(ENV_ID, K=K, T=100.0)
    for seed in range(3):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            _, _, done, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
        assert multi_uav.fly(seed, K=K, T=100.0)["objective"] > info["objective"], seed
