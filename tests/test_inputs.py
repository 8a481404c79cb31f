"""Bad inputs to the Python API raise a ValueError naming the input, before anything changes
(issue 20, item 4): one test per case the issue lists."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from baselines import sca
from ris_uav_env import PHASE_MODELS, RisUavEnv, Scenario, average_rate, draw_channel, draw_flight, phase_model
from ris_uav_env.phases import MAX_PHASE_BITS, DiscretePhases, EstimatedCsiPhases, make_phase_model
from ris_uav_env.vector import RisUavVectorEnv

T = 40
SC = Scenario(T=T)
ZERO = np.zeros(2, dtype=np.float32)


def _channel(h_tilde: complex, scale: float, M: int = SC.M) -> dict[str, object]:
    return {"h_tilde": h_tilde, "h_rg": np.full(M, scale, dtype=np.complex128)}


def _channels(env: object) -> object:
    """The channel(s) of an env's current flight."""
    return env.channels if hasattr(env, "channels") else env.channel  # type: ignore[attr-defined]


def _largest_accepted(env: gym.Env, option: str, users: int = 0) -> float:
    """The largest power of ten (from 1e140) of |h_RG| that ``env`` installs."""
    scale = 1e140
    while True:
        channel = _channel(1.0, scale * 10)
        try:
            env.reset(seed=0, options={option: [channel] * users if users else channel})
        except ValueError:
            return scale
        scale *= 10


def _fly(env: gym.Env, options: dict) -> tuple[list[float], list[np.ndarray]]:
    """One flight's rewards and observations: hover to the RIS (the SNR peak), then to qF."""
    obs, _ = env.reset(seed=0, options=options)
    rewards, observations = [], [obs]
    rng = np.random.default_rng(0)
    done = False
    while not done:
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, done, _, _ = env.step(action)
        rewards.append(reward)
        observations.append(obs)
    return rewards, observations


# ----------------------------------------------------------------------- keywords of a variant
@pytest.mark.parametrize(("name", "value"), [("T", 100), ("w_G", (10.0, 20.0)), ("w_R", (5.0, 0.0)), ("z_R", 30.0)])
def test_random_variant_refuses_the_fields_it_draws(name, value):
    for make in (
        lambda: gym.make("RisUavRandom-v0", **{name: value}),
        lambda: gym.make_vec("RisUavRandom-v0", num_envs=2, **{name: value}),
    ):
        with pytest.raises(ValueError, match=rf"^{name} = .*: variant 'random' sets {name} in every flight") as info:
            make()
        assert "T_range" in str(info.value) and f'"scenario": {{"{name}"' in str(info.value)
    # What the variant does not draw stays a keyword; what it draws is set by its range.
    env = gym.make("RisUavRandom-v0", z_U=90.0, T_range=(100, 100)).unwrapped
    env.reset(seed=0)
    assert env.scenario.z_U == 90.0 and env.scenario.T == 100.0


def test_multiuser_variant_refuses_w_G_which_its_users_replace():
    with pytest.raises(ValueError, match=r"^w_G = .*sets w_G in every flight.*users"):
        gym.make("RisUavMultiUser-v0", w_G=(0.0, 0.0), T=T)


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0"])
def test_unknown_keyword_of_a_variant_raises_naming_it_and_the_accepted_ones(env_id):
    with pytest.raises(ValueError, match=r"^unknown Scenario field\(s\): speed; variant '\w+' takes") as info:
        gym.make(env_id, speed=3)
    assert "phase_bits" in str(info.value) and "z_U" in str(info.value)


# ---------------------------------------------------------------------------------- reset options
def test_complex_theta_is_refused_not_truncated():
    env = RisUavEnv(phase_mode="random", T=T)
    env.reset(seed=0)
    theta = env.theta.copy()
    for bad in (np.ones(SC.M) * (1 + 1j), [1j] * SC.M, ["0.5"] * SC.M, [True] * SC.M):
        with pytest.raises(ValueError, match=r'options\["theta"\] must be (a )?real'):
            env.reset(seed=1, options={"theta": bad})
        np.testing.assert_array_equal(env.theta, theta)
    venv = RisUavVectorEnv(num_envs=2, phase_mode="random", T=T)
    with pytest.raises(ValueError, match=r'options\["theta"\] must be real'):
        venv.reset(seed=0, options={"theta": np.ones((2, SC.M)) * 1j})
    channel = draw_channel(SC, np.random.default_rng(0))
    with pytest.raises(ValueError, match="theta must be real"):
        average_rate(SC, channel, np.zeros((T, 2)), "random", np.ones(SC.M) * 1j)
    with pytest.raises(ValueError, match="trajectory must be real"):
        average_rate(SC, channel, np.zeros((T, 2)) * 1j)


