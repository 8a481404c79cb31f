"""The SB3 VecEnv adapter against SB3's DummyVecEnv route, and PPO/SAC training through it."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env

from agents.sb3_adapter import RisUavSB3VecEnv, make_sb3_vec_env
from ris_uav_env import RisUavEnv, draw_channel
from ris_uav_env.vector import RisUavVectorEnv

T = 40


def test_adapter_matches_dummy_vec_env_transition_for_transition():
    K = 3
    ours = make_sb3_vec_env(num_envs=K, seed=11, T=T)
    theirs = make_vec_env("RisUav-v0", n_envs=K, seed=11, env_kwargs={"T": T})
    np.testing.assert_allclose(ours.reset(), theirs.reset(), rtol=1e-6)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(2 * T + 3):
        actions = rng.uniform(-1, 1, (K, 2)).astype(np.float32)
        obs, rewards, dones, infos = ours.step(actions)
        obs_d, rewards_d, dones_d, infos_d = theirs.step(actions)
        np.testing.assert_allclose(obs, obs_d, rtol=1e-6, atol=1e-7)
        assert rewards.dtype == rewards_d.dtype
        np.testing.assert_allclose(rewards, rewards_d, rtol=1e-6)
        np.testing.assert_array_equal(dones, dones_d)
        for info, info_d in zip(infos, infos_d, strict=True):
            assert set(info) == set(info_d)
            assert info["TimeLimit.truncated"] is info_d["TimeLimit.truncated"] is False
            for key in ("rate", "snr", "d_UG", "d_UR", "slot", "projected"):
                assert type(info[key]) is type(info_d[key])
                assert info[key] == pytest.approx(info_d[key], rel=1e-12)
            if "terminal_observation" in info_d:
                np.testing.assert_allclose(info["terminal_observation"], info_d["terminal_observation"], rtol=1e-6)
                assert info["average_rate"] == pytest.approx(info_d["average_rate"], rel=1e-12)
                assert info["episode"]["l"] == info_d["episode"]["l"] == T
                assert info["episode"]["r"] == pytest.approx(info_d["episode"]["r"], rel=1e-5)
        episodes += int(dones.all())
    assert episodes == 2


def test_terminal_observation_is_the_true_last_observation():
    venv = make_sb3_vec_env(num_envs=2, seed=5, monitor=False, T=T)
    singles = [RisUavEnv(T=T) for _ in range(2)]
    obs = venv.reset()
    np.testing.assert_allclose(obs, [env.reset(seed=5 + i)[0] for i, env in enumerate(singles)], rtol=1e-6)
    rng = np.random.default_rng(1)
    for n in range(1, T + 1):
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        obs, _, dones, infos = venv.step(actions)
        last = [env.step(actions[i])[0] for i, env in enumerate(singles)]
        assert dones.all() == (n == T)
    for i, env in enumerate(singles):
        np.testing.assert_allclose(infos[i]["terminal_observation"], last[i], rtol=1e-6, atol=1e-7)
        assert infos[i]["terminal_observation"][2] == 0.0  # no time left: the flight's last state
        # The returned observation is the next flight's first, from the same stream.
        np.testing.assert_allclose(obs[i], env.reset()[0], rtol=1e-6)
    assert venv.reset_infos == [{"slot": 1}, {"slot": 1}]


def _params(model):
    return torch.cat([p.detach().flatten().clone() for p in model.policy.parameters()])


@pytest.mark.slow
def test_ppo_trains_through_the_adapter():
    venv = make_sb3_vec_env(num_envs=4, seed=0, T=T)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu")
    before = _params(model)
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) >= 4 * (512 // (4 * T))
    assert all(ep["l"] == T for ep in model.ep_info_buffer)
    assert not torch.equal(before, _params(model))


@pytest.mark.slow
def test_sac_trains_through_the_adapter():
    venv = make_sb3_vec_env(num_envs=2, seed=0, T=T)
    model = SAC("MlpPolicy", venv, learning_starts=100, batch_size=64, seed=0, device="cpu")
    before = _params(model)
    model.learn(total_timesteps=300)
    assert model.num_timesteps >= 300
    assert len(model.ep_info_buffer) >= 2 * (300 // (2 * T))
    assert not torch.equal(before, _params(model))
    # SAC's replay buffer stores the true last observation of each finished flight as next_obs.
    buffer = model.replay_buffer
    ends = np.flatnonzero(buffer.dones[: buffer.pos].any(axis=1))
    assert ends.size > 0
    assert np.all(buffer.next_observations[ends, :, 2] == 0.0)


def test_seed_list_and_options_reach_the_sub_envs():
    venv = RisUavSB3VecEnv(RisUavVectorEnv(num_envs=3, T=T, autoreset_mode=AutoresetMode.SAME_STEP))
    sc = venv.venv.scenario
    mine = draw_channel(sc, np.random.default_rng(3))
    venv._seeds = [4, None, 9]
    venv.set_options([{}, {"channel": mine}, {}])
    venv.reset()
    env = RisUavEnv(T=T)
    env.reset(seed=4)
    assert venv.venv.channels[0] == env.channel
    assert venv.venv.channels[1] == mine
    env.reset(seed=9)
    assert venv.venv.channels[2] == env.channel
    assert venv.get_attr("scenario") == [sc] * 3
    assert venv.env_is_wrapped(object) == [False] * 3
    with pytest.raises(ValueError, match="all sub-envs"):
        venv.set_attr("phase_mode", "zero", indices=[0])


def test_adapter_needs_same_step_autoreset():
    with pytest.raises(ValueError, match="SAME_STEP"):
        RisUavSB3VecEnv(RisUavVectorEnv(num_envs=2, T=T))


@pytest.mark.parametrize("monitor", [False, True])
def test_a_refused_seed_or_option_is_dropped_and_the_flights_go_on(monitor):
    """A reset that raises leaves the flights as they were and drops what was queued for it,
    so the next reset works (every later reset raised while the refused seed stayed queued)."""
    venv = make_sb3_vec_env(num_envs=2, seed=5, monitor=monitor, T=T)
    for queue in (lambda: venv.seed(-3), lambda: venv.set_options({"channel": [None, {"h_tilde": 1.0}]})):
        venv.reset()
        venv.step(np.zeros((2, 2), dtype=np.float32))
        channels = venv.get_attr("channels")[0]
        positions = venv.get_attr("positions")[0].copy()
        queue()
        with pytest.raises(ValueError, match=r"seed of sub-env 0 = -3|exactly the keys"):
            venv.reset()
        assert venv.get_attr("channels")[0] == channels
        np.testing.assert_array_equal(venv.get_attr("positions")[0], positions)
        assert venv.reset().shape == (2, 6)  # nothing refused is left queued
    venv.seed(7)
    obs = venv.reset()
    env = RisUavEnv(T=T)
    np.testing.assert_allclose(obs[1], env.reset(seed=8)[0], rtol=1e-6)
    assert venv.get_attr("channels")[0][1] == env.channel
