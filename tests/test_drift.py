"""The four drifts between the backends that issue 31 found, each now a test.

1. The functional backend decoded actions itself (``argmax(a[2:])``): the tutorial's polar action
   [1, -1] (speed 0) moved its UAV by (17.7, -17.7) m while the NumPy env stayed put.
2. It rewrote the samplers: the tutorial's ``RingUser`` made its reset fail with an
   ``AttributeError``. A part the backend cannot run is now refused at ``make`` in one line.
3. ``RisUavVectorEnv.fly`` ignored ``a_max``: its paths were up to 130 m from ``step``'s.
4. In float32 the functional rewards were 1.7e-4 (paper), 8.4e-3 (1-bit) from the NumPy env's
   (``tests/test_conformance.py`` holds float32 to float64).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from tutorials import load_tutorial_settings

import ris_uav_env  # noqa: F401


@pytest.mark.parametrize(
    ("env_id", "kwargs"), [("RisUav-v0", {"T": 60.0, "a_max": 5.0}), ("RisUavRandom-v0", {"a_max": 3.0})]
)
def test_fly_moves_as_step_does_under_an_acceleration_bound(env_id: str, kwargs: dict) -> None:
    K = 4
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (800, K, 2)).astype(np.float32)
    counter = iter(range(800))

    def act(obs: np.ndarray) -> np.ndarray:
        return actions[next(counter)]

    flown = gym.make_vec(env_id, num_envs=K, **kwargs)
    flown.reset(seed=11)
    paths = flown.fly(act)
    stepped = gym.make_vec(env_id, num_envs=K, **kwargs, autoreset_mode="SameStep")
    stepped.reset(seed=11)
    done = np.zeros(K, dtype=bool)
    trajectories: list = [None] * K
    for j in range(800):
        _, _, terminated, _, info = stepped.step(actions[j])
        for i in np.flatnonzero(terminated & ~done):
            final = info["final_info"] if "final_info" in info else info
            trajectories[i] = final["trajectory"][i]
        done |= terminated
        if done.all():
            break
    assert done.all()
    for i in range(K):
        np.testing.assert_allclose(paths[i], trajectories[i], rtol=1e-12, atol=1e-9)


jax = pytest.importorskip("jax")


def test_the_functional_backend_decodes_actions_through_the_action_model() -> None:
    """The polar action [1, -1] is speed 0: the UAV stays put on every backend."""
    load_tutorial_settings()
    from ris_uav_env.functional import make

    env = gym.make("ToyPolar-v0", T=60.0)
    env.reset(seed=0)
    fenv, params = make("ToyPolar-v0", T=60.0)
    _, state = fenv.reset(jax.random.PRNGKey(0), params)
    _, moved, *_ = fenv.step(None, state, jax.numpy.asarray([1.0, -1.0]), params)
    env.step(np.array([1.0, -1.0], dtype=np.float32))
    np.testing.assert_allclose(env.unwrapped.trajectory[1], env.unwrapped.trajectory[0], atol=1e-12)
    np.testing.assert_allclose([float(moved.x), float(moved.y)], [float(state.x), float(state.y)], atol=1e-9)


def test_a_sampler_the_functional_backend_cannot_trace_is_refused_at_make() -> None:
    """The tutorial's ``RingUser`` draws with NumPy's generator: refused in one line naming it."""
    load_tutorial_settings()
    from ris_uav_env.functional import make

    with pytest.raises(ValueError, match=r"^variant 'ring': the instance sampler 'RingUser' .* not on jax") as info:
        make("Ring-v0", radius=60.0, T=100.0)
    assert "\n" not in str(info.value)