@pytest.mark.parametrize(
    ("make", "options", "key"),
    [
        (lambda: RisUavEnv(T=T), {1: 2}, "1"),
        (lambda: RisUavEnv(T=T), {"channel": None, (0,): 1}, r"\(0,\)"),
        (lambda: RisUavVectorEnv(num_envs=2, T=T), {None: 1}, "None"),
        (lambda: RisUavVectorEnv(num_envs=2, T=T), [{2.5: 1}, None], "2.5"),
        (lambda: RisUavEnv(variant="multiuser", T=T), {1: 2}, "1"),
        (lambda: RisUavVectorEnv(num_envs=2, variant="multiuser", T=T), {1: 2}, "1"),
        (lambda: gym.make("RisUavRandom-v0").unwrapped, {"scenario": {1: 2}}, "1"),
    ],
)
def test_non_string_option_keys_raise_naming_the_key(make, options, key):
    env = make()
    env.reset(seed=0)
    before = _channels(env)
    with pytest.raises(ValueError, match=rf"key {key} \(\w+\) is not a string; expected one of"):
        env.reset(seed=1, options=options)
    assert _channels(env) == before  # the flight of seed 0 goes on


# ------------------------------------------------------------------------- SNRs that stay finite
@pytest.mark.parametrize("scale", [1e170, 1e200, 1e300])
def test_channels_that_overflow_the_snr_are_refused_in_every_env(scale):
    big_rg = _channel(1.0, scale)
    big_tilde = _channel(scale, 1e-3)
    single = RisUavEnv(T=T)
    single.reset(seed=0)
    for channel, name in ((big_rg, "h_rg"), (big_tilde, "h_tilde")):
        with pytest.raises(ValueError, match=rf'options\["channel"\] {name}: \|{name}\| = .* makes the SNR overflow'):
            single.reset(seed=1, options={"channel": channel})
    assert single.channel == draw_flight(SC, 0)[0]  # the flight of seed 0 goes on
    single.step(ZERO)
    for env_id in ("RisUav-v0", "RisUavRandom-v0"):
        with pytest.raises(ValueError, match=r"h_rg: .* makes the SNR overflow"):
            gym.make_vec(env_id, num_envs=2).reset(seed=0, options={"channel": [None, big_rg]})
        with pytest.raises(ValueError, match=r"h_rg: .* makes the SNR overflow"):
            gym.make(env_id).reset(seed=0, options={"channel": big_rg})
    for multi in (RisUavEnv(variant="multiuser", T=T), RisUavVectorEnv(num_envs=2, variant="multiuser", T=T)):
        channels = [_channel(1.0, 1e-3)] * 3 + [big_rg]
        with pytest.raises(ValueError, match=r'options\["channels"\]\[3\] h_rg: .* makes the SNR overflow'):
            multi.reset(seed=0, options={"channels": channels})


