"""The acceleration-aware reach of ``motion.bounded_move`` (issue 23): a flight that starts
where qF is reachable under the bound never has to break it, whatever it is told to do, and
the array projection (the vector env's, JAX's) is the single env's."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from disks import project_onto_disks

import ris_uav_env  # noqa: F401  (registers the ids)
from ris_uav_env.energy import slot_velocities
from ris_uav_env.motion import bounded_move, ramp_slots, reach_disks
from ris_uav_env.vector import RisUavVectorEnv

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "pretrained" / "ppo-RisUav-v0-ee.zip"


def _toward(env, target: tuple[float, float], speed: float = 1.0) -> np.ndarray:
    e = np.subtract(target, (env._x, env._y))
    return speed * e / max(float(np.linalg.norm(e)), 1e-12)


def _policies(env, rng: np.random.Generator) -> dict:
    """Adversarial commands (units of D), as functions of the step index n (0-based)."""
    N = env.scenario.N
    q_F = env.scenario.q_F
    far = (q_F[0] - 3000.0, q_F[1] + 1500.0)

    def loiter_then_dash(n: int) -> np.ndarray:
        # A circle at 8 m/s (0.32 D, turning 0.5 rad a slot: within a_max) until 3 slots
        # before the end, then full speed for qF: far too late for a_max.
        if n < N - 3:
            return 0.32 * np.array([math.cos(0.5 * n), math.sin(0.5 * n)])
        return _toward(env, q_F)

    return {
        "random": lambda n: rng.uniform(-2, 2, 2),
        "reversals": lambda n: np.array([1.0 if n % 2 else -1.0, 0.3]),
        "loiter-then-dash": loiter_then_dash,
        "away-then-back": lambda n: _toward(env, far) if n < N - 2 else _toward(env, q_F),
        "away-full-reverse": lambda n: _toward(env, q_F, -1.0) if n % 30 < 25 else _toward(env, q_F),
        "stay": lambda n: np.zeros(2),
        "dash-then-stop": lambda n: _toward(env, q_F) if n < 10 else np.zeros(2),
    }


def _check_flight(env, infos: list[dict]) -> None:
    """No slot broke the bound; |v[n+1] - v[n]| <= a_max delta_t on the whole flight (the last
    slot, to qF, included); constraint (1)."""
    sc = env.scenario
    assert not any(info["accel_violated"] for info in infos)
    q = infos[-1]["trajectory"]
    assert math.dist(q[-1], sc.q_F) <= sc.D * (1 + 1e-12)  # (1b)
    assert np.all(np.linalg.norm(np.diff(q, axis=0), axis=1) <= sc.D * (1 + 1e-12))  # (1a)
    v = slot_velocities(q, sc.q_F, sc.delta_t)
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) <= sc.a_max * sc.delta_t + 1e-9


def _fly(env, policy, seed: int) -> list[dict]:
    env.reset(seed=seed)
    infos, done = [], False
    while not done:
        _, _, done, _, info = env.step(policy(len(infos)))
        infos.append(info)
    return infos


@pytest.mark.parametrize(("T", "a_max"), [(60, 5.0), (80, 1.0), (120, 3.0), (200, 5.0)])
@pytest.mark.parametrize(
    "policy",
    ["random", "reversals", "loiter-then-dash", "away-then-back", "away-full-reverse", "stay", "dash-then-stop"],
)
def test_no_flight_breaks_the_bound(T: int, a_max: float, policy: str) -> None:
    env = gym.make("RisUav-v0", T=T, a_max=a_max, objective="energy_efficiency").unwrapped
    for seed in range(4):
        rng = np.random.default_rng(seed)
        _check_flight(env, _fly(env, _policies(env, rng)[policy], seed))


def test_random_policies_over_many_seeds_never_break_the_bound() -> None:
    env = gym.make("RisUav-v0", T=60, objective="energy_efficiency").unwrapped
    for seed in range(40):
        rng = np.random.default_rng(100 + seed)
        scale = rng.uniform(0.2, 3.0)
        bias = rng.uniform(-1, 1, 2)
        _check_flight(env, _fly(env, lambda n, b=bias, s=scale, r=rng: b + s * r.normal(size=2), seed))


def test_vector_env_flights_of_different_lengths_never_break_the_bound() -> None:
    # Flights of their own lengths: the array projection, k and the free first move per UAV.
    from ris_uav_env.vector import RisUavRandomVectorEnv

    K = 6
    vec = RisUavRandomVectorEnv(num_envs=K, T_range=(60, 90), objective="energy_efficiency")
    vec.reset(seed=3)
    rng = np.random.default_rng(3)
    ended = np.zeros(K, dtype=bool)
    while not ended.all():
        _, _, terminated, _, info = vec.step(rng.uniform(-2, 2, (K, 2)))
        assert not np.any(info["accel_violated"][~ended])
        ended |= terminated


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped EE policy")
def test_the_shipped_policy_flies_within_the_bound() -> None:
    pytest.importorskip("stable_baselines3")
    from agents.policy import load_policy

    policy = load_policy(SHIPPED)
    env = gym.make("RisUav-v0", **policy.metadata["env_kwargs"])
    for seed in (10000, 10001):
        obs, _ = env.reset(seed=seed)
        infos, done = [], False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, done, _, info = env.step(action)
            infos.append(info)
        _check_flight(env.unwrapped, infos)


def test_reach_disks_at_the_last_move_are_constraint_1b_and_the_last_slots_bound() -> None:
    A_x, A_y, A_r, B_x, B_y, B_r = reach_disks(3.0, -4.0, 25.0, 500.0, 20.0, 1, 5.0)
    assert (A_x, A_y, A_r) == (500.0, 20.0, 25.0)  # |q[N] - qF| <= D
    assert (B_x, B_y, B_r) == (251.5, 8.0, 2.5)  # |qF - 2 q[N] + q[N-1]| <= a_bound
    assert ramp_slots(25.0, 5.0) == 19 and ramp_slots(25.0, 50.0) == 1
    # Far from the end (k > M): the lookahead disk |g - alpha u| <= (k - alpha) D, alpha = 9.
    A_x, _, A_r, _, _, _ = reach_disks(0.0, 0.0, 25.0, 1000.0, 0.0, 100, 5.0)
    assert A_x == pytest.approx(100.0) and A_r == pytest.approx(91 * 25.0 / 10)


def test_a_hovering_uav_is_sent_off_in_time() -> None:
    # From a hover at distance L, the reach holds the UAV until L = (k - alpha) D: it then
    # leaves, accelerates within a_max and lands within D of qF.
    env = gym.make("RisUav-v0", T=100, objective="energy_efficiency").unwrapped
    sc = env.scenario
    infos = _fly(env, lambda n: np.zeros(2), 0)
    _check_flight(env, infos)
    q = infos[-1]["trajectory"]
    moved = np.flatnonzero(np.linalg.norm(np.diff(q, axis=0), axis=1) > 1e-9)
    k = sc.N - 1 - moved[0]  # moves left after the first that was forced
    assert math.dist(q[0], sc.q_F) == pytest.approx((k - (ramp_slots(sc.D, 5.0) - 1) / 2) * sc.D, abs=sc.D)


def _random_states(rng: np.random.Generator, K: int):
    """K random UAV states near the end of a flight (so the reach disks bind often)."""
    D, a_bound = 25.0, rng.choice([5.0, 2.0, 12.0])
    x_F, y_F = 500.0, 20.0
    k = rng.integers(1, 40, K)
    r = k * D * rng.uniform(0.3, 1.1, K)
    phi = rng.uniform(0, 2 * np.pi, K)
    x = x_F + r * np.cos(phi)
    y = y_F + r * np.sin(phi)
    m = rng.uniform(-D, D, (2, K))
    a = rng.uniform(-1.5, 1.5, (2, K))
    free = rng.random(K) < 0.2
    return x, y, a, m, free, k, D, x_F, y_F, float(a_bound)


def test_array_projection_is_the_single_uavs() -> None:
    rng = np.random.default_rng(0)
    seen = {"projected": 0, "violated": 0}
    for _ in range(5):
        x, y, a, m, free, k, D, x_F, y_F, a_bound = _random_states(rng, 400)
        out = bounded_move(x, y, a[0], a[1], D, x_F, y_F, k, (m[0], m[1]), free, a_bound)
        for i in range(len(x)):
            prev = None if free[i] else (float(m[0, i]), float(m[1, i]))
            one = bounded_move(
                float(x[i]), float(y[i]), float(a[0, i]), float(a[1, i]), D, x_F, y_F, int(k[i]), prev, False, a_bound
            )
            assert (out[0][i], out[1][i], bool(out[2][i]), bool(out[3][i])) == one
            seen["projected"] += one[2]
            seen["violated"] += one[3]
            if not one[3]:
                # The nearest common point of the disks, as the plain loop finds it.
                disks = [(float(x[i]), float(y[i]), D)]
                A_x, A_y, A_r, B_x, B_y, B_r = reach_disks(float(x[i]), float(y[i]), D, x_F, y_F, int(k[i]), a_bound)
                disks += [(A_x, A_y, A_r), (B_x, B_y, B_r)]
                if prev is not None:
                    disks.append((float(x[i]) + prev[0], float(y[i]) + prev[1], a_bound))
                step = D / max(math.hypot(a[0, i], a[1, i]), 1.0)
                z = project_onto_disks((float(x[i] + step * a[0, i]), float(y[i] + step * a[1, i])), disks)
                assert z is not None and math.dist(z, one[:2]) <= 1e-7
    assert seen["projected"] > 500 and seen["violated"] > 20


def test_jax_projection_is_numpys() -> None:
    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    rng = np.random.default_rng(1)
    x, y, a, m, free, k, D, x_F, y_F, a_bound = _random_states(rng, 500)
    expected = bounded_move(x, y, a[0], a[1], D, x_F, y_F, k, (m[0], m[1]), free, a_bound)

    @jax.jit
    def step(x, y, a_x, a_y, k, m_x, m_y, free):
        return bounded_move(x, y, a_x, a_y, D, x_F, y_F, k, (m_x, m_y), free, a_bound)

    # float64 for this test only: a global switch would turn the other tests' float32 runs into float64.
    with jax.enable_x64(True):
        got = step(*(jnp.asarray(v) for v in (x, y, a[0], a[1], k, m[0], m[1], free)))
    np.testing.assert_allclose(np.asarray(got[0]), expected[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(got[1]), expected[1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.asarray(got[3]), expected[3])


def test_vector_env_flies_as_the_single_env_under_the_bound() -> None:
    K, T = 3, 70
    vec = RisUavVectorEnv(num_envs=K, T=T, objective="energy_efficiency")
    singles = [gym.make("RisUav-v0", T=T, objective="energy_efficiency").unwrapped for _ in range(K)]
    vec.reset(seed=5)
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    rng = np.random.default_rng(5)
    for _ in range(T):
        actions = rng.uniform(-2, 2, (K, 2))
        _, _, _, _, info = vec.step(actions)
        for i, env in enumerate(singles):
            env.step(actions[i])
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(info["trajectory"][i], env.trajectory)
