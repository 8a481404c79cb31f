"""Several UAVs sharing one RIS (``ris_uav_env.multi_uav``): the per-link rates against eqs.
(2)-(5) written out here, the separation d_min and constraint (1) on adversarial and random
flights, the refusals, the single-agent Gymnasium id and the PettingZoo API."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from ris_uav_env import Scenario
from ris_uav_env.multi_uav import (
    ENV_ID,
    MultiUavFlight,
    action_size,
    build,
    dash_safe,
    draw_links,
    link_rates,
    make_fleet,
    pair_distances,
)
from ris_uav_env.objectives import get_objective

RTOL = 1e-9
"""Across code paths: relative."""


def independent_rates(
    sc: Scenario, users: np.ndarray, h_tilde: np.ndarray, h_rg: np.ndarray, q: np.ndarray, link, one_band=False
):
    """Every link's rate from eqs. (2)-(6) written out with NumPy: the RIS phases of eq. (12) for
    ``link``, then |h_UG + h_RG^H Theta h_UR|^2 for every link (with ``one_band``, each link's SINR
    over the other UAVs' power at its user); and the closed form of eq. (13)."""
    rho = 10.0 ** (sc.rho_dB / 10.0)
    gamma0 = sc.P / 10.0 ** ((sc.sigma2_dBm - 30.0) / 10.0)
    i = np.arange(sc.M)
    x_R, y_R = sc.w_R
    K, U = h_tilde.shape

    def parts(k: int, u: int) -> tuple[complex, np.ndarray, float, float]:
        x, y = q[k]
        d_UG = math.sqrt(sc.z_U**2 + (x - users[u, 0]) ** 2 + (y - users[u, 1]) ** 2)
        h_UG = math.sqrt(rho * d_UG**-sc.kappa) * h_tilde[k, u]  # eq. (2)
        d_UR = math.sqrt((sc.z_U - sc.z_R) ** 2 + (x - x_R) ** 2 + (y - y_R) ** 2)
        phi_UR = (x_R - x) / d_UR
        h_UR = math.sqrt(rho / d_UR**2) * np.exp(-2j * np.pi * sc.d_over_lambda * i * phi_UR)  # eq. (3)
        return h_UG, h_UR, d_UG, d_UR

    k_star, u_star = link
    h_UG, h_UR, d_UG, d_UR = parts(k_star, u_star)
    theta = np.angle(h_UG) - np.angle(np.conj(h_rg[u_star]) * h_UR)  # eq. (12): every path in phase with h_UG
    snr = np.empty((K, U))
    for k in range(K):
        for u in range(U):
            h_UG, h_UR, _, _ = parts(k, u)
            amplitude = h_UG + np.sum(np.conj(h_rg[u]) * np.exp(1j * theta) * h_UR)  # eq. (5)
            snr[k, u] = gamma0 * abs(amplitude) ** 2
    if one_band:
        # All UAVs on one band: UAV j's power reaches user u whomever j serves.
        snr = np.array(
            [[snr[k, u] / (1.0 + sum(snr[j, u] for j in range(K) if j != k)) for u in range(U)] for k in range(K)]
        )
    rates = np.log2(1.0 + snr)
    A = math.sqrt(rho) * abs(h_tilde[k_star, u_star])
    B = math.sqrt(rho) * np.sum(np.abs(h_rg[u_star]))
    aligned = math.log2(1.0 + gamma0 * (A * d_UG ** (-sc.kappa / 2) + B / d_UR) ** 2)  # eq. (13)
    return rates, aligned


@pytest.mark.parametrize(("K", "seed"), [(2, 0), (3, 1), (4, 2)])
def test_link_rates_equal_eqs_2_to_5_with_the_ris_aligned_to_one_link(K: int, seed: int) -> None:
    fleet, _ = build(K=K, T=100.0)
    rng = np.random.default_rng(seed)
    h_tilde, h_rg = draw_links(fleet, rng)
    q = fleet.q0s + rng.uniform(-300.0, 300.0, (K, 2))
    for link in [(0, 0), (K - 1, fleet.U - 1), (1, 2)]:
        rates = link_rates(fleet, h_tilde, h_rg, q, link)
        expected, aligned = independent_rates(fleet.scenario, fleet.users, h_tilde, h_rg, q, link)
        np.testing.assert_allclose(rates, expected, rtol=RTOL)
        assert math.isclose(rates[link], aligned, rel_tol=RTOL)
        # The observation's rates are each link's eq. (13), as if the RIS were aligned to it.
        flight = MultiUavFlight(fleet, get_objective("maxmin"), h_tilde, h_rg)
        flight.q = q
        assert math.isclose(flight.aligned_rates()[link], aligned, rel_tol=RTOL)
        # The other links see the RIS link's phases, not their own: they get less than eq. (13) would give.
        others = [(k, u) for k in range(K) for u in range(fleet.U) if (k, u) != link]
        for k, u in others:
            _, own = independent_rates(fleet.scenario, fleet.users, h_tilde, h_rg, q, (k, u))
            assert rates[k, u] < own


@pytest.mark.parametrize(("K", "seed"), [(2, 3), (3, 4)])
def test_one_band_rates_are_the_sinr_over_the_other_uavs_power(K: int, seed: int) -> None:
    """``interference=True``: every backend's rates (``fly_slot``'s, the env's info) equal the SINR
    written out here, gamma_{k,u} / (1 + sum_{j != k} gamma_{j,u}) under the slot's phases."""
    fleet, _ = build(K=K, T=100.0, interference=True)
    rng = np.random.default_rng(seed)
    h_tilde, h_rg = draw_links(fleet, rng)
    q = fleet.q0s + rng.uniform(-300.0, 300.0, (K, 2))
    for link in [(0, 1), (K - 1, 3)]:
        expected, _ = independent_rates(fleet.scenario, fleet.users, h_tilde, h_rg, q, link, one_band=True)
        np.testing.assert_allclose(link_rates(fleet, h_tilde, h_rg, q, link), expected, rtol=RTOL)
        orthogonal, _ = independent_rates(fleet.scenario, fleet.users, h_tilde, h_rg, q, link)
        assert (expected < orthogonal).all()
    env = gym.make(ENV_ID, K=K, T=60.0, interference=True)
    env.reset(seed=seed)
    flight = env.unwrapped.flight
    a = np.zeros((K, action_size(fleet.U)))
    a[np.arange(K), 2 + np.arange(K)] = 1.0  # UAV k serves user k; the RIS goes to UAV 0's link
    _, _, _, _, info = env.step(a.ravel())
    fleet = env.unwrapped.fleet
    expected, _ = independent_rates(fleet.scenario, fleet.users, flight.h_tilde, flight.h_rg, fleet.q0s, (0, 0), True)
    np.testing.assert_allclose(info["rate"], expected[np.arange(K), np.arange(K)], rtol=RTOL)


def test_the_heuristic_flies_one_band_and_bcd_refuses_it_in_one_line() -> None:
    """The cyclic hover heuristic's design needs no rates, so it flies ``interference=True``: the
    same trajectories and schedule, every link's SINR below its SNR, so a lower max-min rate.
    BCD-SCA (and its bound) model orthogonal bands and refuse it in one line naming the argument."""
    from baselines import multi_uav, multi_uav_bcd

    shared = multi_uav.fly(0, K=2, T=60.0, interference=True)
    apart = multi_uav.fly(0, K=2, T=60.0)
    np.testing.assert_allclose(shared["trajectory"], apart["trajectory"], rtol=RTOL)
    assert 0 < shared["objective"] < apart["objective"]
    with pytest.raises(ValueError, match="interference = True: BCD-SCA and its bound model orthogonal") as caught:
        multi_uav_bcd.draw(0, K=2, T=60.0, interference=True)
    assert "\n" not in str(caught.value)


def check_flight(fleet: Any, trajectory: np.ndarray) -> None:
    """d_min in every slot and constraint (1) for every UAV: q_k[1] = q0_k, moves of at most D,
    |q_k[N] - qF_k| <= D; ``trajectory`` (K, N, 2) m."""
    sc = fleet.scenario
    assert trajectory.shape == (fleet.K, sc.N, 2)
    np.testing.assert_array_equal(trajectory[:, 0], fleet.q0s)
    steps = np.hypot(*np.diff(trajectory, axis=1).transpose(2, 0, 1))
    assert steps.max() <= sc.D * (1 + 1e-12), steps.max()
    final = np.hypot(*(trajectory[:, -1] - fleet.qFs).T)
    assert final.max() <= sc.D * (1 + 1e-12), final
    if fleet.K > 1:
        gaps = pair_distances(trajectory.transpose(1, 0, 2))
        assert gaps.min() >= fleet.d_min, gaps.min()


def fly(env: gym.Env, policy: Any, seed: int = 0) -> tuple[dict[str, Any], list[str]]:
    """A whole flight; the last info and each slot's separation status."""
    env.reset(seed=seed)
    statuses = []
    n, done = 0, False
    while not done:
        n += 1
        _, reward, done, _, info = env.step(policy(env.unwrapped.flight.q, n))
        assert isinstance(reward, float)
        assert math.isfinite(reward)
        statuses.append(info["separation"])
        assert info["min_separation"] >= env.unwrapped.fleet.d_min
    return info, statuses


def commanding(directions: np.ndarray, U: int) -> Any:
    """A policy that commands each UAV along ``directions`` (K, 2) in every slot (full speed)."""
    K = len(directions)

    def policy(q: np.ndarray, n: int) -> np.ndarray:
        a = np.zeros((K, action_size(U)), dtype=np.float32)
        a[:, :2] = directions
        return a.ravel()

    return policy


ADVERSARIAL = {
    # Two UAVs flown straight at each other: at full speed they would coincide at x = 0 in slot 9.
    "head-on": ([(-200.0, 0.0), (200.0, 0.0)], [(1.0, 0.0), (-1.0, 0.0)]),
    # Two UAVs whose paths cross at (0, 0) in the same slot.
    "crossing": ([(-200.0, 0.0), (0.0, -200.0)], [(1.0, 0.0), (0.0, 1.0)]),
    # Four UAVs flown at one point from four sides: at full speed all four would be at (0, 0) in slot 9.
    "converging": (
        [(-200.0, 0.0), (200.0, 0.0), (0.0, -200.0), (0.0, 200.0)],
        [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)],
    ),
    # Three UAVs in a row flown head-on into each other, the middle one at the far one.
    "pile-up": ([(-100.0, 0.0), (0.0, 0.0), (300.0, 0.0)], [(1.0, 0.0), (1.0, 0.0), (-1.0, 0.0)]),
}


