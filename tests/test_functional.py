"""The functional JAX env (``ris_uav_env.functional``) against the NumPy envs, setting by setting.

On the same channels (installed from the NumPy env's draw) and the same actions:

* slot by slot (each slot starts from the NumPy env's position, slot and running sums), the
  rewards are equal to 1e-12 relative with float64 (``jax.enable_x64``) and to 1e-5 in float32
  (JAX's default), the terminations equal and the observations close;
* flown on its own for a whole flight, float64 follows the NumPy env to 1e-6 (the lens corner
  of the projection near qF amplifies the last bits of the positions). In float32 the positions
  accumulate float32 rounding (about a millimetre over 740 slots, centimetres through that
  corner), which is why the float32 check is slot by slot.

jit is exercised on every setting and vmap on settings that hold every part (``vmap_cover``);
Gymnasium's functional adapters step it too.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

jax = pytest.importorskip("jax")
jnp = pytest.importorskip("jax.numpy")

from backends import forced, install  # noqa: E402

import ris_uav_env  # noqa: E402, F401
from ris_uav_env.functional import EnvState, RisUavFuncEnv, make  # noqa: E402
from ris_uav_env.mobility import draw_paths  # noqa: E402
from ris_uav_env.phases import (  # noqa: E402
    PhaseModel,
)

SETTINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "paper": ("RisUav-v0", {}),
    "paper-T60": ("RisUav-v0", {"T": 60.0}),
    "random": ("RisUavRandom-v0", {"T_range": (60.0, 100.0)}),
    "1-bit": ("RisUav-v0", {"T": 60.0, "phase_bits": 1}),
    "3-bit": ("RisUavRandom-v0", {"T_range": (60.0, 100.0), "phase_bits": 3}),
    "2-bit nearest": ("RisUav-v0", {"T": 60.0, "phase_bits": 2, "phase_rule": "nearest"}),
    "csi": ("RisUav-v0", {"T": 60.0, "csi_error": 0.3}),
    "csi per slot": ("RisUav-v0", {"T": 60.0, "csi_error": 0.3, "csi_refresh": "slot"}),
    "csi random": ("RisUavRandom-v0", {"T_range": (60.0, 100.0), "csi_error": 0.1, "csi_refresh": "slot"}),
    "multiuser": ("RisUavMultiUser-v0", {"T": 60.0}),
    "multiuser sum": ("RisUavMultiUser-v0", {"T": 60.0, "objective": "sum"}),
    "multiuser 1-bit": ("RisUavMultiUser-v0", {"T": 60.0, "phase_bits": 1}),
    "multiuser csi": ("RisUavMultiUser-v0", {"T": 60.0, "csi_error": 0.2}),
    "multiuser csi per slot": ("RisUavMultiUser-v0", {"T": 60.0, "csi_error": 0.2, "csi_refresh": "slot"}),
    "energy efficiency": ("RisUav-v0", {"T": 60.0, "objective": "energy_efficiency", "a_max": None}),
    "random phases": ("RisUav-v0", {"T": 60.0, "phase_mode": "random"}),
    "zero phases": ("RisUavRandom-v0", {"T_range": (60.0, 100.0), "phase_mode": "zero"}),
    "multiuser random phases": ("RisUavMultiUser-v0", {"T": 60.0, "phase_mode": "random"}),
    "moving user": ("RisUav-v0", {"T": 60.0, "user_speed": 3.0}),
    "moving user, fading": ("RisUav-v0", {"T": 60.0, "user_speed": 2.0, "fading_corr": 0.9}),
    "fading": ("RisUav-v0", {"T": 60.0, "fading_corr": 0.8, "objective": "energy_efficiency", "a_max": None}),
    "moving random": (
        "RisUavRandom-v0",
        {"T_range": (60.0, 100.0), "user_speed": 2.0, "user_motion": "random_waypoint", "fading_corr": 0.95},
    ),
    "multiuser moving": ("RisUavMultiUser-v0", {"T": 60.0, "user_speed": 2.0, "fading_corr": 0.9}),
    "multiuser moving sum": ("RisUavMultiUser-v0", {"T": 60.0, "user_speed": 4.0, "objective": "sum"}),
    "energy efficiency, a_max": ("RisUav-v0", {"T": 60.0, "objective": "energy_efficiency"}),
    "a_max random, moving": ("RisUavRandom-v0", {"T_range": (60.0, 100.0), "a_max": 3.0, "user_speed": 2.0}),
    "multiuser a_max": ("RisUavMultiUser-v0", {"T": 60.0, "a_max": 5.0}),
    "1-bit on csi": ("RisUav-v0", {"T": 60.0, "phase_bits": 1, "csi_error": 0.2}),
    "multiuser 2-bit on csi": ("RisUavMultiUser-v0", {"T": 60.0, "phase_bits": 2, "csi_error": 0.1}),
    "multiuser layouts": ("RisUavMultiUserRandom-v0", {"T": 60.0}),
    "multiuser layouts, csi per slot": (
        "RisUavMultiUserRandom-v0",
        {"T": 60.0, "U": 3, "csi_error": 0.1, "csi_refresh": "slot", "objective": "sum"},
    ),
}


_COMPILED: dict[tuple[str, bool], tuple[Any, Any, Any, Any]] = {}


def compiled(setting: str) -> tuple[Any, Any, Any, Any]:
    """The functional env of ``setting``, its params and its jitted reset and step, made once per
    setting and precision (compiling dominates these tests' time)."""
    key = (setting, bool(jax.config.jax_enable_x64))
    if key not in _COMPILED:
        env_id, kwargs = SETTINGS[setting]
        fenv, params = make(env_id, **kwargs)
        _COMPILED[key] = (fenv, params, jax.jit(fenv.reset), jax.jit(fenv.step))
    return _COMPILED[key]


def fly_both(setting: str, seed: int, force: bool) -> tuple[list[float], list[float], float]:
    """One flight of the NumPy env and of the functional env on its channels, with the same
    random actions (some out of the Box, to be clipped); returns both rewards and the largest
    observation difference. ``force``: every slot starts from the NumPy env's state."""
    env_id, kwargs = SETTINGS[setting]
    ne = gym.make(env_id, **kwargs)
    _, params, reset, step = compiled(setting)
    dtype = params.instance.gamma0.dtype
    obs_np, _ = ne.reset(seed=seed)
    obs, state = reset(jax.random.PRNGKey(seed), params, install(ne, seed))
    worst = float(np.max(np.abs(np.asarray(obs) - obs_np)))
    rng = np.random.default_rng(seed)
    ours, theirs = [], []
    terminated = False
    while not terminated:
        action = rng.uniform(-1.1, 1.1, ne.action_space.shape).astype(np.float32)
        if force:
            state = forced(state, ne.unwrapped, dtype)
        obs_np, reward_np, terminated, _, _ = ne.step(action)
        obs, state, reward, done, _ = step(jax.random.PRNGKey(0), state, jnp.asarray(action), params)
        assert bool(done) == terminated
        ours.append(float(reward))
        theirs.append(float(reward_np))
        worst = max(worst, float(np.max(np.abs(np.asarray(obs) - obs_np))))
    return ours, theirs, worst


def _paper_fast(settings: list[str]) -> list[Any]:
    """The paper's setting in the fast tier; every other one is jitted in the slow tier."""
    return [pytest.param(s, marks=[] if s == "paper" else [pytest.mark.slow]) for s in settings]


@pytest.fixture
def x64() -> Any:
    with jax.enable_x64(True):
        yield


@pytest.mark.parametrize("setting", _paper_fast(sorted(SETTINGS)))
def test_float64_slots_equal_numpy(setting: str, x64: Any) -> None:
    ours, theirs, worst = fly_both(setting, seed=3, force=True)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12 * max(map(abs, theirs)))
    assert worst <= 1e-6


