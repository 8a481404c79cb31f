"""The conformance suite: every registered setting flown on every backend, generated from the
registries, so that no backend can drift from another without a test failing.

The settings are not listed by hand. Every Gymnasium id whose entry point is a ``ris_uav_env``
shell (the package's ids and the tutorials' ``ToyPolar-v0`` and ``Ring-v0``, registered here as a
user would) is crossed with the part values of the registries: the phase models
(``phases.PHASE_MODELS`` and the parameterised b-bit / CSI models of ``make_phase_model``), the
objectives (``objectives.OBJECTIVES``), the acceleration bound and the users' motion
(``mobility.MOTION_MODELS``, fading). A combination applies when the NumPy env accepts it; a new
id, phase model or objective joins the suite with no test written.

* single vs vector (NumPy): every applicable combination, on the same seeds and the same random
  actions (out-of-box ones included, which the Box clips): rewards, observations and the info
  fields of every step (rate, SNR, distances, energy, served user, user position, projection,
  clipping) and of the last (trajectory, R-bar, energy, schedule, user rates, objective).
* single vs functional (JAX, float64): the functional env on the single env's draws
  (``backends.install``), each slot from the single env's state (``backends.forced``): the same
  fields, and the next position. The fast tier flies a covering set in which every value of every
  factor appears; the slow tier flies every pair of values of two factors (``pairwise``).
  A setting the functional backend cannot run is refused at ``make`` in one line that names the part.
* functional float32 against float64: within 1e-5 relative on the paper setting, 1e-4 with b-bit phases
  and with the practical RIS (``FLOAT32`` says why).

Floats from different code paths are compared with a relative tolerance (1e-9), never ``==``;
observations are float32, so to two units in their last place.
"""

from __future__ import annotations

import itertools
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from backends import forced, install
from tutorials import load_tutorial_settings

import ris_uav_env  # noqa: F401
from ris_uav_env.mobility import MOTION_MODELS
from ris_uav_env.objectives import OBJECTIVES
from ris_uav_env.phases import PHASE_MODELS
from ris_uav_env.registry import BACKENDS, backends_of
from ris_uav_env.seeds import test_seeds

load_tutorial_settings()

RTOL = 1e-9
"""Across code paths (single, vector, functional in float64): relative."""
OBS_RTOL = 2.0**-22
"""Observations are float32: two units in the last place."""


NOT_FLOWN = {
    "RisUavMultiUav-v0": "several UAVs fly their own step (ris_uav_env.multi_uav.fly_slot), on shells of their own"
    " (multi_uav_vector, multi_uav_functional) that take none of the single-UAV parts crossed here;"
    " tests/test_conformance_multi_uav.py flies it on the three backends",
}
"""Ids of ``ris_uav_env`` entry points that the single-UAV shells do not fly, with the reason."""


def shell_ids() -> list[str]:
    """Every registered id whose entry point is a ``ris_uav_env`` shell (``NOT_FLOWN`` left out)."""
    return sorted(
        env_id
        for env_id, spec in gym.registry.items()
        if str(spec.entry_point).startswith("ris_uav_env.") and "variant" in spec.kwargs and env_id not in NOT_FLOWN
    )


IDS = shell_ids()
"""The ids at collection (a test that registers one later is not flown here)."""


def short(env_id: str) -> dict[str, Any]:
    """Keywords that keep a flight short: T = 60 s, or T in [60, 80] s where the id draws T."""
    try:
        gym.make(env_id, T=60.0)
    except ValueError:
        return {"T_range": (60.0, 80.0)}
    return {"T": 60.0}


def factors() -> dict[str, list[dict[str, Any]]]:
    """The part values of the registries, one factor each; ``{}`` is the id's own part."""
    phases: list[dict[str, Any]] = [{"phase_mode": name} for name in PHASE_MODELS if name != "optimal"]
    phases += [
        {},
        {"phase_bits": 1},
        {"phase_bits": 2, "phase_rule": "nearest"},
        {"csi_error": 0.2},
        {"csi_error": 0.2, "csi_refresh": "slot"},
        {"phase_bits": 1, "csi_error": 0.2},
        {"phase_mode": "practical"},
        {"beta_min": 0.5, "phase_bits": 1},
        {"phase_mode": "practical", "phase_bits": 2, "csi_error": 0.2},
    ]
    motion: list[dict[str, Any]] = [{}, {"fading_corr": 0.9}]
    motion += [{"user_speed": 2.0, "user_motion": name} for name in MOTION_MODELS]
    return {
        "phase": phases,
        "objective": [{}, *({"objective": name} for name in OBJECTIVES)],
        "a_max": [{}, {"a_max": 3.0}],
        "motion": motion,
    }