@pytest.mark.parametrize("case", ADVERSARIAL)
def test_adversarial_flights_keep_d_min_and_constraint_1(case: str) -> None:
    starts, directions = ADVERSARIAL[case]
    K = len(starts)
    # Out and back: qF = q0, so the flights have time to meet; T = 60 s, D = 25 m.
    env = gym.make(ENV_ID, K=K, q0s=starts, qFs=starts, T=60.0, d_min=10.0)
    directions = np.array(directions) / np.linalg.norm(directions, axis=1, keepdims=True)
    info, statuses = fly(env, commanding(directions, env.unwrapped.fleet.U))
    check_flight(env.unwrapped.fleet, info["trajectory"])
    # The flights did conflict, and the first slots (far apart) were flown as commanded.
    assert set(statuses) & {"repaired", "partial", "fallback"}, statuses
    assert statuses[0] == "commanded"
    np.testing.assert_allclose(info["trajectory"][:, 1] - info["trajectory"][:, 0], 25.0 * directions, rtol=RTOL)


@pytest.mark.parametrize("K", [2, 3, 4])
def test_random_flights_of_the_gymnasium_id_keep_d_min_and_constraint_1(K: int) -> None:
    env = gym.make(ENV_ID, K=K, T=80.0, d_min=30.0)
    rng = np.random.default_rng(K)
    space = env.action_space
    # Some actions outside the Box, which the env clips.
    info, _ = fly(env, lambda q, n: rng.uniform(-1.3, 1.3, space.shape).astype(np.float32), seed=K)
    check_flight(env.unwrapped.fleet, info["trajectory"])
    assert info["objective"] == pytest.approx(info["user_rates"].min(), rel=1e-12)
    assert info["objective"] > 0
    assert info["schedule"].shape == (80, K) and info["ris_links"].shape == (80, 2)