@pytest.mark.parametrize("setting", ["paper", "random", "multiuser", "csi per slot"])
def test_float64_flight_follows_numpy(setting: str, x64: Any) -> None:
    """Flown on its own for a whole flight: equal until the projection's lens corner near qF
    (an intersection of two near-tangent circles, ill-conditioned) amplifies the last bits."""
    ours, theirs, worst = fly_both(setting, seed=3, force=False)
    np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-6 * max(map(abs, theirs)))
    assert worst <= 1e-5


BOUNDED = {name for name, (env_id, kwargs) in SETTINGS.items() if make(env_id, **kwargs)[0].base.a_max is not None}
"""The settings with an acceleration bound a_max: float64 only (``FunctionalRisUav.step``)."""


@pytest.mark.parametrize("setting", _paper_fast(sorted(set(SETTINGS) - BOUNDED)))
def test_float32_slots_equal_numpy(setting: str) -> None:
    ours, theirs, worst = fly_both(setting, seed=5, force=True)
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-5 * max(map(abs, theirs)))
    # The next position through the lens corner carries float32 rounding times its conditioning.
    assert worst <= 1e-3


def _features(setting: str) -> set[str]:
    """What a setting is made of, for ``vmap_cover``: its env id, each keyword's value where it
    names a part (a string, a bit count or None) and the presence of each other numeric one."""
    env_id, kwargs = SETTINGS[setting]
    # The defaults that pick a part where their keyword is not given: CSI estimated once a flight, and the
    # optimal b-bit rule.
    if "csi_error" in kwargs:
        kwargs = {"csi_refresh": "flight", **kwargs}
    if "phase_bits" in kwargs:
        kwargs = {"phase_rule": "optimal", **kwargs}
    named = {k for k, v in kwargs.items() if isinstance(v, str) or v is None or k == "phase_bits"}
    return {env_id, *(f"{k}={kwargs[k]!r}" for k in named), *(set(kwargs) - named)}


