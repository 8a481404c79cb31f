"""RisUavVectorEnv against the single RisUavEnv and Gymnasium's SyncVectorEnv of it."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_feasible
from gymnasium.vector import AutoresetMode

from ris_uav_env import Channel, RisUavEnv, Scenario, draw_channel
from ris_uav_env.channel import draw_channels, gains, gains_of
from ris_uav_env.vector import RisUavVectorEnv

T = 40  # the shortest paper flight: 40 slots, so episodes end quickly
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def _actions(rng, K):
    # Box corners included: |a| > 1 is scaled back to the unit disk by the dynamics.
    return rng.uniform(-1.0, 1.0, size=(K, 2)).astype(np.float32)


def _assert_obs(vec_obs, single_obs):
    np.testing.assert_allclose(vec_obs, single_obs, rtol=1e-6, atol=1e-7)


def _run_against_singles(seed, K, autoreset_mode, phase_mode="optimal", steps=2 * T + 5):
    """Step K single envs seeded seed..seed+K-1 and the vector env with the same actions."""
    venv = RisUavVectorEnv(num_envs=K, T=T, phase_mode=phase_mode, autoreset_mode=autoreset_mode)
    singles = [RisUavEnv(T=T, phase_mode=phase_mode) for _ in range(K)]
    obs, info = venv.reset(seed=seed)
    _assert_obs(obs, np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]))
    assert info["slot"].tolist() == [1] * K
    rng = np.random.default_rng(seed)
    pending_reset = False
    episodes = 0
    for _ in range(steps):
        actions = _actions(rng, K)
        obs, reward, terminated, truncated, info = venv.step(actions)
        if pending_reset:  # NEXT_STEP: this step only resets
            _assert_obs(obs, np.stack([env.reset()[0] for env in singles]))
            assert not reward.any() and not terminated.any() and not truncated.any()
            pending_reset = False
            continue
        results = [env.step(actions[i]) for i, env in enumerate(singles)]
        np.testing.assert_allclose(reward, [r[1] for r in results], rtol=1e-12)
        np.testing.assert_array_equal(terminated, [r[2] for r in results])
        np.testing.assert_array_equal(truncated, [r[3] for r in results])
        last_obs = np.stack([r[0] for r in results])
        step_info = info
        if terminated.all():
            episodes += 1
            if autoreset_mode == AutoresetMode.SAME_STEP:
                _assert_obs(np.stack(info["final_obs"]), last_obs)
                _assert_obs(obs, np.stack([env.reset()[0] for env in singles]))
                step_info = info["final_info"]
                assert info["slot"].tolist() == [1] * K
            else:
                _assert_obs(obs, last_obs)
                pending_reset = True
            for i, r in enumerate(results):
                np.testing.assert_allclose(step_info["trajectory"][i], r[4]["trajectory"], rtol=1e-12)
                assert step_info["average_rate"][i] == pytest.approx(r[4]["average_rate"], rel=1e-12)
        else:
            assert not terminated.any()
            _assert_obs(obs, last_obs)
        for key in ("rate", "snr", "d_UG", "d_UR"):
            np.testing.assert_allclose(step_info[key], [r[4][key] for r in results], rtol=1e-12)
            assert step_info[f"_{key}"].all()
        np.testing.assert_array_equal(step_info["slot"], [r[4]["slot"] for r in results])
        np.testing.assert_array_equal(step_info["projected"], [r[4]["projected"] for r in results])
    assert episodes == 2


@pytest.mark.parametrize("autoreset_mode", MODES)
@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_num_envs_1_matches_the_single_env_across_an_autoreset(seed, autoreset_mode):
    _run_against_singles(seed, 1, autoreset_mode)


@pytest.mark.parametrize("autoreset_mode", MODES)
@pytest.mark.parametrize("phase_mode", ["optimal", "random", "zero"])
def test_num_envs_k_matches_k_single_envs_seeded_s_to_s_plus_k_minus_1(phase_mode, autoreset_mode):
    _run_against_singles(7, 4, autoreset_mode, phase_mode)


@pytest.mark.parametrize("autoreset_mode", MODES)
def test_info_matches_sync_vector_env_of_the_single_env(autoreset_mode):
    K = 3
    native = gym.make_vec("RisUav-v0", num_envs=K, T=T, autoreset_mode=autoreset_mode)
    sync = gym.make_vec(
        "RisUav-v0", num_envs=K, T=T, vectorization_mode="sync", vector_kwargs={"autoreset_mode": autoreset_mode}
    )
    assert isinstance(native, RisUavVectorEnv)
    assert native.metadata["autoreset_mode"] == autoreset_mode
    native.reset(seed=3)
    sync.reset(seed=3)
    rng = np.random.default_rng(3)

    def compare(a, b):
        assert set(a) == set(b)
        for key, value in b.items():
            if isinstance(value, dict):
                compare(a[key], value)
            elif key == "final_obs":
                _assert_obs(np.stack(a[key]), np.stack(value))
            else:
                assert a[key].dtype == value.dtype, key
                np.testing.assert_allclose(a[key], value, rtol=1e-12)

    for _ in range(T + 2):
        actions = _actions(rng, K)
        got, want = native.step(actions), sync.step(actions)
        _assert_obs(got[0], want[0])
        compare(got[4], want[4])


def test_final_trajectories_are_feasible_and_start_at_q0():
    venv = RisUavVectorEnv(num_envs=5, T=T, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(T):
        *_, info = venv.step(rng.uniform(-1, 1, (5, 2)))
    assert info["_final_info"].all()
    for q in info["final_info"]["trajectory"]:
        assert_feasible(venv.scenario, q)


def test_make_vec_passes_scenario_fields_and_phase_mode():
    venv = gym.make_vec("RisUav-v0", num_envs=2, T=60, phase_mode="random")
    assert isinstance(venv, RisUavVectorEnv)
    assert venv.scenario.N == 60 and venv.phase_mode == "random"
    assert venv.observation_space.shape == (2, 6) and venv.action_space.shape == (2, 2)
    obs, _ = venv.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (2, 6)
    assert venv.single_observation_space.contains(obs[0])


def test_seed_list_seeds_each_sub_env_and_none_keeps_its_stream():
    venv = RisUavVectorEnv(num_envs=3, T=T)
    venv.reset(seed=[10, 20, 30])
    for i, s in enumerate([10, 20, 30]):
        env = RisUavEnv(T=T)
        env.reset(seed=s)
        assert venv.channels[i] == env.channel
    venv.reset(seed=[None, 5, None])
    env = RisUavEnv(T=T)
    env.reset(seed=10)
    env.reset()
    assert venv.channels[0] == env.channel
    env.reset(seed=5)
    assert venv.channels[1] == env.channel


def test_reset_options_install_channels_per_sub_env_or_for_all():
    sc = RisUavEnv(T=T).scenario
    mine = draw_channel(sc, np.random.default_rng(99))
    venv = RisUavVectorEnv(num_envs=3, T=T, phase_mode="random")
    venv.reset(seed=0, options={"channel": mine})
    assert all(ch == mine for ch in venv.channels)
    venv.reset(seed=0, options={"channel": [None, {"h_tilde": mine.h_tilde, "h_rg": mine.h_rg}, None]})
    env = RisUavEnv(T=T, phase_mode="random")
    env.reset(seed=0)
    assert venv.channels[0] == env.channel and venv.channels[1] == mine
    np.testing.assert_array_equal(venv.thetas[0], env.theta)
    # With its channel installed, sub-env 1 draws only its phases from seed 1, as the single env does.
    env.reset(seed=1, options={"channel": mine})
    np.testing.assert_array_equal(venv.thetas[1], env.theta)
    theta = np.linspace(0.0, 1.0, sc.M)
    venv.reset(seed=0, options={"theta": theta})
    assert all(np.array_equal(t, theta) for t in venv.thetas)
    thetas = np.stack([theta, 2 * theta, 3 * theta])
    venv.reset(seed=0, options={"theta": thetas})
    np.testing.assert_array_equal(venv.thetas, thetas)


@pytest.mark.parametrize(
    "options",
    [
        {"unknown": 1},
        {"channel": "nope"},
        {"channel": Channel(h_tilde=1.0, h_rg=np.ones(3))},
        {"channel": [None, None]},
        {"theta": np.zeros(4)},
    ],
)
def test_bad_reset_options_raise(options):
    venv = RisUavVectorEnv(num_envs=3, T=T, phase_mode="random")
    with pytest.raises(ValueError):
        venv.reset(seed=0, options=options)


def test_theta_outside_random_mode_raises():
    with pytest.raises(ValueError, match="theta"):
        RisUavVectorEnv(num_envs=2, T=T).reset(options={"theta": np.zeros(90)})


@pytest.mark.parametrize(
    "actions",
    [np.zeros((3, 2)), np.zeros(2), np.full((2, 2), np.nan), np.full((2, 2), 0.5j), [["a", "b"], ["c", "d"]]],
)
def test_bad_actions_raise_value_error(actions):
    venv = RisUavVectorEnv(num_envs=2, T=T)
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.step(actions)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError):
        RisUavVectorEnv(num_envs=2, T=T).step(np.zeros((2, 2)))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_envs": 0},
        {"num_envs": 2.5},
        {"phase_mode": "best"},
        {"autoreset_mode": AutoresetMode.DISABLED},
        {"autoreset_mode": "sometimes"},
        {"render_mode": "human"},
        {"T": 10},
        {"bogus": 1},
    ],
)
def test_bad_constructor_arguments_raise(kwargs):
    with pytest.raises(ValueError):
        RisUavVectorEnv(**{"num_envs": 2, **kwargs})


def test_bad_seed_raises():
    with pytest.raises(ValueError, match="seed"):
        RisUavVectorEnv(num_envs=2, T=T).reset(seed=[1, 2, 3])


def test_returned_arrays_are_not_internal_buffers():
    venv = RisUavVectorEnv(num_envs=2, T=T)
    obs, _ = venv.reset(seed=0)
    obs[:] = 0.0
    obs2, reward, *_ = venv.step(np.zeros((2, 2)))
    reward[:] = -1.0
    assert np.all(obs2[:, 0] != 0.0)
    assert venv.step(np.zeros((2, 2)))[1].min() > 0.0


def test_render_gives_one_top_view_per_sub_env():
    pytest.importorskip("matplotlib")
    venv = RisUavVectorEnv(num_envs=2, T=T, render_mode="rgb_array")
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2)))
    frames = venv.render()
    assert len(frames) == 2
    assert all(frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 for frame in frames)


def test_draw_channels_gives_each_stream_the_draw_of_draw_channel():
    sc = Scenario(M=17)
    h_tilde, h_rg = draw_channels(sc, [np.random.default_rng(s) for s in range(6)])
    A, B = gains_of(sc, h_tilde, h_rg)
    for s in range(6):
        channel = draw_channel(sc, np.random.default_rng(s))
        assert h_tilde[s] == channel.h_tilde
        np.testing.assert_array_equal(h_rg[s], channel.h_rg)
        assert (A[s], B[s]) == gains(sc, channel)
