import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_feasible

from ris_uav_env import RisUavRandomEnv, Scenario, average_rate


def test_instances_are_drawn_within_the_documented_ranges():
    env = RisUavRandomEnv()
    Ts, users, ris = [], [], []
    for seed in range(300):
        env.reset(seed=seed)
        sc = env.scenario
        Ts.append(sc.T)
        users.append(sc.w_G)
        ris.append((*sc.w_R, sc.z_R))
        assert (sc.q_0, sc.q_F, sc.z_U, sc.M) == (Scenario().q_0, Scenario().q_F, 80.0, 90)
    Ts, users, ris = np.array(Ts), np.array(users), np.array(ris)
    assert np.all(Ts == np.round(Ts)) and Ts.min() >= 60 and Ts.max() <= 740
    assert np.all((users[:, 0] >= -400) & (users[:, 0] <= 400) & (users[:, 1] >= -100) & (users[:, 1] <= 150))
    assert np.all((ris[:, 0] >= -400) & (ris[:, 0] <= 400) & (ris[:, 1] == 0) & (ris[:, 2] >= 20) & (ris[:, 2] <= 60))
    # Spread over the ranges, not stuck at one value.
    assert Ts.max() - Ts.min() > 500 and np.ptp(users[:, 0]) > 600 and np.ptp(ris[:, 2]) > 30


def test_constructor_ranges_change_the_draws():
    env = gym.make("RisUavRandom-v0", T_range=(100, 120), z_R_range=(30, 31))
    for seed in range(20):
        env.reset(seed=seed)
        sc = env.unwrapped.scenario
        assert 100 <= sc.T <= 120 and 30 <= sc.z_R <= 31


def test_pinning_an_instance_reproduces_it_exactly():
    env = RisUavRandomEnv()
    env.reset(seed=3)
    sc, ch = env.scenario, env.channel
    pin = {
        "scenario": {"T": sc.T, "w_G": sc.w_G, "w_R": sc.w_R, "z_R": sc.z_R},
        "channel": {"h_tilde": ch.h_tilde, "h_rg": ch.h_rg},
    }
    obs_a, _ = env.reset(seed=3)
    rewards_a = [env.step(np.array([0.3, 0.2], dtype=np.float32))[1] for _ in range(20)]
    obs_b, _ = env.reset(seed=999, options=pin)
    assert env.scenario == sc and env.channel == ch
    rewards_b = [env.step(np.array([0.3, 0.2], dtype=np.float32))[1] for _ in range(20)]
    np.testing.assert_array_equal(obs_a, obs_b)
    assert rewards_a == rewards_b
    env.reset(seed=0, options={"scenario": {"T": 123}})
    assert env.scenario.T == 123


@pytest.mark.parametrize(
    ("pinned", "message"),
    [
        ({"T": 30}, "T = 30 s"),
        ({"T": 800}, "T = 800 lies outside its range"),
        ({"z_R": 100}, "z_R = 100"),
        ({"w_G": (0.0, np.nan)}, "w_G = "),
        ({"w_R": (0.0, 5.0)}, "y_R = 0"),
        ({"x_U": 1}, "unknown field"),
    ],
)
def test_invalid_pinned_values_raise_naming_the_field(pinned, message):
    with pytest.raises(ValueError, match=message):
        RisUavRandomEnv().reset(seed=0, options={"scenario": pinned})


def test_invalid_ranges_raise():
    with pytest.raises(ValueError, match="needs at least 40 s"):
        RisUavRandomEnv(T_range=(20, 100))
    with pytest.raises(ValueError, match="z_R_range"):
        RisUavRandomEnv(z_R_range=(50, 20))
    with pytest.raises(ValueError, match="z_R = 90 m"):
        RisUavRandomEnv(z_R_range=(20, 90))


def test_observation_stays_in_its_box_and_flights_are_feasible():
    env = RisUavRandomEnv()
    rng = np.random.default_rng(0)
    for seed in range(25):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        rewards = []
        terminated = False
        while not terminated:
            away = rng.random() < 0.5
            a = rng.uniform(-1, 1, 2) if not away else -np.sign(obs[:2]) * np.array([1.0, 1.0])
            obs, reward, terminated, _, info = env.step(a.astype(np.float32))
            assert env.observation_space.contains(obs), obs
            rewards.append(reward)
        sc = env.scenario
        assert len(rewards) == sc.N
        assert_feasible(sc, info["trajectory"])
        assert np.mean(rewards) == pytest.approx(average_rate(sc, env.channel, info["trajectory"]), rel=1e-12)


def test_check_env_passes_on_the_random_env():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("RisUavRandom-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


def test_observation_carries_the_geometry():
    env = RisUavRandomEnv()
    obs, _ = env.reset(seed=1)
    sc = env.scenario
    np.testing.assert_allclose(obs[4:6], (np.asarray(sc.w_G) - sc.q_0) / 500.0, rtol=1e-6)
    np.testing.assert_allclose(obs[6:8], (np.asarray(sc.w_R) - sc.q_0) / 500.0, rtol=1e-6, atol=1e-7)
    assert obs[8] == pytest.approx(sc.z_R / 80.0)
    assert obs[2] == pytest.approx(sc.N / 740)


class _TowardsUser:
    """A stand-in policy for the random env: fly towards the user seen in the observation."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        d = obs[4:6]
        return (d / max(np.linalg.norm(d), 1e-9)).astype(np.float32), state


def test_policy_method_flies_a_pinned_random_instance():
    from baselines.compare import PolicyMethod, compare
    from ris_uav_env.variants import draw_instance

    sc, ch = draw_instance(17)
    env = RisUavRandomEnv()
    env.reset(seed=17)
    assert env.scenario == sc and env.channel == ch
    results = compare(sc, ch, [PolicyMethod(_TowardsUser(), "towards user", env_id="RisUavRandom-v0")])
    q = results["towards user"].trajectory
    assert_feasible(sc, q)
    assert results["towards user"].average_rate == pytest.approx(average_rate(sc, ch, q))
    with pytest.raises(ValueError, match="beyond the pinnable fields"):
        PolicyMethod(_TowardsUser(), env_id="RisUavRandom-v0").trajectory(sc.replace(M=10), ch)


def test_observation_carries_the_link_share_and_rate():
    from ris_uav_env.channel import distances, gains

    env = RisUavRandomEnv()
    obs, _ = env.reset(seed=4)
    obs, *_ = env.step(np.array([0.0, 0.0], dtype=np.float32))
    sc = env.scenario
    A, B = gains(sc, env.channel)
    d_UG, d_UR = distances(sc, *env.trajectory[-1])
    direct, reflected = A * d_UG ** (-sc.kappa / 2), B / d_UR
    assert obs[11] == pytest.approx(reflected / (direct + reflected), rel=1e-6)
    next_rate = np.log2(1 + sc.gamma0 * (direct + reflected) ** 2)
    assert obs[12] == pytest.approx(next_rate / (1 + next_rate), rel=1e-6)


def test_observation_carries_the_landmark_rates():
    from ris_uav_env.channel import distances, gains, rate, snr_aligned

    env = RisUavRandomEnv()
    obs, _ = env.reset(seed=5)
    sc = env.scenario
    A, B = gains(sc, env.channel)
    for index, point in ((13, sc.w_G), (14, sc.w_R)):
        r = rate(snr_aligned(sc, A, B, *distances(sc, *point)))
        assert obs[index] == pytest.approx(r / (1 + r), rel=1e-6)
