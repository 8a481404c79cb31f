"""RisUavMultiUser-v0: U users, TDMA, the max-min (or sum) objective as the return."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_close
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ris_uav_env  # noqa: F401  (registers the ids)
from ris_uav_env.channel import rate, snr_full
from ris_uav_env.multiuser import DEFAULT_USERS, schedule_rates, served_phases, user_scenarios

T = 40


def _fly(env, actions, seed=0, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    steps = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        steps.append((obs, reward, terminated, truncated, info))
        if terminated:
            break
    return steps


def _random_actions(N, U, seed):
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (N, 2 + U)).astype(np.float32)


@pytest.mark.parametrize("objective", ["maxmin", "sum"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_return_equals_the_objective_of_the_users_average_rates(objective, seed):
    env = gym.make("RisUavMultiUser-v0", T=T, objective=objective)
    steps = _fly(env, _random_actions(T, 4, seed), seed=seed)
    info = steps[-1][4]
    assert len(steps) == T and steps[-1][2]
    ret = sum(s[1] for s in steps)
    u = env.unwrapped
    expected = schedule_rates(u.scenario, u.users, u.channels, info["trajectory"], info["schedule"])
    np.testing.assert_allclose(info["user_rates"], expected, rtol=1e-12)
    value = expected.min() if objective == "maxmin" else expected.sum()
    assert ret == pytest.approx(value, rel=1e-12, abs=1e-15)
    assert info["objective"] == pytest.approx(value, rel=1e-12)
    assert [s[4]["served"] for s in steps] == info["schedule"].tolist()


def test_served_users_phases_are_eq12_and_the_rate_is_eq5():
    env = gym.make("RisUavMultiUser-v0", T=T)
    actions = _random_actions(T, 4, 7)
    steps = _fly(env, actions, seed=3)
    u = env.unwrapped
    scenarios = user_scenarios(u.scenario, u.users)
    trajectory = steps[-1][4]["trajectory"]
    for n, (_, _, _, _, info) in enumerate(steps):
        k = info["served"]
        assert k == int(np.argmax(np.clip(actions[n, 2:], -1, 1)))
        x, y = trajectory[n]
        theta = served_phases(scenarios[k], u.channels[k], x, y)
        assert info["rate"] == pytest.approx(float(rate(snr_full(scenarios[k], u.channels[k], x, y, theta))), rel=1e-10)


@pytest.mark.parametrize("kind", ["random", "away", "corner"])
def test_constraint_1_holds_under_random_and_adversarial_actions(kind):
    env = gym.make("RisUavMultiUser-v0", T=T)
    sc = env.unwrapped.scenario
    rng = np.random.default_rng(0)
    if kind == "random":
        actions = _random_actions(T, 4, 1)
    elif kind == "away":
        actions = np.tile(np.array([-1.0, 0.0, 0, 0, 0, 1], dtype=np.float32), (T, 1))
    else:
        actions = np.tile(np.array([1.0, 1.0, 1, 0, 0, 0], dtype=np.float32), (T, 1)) * rng.choice([-5, 5], (T, 1))
    info = _fly(env, actions)[-1][4]
    q = info["trajectory"]
    assert q.shape == (sc.N, 2)
    np.testing.assert_allclose(q[0], sc.q_0)
    assert np.all(np.linalg.norm(np.diff(q, axis=0), axis=1) <= sc.D * (1 + 1e-9))
    assert np.linalg.norm(q[-1] - np.asarray(sc.q_F)) <= sc.D * (1 + 1e-9)


def test_both_checkers_pass():
    gym_check_env(gym.make("RisUavMultiUser-v0", T=T, render_mode="rgb_array").unwrapped)
    sb3_check_env(gym.make("RisUavMultiUser-v0", T=T).unwrapped)


@pytest.mark.parametrize("objective", ["maxmin", "sum"])
def test_vector_env_equals_single_envs(objective):
    K = 3
    envs = gym.make_vec("RisUavMultiUser-v0", num_envs=K, T=T, objective=objective)
    actions = _random_actions(T * K, 4, 5).reshape(T, K, 6)
    obs, _ = envs.reset(seed=10)
    singles = [gym.make("RisUavMultiUser-v0", T=T, objective=objective) for _ in range(K)]
    single_obs = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    assert_close(obs, np.stack(single_obs))
    for n in range(T):
        obs, reward, terminated, _, info = envs.step(actions[n])
        for i, env in enumerate(singles):
            o, r, t, _, inf = env.step(actions[n, i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-7)
            assert reward[i] == pytest.approx(r, rel=1e-9, abs=1e-15)
            assert terminated[i] == t
            assert info["served"][i] == inf["served"]
            assert info["projected"][i] == inf["projected"]
            if t:
                np.testing.assert_allclose(info["trajectory"][i], inf["trajectory"], rtol=1e-12)
                np.testing.assert_array_equal(info["schedule"][i], inf["schedule"])
                np.testing.assert_allclose(info["user_rates"][i], inf["user_rates"], rtol=1e-9)
    # NEXT_STEP autoreset: the step after the last returns reset observations and reward 0.
    obs, reward, terminated, _, _ = envs.step(actions[0])
    assert not terminated.any() and not reward.any()
    for i, env in enumerate(singles):
        channels = envs.unwrapped.channels[i]
        assert all(c is not None for c in channels)
        assert obs.shape == (K, env.observation_space.shape[0])


def test_seeded_reset_is_deterministic_and_channels_install():
    env = gym.make("RisUavMultiUser-v0", T=T)
    a = _fly(env, _random_actions(T, 4, 2), seed=4)
    channels = env.unwrapped.channels
    b = _fly(env, _random_actions(T, 4, 2), seed=4)
    assert [s[1] for s in a] == [s[1] for s in b]
    c = _fly(env, _random_actions(T, 4, 2), seed=99, options={"channels": list(channels)})
    assert [s[1] for s in a] == [s[1] for s in c]
    assert len(channels) == len(DEFAULT_USERS)


@pytest.mark.parametrize(
    "users",
    [np.zeros((0, 2)), np.zeros((3,)), np.zeros((2, 3)), [[0.0, np.nan]], [[0.0, np.inf], [1.0, 2.0]], "abc"],
)
def test_bad_users_raise(users):
    with pytest.raises(ValueError, match="users"):
        gym.make("RisUavMultiUser-v0", users=users)
    with pytest.raises(ValueError, match="users"):
        gym.make_vec("RisUavMultiUser-v0", num_envs=2, users=users)


def test_any_user_layout_and_bad_arguments():
    users = [[0.0, 70.0], [100.0, -30.0]]
    env = gym.make("RisUavMultiUser-v0", users=users, T=T)
    assert env.action_space.shape == (4,) and env.observation_space.shape == (14,)
    info = _fly(env, _random_actions(T, 2, 0))[-1][4]
    assert info["user_rates"].shape == (2,)
    with pytest.raises(ValueError, match="objective"):
        gym.make("RisUavMultiUser-v0", objective="median")


def test_failed_reset_and_bad_actions_leave_the_flight_unchanged():
    env = gym.make("RisUavMultiUser-v0", T=T)
    env.reset(seed=0)
    env.step(np.zeros(6, dtype=np.float32))
    before = env.unwrapped.channels, env.unwrapped.trajectory.copy()
    with pytest.raises(ValueError, match="channels"):
        env.reset(seed=1, options={"channels": [None]})
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0], dtype=np.float32))
    assert env.unwrapped.channels is before[0]
    np.testing.assert_array_equal(env.unwrapped.trajectory, before[1])
