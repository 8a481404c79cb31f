"""The upper bound on R-bar: above every method and every flown trajectory, and tight."""

import numpy as np
import pytest

from baselines import bounds, heuristic, sca
from baselines.compare import compare, paper_methods
from ris_uav_env import RisUavEnv, Scenario, draw_flight, slot_rates
from ris_uav_env.channel import distances


def test_slot_bounds_dominate_a_dense_grid_and_stay_close() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 0)
    slot = bounds.slot_bounds(sc, channel)
    lemma = sca.Lemma1.beamforming(sc, channel)
    for n in range(sc.N):
        q0, qF = np.asarray(sc.q_0), np.asarray(sc.q_F)
        r0, rF = n * sc.D, (sc.N - n) * sc.D
        lo = np.maximum(q0 - r0, qF - rF)
        hi = np.minimum(q0 + r0, qF + rF)
        x, y = np.meshgrid(np.linspace(lo[0], hi[0], 201), np.linspace(lo[1], hi[1], 201))
        inside = (np.hypot(x - q0[0], y - q0[1]) <= r0) & (np.hypot(x - qF[0], y - qF[1]) <= rF)
        grid = lemma.rate(*distances(sc, x[inside], y[inside])) if inside.any() else lemma.rate(*distances(sc, *q0))
        assert slot[n] >= np.max(grid)
        assert slot[n] <= np.max(grid) + 0.05  # the grid is coarse; the bound is not loose by more


@pytest.mark.parametrize(("T", "seed"), [(60, 1), (100, 2), (200, 3)])
def test_bound_above_every_method_and_random_flights(T: int, seed: int) -> None:
    sc = Scenario(T=T)
    channel, theta = draw_flight(sc, seed, "random")
    ub = bounds.upper_bound(sc, channel)
    results = compare(sc, channel, paper_methods(), theta=theta)
    for result in results.values():
        assert result.average_rate <= ub
    # SCA is within 0.2 % of the bound: the bound is tight, not merely valid.
    assert results["JT&PB"].average_rate >= 0.998 * ub
    rng = np.random.default_rng(seed)
    for phase_mode in ("optimal", "random", "zero"):
        env = RisUavEnv(scenario=sc, phase_mode=phase_mode)
        env.reset(seed=seed, options={"channel": channel})
        drift = rng.uniform(-1, 1, 2)
        while True:
            action = np.clip(drift + 0.5 * rng.standard_normal(2), -1, 1).astype(np.float32)
            *_, terminated, _, info = env.step(action)
            if terminated:
                break
        assert info["average_rate"] <= ub


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_bound_holds_for_another_geometry() -> None:
    sc = Scenario(T=80, w_G=(150.0, -60.0), w_R=(-120.0, 40.0), q_0=(-400.0, -100.0), q_F=(300.0, 250.0))
    for seed in range(3):
        channel, _ = draw_flight(sc, seed)
        ub = bounds.upper_bound(sc, channel)
        best = sca.solve(sc, channel).average_rate
        # Valid, and only as tight as the slots' independence allows (see bounds' docstring).
        assert slot_rates(sc, channel, heuristic.trajectory(sc)).mean() < best <= ub


def test_bad_rtol_raises() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 0)
    with pytest.raises(ValueError, match="rtol"):
        bounds.upper_bound(sc, channel, rtol=0.0)
