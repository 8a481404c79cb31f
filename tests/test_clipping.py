"""Gymnasium's Box convention: an out-of-bound finite action acts as the action at the bound."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry

import ris_uav_env  # noqa: F401  (registers the ids)

IDS = sorted(env_id for env_id in registry if env_id.startswith("RisUav"))
KWARGS = {"RisUav-v0": {"T": 40}, "RisUavRandom-v0": {"T_range": (40, 45)}, "RisUavMultiUser-v0": {"T": 40}}


def _bounds(env_id, component, side, shape):
    """A point of the Box boundary (``action``) and the same point pushed 100 beyond it."""
    at = np.full(shape, 0.3, dtype=np.float32)
    at[..., component] = 1.0 if side > 0 else -1.0
    beyond = at.copy()
    beyond[..., component] += 100.0 * side
    return at, beyond


def test_every_registered_id_is_covered():
    assert {"RisUav-v0", "RisUavRandom-v0"} <= set(IDS)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(("component", "side"), [(0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_out_of_bound_action_equals_the_bound_in_the_single_env(env_id, component, side):
    # Component -1 is the last entry: the y-move, or a user's score in the multi-user env.
    shape = gym.make(env_id, **KWARGS.get(env_id, {})).action_space.shape
    at, beyond = _bounds(env_id, component, side, shape)
    runs = []
    for action in (at, beyond):
        env = gym.make(env_id, **KWARGS.get(env_id, {}))
        obs, _ = env.reset(seed=3)
        steps = []
        for _ in range(5):
            obs, reward, terminated, truncated, info = env.step(action)
            steps.append((obs, reward, terminated, truncated, info))
        runs.append(steps)
    for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(*runs, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, u1) == (r2, t2, u2)
        assert i1["clipped"] is False and i2["clipped"] is True
        assert {k: v for k, v in i1.items() if k != "clipped"} == {k: v for k, v in i2.items() if k != "clipped"}


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(("component", "side"), [(0, 1), (1, -1), (-1, 1)])
def test_out_of_bound_action_equals_the_bound_in_the_vector_env(env_id, component, side):
    K = 3
    shape = gym.make(env_id, **KWARGS.get(env_id, {})).action_space.shape
    at, beyond = _bounds(env_id, component, side, (K, *shape))
    beyond[0] = at[0]  # sub-env 0 in bounds: only the others are clipped
    runs = []
    for action in (at, beyond):
        envs = gym.make_vec(env_id, num_envs=K, **KWARGS.get(env_id, {}))
        envs.reset(seed=3)
        runs.append([envs.step(action) for _ in range(5)])
    for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(*runs, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(u1, u2)
        assert not i1["clipped"].any()
        np.testing.assert_array_equal(i2["clipped"], [False, True, True])
        for key in set(i1) - {"clipped"}:
            np.testing.assert_array_equal(i1[key], i2[key])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_still_raise(bad):
    env = gym.make("RisUav-v0", T=40)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([bad, 0.0]))
    envs = gym.make_vec("RisUav-v0", num_envs=2, T=40)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.array([[0.0, 0.0], [bad, 0.0]]))
