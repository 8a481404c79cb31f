"""The conformance suite of several UAVs (``RisUavMultiUav-v0``): the single-agent env, the native
vector env and the functional backend (JAX) flown on the same seeds and the same random actions, for
K = 2 and K = 3.

All three fly ``multi_uav.fly_slot`` (the single env at batch 1, the vector env over its flights,
the functional backend traced under JAX), so what this holds equal is the shells around it: the
seeding and draws, the action's clipping and decoding, the state they carry and the info they
report. The flights include out-of-box actions (clipped) and flights that meet (head-on lanes,
flights drawn to the centre), so that every path of the separation projection (commanded,
repaired, partial, fallback) is flown; ``test_the_flights_take_every_separation_path`` checks
they do.

* single vs vector (NumPy): rewards, observations and every info field of every step (served
  users, RIS link, rates, positions, projection, separation status, min separation, clipping) and
  of the last (trajectory, schedule, RIS links, user rates, objective).
* single vs functional (float64): the functional env flown on its own on the single env's draws
  (``options={"channel": ...}``), every slot: the same fields and q[n+1], then its summary.
* functional float32 against float64 (``FLOAT32`` says why the tolerances are what they are).

Floats from different code paths are compared with a relative tolerance (1e-9), never ``==``;
observations are float32, so to two units in their last place.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from ris_uav_env.multi_uav import ENV_ID, SEPARATION_MARGIN, SEPARATION_STATUSES

RTOL = 1e-9
"""Across code paths (single, vector, functional in float64): relative."""
OBS_RTOL = 2.0**-22
"""Observations are float32: two units in the last place."""

HEAD_ON = [(-200.0, 0.0), (200.0, 0.0)]
PILE_UP = [(-100.0, 0.0), (0.0, 0.0), (300.0, 0.0)]
CASES: dict[str, dict[str, Any]] = {
    # Out and back (qF = q0) along one line: the UAVs are drawn at each other.
    "K=2 head-on": {"K": 2, "T": 60.0, "q0s": HEAD_ON, "qFs": HEAD_ON},
    "K=2 head-on nearly straight": {"K": 2, "T": 60.0, "q0s": HEAD_ON, "qFs": HEAD_ON},
    "K=3 pile-up": {"K": 3, "T": 60.0, "q0s": PILE_UP, "qFs": PILE_UP},
    # The default lanes, the UAVs drawn to the centre on their way.
    "K=2 lanes": {"K": 2, "T": 60.0},
    "K=3 lanes": {"K": 3, "T": 60.0, "d_min": 30.0},
    "K=3 lanes sum": {"K": 3, "T": 60.0, "objective": "sum"},
    "K=3 one band": {"K": 3, "T": 60.0, "interference": True},
    "K=1": {"K": 1, "T": 60.0},
    # The default lanes flown towards qF, the paper's flight for each UAV: they never meet.
    "K=3 lanes to qF": {"K": 3, "T": 60.0, "d_min": 30.0},
}
SPREAD = {"K=2 head-on nearly straight": 0.01, "K=3 lanes to qF": 0.1}
"""How far the moves stray from the centre's direction (0.3 where not listed). Nearly straight at
each other, the repair often cannot part two UAVs and the fallback dashes them; exactly straight,
the UAVs' own moves would coincide, and whether they coincide to the last bit (the repair pushes
along q[n]'s line) or differ by 1e-15 m (it pushes along that) is a tie across backends."""
TO_QF = ("K=3 lanes to qF",)
"""The cases whose moves head for each UAV's qF rather than the centre."""
FUNCTIONAL = ["K=2 head-on nearly straight", "K=3 lanes"]
"""The fast tier's functional settings (compiling a step takes a few seconds); the slow tier flies the rest."""

STEP_FIELDS = ("served", "ris_link", "rate", "positions", "min_separation")
FLAG_FIELDS = ("projected", "clipped")
LAST_FIELDS = ("trajectory", "schedule", "ris_links", "user_rates", "objective")


def close(a: Any, b: Any, what: str, rtol: float = RTOL) -> None:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    scale = max(float(np.max(np.abs(b), initial=0.0)), 1e-300)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * scale, err_msg=what)


def actions(case: str, seed: int, batch: int = 1) -> np.ndarray:
    """N slots of random actions (N, batch, K (3 + U)) float32, some entries out of the Box: the
    scores and bids uniform in [-1.2, 1.2], the moves towards the origin (the lanes' centre is
    (0, 20) m; ``TO_QF``: towards each UAV's qF) give or take ``SPREAD``, so that the UAVs meet."""
    env = gym.make(ENV_ID, **CASES[case]).unwrapped
    fleet = env.fleet
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.2, 1.2, (fleet.scenario.N, batch, fleet.K, 3 + fleet.U))
    goal = fleet.qFs if case in TO_QF else 0.0
    inward = (goal - fleet.q0s) / np.maximum(np.linalg.norm(goal - fleet.q0s, axis=1, keepdims=True), 1.0)
    spread = SPREAD.get(case, 0.3)
    a[..., :2] = inward + rng.uniform(-spread, spread, a[..., :2].shape)
    return a.reshape(fleet.scenario.N, batch, -1).astype(np.float32)