def test_random_fleets_with_random_actions_keep_d_min_and_constraint_1() -> None:
    """Endpoints drawn in a 300 m square (the fleets make_fleet accepts), flown with random actions
    biased towards one point, so that the UAVs keep meeting."""
    rng = np.random.default_rng(7)
    flown = 0
    statuses: set[str] = set()
    while flown < 30:
        K = int(rng.integers(2, 5))
        q0s, qFs = rng.uniform(-150.0, 150.0, (2, K, 2))
        try:
            env = gym.make(ENV_ID, K=K, q0s=q0s, qFs=qFs, T=40.0, d_min=float(rng.uniform(5.0, 40.0)))
        except ValueError:
            continue
        flown += 1
        size = action_size(env.unwrapped.fleet.U)

        def policy(q: np.ndarray, n: int, K: int = K, size: int = size) -> np.ndarray:
            a = rng.uniform(-1.0, 1.0, (K, size))
            a[:, :2] = 0.5 * a[:, :2] - q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1.0)
            return a.ravel()

        info, seen = fly(env, policy, seed=flown)
        check_flight(env.unwrapped.fleet, info["trajectory"])
        statuses |= set(seen)
    assert statuses >= {"commanded", "partial", "fallback"}, statuses


def test_the_return_is_the_max_min_rate_and_sum_is_an_option() -> None:
    for objective, f in (("maxmin", np.min), ("sum", np.sum)):
        env = gym.make(ENV_ID, T=60.0, objective=objective)
        env.reset(seed=5)
        total, done = 0.0, False
        rng = np.random.default_rng(0)
        while not done:
            _, reward, done, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            total += reward
        assert math.isclose(total, f(info["user_rates"]), rel_tol=1e-9, abs_tol=1e-15)