def label(env_id: str, kwargs: dict[str, Any]) -> str:
    return env_id + "".join(f" {k}={v}" for k, v in kwargs.items() if k not in ("T", "T_range"))


@cache
def applicable() -> tuple[tuple[str, tuple[tuple[str, Any], ...], tuple[int, ...]], ...]:
    """Every (id, kwargs, factor levels) that the NumPy env accepts."""
    found = []
    table = factors()
    for env_id in IDS:
        base = short(env_id)
        for levels in itertools.product(*(range(len(values)) for values in table.values())):
            kwargs = dict(base)
            for values, level in zip(table.values(), levels, strict=True):
                kwargs.update(values[level])
            try:
                gym.make(env_id, **kwargs)
            except ValueError:
                continue
            found.append((env_id, tuple(kwargs.items()), levels))
    return tuple(found)


@cache
def functional_ids() -> frozenset[str]:
    """The ids whose own parts the functional backend runs (none without JAX)."""
    try:
        from ris_uav_env.functional import make
    except ImportError:
        return frozenset()
    runs = set()
    for env_id in IDS:
        try:
            make(env_id, **short(env_id))
        except ValueError:
            continue
        runs.add(env_id)
    return frozenset(runs)


def covering(strength: int, ids: frozenset[str] | None = None) -> list[tuple[str, dict[str, Any]]]:
    """A greedy covering set of the applicable settings (on ``ids`` only, if given): every value of
    every factor (strength 1), or every pair of values of two factors (strength 2), the id counted as
    a factor, in at least one setting (where some applicable setting has it)."""

    def tuples(entry: tuple[str, Any, tuple[int, ...]]) -> set[tuple[tuple[int, Any], ...]]:
        values = (entry[0], *entry[2])
        return set(itertools.combinations(enumerate(values), strength))

    entries = [e for e in applicable() if ids is None or e[0] in ids]
    todo = set().union(*(tuples(e) for e in entries))
    chosen = []
    while todo:
        best = max(entries, key=lambda e: len(tuples(e) & todo))
        todo -= tuples(best)
        chosen.append((best[0], dict(best[1])))
    return chosen


def minus(settings: list[tuple[str, dict[str, Any]]], done: list[tuple[str, dict[str, Any]]]) -> list[Any]:
    seen = {label(*s) for s in done}
    return [s for s in settings if label(*s) not in seen]


EVERY = [(e, dict(k)) for e, k, _ in applicable()]
PAIRS = covering(2)
VALUES = covering(1, functional_ids()) + [(e, short(e)) for e in IDS if e not in functional_ids()]
"""The fast tier's functional settings: every value of every factor on an id the functional
backend runs (on an id it refuses for the id's own parts, a value would be refused, not flown),
and each other id once, for its refusal."""


# ------------------------------------------------------------------ comparisons
FLAG_FIELDS = ("projected", "clipped", "accel_violated")
STEP_FIELDS = ("rate", "snr", "d_UG", "d_UR", "energy", "served", "user_position", "slot", *FLAG_FIELDS)
SUMMARY_FIELDS = ("average_rate", "energy_total", "user_rates", "objective")
LAST_FIELDS = ("trajectory", "schedule", *SUMMARY_FIELDS)
"""The functional state keeps no path: its trajectory is checked slot by slot (q[n+1])."""


def close(a: Any, b: Any, what: str, rtol: float = RTOL) -> None:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    scale = max(float(np.max(np.abs(b), initial=0.0)), 1e-300)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * scale, err_msg=what)