def same_info(single: dict[str, Any], other: dict[str, Any], fields: tuple[str, ...], what: str) -> None:
    for key in fields:
        assert key in other, f"{what}: {key} missing"
        close(other[key], single[key], f"{what}: {key}")


@pytest.mark.parametrize("case", CASES)
def test_single_and_vector_fly_alike(case: str) -> None:
    kwargs, B, seed = CASES[case], 2, 3
    envs = gym.make_vec(ENV_ID, num_envs=B, **kwargs)
    singles = [gym.make(ENV_ID, **kwargs) for _ in range(B)]
    obs_v, info_v = envs.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=seed + i)
        close(obs_v[i], obs, f"{case}: reset obs {i}", OBS_RTOL)
    for a in actions(case, seed, B):
        obs_v, reward_v, terminated_v, truncated_v, info_v = envs.step(a)
        assert not truncated_v.any()
        for i, env in enumerate(singles):
            obs, reward, terminated, _, info = env.step(a[i])
            where = f"{case}: env {i} slot {info['slot']}"
            close(reward_v[i], reward, f"{where}: reward")
            close(obs_v[i], obs, f"{where}: obs", OBS_RTOL)
            assert bool(terminated_v[i]) == terminated and info_v["slot"][i] == info["slot"], where
            mine = {key: value[i] for key, value in info_v.items() if not key.startswith("_")}
            same_info(info, mine, STEP_FIELDS, where)
            assert mine["separation"] == info["separation"], where
            for key in FLAG_FIELDS:
                np.testing.assert_array_equal(mine[key], info[key], err_msg=f"{where}: {key}")
            if terminated:
                same_info(info, mine, LAST_FIELDS, where)
    assert terminated_v.all()
    # NEXT_STEP: the step after the last starts new flights from the same generators, as the
    # single envs' next reset does.
    obs_v, reward_v, terminated_v, _, _ = envs.step(actions(case, seed, B)[0])
    assert not terminated_v.any() and not reward_v.any()
    for i, env in enumerate(singles):
        close(obs_v[i], env.reset()[0], f"{case}: autoreset obs {i}", OBS_RTOL)


def test_the_flights_take_every_separation_path() -> None:
    """The cases' flights (the single envs', which the other backends are held to) fly every
    status of ``multi_uav.separate``."""
    seen = set()
    for case, kwargs in CASES.items():
        env = gym.make(ENV_ID, **kwargs)
        env.reset(seed=3)
        for a in actions(case, 3)[:, 0]:
            seen.add(env.step(a)[4]["separation"])
    assert seen == set(SEPARATION_STATUSES), seen


def test_the_vector_env_autoresets_in_the_same_step_when_asked() -> None:
    kwargs = CASES["K=2 lanes"]
    envs = gym.make_vec(ENV_ID, num_envs=2, autoreset_mode="SameStep", **kwargs)
    single = gym.make(ENV_ID, **kwargs)
    envs.reset(seed=0)
    single.reset(seed=0)
    for a in actions("K=2 lanes", 0, 2):
        obs_v, _, terminated_v, _, info_v = envs.step(a)
        obs, _, terminated, _, info = single.step(a[0])
    assert terminated and terminated_v.all() and info_v["_final_obs"].all()
    close(info_v["final_obs"][0], obs, "final obs", OBS_RTOL)
    close(info_v["final_info"]["objective"][0], info["objective"], "final objective")
    close(obs_v[0], single.reset()[0], "the new flight's obs (the generator goes on)", OBS_RTOL)


def test_the_vector_env_refuses_bad_arguments_in_one_line() -> None:
    from ris_uav_env.multi_uav_vector import RisUavMultiUavVectorEnv

    for kwargs, match in (
        ({"num_envs": 0}, "num_envs = 0"),
        ({"num_envs": 2, "K": 5}, "K = 5"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode"),
        ({"num_envs": 2, "autoreset_mode": "Disabled"}, "autoreset_mode"),
    ):
        with pytest.raises(ValueError, match=match) as caught:
            RisUavMultiUavVectorEnv(**kwargs)
        assert "\n" not in str(caught.value)
    envs = gym.make_vec(ENV_ID, num_envs=2, T=60.0)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(envs.action_space.sample())
    with pytest.raises(ValueError, match="reset options"):
        envs.reset(seed=0, options={"channel": 1})
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[0, 1, 2])