def test_the_gymnasium_env_passes_the_env_checkers_and_sb3_trains_it() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(ENV_ID, T=60.0).unwrapped, skip_render_check=True)
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(gym.make(ENV_ID, K=3, T=60.0).unwrapped, warn=False)
    model = sb3.PPO("MlpPolicy", gym.make(ENV_ID, K=2, T=60.0), n_steps=64, batch_size=32, n_epochs=1, seed=0)
    model.learn(128)
    assert model.num_timesteps == 128


def test_observations_stay_in_their_boxes_and_seeds_repeat() -> None:
    env = gym.make(ENV_ID, K=3, T=60.0)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        seen = [obs]
        rng = np.random.default_rng(1)
        done = False
        while not done:
            obs, _, done, _, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            assert env.observation_space.contains(obs)
            seen.append(obs)
        runs.append(np.array(seen))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"interference": "yes"}, r"interference = 'yes': expected True \(one band, SINR\) or False"),
        ({"K": 5}, "K = 5: expected a whole number of UAVs from 1 to 4"),
        ({"K": 0}, "K = 0"),
        ({"d_min": -1.0}, "d_min = -1.0"),
        ({"objective": "rate"}, "objective = 'rate': several UAVs take 'maxmin', 'sum'"),
        ({"objective": "energy_efficiency"}, "objective = 'energy_efficiency'"),
        ({"a_max": 3.0}, "a_max = 3.0: the acceleration bound is not modelled"),
        ({"w_G": (0.0, 0.0)}, "w_G = .*users="),
        ({"q0s": [(0.0, 0.0)]}, r"q0s must be K = 2 finite positions"),
        ({"q0s": [(-500.0, 20.0), (-495.0, 20.0)]}, "q0s: two UAVs are 5 m apart, closer than d_min = 10 m"),
        ({"T": 30.0}, "T = 30 s: flying 1000 m at v_max = 25 m/s needs at least 40 s"),
        (
            {"T": 40.0, "q0s": [(-500.0, -5.0), (-600.0, 45.0)]},
            r"UAV 1 \(q0s\[1\] = \[-600.0, 45.0\].*needs at least 44 s",
        ),
        ({"bogus": 1}, "unknown Scenario field"),
        # Swapped lanes: the straight dashes cross, so no separation could be guaranteed.
        ({"q0s": [(-500.0, -5.0), (-500.0, 45.0)], "qFs": [(500.0, 45.0), (500.0, -5.0)]}, "dashes"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match) as caught:
        gym.make(ENV_ID, **kwargs)
    assert "\n" not in str(caught.value)


def test_bad_actions_and_options_are_refused() -> None:
    env = gym.make(ENV_ID, T=60.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(14))
    with pytest.raises(ValueError, match="reset options"):
        env.reset(seed=0, options={"channel": 1})
    env.reset(seed=0)
    for bad in (np.zeros(13), np.full(14, np.nan)):
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)
    _, _, _, _, info = env.step(np.full(14, 5.0))
    assert info["clipped"] is True and info["slot"] == 1