def same_info(single: dict[str, Any], other: dict[str, Any], fields: tuple[str, ...], what: str) -> None:
    """The single env's info fields against the other backend's (for one flight)."""
    for key in fields:
        if key in single:
            assert key in other, f"{what}: {key} missing"
            close(other[key], single[key], f"{what}: {key}")
    for key in FLAG_FIELDS:
        if key in single and key in fields:
            assert bool(other[key]) == bool(single[key]), f"{what}: {key}"


def actions_for(space: gym.spaces.Box, rng: np.random.Generator, shape: tuple[int, ...] = ()) -> np.ndarray:
    """Random actions, some out of the Box (which every backend clips the same way)."""
    return rng.uniform(-1.2, 1.2, (*shape, *space.shape)).astype(np.float32)


def fly_single_and_vector(env_id: str, kwargs: dict[str, Any], seed: int, K: int = 2) -> None:
    envs = gym.make_vec(env_id, num_envs=K, **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(K)]
    what = label(env_id, kwargs)
    obs_v, _ = envs.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=seed + i)
        close(obs_v[i], obs, f"{what}: reset obs {i}", OBS_RTOL)
    rng = np.random.default_rng(seed)
    live = np.ones(K, dtype=bool)
    while live.any():
        actions = actions_for(singles[0].action_space, rng, (K,))
        obs_v, reward_v, terminated_v, _, info_v = envs.step(actions)
        for i in np.flatnonzero(live):
            obs, reward, terminated, _, info = singles[i].step(actions[i])
            where = f"{what}: env {i} slot {info['slot']}"
            close(reward_v[i], reward, f"{where}: reward")
            close(obs_v[i], obs, f"{where}: obs", OBS_RTOL)
            assert bool(terminated_v[i]) == terminated, where
            mine = {key: value[i] for key, value in info_v.items() if info_v.get(f"_{key}", np.zeros(K, bool))[i]}
            same_info(info, mine, STEP_FIELDS, where)
            if terminated:
                same_info(info, mine, LAST_FIELDS, where)
                live[i] = False


@pytest.mark.parametrize(("env_id", "kwargs"), PAIRS, ids=lambda v: str(v))
def test_single_and_vector_fly_alike(env_id: str, kwargs: dict[str, Any]) -> None:
    fly_single_and_vector(env_id, kwargs, seed=3)


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "kwargs"), minus(EVERY, PAIRS), ids=lambda v: str(v))
def test_single_and_vector_fly_alike_on_every_setting(env_id: str, kwargs: dict[str, Any]) -> None:
    fly_single_and_vector(env_id, kwargs, seed=3)


def test_the_suite_covers_every_registered_id_and_part() -> None:
    """The generated settings reach every id, every registered phase model and objective."""
    entries = applicable()
    assert {e for e, _, _ in entries} == set(IDS) >= {"RisUav-v0", "RisUavMultiUserRandom-v0", "ToyPolar-v0", "Ring-v0"}
    assert set(NOT_FLOWN) <= set(gym.registry), "an id left out of the suite is no longer registered"
    table = factors()
    for name, values in table.items():
        used = {levels[list(table).index(name)] for _, _, levels in entries}
        assert used == set(range(len(values))), f"{name}: values no id accepts"


# ------------------------------------------------------------------ functional
jax = pytest.importorskip("jax")
jnp = pytest.importorskip("jax.numpy")
from ris_uav_env.functional import PART_KINDS, make  # noqa: E402

_JITTED: dict[str, Any] = {}


def functional(env_id: str, kwargs: dict[str, Any]) -> Any:
    key = f"{env_id} {sorted(kwargs.items())} {jax.config.jax_enable_x64}"
    if key not in _JITTED:
        fenv, params = make(env_id, **kwargs)
        _JITTED[key] = (fenv, params, jax.jit(fenv.reset), jax.jit(fenv.step), jax.jit(fenv.summary))
    return _JITTED[key]


def refused(env_id: str, kwargs: dict[str, Any]) -> str | None:
    """The functional backend's one-line refusal of the setting, or None where it runs it."""
    try:
        make(env_id, **kwargs)
    except ValueError as exc:
        return str(exc)
    return None