# ------------------------------------------------------------------ functional
jax = pytest.importorskip("jax")
jnp = pytest.importorskip("jax.numpy")
from ris_uav_env.functional import make  # noqa: E402

_JITTED: dict[str, Any] = {}


def functional(case: str) -> Any:
    key = f"{sorted(CASES[case].items())} {jax.config.jax_enable_x64}"  # one compile per fleet and dtype
    if key not in _JITTED:
        fenv, params = make(ENV_ID, **CASES[case])
        _JITTED[key] = (fenv, params, jax.jit(fenv.reset), jax.jit(fenv.step))
    return _JITTED[key]


def draws(env: gym.Env) -> dict[str, Any]:
    """The functional reset options of the single env's flight: its links' draws."""
    flight = env.unwrapped.flight
    return {"channel": {"h_tilde": flight.h_tilde, "h_rg": flight.h_rg}}


def fly_single_and_functional(case: str, seed: int) -> None:
    env = gym.make(ENV_ID, **CASES[case])
    fenv, params, reset, step = functional(case)
    obs_np, _ = env.reset(seed=seed)
    obs, state = reset(jax.random.PRNGKey(seed), params, draws(env))
    close(obs, obs_np, f"{case}: reset obs", OBS_RTOL)
    for a in actions(case, seed)[:, 0]:
        obs_np, reward_np, terminated, _, info_np = env.step(a)
        obs, state, reward, done, info = step(None, state, jnp.asarray(a), params)
        where = f"{case}: slot {info_np['slot']}"
        close(reward, reward_np, f"{where}: reward")
        close(obs, obs_np, f"{where}: obs", OBS_RTOL)
        assert bool(done) == terminated and int(info["slot"]) == info_np["slot"], where
        same_info(info_np, info, STEP_FIELDS, where)
        assert SEPARATION_STATUSES[int(info["separation"])] == info_np["separation"], where
        for key in FLAG_FIELDS:
            np.testing.assert_array_equal(np.asarray(info[key]), info_np[key], err_msg=f"{where}: {key}")
        close(state.q, env.unwrapped.flight.q, f"{where}: q[n+1]")
    summary = fenv.summary(state, params)
    close(summary["user_rates"], info_np["user_rates"], f"{case}: user rates")
    close(summary["objective"], info_np["objective"], f"{case}: objective")


@pytest.mark.parametrize("case", FUNCTIONAL)
def test_single_and_functional_fly_alike(case: str) -> None:
    with jax.enable_x64(True):
        fly_single_and_functional(case, seed=5)


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in CASES if c not in FUNCTIONAL])
def test_single_and_functional_fly_alike_on_the_other_cases(case: str) -> None:
    with jax.enable_x64(True):
        fly_single_and_functional(case, seed=5)


@pytest.mark.slow
def test_the_functional_backend_vmaps_and_autoresets() -> None:
    """A batch of flights under ``jax.vmap`` flies as each flight alone; ``step_autoreset`` starts
    a new flight after the last slot and keeps the terminal observation."""
    case = "K=2 lanes"
    with jax.enable_x64(True):
        fenv, params, reset, step = functional(case)
        keys = jax.random.split(jax.random.PRNGKey(0), 3)
        _, states = jax.jit(jax.vmap(fenv.reset, in_axes=(0, None)))(keys, params)
        batch_step = jax.jit(jax.vmap(fenv.step, in_axes=(None, 0, 0, None)))
        auto = jax.jit(fenv.step_autoreset)
        a = jnp.asarray(actions(case, 0, 3))
        for n in range(a.shape[0]):
            _, alone, reward, _, _ = step(None, jax.tree_util.tree_map(lambda x: x[1], states), a[n, 1], params)
            _, states, rewards, done, _ = batch_step(None, states, a[n], params)
            close(rewards[1], reward, f"slot {n + 1}: reward")
            close(states.q[1], alone.q, f"slot {n + 1}: q[n+1]")
        assert bool(done.all())
        _, last = reset(keys[0], params)
        for n in range(a.shape[0]):
            obs, last, _, done, info = auto(keys[n % 3], last, a[n, 0], params)
        assert bool(done) and int(last.n) == 1 and info["final_obs"].shape == obs.shape


def rewards_flown(case: str, seed: int, x64: bool) -> np.ndarray:
    """The functional env's rewards flown on its own on the single env's draw of ``seed``."""
    env = gym.make(ENV_ID, **CASES[case])
    env.reset(seed=seed)
    with jax.enable_x64(x64):
        _, params, reset, step = functional(case)
        _, state = reset(jax.random.PRNGKey(seed), params, draws(env))
        rewards = []
        for a in actions(case, seed)[:, 0]:
            _, state, reward, _, _ = step(None, state, jnp.asarray(a), params)
            rewards.append(float(reward))
    return np.array(rewards)