def test_the_functional_backend_builds_the_id_and_refuses_bad_arguments_in_one_line() -> None:
    """``ris_uav_env.functional.make`` builds the id's own shell (``multi_uav_functional``); its
    flights are held to the NumPy envs' in ``tests/test_conformance_multi_uav.py``."""
    pytest.importorskip("jax")
    from ris_uav_env.functional import make
    from ris_uav_env.multi_uav_functional import FunctionalMultiUav

    fenv, params = make(ENV_ID, K=3, d_min=20.0)
    assert isinstance(fenv, FunctionalMultiUav) and params.q0s.shape == (3, 2)
    assert fenv.action_space == gym.make(ENV_ID, K=3, d_min=20.0).action_space
    for kwargs, match in (({"K": 5}, "K = 5"), ({"render_mode": "human"}, "render_mode")):
        with pytest.raises(ValueError, match=match) as caught:
            make(ENV_ID, **kwargs)
        assert "\n" not in str(caught.value)


def test_the_default_lanes_are_symmetric_about_the_papers_endpoints() -> None:
    for K in (1, 2, 3, 4):
        fleet = make_fleet(Scenario(T=100.0), K)
        np.testing.assert_allclose(fleet.q0s.mean(axis=0), (-500.0, 20.0), rtol=RTOL)
        np.testing.assert_allclose(fleet.qFs.mean(axis=0), (500.0, 20.0), rtol=RTOL)
        assert dash_safe(fleet.q0s, fleet.qFs, 25.0, fleet.scenario.N - 1, fleet.d_min)
    np.testing.assert_array_equal(make_fleet(Scenario(T=100.0), 2).q0s, [(-500.0, -5.0), (-500.0, 45.0)])


# ------------------------------------------------------------------ PettingZoo
def test_the_pettingzoo_env_passes_the_api_and_seed_tests() -> None:
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from ris_uav_env.multi_uav_pettingzoo import parallel_env

    for K in (2, 3):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the API test's complaints are warnings
            parallel_api_test(parallel_env(K=K, T=60.0), num_cycles=100)
            parallel_seed_test(lambda K=K: parallel_env(K=K, T=60.0), num_cycles=100)


def test_the_pettingzoo_env_flies_the_single_agent_envs_flight() -> None:
    pytest.importorskip("pettingzoo")
    from ris_uav_env.multi_uav_pettingzoo import parallel_env

    par = parallel_env(K=3, T=60.0)
    single = gym.make(ENV_ID, K=3, T=60.0)
    obs, _ = par.reset(seed=4)
    flat, _ = single.reset(seed=4)
    np.testing.assert_array_equal(par.state(), flat)
    assert par.observation_space("uav_1").contains(obs["uav_1"])
    rng = np.random.default_rng(0)
    while par.agents:
        actions = {a: rng.uniform(-1, 1, par.action_space(a).shape).astype(np.float32) for a in par.agents}
        obs, rewards, terminations, _, infos = par.step(actions)
        flat, reward, done, _, info = single.step(np.concatenate(list(actions.values())))
        np.testing.assert_array_equal(par.state(), flat)
        assert set(rewards.values()) == {reward}
        assert all(v == done for v in terminations.values())
    np.testing.assert_array_equal(infos["uav_0"]["trajectory"], info["trajectory"])
    with pytest.raises(RuntimeError, match="reset"):
        par.step({})
    par.reset(seed=0)
    good = {agent: np.zeros(7) for agent in par.agents}
    for bad, match in (
        ({"uav_0": np.zeros(7), "uav_1": np.zeros(7)}, "no action for uav_2"),
        ({**good, "uav_9": np.zeros(7)}, "uav_9 is not a live agent"),
        ({**good, "uav_1": np.zeros(6)}, r"actions\['uav_1'\]: action must have shape \(7,\)"),
        ({**good, "uav_2": np.full(7, np.inf)}, r"actions\['uav_2'\]: action must be finite"),
    ):
        with pytest.raises(ValueError, match=match):
            par.step(bad)
    _, _, _, _, infos = par.step({**good, "uav_1": np.full(7, 3.0)})
    assert infos["uav_0"]["slot"] == 1  # the refused steps left the flight where it was
    assert [infos[a]["clipped"] for a in par.possible_agents] == [False, True, False]
