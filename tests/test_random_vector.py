import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from ris_uav_env import RisUavRandomEnv
from ris_uav_env.vector import RisUavRandomVectorEnv

SHORT = {"T_range": (40, 47)}


def _actions(rng, K):
    return rng.uniform(-1, 1, size=(K, 2)).astype(np.float32)


@pytest.mark.parametrize("phase_mode", ["optimal", "random", "zero"])
@pytest.mark.parametrize("seed", [0, 11])
def test_matches_k_single_envs_across_autoresets(phase_mode, seed):
    K = 3
    vec = RisUavRandomVectorEnv(num_envs=K, phase_mode=phase_mode, **SHORT)
    singles = [RisUavRandomEnv(phase_mode=phase_mode, **SHORT) for _ in range(K)]
    obs, _ = vec.reset(seed=seed)
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    pending = [False] * K
    rng = np.random.default_rng(seed)
    episodes_done = 0
    for _ in range(150):
        actions = _actions(rng, K)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP: this step resets sub-env i
                expected_obs, _ = env.reset()
                assert reward[i] == 0.0 and not terminated[i]
                pending[i] = False
            else:
                expected_obs, r, term, trunc, single_info = env.step(actions[i])
                assert reward[i] == pytest.approx(r, rel=1e-12)
                assert terminated[i] == term and truncated[i] == trunc
                if term:
                    pending[i] = True
                    episodes_done += 1
                    np.testing.assert_allclose(info["trajectory"][i], single_info["trajectory"], rtol=0, atol=1e-9)
                    assert info["average_rate"][i] == pytest.approx(single_info["average_rate"], rel=1e-12)
            np.testing.assert_allclose(obs[i], expected_obs, rtol=1e-6, atol=1e-6)
    assert episodes_done >= 2 * K


def test_same_step_autoreset_gives_the_final_observation():
    vec = RisUavRandomVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, **SHORT)
    single = RisUavRandomEnv(**SHORT)
    vec.reset(seed=5)
    single.reset(seed=5)
    a = np.zeros((2, 2), dtype=np.float32)
    while True:
        obs, _, terminated, _, info = vec.step(a)
        s_obs, _, s_term, _, _ = single.step(a[0])
        if terminated[0]:
            assert s_term
            np.testing.assert_allclose(info["final_obs"][0], s_obs, rtol=1e-6, atol=1e-6)
            next_obs, _ = single.reset()
            np.testing.assert_allclose(obs[0], next_obs, rtol=1e-6, atol=1e-6)
            break


def test_make_vec_uses_the_native_vector_env_and_checks_inputs():
    vec = gym.make_vec("RisUavRandom-v0", num_envs=4)
    assert isinstance(vec, RisUavRandomVectorEnv)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((4, 2), dtype=np.float32))
    vec.reset(seed=0)
    assert vec.observation_space.contains(vec.reset(seed=0)[0])
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="num_envs"):
        RisUavRandomVectorEnv(num_envs=0)


def test_pinned_options_per_sub_env():
    vec = RisUavRandomVectorEnv(num_envs=2)
    vec.reset(seed=0, options=[{"scenario": {"T": 100}}, None])
    assert vec.flight(0)[0].T == 100 and vec.scenarios.N[0] == 100
    with pytest.raises(ValueError, match="z_R"):
        vec.reset(seed=0, options={"scenario": {"z_R": 100}})


def _steer(obs):
    """A deterministic closed-loop policy: head for the user, slowing as the time runs out."""
    return np.clip(np.stack([obs[:, 4], obs[:, 5]], axis=1) * 4.0 * obs[:, 2:3] * 20.0, -1.0, 1.0)


def test_fly_gives_the_trajectories_of_stepping_the_same_policy():
    K = 4
    kwargs = {"T_range": (40, 90)}
    flown = RisUavRandomVectorEnv(num_envs=K, **kwargs)
    stepped = RisUavRandomVectorEnv(num_envs=K, **kwargs)
    flown.reset(seed=5)
    trajectories = flown.fly(_steer)
    obs, _ = stepped.reset(seed=5)
    expected = [None] * K
    while any(q is None for q in expected):
        obs, _, terminated, _, info = stepped.step(_steer(obs))
        for i in np.flatnonzero(terminated):
            expected[i] = expected[i] if expected[i] is not None else info["trajectory"][i]
    assert len({len(q) for q in trajectories}) > 1
    for q, q_ref, sc in zip(trajectories, expected, flown.scenarios.N, strict=True):
        assert q.shape == (sc, 2)
        np.testing.assert_array_equal(q, q_ref)
    with pytest.raises(RuntimeError, match="fresh reset"):
        flown.fly(_steer)
    obs, _ = flown.reset(seed=5)
    flown.step(_steer(obs))
    with pytest.raises(RuntimeError, match="fresh reset"):
        flown.fly(_steer)