FLOAT32 = [("K=3 lanes to qF", 1e-5)]
"""Within issue 31's 1e-5 of the largest reward, on flights the separation never turns (the
paper's flight for each UAV). Where it does, float32 and float64 are not comparable slot by slot:
the margin of d_min (``SEPARATION_MARGIN``, 1e-9) is below float32's resolution, and a repaired
pair sits at d_min (1 + 2e-9), so whether a move is safe is a tie in float32
(``test_float32_and_float64_part_only_at_a_tie_of_the_separation``); one tie turned the other way
moved the flights of "K=3 lanes" 4 m apart in slot 5 (seed 11)."""


def check_float32(case: str, rtol: float) -> None:
    for seed in (11, 12):
        single = rewards_flown(case, seed, x64=False)
        double = rewards_flown(case, seed, x64=True)
        np.testing.assert_allclose(single, double, rtol=rtol, atol=rtol * np.abs(double).max())


@pytest.mark.parametrize(("case", "rtol"), FLOAT32, ids=str)
def test_float32_flies_as_float64(case: str, rtol: float) -> None:
    check_float32(case, rtol)


def statuses_flown(case: str, seed: int, x64: bool) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The functional env's separation statuses, positions q[n] (N, K, 2) m and min separations at
    q[n] (N,) m, flown on its own on the single env's draw of ``seed``."""
    env = gym.make(ENV_ID, **CASES[case])
    env.reset(seed=seed)
    with jax.enable_x64(x64):
        _, params, reset, step = functional(case)
        _, state = reset(jax.random.PRNGKey(seed), params, draws(env))
        statuses, positions, gaps = [], [], []
        for a in actions(case, seed)[:, 0]:
            _, state, _, _, info = step(None, state, jnp.asarray(a), params)
            statuses.append(int(info["separation"]))
            positions.append(np.asarray(info["positions"], dtype=np.float64))
            gaps.append(float(info["min_separation"]))
    return statuses, np.array(positions), np.array(gaps)


def test_float32_and_float64_part_only_at_a_tie_of_the_separation() -> None:
    """Where the separation acts, float32 and float64 fly alike until a slot whose q[n] has a pair
    at d_min within float32's resolution (a pair the repair left at d_min (1 + 2e-9)): there the
    safety test is a tie in float32, and the two take different choices of ``separate``."""
    d_min = CASES["K=3 lanes"]["d_min"]
    assert np.float32(d_min) * np.float32(1.0 + SEPARATION_MARGIN) == np.float32(d_min)  # the margin is lost
    single, q32, _ = statuses_flown("K=3 lanes", 11, x64=False)
    double, q64, gaps = statuses_flown("K=3 lanes", 11, x64=True)
    parted = next(n for n in range(len(double)) if single[n] != double[n])
    assert abs(gaps[parted] / d_min - 1.0) < 2.0**-23, gaps[parted]
    close(q32[: parted + 1], q64[: parted + 1], "the positions up to the tie", rtol=1e-6)


def test_a_bad_action_is_refused_alike_on_every_backend() -> None:
    """The NumPy envs and the functional backend's checked entry refuse a NaN, an infinity or a
    wrong shape with a ValueError naming the action; the jitted step's NaN guard moves as the zero
    action and says so."""
    case = FUNCTIONAL[0]
    kwargs = CASES[case]
    env = gym.make(ENV_ID, **kwargs)
    env.reset(seed=0)
    envs = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    envs.reset(seed=0)
    size = env.action_space.shape[0]
    with jax.enable_x64(True):
        fenv, params, reset, step = functional(case)
        _, state = reset(jax.random.PRNGKey(0), params, draws(env))  # compiled as in the tests above
    for bad in (np.full(size, np.nan), np.full(size, np.inf), np.zeros(size + 1)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
        with pytest.raises(ValueError, match="action"):
            envs.step(np.stack([bad, bad]))
        with pytest.raises(ValueError, match="action"):
            fenv.checked_step(None, state, bad, params)
    assert env.unwrapped.flight.n == 1 and envs.n == 1
    with jax.enable_x64(True):
        _, moved, reward, _, info = step(None, state, jnp.full(size, jnp.nan, dtype=jnp.float32), params)
        _, zero, _, _, _ = step(None, state, jnp.zeros(size, dtype=jnp.float32), params)
    assert bool(info["non_finite_action"]) and np.isfinite(float(reward))
    close(moved.q, zero.q, "the NaN guard's move")
    with pytest.raises(ValueError, match="unknown reset option"):
        fenv.reset(None, params, {"theta": 0})
    with pytest.raises(ValueError, match=r'options\["channel"\]\["h_tilde"\] must have shape \(2, 4\)'):
        fenv.reset(None, params, {"channel": {"h_tilde": np.zeros(3), "h_rg": np.zeros((4, 100))}})