def fly_single_and_functional(env_id: str, kwargs: dict[str, Any], seed: int) -> None:
    what = label(env_id, kwargs)
    env = gym.make(env_id, **kwargs)
    ne = env.unwrapped
    _, params, reset, step, summary = functional(env_id, kwargs)
    dtype = params.instance.gamma0.dtype
    obs_np, _ = env.reset(seed=seed)
    obs, state = reset(jax.random.PRNGKey(seed), params, install(env, seed))
    close(obs, obs_np, f"{what}: reset obs", OBS_RTOL)
    rng = np.random.default_rng(seed)
    terminated = False
    while not terminated:
        action = actions_for(env.action_space, rng)
        state = forced(state, ne, dtype)
        obs_np, reward_np, terminated, _, info_np = env.step(action)
        obs, state, reward, done, info = step(jax.random.PRNGKey(0), state, jnp.asarray(action), params)
        where = f"{what}: slot {info_np['slot']}"
        close(reward, reward_np, f"{where}: reward")
        close(obs, obs_np, f"{where}: obs", OBS_RTOL)
        assert bool(done) == terminated, where
        same_info(info_np, info, STEP_FIELDS, where)
        if not terminated:
            close([state.x, state.y], [ne._x, ne._y], f"{where}: q[n+1]")
    same_info(info_np, summary(state, params), SUMMARY_FIELDS, f"{what}: summary")


def check_functional(env_id: str, kwargs: dict[str, Any]) -> None:
    message = refused(env_id, kwargs)
    if message is not None:
        # Refused in one line that names the part, and only for a part that runs on NumPy alone.
        assert "\n" not in message and any(f"the {kind} " in message for kind in PART_KINDS), message
        parts = gym.make(env_id, **kwargs).unwrapped
        parts = (parts.sampler, parts.action_model, parts.phase_model, parts.objective, parts._observer)
        assert any("jax" not in backends_of(p) for p in parts), message
        return
    with jax.enable_x64(True):
        fly_single_and_functional(env_id, kwargs, seed=5)


@pytest.mark.parametrize(("env_id", "kwargs"), VALUES, ids=lambda v: str(v))
def test_single_and_functional_fly_alike(env_id: str, kwargs: dict[str, Any]) -> None:
    check_functional(env_id, kwargs)


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "kwargs"), minus(PAIRS, VALUES), ids=lambda v: str(v))
def test_single_and_functional_fly_alike_on_every_pair_of_parts(env_id: str, kwargs: dict[str, Any]) -> None:
    check_functional(env_id, kwargs)


def test_every_built_in_part_runs_on_every_backend() -> None:
    """The package's own parts declare both backends; a user's part may be NumPy-only."""
    for env_id, kwargs in PAIRS:
        u = gym.make(env_id, **kwargs).unwrapped
        for part in (u.sampler, u.action_model, u.phase_model, u.objective, u._observer):
            home = part.value if part is u.objective else part
            if type(home).__module__.startswith("ris_uav_env") or getattr(home, "__module__", "").startswith(
                "ris_uav_env"
            ):
                assert backends_of(part) == BACKENDS, (env_id, part)


