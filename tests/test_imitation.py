import gymnasium as gym
import numpy as np
import pytest

from agents import load_policy
from agents.imitation import expert_action, expert_target
from agents.wrappers import InstanceScaledReward
from ris_uav_env import RisUavRandomEnv
from ris_uav_env.channel import gains
from ris_uav_env.cli import main
from ris_uav_env.random_env import hover_rate


def test_expert_flies_at_full_speed_and_lands_on_its_target():
    target = np.array([[100.0, 0.0], [10.0, 0.0]])
    a = expert_action(np.zeros(2), np.zeros(2), target, 25.0)
    np.testing.assert_allclose(a, [[1.0, 0.0], [0.4, 0.0]], rtol=1e-6)


def test_expert_target_is_on_the_user_ris_segment_and_beats_both_landmarks():
    env = RisUavRandomEnv()
    env.reset(seed=3)
    p = expert_target(env)
    w_G, w_R = np.asarray(env.scenario.w_G), np.asarray(env.scenario.w_R)
    t = (p - w_G) @ (w_R - w_G) / np.sum((w_R - w_G) ** 2)
    np.testing.assert_allclose(p, w_G + t * (w_R - w_G), atol=1e-9)
    A, B = gains(env.scenario, env.channel)
    assert hover_rate(env.scenario, A, B, p) >= max(hover_rate(env.scenario, A, B, q) for q in (w_G, w_R)) - 1e-12


def test_instance_scaled_reward_divides_by_a_constant_per_flight():
    raw = gym.make("RisUavRandom-v0", T_range=(60, 60))
    scaled = InstanceScaledReward(gym.make("RisUavRandom-v0", T_range=(60, 60)))
    raw.reset(seed=1)
    scaled.reset(seed=1)
    u = raw.unwrapped
    A, B = gains(u.scenario, u.channel)
    ref = max(hover_rate(u.scenario, A, B, p) for p in (u.scenario.w_G, u.scenario.w_R))
    for _ in range(5):
        a = np.array([0.5, -0.2], dtype=np.float32)
        assert scaled.step(a)[1] == pytest.approx(raw.step(a)[1] / ref, rel=1e-12)


def test_imitate_cli_trains_a_policy_that_acts_on_raw_observations(tmp_path):
    out = tmp_path / "run"
    args = [
        "imitate",
        "--out",
        str(out),
        "--rounds",
        "2",
        "--steps",
        "40",
        "--n-envs",
        "4",
        "--epochs",
        "1",
        "--net",
        "16",
        "16",
        "--finetune-steps",
        "64",
        "--warmup-steps",
        "64",
    ]
    assert main(args) == 0
    policy = load_policy(out / "model.zip")
    assert policy.metadata["trained_by"] == "dagger+ppo" and policy.metadata["env_id"] == "RisUavRandom-v0"
    env = gym.make("RisUavRandom-v0")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (2,) and env.action_space.contains(action.astype(np.float32))
    assert (out / "run.json").is_file()