def vmap_cover() -> list[str]:
    """Settings that hold every feature of every setting (``_features``) at least once, picked
    greedily (the most features not yet held first; ties by name). The vmapped programs are
    jitted for these only: vmap's batching acts on each part, so a part batched right in one
    setting is batched right in the others, and the jit of every setting is the slot tests'."""
    todo = set().union(*map(_features, SETTINGS))
    cover: list[str] = []
    while todo:
        best = min(SETTINGS, key=lambda s: (-len(_features(s) & todo), s))
        cover.append(best)
        todo -= _features(best)
    return sorted(cover)


def test_the_vmap_cover_holds_every_feature_in_fewer_settings() -> None:
    held = set().union(*map(_features, vmap_cover()))
    assert held == set().union(*map(_features, SETTINGS))
    assert {"RisUavMultiUserRandom-v0", "phase_bits=1", "csi_refresh='flight'", "objective='energy_efficiency'"} <= held
    assert len(vmap_cover()) < len(SETTINGS)


@pytest.mark.slow
@pytest.mark.parametrize("setting", vmap_cover())
def test_vmap_of_jit_matches_one_by_one(setting: str, request: Any) -> None:
    """A batch under jit(vmap(...)) is each flight on its own, with per-flight keys
    (the settings of ``vmap_cover``)."""
    if setting in BOUNDED:
        request.getfixturevalue("x64")
    fenv, params, reset_one, step_one = compiled(setting)
    K = 3
    keys = jax.random.split(jax.random.PRNGKey(0), K)
    reset = jax.jit(jax.vmap(fenv.reset, in_axes=(0, None)))
    step = jax.jit(jax.vmap(fenv.step, in_axes=(0, 0, 0, None)))
    obs, state = reset(keys, params)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (K, *fenv.action_space.shape), minval=-1.0, maxval=1.0)
    _, _, reward, _, _ = step(keys, state, actions, params)
    assert obs.shape == (K, *fenv.observation_space.shape) and reward.shape == (K,)
    for i in range(K):
        o, s = reset_one(keys[i], params)
        np.testing.assert_allclose(np.asarray(o), np.asarray(obs[i]), rtol=1e-6, atol=1e-6)
        _, _, r, _, _ = step_one(keys[i], s, actions[i], params)
        np.testing.assert_allclose(float(r), float(reward[i]), rtol=1e-5)
    assert bool(jnp.all(jnp.isfinite(reward)))


