"""The propulsion energy in the envs (issue 23): info["energy"], the energy-efficiency objective,
and the acceleration bound of ``Scenario.a_max`` in the projection."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from disks import project_onto_disks

import ris_uav_env  # noqa: F401  (registers the ids)
from ris_uav_env.energy import flight_energy, meets_acceleration, slot_velocities
from ris_uav_env.scenario import Scenario
from ris_uav_env.vector import RisUavRandomVectorEnv, RisUavVectorEnv

SETTINGS = [
    ("RisUav-v0", {"T": 60}),
    ("RisUavRandom-v0", {"T_range": (60, 80)}),
    ("RisUavMultiUser-v0", {"T": 60}),
    ("RisUav-v0", {"T": 60, "objective": "energy_efficiency"}),
]


def fly(env: gym.Env, policy, seed: int = 0):
    """One flight: the infos of its steps, its rewards and the last observation."""
    obs, _ = env.reset(seed=seed)
    infos, rewards, observations = [], [], [obs]
    done = False
    while not done:
        obs, reward, done, _, info = env.step(policy(obs, len(infos)))
        infos.append(info)
        rewards.append(reward)
        observations.append(obs)
    return infos, rewards, observations


@pytest.mark.parametrize(("env_id", "kwargs"), SETTINGS)
def test_info_energy_sums_to_the_flight_energy_of_the_trajectory(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs).unwrapped
    env.action_space.seed(3)
    infos, _, _ = fly(env, lambda obs, n: 1.3 * env.action_space.sample())
    sc = env.scenario
    energies = [info["energy"] for info in infos]
    expected = flight_energy(infos[-1]["trajectory"], sc.q_F, sc.delta_t).sum()
    assert len(energies) == sc.N and all(e > 0 for e in energies)
    assert math.fsum(energies) == pytest.approx(expected, abs=1e-9)
    assert infos[-1]["energy_total"] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("objective", [None, "energy_efficiency"])
def test_vector_info_energy_sums_to_the_flight_energy(objective: str | None) -> None:
    kwargs = {} if objective is None else {"objective": objective}
    env = RisUavVectorEnv(num_envs=3, T=40, **kwargs)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    total = np.zeros(3)
    for _ in range(40):
        _, _, terminated, _, info = env.step(rng.uniform(-1.5, 1.5, (3, 2)))
        total += info["energy"]
    assert terminated.all()
    for i in range(3):
        expected = flight_energy(info["trajectory"][i], env.scenario.q_F, env.scenario.delta_t).sum()
        assert total[i] == pytest.approx(expected, abs=1e-9)
        assert info["energy_total"][i] == pytest.approx(expected, abs=1e-9)


def test_vector_energy_of_flights_of_different_lengths() -> None:
    env = RisUavRandomVectorEnv(num_envs=3, T_range=(60, 70))
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    total = np.zeros(3)
    ended = np.zeros(3, dtype=bool)
    checked = 0
    while not ended.all():
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, (3, 2)))
        total += np.where(ended, 0.0, info["energy"])
        for i in np.flatnonzero(terminated & ~ended):
            expected = flight_energy(info["trajectory"][i], env.base_scenario.q_F, 1.0).sum()
            assert total[i] == pytest.approx(expected, abs=1e-9)
            assert info["energy_total"][i] == pytest.approx(expected, abs=1e-9)
            checked += 1
        ended |= terminated
    assert checked == 3


def test_energy_efficiency_return_is_the_objective_exactly() -> None:
    env = gym.make("RisUav-v0", T=120, objective="energy_efficiency").unwrapped
    rng = np.random.default_rng(5)
    infos, rewards, _ = fly(env, lambda obs, n: rng.uniform(-1, 1, 2))
    rates = [info["rate"] for info in infos]
    EE = math.fsum(rates) * env.scenario.delta_t / math.fsum(info["energy"] for info in infos)
    assert env.return_scale == 1
    assert math.fsum(rewards) == pytest.approx(EE, rel=1e-12)
    assert infos[-1]["objective"] == pytest.approx(EE, rel=1e-12)


def test_vector_energy_efficiency_matches_the_single_env() -> None:
    K, T = 2, 50
    vec = RisUavVectorEnv(num_envs=K, T=T, objective="energy_efficiency")
    singles = [gym.make("RisUav-v0", T=T, objective="energy_efficiency").unwrapped for _ in range(K)]
    obs, _ = vec.reset(seed=7)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=7 + i)
        np.testing.assert_array_equal(obs[i], o)
    rng = np.random.default_rng(7)
    returns = np.zeros(K)
    for _ in range(T):
        actions = rng.uniform(-1.2, 1.2, (K, 2))
        obs, reward, terminated, _, info = vec.step(actions)
        returns += reward
        for i, env in enumerate(singles):
            o, r, _, _, inf = env.step(actions[i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-6)
            assert reward[i] == pytest.approx(r, rel=1e-9, abs=1e-15)
            assert info["energy"][i] == pytest.approx(inf["energy"], rel=1e-12)
            assert bool(info["accel_violated"][i]) == inf["accel_violated"]
    assert terminated.all()
    np.testing.assert_allclose(returns, info["objective"], rtol=1e-12)


def test_energy_efficiency_bounds_the_acceleration_by_default() -> None:
    assert gym.make("RisUav-v0", objective="energy_efficiency").unwrapped.scenario.a_max == 5.0
    assert gym.make("RisUav-v0", objective="energy_efficiency", a_max=2.0).unwrapped.scenario.a_max == 2.0
    assert gym.make("RisUav-v0", objective="energy_efficiency", a_max=None).unwrapped.scenario.a_max is None
    bounded = gym.make("RisUav-v0", objective="energy_efficiency").unwrapped
    assert bounded.observation_space.shape == (8,)
    # Every rate setting is unchanged: no bound, the observation without the velocity.
    plain = gym.make("RisUav-v0").unwrapped
    assert plain.scenario.a_max is None and plain.observation_space.shape == (6,)
    _, _, _, _, info = (plain.reset(seed=0), plain.step(np.zeros(2)))[1]
    assert "accel_violated" not in info


def test_energy_efficiency_with_several_users_raises() -> None:
    with pytest.raises(ValueError, match="one user"):
        gym.make("RisUavMultiUser-v0", objective="energy_efficiency")
    with pytest.raises(ValueError, match="one user"):
        RisUavVectorEnv(num_envs=2, variant="multiuser", objective="energy_efficiency")


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "5", True])
def test_a_max_is_validated(bad: object) -> None:
    with pytest.raises(ValueError, match="a_max"):
        Scenario(a_max=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="a_max"):
        gym.make("RisUav-v0", a_max=bad)


def test_rotary_wing_is_validated() -> None:
    with pytest.raises(ValueError, match="rotary_wing"):
        Scenario(rotary_wing=(20.0, 1.225))  # type: ignore[arg-type]


def _policies(rng: np.random.Generator):
    """Adversarial actions: random, bang-bang reversals, away from qF then back, circling."""
    return {
        "random": lambda obs, n: rng.uniform(-2, 2, 2),
        "reversals": lambda obs, n: np.array([1.0 if n % 2 else -1.0, 0.3]),
        "away": lambda obs, n: np.array([-1.0, 1.0]) if n < 40 else np.array([1.0, -1.0]),
        "circle": lambda obs, n: np.array([math.cos(n), math.sin(n)]),
        "stay": lambda obs, n: np.zeros(2),
    }


@pytest.mark.parametrize("a_max", [5.0, 1.0])
@pytest.mark.parametrize("policy", ["random", "reversals", "away", "circle", "stay"])
def test_the_acceleration_bound_holds_whenever_it_can_and_qF_is_reached(a_max: float, policy: str) -> None:
    T = 80
    env = gym.make("RisUav-v0", T=T, a_max=a_max).unwrapped
    sc = env.scenario
    infos, _, observations = fly(env, _policies(np.random.default_rng(11))[policy])
    q = infos[-1]["trajectory"]
    assert math.dist(q[-1], sc.q_F) <= sc.D * (1 + 1e-12)  # constraint (1b), always
    assert np.all(np.linalg.norm(np.diff(q, axis=0), axis=1) <= sc.D * (1 + 1e-12))  # (1a)
    v = slot_velocities(q, sc.q_F, sc.delta_t)
    change = np.linalg.norm(np.diff(v, axis=0), axis=1)  # change[m] = |v[m+2] - v[m+1]|, slot m+2 decided at step m+2
    violated = [info["accel_violated"] for info in infos]
    for n in range(2, sc.N):  # step n (1-based) decides v[n]; the first move is free
        if not violated[n - 1]:
            assert change[n - 2] <= a_max * sc.delta_t + 1e-9, (policy, n)
    if not violated[sc.N - 2]:
        assert change[sc.N - 2] <= a_max * sc.delta_t + 1e-9  # the last slot, to qF
    if not any(violated):
        assert meets_acceleration(q, sc.q_F, sc.delta_t, a_max)
    # The observation carries the current velocity v[n-1] / v_max (0 in slot 1 and at the end).
    np.testing.assert_allclose(observations[0][6:], 0.0)
    for n in range(1, sc.N):
        np.testing.assert_allclose(observations[n][6:], (q[n] - q[n - 1]) / sc.D, atol=1e-6)


def test_a_gentle_flight_never_needs_to_violate_the_bound() -> None:
    # Straight towards qF at |qF - q0| / T = 12.5 m/s (the first move is free): the bound holds
    # at every step, so the projection never has to give it up.
    env = gym.make("RisUav-v0", T=80, a_max=1.0).unwrapped
    infos, _, _ = fly(env, lambda obs, n: np.array([0.5, 0.0]))
    sc = env.scenario
    assert not any(info["accel_violated"] for info in infos)
    assert meets_acceleration(infos[-1]["trajectory"], sc.q_F, sc.delta_t, 1.0)


def test_vector_env_keeps_the_bound_as_the_single_env() -> None:
    K, T = 3, 60
    vec = RisUavVectorEnv(num_envs=K, T=T, a_max=2.0)
    singles = [gym.make("RisUav-v0", T=T, a_max=2.0).unwrapped for _ in range(K)]
    vec.reset(seed=4)
    for i, env in enumerate(singles):
        env.reset(seed=4 + i)
    rng = np.random.default_rng(4)
    for _ in range(T):
        actions = rng.uniform(-2, 2, (K, 2))
        vec_obs, _, _, _, info = vec.step(actions)
        for i, env in enumerate(singles):
            obs, _, _, _, inf = env.step(actions[i])
            np.testing.assert_array_equal(vec_obs[i], obs)
            assert bool(info["accel_violated"][i]) == inf["accel_violated"]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(info["trajectory"][i], env.trajectory)


def test_projection_onto_disks_is_the_nearest_common_point() -> None:
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.linspace(-3, 3, 601), np.linspace(-3, 3, 601)), axis=-1).reshape(-1, 2)
    seen_empty = seen_point = 0
    for _ in range(60):
        disks = [(*rng.uniform(-1, 1, 2), rng.uniform(0.3, 1.5)) for _ in range(3)]
        p = tuple(rng.uniform(-3, 3, 2))
        z = project_onto_disks(p, disks)
        common = np.all([np.hypot(*(grid - c[:2]).T) <= c[2] for c in disks], axis=0)
        if z is None:
            assert not common.any()
            seen_empty += 1
            continue
        seen_point += 1
        assert all(math.hypot(z[0] - c_x, z[1] - c_y) <= r + 1e-9 for c_x, c_y, r in disks)
        if common.any():
            nearest = np.min(np.hypot(*(grid[common] - p).T))
            assert math.dist(z, p) <= nearest + 1e-12
    assert seen_point > 10
