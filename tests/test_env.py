import multiprocessing as mp
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_feasible

import ris_uav_env
from ris_uav_env import Channel, RisUavEnv, Scenario, average_rate, draw_flight


def fly(env, policy, seed=None, options=None):
    """Run one episode; return (rewards, infos, observations)."""
    obs, info = env.reset(seed=seed, options=options)
    rewards, infos, observations = [], [info], [obs]
    terminated = False
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(policy(env.unwrapped, obs))
        assert not truncated
        rewards.append(reward)
        infos.append(info)
        observations.append(obs)
    return rewards, infos, observations


def random_policy(rng):
    return lambda env, obs: rng.uniform(-1, 1, size=2).astype(np.float32)


def away_from_qF(env, obs):
    q = np.array(env.trajectory[-1])
    d = q - np.asarray(env.scenario.q_F)
    n = np.linalg.norm(d)
    return (d / n if n > 0 else np.array([1.0, 0.0])).astype(np.float32)


def zero_policy(env, obs):
    return np.zeros(2, dtype=np.float32)


def corner_policy(env, obs):
    return np.array([-1.0, 1.0], dtype=np.float32)


def test_gymnasium_check_env_passes_with_warnings_as_errors():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("RisUav-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_sb3_check_env_passes_with_warnings_as_errors():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make("RisUav-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def test_registration_and_kwargs():
    env = gym.make("RisUav-v0", T=100, phase_mode="random")
    assert env.unwrapped.scenario == Scenario(T=100)
    assert env.unwrapped.phase_mode == "random"
    assert env.spec.max_episode_steps is None
    import importlib

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # registering an id twice would warn "Overriding environment"
        importlib.reload(ris_uav_env)
    assert gym.make("ris_uav_env:RisUav-v0").unwrapped.scenario == Scenario()


@pytest.mark.parametrize("T", [40, 41, 60, 137])
@pytest.mark.parametrize("policy_name", ["random", "away", "zero", "corner"])
@pytest.mark.parametrize("seed", [0, 1])
def test_any_actions_give_a_feasible_flight_of_N_steps(T, policy_name, seed):
    env = gym.make("RisUav-v0", T=T)
    policy = {
        "random": random_policy(np.random.default_rng(seed)),
        "away": away_from_qF,
        "zero": zero_policy,
        "corner": corner_policy,
    }[policy_name]
    rewards, infos, _ = fly(env, policy, seed=seed)
    sc = env.unwrapped.scenario
    assert len(rewards) == sc.N
    q = infos[-1]["trajectory"]
    assert_feasible(sc, q)
    R_bar = average_rate(sc, env.unwrapped.channel, q)
    assert np.sum(rewards) / sc.N == pytest.approx(R_bar, rel=1e-12)
    assert infos[-1]["average_rate"] == pytest.approx(R_bar, rel=1e-12)
    assert [i["rate"] for i in infos[1:]] == rewards


def test_away_policy_is_projected_and_ends_within_D():
    env = gym.make("RisUav-v0", T=60)
    _, infos, _ = fly(env, away_from_qF, seed=0)
    assert any(i["projected"] for i in infos[1:])
    q = infos[-1]["trajectory"]
    assert np.linalg.norm(q[-1] - np.asarray(env.unwrapped.scenario.q_F)) == pytest.approx(25.0, abs=1e-6)


@pytest.mark.parametrize("phase_mode", ["optimal", "random", "zero"])
def test_return_over_N_is_average_rate_in_every_phase_mode(phase_mode):
    env = gym.make("RisUav-v0", T=50, phase_mode=phase_mode)
    rewards, infos, _ = fly(env, random_policy(np.random.default_rng(3)), seed=3)
    u = env.unwrapped
    expected = average_rate(u.scenario, u.channel, infos[-1]["trajectory"], phase_mode, u.theta)
    assert np.mean(rewards) == pytest.approx(expected, rel=1e-12)


def test_optimal_phases_give_the_highest_return_on_the_same_channel():
    returns = {}
    for mode in ("optimal", "random", "zero"):
        env = gym.make("RisUav-v0", T=60, phase_mode=mode)
        returns[mode] = sum(fly(env, zero_policy, seed=11)[0])
    assert returns["optimal"] > returns["random"] and returns["optimal"] > returns["zero"]


def test_seeded_determinism():
    runs = []
    for _ in range(2):
        env = gym.make("RisUav-v0", T=60)
        rewards, infos, obs = fly(env, random_policy(np.random.default_rng(7)), seed=42)
        runs.append((rewards, infos[-1]["trajectory"], np.array(obs)))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    env = gym.make("RisUav-v0")
    env.reset(seed=1)
    first = env.unwrapped.channel
    env.reset(seed=2)
    assert env.unwrapped.channel != first
    env.reset(seed=1)
    assert env.unwrapped.channel == first
    channel, _ = draw_flight(env.unwrapped.scenario, 1)
    assert channel == first


def test_reset_options_install_a_channel_exactly():
    sc = Scenario(T=60)
    rng = np.random.default_rng(0)
    h_rg = rng.standard_normal(sc.M) + 1j * rng.standard_normal(sc.M)
    env = gym.make("RisUav-v0", T=60)
    obs, _ = env.reset(seed=123, options={"channel": {"h_tilde": 0.3 - 0.4j, "h_rg": h_rg}})
    ch = env.unwrapped.channel
    assert ch.h_tilde == 0.3 - 0.4j
    np.testing.assert_array_equal(ch.h_rg, h_rg)
    assert obs[4] == np.float32(0.5 / 1.5)
    rewards_a = fly(env, zero_policy, options={"channel": ch})[0]
    rewards_b = fly(env, zero_policy, seed=999, options={"channel": Channel(0.3 - 0.4j, h_rg)})[0]
    assert rewards_a == rewards_b


def test_reset_theta_option_in_random_mode():
    env = gym.make("RisUav-v0", T=60, phase_mode="random")
    theta = np.linspace(0, 6, 90)
    env.reset(seed=0, options={"theta": theta})
    np.testing.assert_array_equal(env.unwrapped.theta, theta)


def test_pickle_round_trip_mid_episode():
    env = RisUavEnv(T=60)
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.array([0.5, 0.5], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.1, -0.9], dtype=np.float32)
    out_a, out_b = env.step(a), clone.step(a)
    np.testing.assert_array_equal(out_a[0], out_b[0])
    assert out_a[1] == out_b[1]