@pytest.mark.parametrize("kwargs", [{}, {"phase_mode": "random"}, {"phase_mode": "zero"}, {"phase_bits": 2}])
def test_the_largest_accepted_channel_gives_finite_rewards_and_observations(kwargs):
    """The bound of ``check_channel_snr`` holds for every phase model: just below it a whole
    flight (which passes the RIS) has finite rewards and observations in the Box."""
    for env in (RisUavEnv(T=T, **kwargs), gym.make("RisUavRandom-v0", **kwargs).unwrapped):
        scale = _largest_accepted(env, "channel")
        rewards, observations = _fly(env, {"channel": _channel(1.0, scale)})
        assert all(math.isfinite(r) for r in rewards) and max(rewards) > 900  # log2 of an SNR near 1e299
        assert all(env.observation_space.contains(o) for o in observations)
    multi = RisUavEnv(variant="multiuser", T=T)
    scale = _largest_accepted(multi, "channels", users=4)
    rewards, observations = _fly(multi, {"channels": [_channel(1.0, scale)] * 4})
    assert all(math.isfinite(r) for r in rewards) and all(multi.observation_space.contains(o) for o in observations)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("sigma2_dBm", 1e308, r"sigma2_dBm = 1e\+308: 10\^\(sigma2_dBm / 10\) overflows"),
        ("beta_dB", 1e308, r"beta_dB = 1e\+308: 10\^\(beta_dB / 10\) overflows"),
        ("rho_dB", 1e308, r"rho_dB = 1e\+308: 10\^\(rho_dB / 10\) overflows"),
        ("sigma2_dBm", -1e308, "sigma2_dBm = -1e"),
        ("rho_dB", 1500.0, r"rho_dB = 1500: the SNR \(eq. 13\) near the RIS reaches"),
        ("P", 1e300, r"P = 1e\+300 W.*gamma0 = P / sigma\^2 = inf"),
        ("kappa", 1e300, "kappa"),
        ("delta_t", 1e-310, "T / delta_t"),
    ],
)
def test_scenario_fields_that_overflow_the_snr_raise_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        Scenario(**{field: value})
    with pytest.raises(ValueError, match=field):
        gym.make("RisUav-v0", **{field: value})


# ------------------------------------------------------------------------------------ make_vec
@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0"])
@pytest.mark.parametrize("num_envs", [0, -1, "2", 2.0, True])
def test_native_make_vec_refuses_a_bad_num_envs(env_id, num_envs):
    with pytest.raises(ValueError, match=rf"num_envs = {num_envs!r}: expected a whole number >= 1"):
        gym.make_vec(env_id, num_envs=num_envs)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vectorisers_do_not_build_an_env_from_a_bad_num_envs(mode):
    """Gymnasium's sync/async vectorisers never call our code with num_envs (they call the
    single env's entry point num_envs times), so the message is Gymnasium's (an IndexError or
    TypeError in 1.2); this pins that no env comes out of it."""
    for num_envs in (0, -1, "2"):
        with pytest.raises((IndexError, TypeError, ValueError)):
            gym.make_vec("RisUav-v0", num_envs=num_envs, vectorization_mode=mode)


# ------------------------------------------------------------------------------- phase models
@pytest.mark.parametrize("bits", [MAX_PHASE_BITS + 1, 16, 64])
def test_phase_bits_beyond_the_cap_raise(bits):
    with pytest.raises(ValueError, match=rf"phase_bits = {bits}: expected 1 <= phase_bits <= {MAX_PHASE_BITS}"):
        gym.make("RisUav-v0", phase_bits=bits)
    with pytest.raises(ValueError, match="phase_mode"):
        phase_model(f"{bits}-bit optimal")
    assert RisUavEnv(T=T, phase_bits=MAX_PHASE_BITS).phase_model.L == 2**MAX_PHASE_BITS


def test_making_an_env_does_not_grow_the_registry():
    registered = dict(PHASE_MODELS)
    before = phase_model("4-bit optimal")
    gym.make("RisUav-v0", phase_bits=4)
    gym.make("RisUav-v0", phase_bits=3, phase_rule="nearest")
    gym.make("RisUav-v0", csi_error=0.3, csi_refresh="slot")
    make_phase_model(csi_error=0.123456789)
    assert PHASE_MODELS == registered
    # A parameterised model's name reads back the same model whether or not one was made.
    assert phase_model("4-bit optimal") is before and isinstance(before, DiscretePhases) and before.bits == 4
    nearest = phase_model(make_phase_model(phase_bits=3, phase_rule="nearest").name)
    assert isinstance(nearest, DiscretePhases) and (nearest.bits, nearest.rule) == (3, "nearest")
    for refresh in ("flight", "slot"):
        csi = phase_model(make_phase_model(csi_error=0.123456789, csi_refresh=refresh).name)
        assert isinstance(csi, EstimatedCsiPhases) and (csi.csi_error, csi.refresh) == (0.123456789, refresh)
    assert phase_model("csi 0.1").csi_error == 0.1 and phase_model("csi 0.1").name == "csi 0.1"
    for name in ("4-bit best", "0-bit optimal", "csi 0.10", "csi -1", "csi 0", "csi x per slot"):
        with pytest.raises(ValueError, match=f"phase_mode = '{name}': expected one of optimal, random, zero"):
            phase_model(name)