@pytest.mark.slow
def test_vmap_over_params() -> None:
    """Params are data: a batch of link budgets in one call, each as its own make() would give."""
    fenv, params = make("RisUav-v0", T=100.0)
    P = jnp.asarray([1.0, 10.0])  # gamma0 scaled by 1 and 10
    batch = params._replace(instance=params.instance._replace(gamma0=params.instance.gamma0 * P))
    in_axes = params._replace(
        instance=jax.tree_util.tree_map(lambda _: None, params.instance)._replace(gamma0=0), ranges=None, users=None
    )
    reset = jax.jit(jax.vmap(fenv.reset, in_axes=(None, in_axes)))
    _, state = reset(jax.random.PRNGKey(0), batch)
    step = jax.jit(jax.vmap(fenv.step, in_axes=(None, 0, None, in_axes)))
    _, _, reward, _, _ = step(jax.random.PRNGKey(0), state, jnp.zeros(2), batch)
    _, state_1 = jax.jit(fenv.reset)(jax.random.PRNGKey(0), params)
    _, _, reward_1, _, _ = jax.jit(fenv.step)(jax.random.PRNGKey(0), state_1, jnp.zeros(2), params)
    np.testing.assert_allclose(float(reward[0]), float(reward_1), rtol=1e-6)
    assert float(reward[1]) > float(reward[0])


@pytest.mark.slow
def test_scan_over_a_flight_gives_its_average_rate() -> None:
    """``lax.scan`` over the N slots: the return over N is the ``average_rate`` of the summary."""
    fenv, params = make("RisUav-v0", T=100.0)
    _, state = jax.jit(fenv.reset)(jax.random.PRNGKey(2), params)

    def body(state: EnvState, key: Any) -> tuple[EnvState, Any]:
        _, state, reward, done, _ = fenv.step(key, state, jnp.asarray([1.0, 0.0]), params)
        return state, (reward, done)

    state, (rewards, done) = jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(jax.random.PRNGKey(3), 100)))(
        state
    )
    assert bool(done[-1]) and not bool(jnp.any(done[:-1]))
    average = jax.jit(fenv.summary)(state, params)["average_rate"]
    np.testing.assert_allclose(float(rewards.sum()) / 100, float(average), rtol=1e-5)


@pytest.mark.slow
def test_an_acceleration_bound_needs_float64() -> None:
    fenv, params = make("RisUav-v0", T=60.0, a_max=5.0)
    _, state = fenv.reset(jax.random.PRNGKey(0), params)
    with pytest.raises(ValueError, match="needs float64"):
        fenv.step(jax.random.PRNGKey(0), state, jnp.zeros(2), params)


def test_make_refuses_what_it_does_not_offer() -> None:
    with pytest.raises(ValueError, match="moving users are modelled with the optimal phases"):
        make("RisUav-v0", user_speed=1.0, phase_bits=1)
    with pytest.raises(ValueError, match="does not render"):
        make("RisUav-v0", render_mode="rgb_array")

    class Halved(PhaseModel):
        name = "halved"

        def phases(self, scenario: Any, channel: Any, x: Any, y: Any, state: Any) -> Any:
            return np.full((*np.shape(x), scenario.M), np.pi)

    with pytest.raises(ValueError, match=r"phase model 'halved' \(Halved\) runs on numpy only, not on jax"):
        make("RisUav-v0", phase_mode=Halved())
    with pytest.raises(ValueError, match="registered"):
        make("NoSuchEnv-v0")
    with pytest.raises(ValueError, match="ris_uav_env"):
        make("CartPole-v1")


