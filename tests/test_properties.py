"""Property-based tests: the env's invariants hold for any valid scenario."""

import math

import numpy as np
import pytest
from conftest import assert_feasible
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ris_uav_env import RisUavEnv, Scenario, average_rate

coord = st.floats(-800, 800)
point = st.tuples(coord, coord)


@st.composite
def scenarios(draw):
    q_0, q_F, w_G, w_R = draw(point), draw(point), draw(point), draw(point)
    z_U = draw(st.floats(30, 200))
    z_R = draw(st.floats(1, z_U - 1))
    v_max = draw(st.floats(5, 40))
    delta_t = draw(st.sampled_from([0.5, 1.0, 2.0]))
    D = v_max * delta_t
    N = max(1, math.ceil(math.dist(q_0, q_F) / D + 1e-9)) + draw(st.integers(0, 40))
    return Scenario(
        q_0=q_0,
        q_F=q_F,
        w_G=w_G,
        w_R=w_R,
        z_U=z_U,
        z_R=z_R,
        v_max=v_max,
        delta_t=delta_t,
        T=N * delta_t,
        M=draw(st.integers(1, 64)),
        alpha=draw(st.floats(2, 4)),
        kappa=draw(st.floats(2, 4)),
        beta_dB=draw(st.floats(-10, 10)),
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    sc=scenarios(),
    seed=st.integers(0, 2**31),
    style=st.sampled_from(["random", "away", "zero", "towards_user"]),
    phase_mode=st.sampled_from(["optimal", "random", "zero"]),
)
def test_flight_invariants_for_any_valid_scenario(sc, seed, style, phase_mode):
    env = RisUavEnv(scenario=sc, phase_mode=phase_mode)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rewards = []
    terminated = False
    while not terminated:
        assert env.observation_space.contains(obs)
        q = env.trajectory[-1]
        if style == "random":
            a = rng.uniform(-1, 1, 2)
        elif style == "zero":
            a = np.zeros(2)
        else:
            target = np.asarray(sc.w_G) if style == "towards_user" else 2 * q - np.asarray(sc.q_F)
            d = target - q
            a = d / max(np.linalg.norm(d), 1e-9)
        obs, reward, terminated, truncated, info = env.step(a.astype(np.float32))
        assert not truncated and math.isfinite(reward) and reward >= 0
        rewards.append(reward)
    assert env.observation_space.contains(obs)
    assert len(rewards) == sc.N
    assert_feasible(sc, info["trajectory"])
    expected = average_rate(sc, env.channel, info["trajectory"], phase_mode, env.theta)
    assert np.mean(rewards) == pytest.approx(expected, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(q_0=point, q_F=point, v_max=st.floats(1, 50), N=st.integers(1, 400))
def test_scenario_accepts_exactly_the_reachable_flight_times(q_0, q_F, v_max, N):
    span = math.dist(q_0, q_F)
    if abs(N * v_max - span) < 1e-6 * max(span, 1.0):
        return  # too close to the boundary to call
    if N * v_max >= span:
        assert Scenario(q_0=q_0, q_F=q_F, v_max=v_max, T=N).N == N
    else:
        with pytest.raises(ValueError, match="needs at least"):
            Scenario(q_0=q_0, q_F=q_F, v_max=v_max, T=N)