def test_csi_refresh_without_csi_error_raises_like_phase_rule_without_phase_bits():
    with pytest.raises(ValueError, match="csi_refresh = 'slot' applies only with csi_error"):
        gym.make("RisUav-v0", csi_refresh="slot")
    with pytest.raises(ValueError, match="csi_refresh = 'slot' applies only with csi_error"):
        gym.make_vec("RisUav-v0", num_envs=2, csi_refresh="slot")
    assert gym.make("RisUav-v0", csi_refresh="flight").unwrapped.phase_model is phase_model("optimal")


# -------------------------------------------------------------------------------- sca.solve
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"max_iter": 1.5}, "max_iter"),
        ({"max_iter": -1}, "max_iter"),
        ({"max_iter": True}, "max_iter"),
        ({"max_iter": "3"}, "max_iter"),
        ({"max_iter": np.float64(2.0)}, "max_iter"),
        ({"epsilon": 0}, "epsilon"),
        ({"epsilon": -1e-4}, "epsilon"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"epsilon": float("inf")}, "epsilon"),
        ({"epsilon": "1e-4"}, "epsilon"),
        ({"form": "cone"}, "form"),
        ({"form": ["soc"]}, "form"),
        ({"dpp": "yes"}, "dpp"),
        ({"solver_options": [("max_iter", 1)]}, "solver_options"),
        ({"init": np.zeros((T, 2)) * 1j}, "trajectory must be real"),
    ],
)
def test_sca_solve_checks_its_arguments_before_any_work(kwargs, name):
    channel = draw_channel(SC, np.random.default_rng(0))
    with pytest.raises(ValueError, match=name):
        sca.solve(SC, channel, **kwargs)
    if "max_iter" in kwargs or "epsilon" in kwargs:
        lemma = sca.Lemma1.beamforming(SC, channel)
        with pytest.raises(ValueError, match=name):
            sca.run(SC, lemma, lambda q: 0.0, np.zeros((T, 2)), **kwargs)


# ------------------------------------------------------------- issue 36: values, backends, CLI
# The other classes of issue 36 have their own files: tests/test_safe_resume.py (resume without
# unpickling), tests/test_bounded_load.py (bounded, checked model files), tests/test_cli_twice.py
# (every writing command run twice into one output).
def test_an_a_max_that_overflows_later_is_refused_at_make():
    with pytest.raises(ValueError, match=r"a_max = 1e\+300: above 1e\+06 m/s\^2"):
        gym.make("RisUav-v0", a_max=1e300)
    gym.make("RisUav-v0", a_max=1e6).close()  # the limit itself is accepted


def _with(path: np.ndarray, value: float) -> np.ndarray:
    changed = path.copy()
    changed[3, 0] = value
    return changed


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p: _with(p, 1e300), r"must stay within 1e\+07 in magnitude"),
        (lambda p: _with(p, np.nan), "must be finite"),
        (lambda p: p + 1j, "must be real, got complex values"),
    ],
    ids=["1e300", "nan", "complex"],
)
def test_a_user_path_that_overflows_or_loses_its_imaginary_part_is_refused_at_reset(change, message):
    env = gym.make("RisUav-v0", user_speed=1.0)
    N = env.unwrapped.scenario.N
    path = np.tile(np.asarray(env.unwrapped.scenario.w_G, dtype=float), (N, 1))
    env.reset(seed=0, options={"user_path": path})  # the still user's path is accepted
    with pytest.raises(ValueError, match=r'options\["user_path"\] ' + message):
        env.reset(seed=0, options={"user_path": change(path)})


def test_sca_given_a_dict_for_the_channel_names_it():
    channel = draw_channel(SC, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"channel: a dict, expected a ris_uav_env\.channel\.Channel"):
        sca.solve(SC, {"h_tilde": channel.h_tilde, "h_rg": channel.h_rg})
    with pytest.raises(ValueError, match=r"scenario: a dict, expected a ris_uav_env\.scenario\.Scenario"):
        sca.solve({"T": T}, channel)