@pytest.mark.slow
def test_gymnasium_adapters_step_it() -> None:
    """Gymnasium's FunctionalJaxEnv and FunctionalJaxVectorEnv over ``RisUavFuncEnv``: a flight of
    N = 50 slots through the Gymnasium API, and the vector env's reset the step after."""
    from gymnasium.envs.functional_jax_env import FunctionalJaxEnv, FunctionalJaxVectorEnv

    func_env = RisUavFuncEnv("RisUav-v0", T=50.0)
    func_env.transform(jax.jit)
    env = FunctionalJaxEnv(func_env)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(np.asarray(obs))
    rewards = []
    for _ in range(50):
        obs, reward, terminated, truncated, _ = env.step(np.array([1.0, 0.0], dtype=np.float32))
        rewards.append(reward)
        assert not truncated
    assert terminated and isinstance(rewards[0], float) and all(r > 0 for r in rewards)
    venv = FunctionalJaxVectorEnv(RisUavFuncEnv("RisUav-v0", T=50.0), num_envs=3)
    venv.func_env.transform(jax.jit)  # jit(vmap(...))
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 6)
    for _ in range(50):
        obs, reward, terminated, _, _ = venv.step(jnp.tile(jnp.asarray([1.0, 0.0]), (3, 1)))
    assert bool(jnp.all(terminated))
    obs, reward, terminated, _, _ = venv.step(jnp.zeros((3, 2)))
    assert not bool(jnp.any(terminated)) and np.all(np.asarray(venv.state.n) == 1)


@pytest.mark.slow
def test_bench_functional_measures_every_method_and_reports_them() -> None:
    """``ris-uav bench``'s functional part, at 4 envs and N = 60 (no timing is asserted)."""
    from agents.bench import _functional_markdown
    from ris_uav_env.bench import bench_functional

    report = bench_functional({"functional_sizes": [4], "repeats": 1}, {"paper": {"T": 60.0}})
    (row,) = report["rows"]
    assert set(row["results"]) == {"numpy", "CartPoleVectorEnv", "jit(vmap(step))", "lax.scan"}
    assert all(r["steps_per_s"] > 0 and r["env_steps"] == 4 * 61 for r in row["results"].values())
    markdown = "\n".join(_functional_markdown(report))
    assert "| paper | 60 s | 4 |" in markdown and "lax.scan" in markdown


@pytest.mark.slow
@pytest.mark.parametrize("user_motion", ["gauss_markov", "random_waypoint"])
def test_drawn_user_paths_follow_the_motion_model(user_motion: str) -> None:
    """Paths drawn under jit (``mobility``'s slots under ``lax.scan``): inside the region, no faster
    than the model allows, at the mean speed of NumPy's ``draw_paths`` (the same law, other numbers)."""
    from ris_uav_env.mobility import UserMotion

    speed, K, N = 2.0, 64, 200
    fenv, params = make("RisUavMultiUser-v0", T=float(N), user_speed=speed, user_motion=user_motion)
    _, state = jax.jit(jax.vmap(fenv.reset, in_axes=(0, None)))(jax.random.split(jax.random.PRNGKey(4), K), params)
    path = np.asarray(state.users.path)  # (K, N, U, 2)
    motion = UserMotion(user_speed=speed, user_motion=user_motion)
    assert path.shape == (K, N, fenv.U, 2) and motion.inside(path)
    np.testing.assert_allclose(path[:, 0], np.broadcast_to(np.asarray(params.users), path[:, 0].shape))
    step = np.hypot(*np.moveaxis(np.diff(path, axis=1), -1, 0))  # m per 1 s slot
    assert step.max() <= motion.speed_bound * (1 + 1e-5)
    rng = np.random.default_rng(0)
    reference = np.stack([draw_paths(motion, np.asarray(fenv.users), N, 1.0, rng) for _ in range(K)])
    expected = np.hypot(*np.moveaxis(np.diff(reference, axis=1), -1, 0)).mean()
    assert abs(step.mean() - expected) < 0.1 * expected
    assert np.all(np.isfinite(np.asarray(state.users.A)))