def rewards_flown(env_id: str, kwargs: dict[str, Any], seed: int, x64: bool) -> np.ndarray:
    """The functional env's rewards flown on its own (no forcing) on the NumPy env's draw of
    ``seed``, with random actions (some out of the Box)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    options = install(env, seed)
    with jax.enable_x64(x64):
        fenv, params, reset, step, _ = functional(env_id, kwargs)
        _, state = reset(jax.random.PRNGKey(seed), params, options)
        rng = np.random.default_rng(seed)
        rewards, done = [], False
        while not done:
            _, state, reward, done, _ = step(None, state, jnp.asarray(actions_for(fenv.action_space, rng)), params)
            rewards.append(float(reward))
    return np.array(rewards)


FLOAT32 = [
    ("RisUav-v0", {"T": 100.0}, 1e-5),
    ("RisUav-v0", {"T": 100.0, "phase_bits": 1}, 1e-4),
    ("RisUav-v0", {"T": 100.0, "phase_bits": 2}, 1e-4),
    # The practical RIS: 1e-4, not the paper's 1e-5. Its optimum depends on the phase of each c_i
    # (beta(theta_i)), which x turns by up to 2 pi (d / lambda) (M - 1) / d_UR rad per m (5 rad/m at
    # d_UR = 52 m); the ideal optimum |a0| + sum_i |c_i| does not. So float32's drift of the position
    # (up to 2e-4 m) moves a slot's reward 100 times more near the RIS: 3.5e-5 continuous and 2.0e-5
    # with 2 bits on the first 5 test draws (results/practical/float32/float32.md).
    ("RisUav-v0", {"T": 100.0, "phase_mode": "practical", "phase_bits": 2}, 1e-4),
]
FLOAT32_SLOW = [
    ("RisUavRandom-v0", {"T_range": (100.0, 200.0)}, 1e-5),
    ("RisUav-v0", {"T": 100.0, "csi_error": 0.1}, 1e-5),
    ("RisUav-v0", {"T": 100.0, "phase_mode": "practical"}, 1e-4),  # 5-10 s, mostly compiling
    ("RisUavMultiUser-v0", {"T": 100.0}, 1e-5),
    ("RisUavMultiUser-v0", {"T": 100.0, "phase_bits": 1}, 1e-4),
]


def check_float32(env_id: str, kwargs: dict[str, Any], rtol: float) -> None:
    """Every slot of whole flights on unseen draws (test-range seeds), the functional env flown
    on its own in float32 and in float64."""
    for seed in test_seeds(2):
        single = rewards_flown(env_id, kwargs, seed, x64=False)
        double = rewards_flown(env_id, kwargs, seed, x64=True)
        np.testing.assert_allclose(single, double, rtol=rtol, atol=rtol * np.abs(double).max())


@pytest.mark.parametrize(("env_id", "kwargs", "rtol"), FLOAT32, ids=lambda v: str(v))
def test_float32_flies_as_float64(env_id: str, kwargs: dict[str, Any], rtol: float) -> None:
    """Before the lens corner of ``motion._project`` was written through the circles' overlap,
    float32 drifted by 4 cm after the first projection onto qF's reach disk: 1.1e-4 relative on
    the paper setting at T = 100 s (8.4e-3 with a 1-bit RIS, issue 31)."""
    check_float32(env_id, kwargs, rtol)


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "kwargs", "rtol"), FLOAT32_SLOW, ids=lambda v: str(v))
def test_float32_flies_as_float64_on_the_other_ids(env_id: str, kwargs: dict[str, Any], rtol: float) -> None:
    check_float32(env_id, kwargs, rtol)


BAD_ACTIONS = {
    "a wrong shape": lambda space: np.zeros(space.shape[0] + 1, dtype=np.float32),
    "a NaN": lambda space: np.full(space.shape, np.nan, dtype=np.float32),
    "an infinity": lambda space: np.full(space.shape, np.inf, dtype=np.float32),
    "a complex value": lambda space: np.zeros(space.shape, dtype=np.complex64),
}


@pytest.mark.parametrize("bad", sorted(BAD_ACTIONS))
@pytest.mark.parametrize("env_id", [e for e in IDS if refused(e, short(e)) is None])
def test_a_bad_action_is_refused_alike_on_every_backend(env_id: str, bad: str) -> None:
    """The NumPy envs and the functional backend's checked entry refuse it with a ValueError, and
    leave the flight as it was; the jitted step's NaN guard moves as the zero action and says so."""
    kwargs = short(env_id)
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    action = BAD_ACTIONS[bad](env.action_space)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    assert env.unwrapped._n == 1
    envs = gym.make_vec(env_id, num_envs=2, **kwargs)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        envs.step(np.stack([action, action]))
    fenv, params, reset, step, _ = functional(env_id, kwargs)
    _, state = reset(jax.random.PRNGKey(0), params)
    with pytest.raises(ValueError, match="action"):
        fenv.checked_step(None, state, action, params)
    if bad in ("a NaN", "an infinity"):
        _, moved, reward, _, info = step(None, state, jnp.asarray(action), params)
        _, zero, _, _, _ = step(None, state, jnp.zeros(env.action_space.shape), params)
        assert bool(info["non_finite_action"]) and np.isfinite(float(reward))
        close([moved.x, moved.y], [zero.x, zero.y], f"{env_id}: the NaN guard's move")