def test_functional_make_refuses_a_bad_id_and_bad_kwargs():
    functional = pytest.importorskip("ris_uav_env.functional")
    with pytest.raises(ValueError, match="env_id = 5: expected a registered id string"):
        functional.make(5)
    with pytest.raises(ValueError, match="unknown env id"):
        functional.make("RisUav-v9")
    with pytest.raises(ValueError, match="unknown Scenario field"):
        functional.make("RisUav-v0", foo=1)
    with pytest.raises(ValueError, match="a_max"):
        functional.make("RisUav-v0", a_max=1e300)


def _functional_options(M: int, N: int) -> dict[str, tuple[dict, str]]:
    ones = np.ones(M, dtype=complex)
    return {
        "nan channel": ({"channel": {"h_tilde": np.nan + 0j, "h_rg": ones}}, r'\["h_tilde"\] must be finite'),
        "h_rg of 3": ({"channel": {"h_tilde": 1 + 0j, "h_rg": ones[:3]}}, rf'\["h_rg"\] must have shape \({M},\)'),
        "no h_rg": ({"channel": {"h_tilde": 1 + 0j}}, 'needs "h_tilde" and "h_rg"'),
        "text channel": ({"channel": {"h_tilde": "1", "h_rg": ones}}, r'\["h_tilde"\] must be numeric'),
        "unknown key": ({"chanel": {}}, "unknown key 'chanel'"),
        "not a dict": ([("channel", 1)], "options must be a dict"),
        "fixed instance": ({"scenario": {"T": 100.0}}, "draws no instance to pin"),
    }


@pytest.mark.parametrize("case", sorted(_functional_options(1, 1)))
def test_functional_reset_refuses_bad_options_naming_them_eager_and_under_jit(case):
    pytest.importorskip("jax")
    import jax

    from ris_uav_env import functional

    env, params = functional.make("RisUav-v0")
    options, message = _functional_options(env.base.M, env.N_max)[case]
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match=message):
        env.reset(key, params, options)
    # Under jit the values are traced (and JAX itself refuses text): the shapes and keys are still checked.
    if case not in ("nan channel", "text channel", "not a dict"):
        with pytest.raises(ValueError, match=message):
            jax.jit(env.reset)(key, params, options)


def test_functional_user_path_is_checked_as_the_numpy_envs():
    pytest.importorskip("jax")
    import jax

    from ris_uav_env import functional

    env, params = functional.make("RisUav-v0", user_speed=1.0)
    path = np.zeros((env.N_max, 2))
    path[3, 0] = 1e300
    with pytest.raises(ValueError, match=r'options\["user_path"\] must stay within'):
        env.reset(jax.random.PRNGKey(0), params, {"user_path": path})
    with pytest.raises(ValueError, match=r'options\["user_path"\] must have shape'):
        env.reset(jax.random.PRNGKey(0), params, {"user_path": path[:, :1]})


def test_functional_actions_are_checked_and_nan_is_guarded_under_jit():
    pytest.importorskip("jax")
    import jax
    import jax.numpy as jnp

    from ris_uav_env import functional

    env, params = functional.make("RisUav-v0")
    key = jax.random.PRNGKey(0)
    _, state = env.reset(key, params)
    step = jax.jit(env.step)
    for action, message in ((jnp.zeros(3), r"action must have shape \(2,\), got \(3,\)"),
                            (jnp.array([1 + 1j, 0j]), "action must be real")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            env.step(key, state, action, params)
        with pytest.raises(ValueError, match=message):
            step(key, state, action, params)
    with pytest.raises(ValueError, match="action must be finite"):
        env.checked_step(key, state, jnp.array([jnp.nan, 0.0]), params)
    # The NaN guard: the zero action's move, flagged; nothing NaN in the state or observation.
    obs, guarded, reward, _, info = step(key, state, jnp.array([jnp.nan, 0.0]), params)
    _, zero, zero_reward, _, zero_info = step(key, state, jnp.zeros(2), params)
    assert bool(info["non_finite_action"]) and not bool(zero_info["non_finite_action"])
    assert bool(jnp.all(jnp.isfinite(obs)))
    assert float(guarded.x) == float(zero.x) and float(guarded.y) == float(zero.y)
    assert float(reward) == float(zero_reward)