def _make_in_subprocess(queue):
    import gymnasium as gym

    env = gym.make("ris_uav_env:RisUav-v0", T=60)
    obs, _ = env.reset(seed=0)
    queue.put(obs.tolist())


def test_make_in_a_fresh_spawned_subprocess():
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_make_in_subprocess, args=(queue,))
    proc.start()
    obs = queue.get(timeout=120)
    proc.join(timeout=60)
    assert proc.exitcode == 0
    expected, _ = gym.make("RisUav-v0", T=60).reset(seed=0)
    np.testing.assert_array_equal(np.array(obs, dtype=np.float32), expected)


def test_observation_is_in_its_box_and_markov_features():
    env = gym.make("RisUav-v0", T=80)
    _, _, observations = fly(env, random_policy(np.random.default_rng(0)), seed=0)
    space = env.observation_space
    for obs in observations:
        assert obs.dtype == np.float32 and space.contains(obs)
    sc = env.unwrapped.scenario
    assert observations[0][2] == 1.0 and observations[-1][2] == 0.0
    assert all(obs[3] >= -1e-6 for obs in observations[:-1])
    np.testing.assert_allclose(observations[0][:2], [-1.0, 0.0])
    A, _ = ris_uav_env.gains(sc, env.unwrapped.channel)
    c_A = A / np.sqrt(sc.rho)
    assert observations[0][4] == pytest.approx(c_A / (1 + c_A), rel=1e-6)


def test_info_keys():
    env = gym.make("RisUav-v0", T=40)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert {"rate", "snr", "d_UG", "d_UR", "slot", "projected"} <= set(info)
    assert info["slot"] == 1 and info["d_UG"] == pytest.approx(np.sqrt(80**2 + 500**2 + 50**2))
    assert info["rate"] == pytest.approx(np.log2(1 + info["snr"]))


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.array([np.nan, 0.0], dtype=np.float32), "finite"),
        (np.array([np.inf, 0.0]), "finite"),
        (np.array([0.0, 0.0, 0.0]), r"shape \(2,\)"),
        (np.zeros((1, 2)), r"shape \(2,\)"),
        ("left", "numeric"),
        (np.array([0.5 + 0.1j, 0.0]), "real"),
        ([0.5j, 0.0], "real"),
    ],
)
def test_bad_actions_raise(action, message):
    env = gym.make("RisUav-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_stepping_outside_an_episode_raises():
    env = RisUavEnv(T=40)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(RuntimeError, match="the flight is over"):
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"T": 30}, "needs at least 40 s"),
        ({"speed": 3}, "unknown Scenario field"),
        ({"phase_mode": "best"}, "phase_mode = 'best'"),
        ({"render_mode": "ascii"}, "render_mode = 'ascii'"),
        ({"scenario": "paper"}, "scenario must be a ris_uav_env.Scenario"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RisUavEnv(**kwargs)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"chanel": {}}, "unknown reset option"),
        ({"channel": {"h_tilde": 1.0}}, "exactly the keys"),
        ({"channel": {"h_tilde": 1.0, "h_rg": np.ones(3)}}, "M = 90 elements"),
        ({"channel": {"h_tilde": np.nan, "h_rg": np.ones(90)}}, "finite"),
        ({"theta": np.zeros(90)}, "only with phase_mode"),
    ],
)
def test_bad_reset_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        RisUavEnv().reset(seed=0, options=options)


def test_bad_theta_option_raises():
    with pytest.raises(ValueError, match=r"shape \(90,\)"):
        RisUavEnv(phase_mode="random").reset(seed=0, options={"theta": np.zeros(3)})
