"""One flight core for every setting (issue 22): the five parts of a setting come from their
registries, every registered id runs on the two shells, and the phase model composes with
the multi-user setting (b-bit against brute force, imperfect CSI against eq. (5) on the true
channel with eq. (12)'s phases on the estimate), the vector env equal to the single envs."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_close
from gymnasium.envs.registration import registry
from gymnasium.utils.env_checker import check_env

import ris_uav_env  # noqa: F401  (registers the ids)
from ris_uav_env import RisUavEnv, RisUavVectorEnv, average_rate
from ris_uav_env.actions import ACTION_MODELS
from ris_uav_env.channel import Channel, distances, gains_of, optimal_phases, rate, snr_full
from ris_uav_env.multiuser import DEFAULT_USERS, UsersInstance, draw_user_channels
from ris_uav_env.objectives import OBJECTIVES
from ris_uav_env.phases import draw_estimation_error
from ris_uav_env.variants import VARIANTS, Variant, register_variant

T = 40


def _actions(env, seed, steps):
    shape = env.action_space.shape[-1:]
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (steps, *shape)).astype(np.float32)


def _fly(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    steps = []
    for a in actions:
        obs, reward, terminated, _, info = env.step(a)
        steps.append((obs, reward, info))
        if terminated:
            return steps
    raise AssertionError("the flight did not end")


def test_the_parts_have_one_registry_each():
    assert set(ACTION_MODELS) >= {"move", "move+schedule"}
    assert set(OBJECTIVES) >= {"rate", "maxmin", "sum"}
    assert VARIANTS["multiuser"].action == "move+schedule" and VARIANTS["multiuser"].objective == "maxmin"
    assert VARIANTS["paper"].action == "move" and VARIANTS["paper"].objective == "rate"


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0", "RisUavMultiUserRandom-v0"])
def test_every_registered_id_runs_on_the_two_shells(env_id):
    spec = registry[env_id]
    assert spec.entry_point.split(":")[0] == "ris_uav_env.env"
    assert spec.vector_entry_point.split(":")[0] == "ris_uav_env.vector"
    kwargs = {} if env_id == "RisUavRandom-v0" else {"T": T}
    env = gym.make(env_id, **kwargs).unwrapped
    assert isinstance(env, RisUavEnv)
    check_env(env)
    envs = gym.make_vec(env_id, num_envs=2, **kwargs)
    assert isinstance(envs, RisUavVectorEnv)
    envs.reset(seed=0)
    envs.step(envs.action_space.sample())


def test_a_new_setting_needs_no_shell_of_its_own():
    """Two users and the sum objective, registered in one call: both shells serve it, the
    vector env equal to the single envs, and the return telescopes to the sum of R-bar_k."""
    users = [[0.0, 70.0], [120.0, -40.0]]
    register_variant(
        Variant(
            "two-users-sum",
            sampler=lambda base: UsersInstance(base, users),
            observation="users",
            action="move+schedule",
            objective="sum",
        ),
        env_id="TwoUsersSum-v0",
    )
    env = gym.make("TwoUsersSum-v0", T=T)
    assert env.action_space.shape == (4,)
    steps = _fly(env, 3, _actions(env, 3, T))
    info = steps[-1][2]
    assert sum(s[1] for s in steps) == pytest.approx(info["user_rates"].sum(), rel=1e-12)
    K = 2
    envs = gym.make_vec("TwoUsersSum-v0", num_envs=K, T=T)
    actions = np.stack([_actions(env, 10 + i, T) for i in range(K)], axis=1)
    obs, _ = envs.reset(seed=3)
    singles = [gym.make("TwoUsersSum-v0", T=T) for _ in range(K)]
    assert_close(obs, np.stack([e.reset(seed=3 + i)[0] for i, e in enumerate(singles)]))
    for n in range(T):
        obs, reward, _, _, _ = envs.step(actions[n])
        for i, single in enumerate(singles):
            o, r, *_ = single.step(actions[n, i])
            assert_close(obs[i], o)
            assert_close(reward[i], r)


def test_an_objective_swaps_on_the_paper_setting():
    """``objective="sum"`` on RisUav-v0: the reward is the change of S, so the return is
    R-bar (eq. 8) itself, return scale 1."""
    register_variant(Variant("paper-sum", "paper", "paper", objective="sum"))
    env = RisUavEnv(variant="paper-sum", T=T)
    assert env.return_scale == 1
    steps = _fly(env, 0, _actions(env, 0, T))
    info = steps[-1][2]
    expected = average_rate(env.scenario, env.channel, info["trajectory"])
    assert sum(s[1] for s in steps) == pytest.approx(expected, rel=1e-12)
    assert info["objective"] == pytest.approx(expected, rel=1e-12)


def _served_links(env, steps):
    """(slot n, served user k, q[n]) of every step of a multi-user flight."""
    trajectory = steps[-1][2]["trajectory"]
    return [(n + 1, info["served"], trajectory[n]) for n, (_, _, info) in enumerate(steps)]


MULTIUSER_IDS = ["RisUavMultiUser-v0", "RisUavMultiUserRandom-v0"]
"""The fixed layout of users and the random one (users and RIS drawn at every reset)."""


@pytest.mark.parametrize("env_id", MULTIUSER_IDS)
@pytest.mark.parametrize("bits", [1, 2])
def test_multiuser_b_bit_rate_is_the_served_users_discrete_optimum_by_brute_force(env_id, bits):
    env = gym.make(env_id, T=T, M=4, phase_bits=bits)
    u = env.unwrapped
    steps = _fly(env, 5, _actions(env, 5, T))
    L = 2**bits
    thetas = np.array(list(itertools.product(range(L), repeat=4))) * (2 * np.pi / L)  # all L^M phase vectors
    served = set()
    for (n, k, (x, y)), (_, _, info) in zip(_served_links(u, steps), steps, strict=True):
        sc_k = u.user_scenarios[k]
        assert sc_k.w_G == tuple(u.users[k]) and sc_k.w_R == u.scenario.w_R and sc_k.z_R == u.scenario.z_R
        best = rate(snr_full(sc_k, u.channels[k], np.full(len(thetas), x), np.full(len(thetas), y), thetas)).max()
        assert info["rate"] == pytest.approx(float(best), rel=1e-9), (n, k)
        served.add(k)
    assert len(served) > 1  # the random scores served several users


def _layout(env_id, seed):
    """The users (U, 2) and RIS (x_R, z_R) of ``reset(seed=seed)``, drawn again from its
    stream (nothing for the fixed layout), and the generator after them."""
    rng = np.random.default_rng(seed)
    if env_id == "RisUavMultiUser-v0":
        return np.array(DEFAULT_USERS), (0.0, 40.0), rng
    users = rng.uniform((-400.0, -100.0), (400.0, 150.0), size=(4, 2))  # x_1, y_1, ..., x_U, y_U
    x_R, z_R = rng.uniform(-400.0, 400.0), rng.uniform(20.0, 60.0)
    return users, (x_R, z_R), rng


def _estimates(env_id, u, seed, eps, refresh):
    """Each user's channel estimate (slot by slot for ``refresh="slot"``), drawn again from the
    stream of ``reset(seed=seed)``: the layout, the users' channels, then each user's
    estimation error."""
    users, (x_R, z_R), rng = _layout(env_id, seed)
    np.testing.assert_array_equal(u.users, users)
    assert u.scenario.w_R == (x_R, 0.0) and u.scenario.z_R == z_R
    scenarios = [u.scenario.replace(w_G=(float(x), float(y))) for x, y in users]
    channels = draw_user_channels(scenarios, rng)
    assert all(c == d for c, d in zip(channels, u.channels, strict=True))
    slots = u.scenario.N if refresh == "slot" else None
    errors = [draw_estimation_error(sc, eps, rng, slots=slots) for sc in scenarios]
    return scenarios, channels, errors


@pytest.mark.parametrize("env_id", MULTIUSER_IDS)
@pytest.mark.parametrize("refresh", ["flight", "slot"])
def test_multiuser_csi_rate_is_the_true_channel_under_phases_set_on_the_estimate(env_id, refresh):
    eps, seed = 0.1, 8
    env = gym.make(env_id, T=T, csi_error=eps, csi_refresh=refresh)
    u = env.unwrapped
    steps = _fly(env, seed, _actions(env, seed, T))
    scenarios, channels, errors = _estimates(env_id, u, seed, eps, refresh)
    exact = gym.make(env_id, T=T)
    exact_steps = _fly(exact, seed, _actions(env, seed, T))
    np.testing.assert_array_equal(exact.unwrapped.users, u.users)  # the layout is drawn before the channels
    for (n, k, (x, y)), (_, _, info) in zip(_served_links(u, steps), steps, strict=True):
        e = errors[k][n - 1] if refresh == "slot" else errors[k]
        estimate = Channel(h_tilde=channels[k].h_tilde + e[0], h_rg=channels[k].h_rg + e[1:])
        theta = optimal_phases(scenarios[k], estimate, x, y)  # eq. (12) on the estimate
        assert info["rate"] == pytest.approx(float(rate(snr_full(scenarios[k], channels[k], x, y, theta))), rel=1e-9)
    # Phases set on an estimate never beat eq. (12) on the true channel at the same points.
    assert all(s[2]["rate"] <= e[2]["rate"] * (1 + 1e-12) for s, e in zip(steps, exact_steps, strict=True))


def test_multiuser_random_phases_are_one_ris_configuration_for_every_user():
    """``phase_mode="random"``: one unconfigured RIS, its phases drawn once per flight after
    the users' channels; the served user's rate is eq. (5) with them."""
    env = gym.make("RisUavMultiUser-v0", T=T, phase_mode="random")
    u = env.unwrapped
    steps = _fly(env, 6, _actions(env, 6, T))
    rng = np.random.default_rng(6)
    draw_user_channels(u.user_scenarios, rng)
    theta = rng.uniform(0.0, 2 * np.pi, size=u.scenario.M)
    assert all(np.array_equal(state, theta) for state in u.theta)
    for (n, k, (x, y)), (_, _, info) in zip(_served_links(u, steps), steps, strict=True):
        expected = rate(snr_full(u.user_scenarios[k], u.channels[k], x, y, theta))
        assert info["rate"] == pytest.approx(float(expected), rel=1e-12), (n, k)


@pytest.mark.parametrize("env_id", MULTIUSER_IDS)
@pytest.mark.parametrize(
    "kwargs",
    [{}, {"phase_bits": 1}, {"csi_error": 0.1}, {"csi_error": 0.1, "csi_refresh": "slot"}, {"phase_mode": "random"}],
)
def test_multiuser_vector_env_with_a_phase_model_equals_the_single_envs(env_id, kwargs):
    K = 3
    envs = gym.make_vec(env_id, num_envs=K, T=T, M=8, **kwargs)
    singles = [gym.make(env_id, T=T, M=8, **kwargs) for _ in range(K)]
    actions = np.stack([_actions(singles[0], 20 + i, T) for i in range(K)], axis=1)
    obs, _ = envs.reset(seed=40)
    assert_close(obs, np.stack([e.reset(seed=40 + i)[0] for i, e in enumerate(singles)]))
    for n in range(T):
        obs, reward, terminated, _, info = envs.step(actions[n])
        for i, single in enumerate(singles):
            o, r, t, _, inf = single.step(actions[n, i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-7)
            assert reward[i] == pytest.approx(r, rel=1e-9, abs=1e-15)
            assert info["rate"][i] == pytest.approx(inf["rate"], rel=1e-9)
            assert info["served"][i] == inf["served"] and terminated[i] == t
            if t:
                np.testing.assert_allclose(info["user_rates"][i], inf["user_rates"], rtol=1e-9)
    users = envs.unwrapped.users
    for i, single in enumerate(singles):
        assert_close(users[i] if users.ndim == 3 else users, single.unwrapped.users)


def test_a_served_users_snr_is_eq13_also_away_from_the_observed_position():
    """The served link reads the SNRs the observation computed at q[n]; anywhere else it
    computes eq. (13) itself: both equal ``multiuser.user_snr``, for one flight and for K."""
    from ris_uav_env.multiuser import user_snr

    env = RisUavEnv(variant="multiuser", T=T)
    env.reset(seed=2)
    envs = RisUavVectorEnv(num_envs=3, variant="multiuser", T=T)
    envs.reset(seed=2)
    sc, users = env.scenario, env.users
    A, B = gains_of(sc, np.array([c.h_tilde for c in env.channels]), np.stack([c.h_rg for c in env.channels]))
    for x, y in [env.scenario.q_0, (120.0, -35.0)]:
        expected_single = user_snr(sc, users.tolist(), A.tolist(), B.tolist(), x, y)
        for k in range(env.U):
            link, snr = env._serve(env.scenario, k, 1)
            d_UG, d_UR = distances(link, x, y)
            assert snr(x, y, d_UG, d_UR, 1) == expected_single[k]
        served = np.array([0, 3, 1])
        link, snr = envs._serve(envs.scenarios, served, 1)
        xs, ys = np.full(3, x), np.full(3, y)
        d_UG, d_UR = distances(link, xs, ys)
        A_K, B_K = gains_of(sc, envs._population.h_tilde, envs._population.h_rg)
        expected = user_snr(sc, users, A_K, B_K, xs, ys)[np.arange(3), served]
        np.testing.assert_array_equal(snr(xs, ys, d_UG, d_UR, 1), expected)


def test_a_random_layout_is_drawn_at_reset_and_observed():
    """``RisUavMultiUserRandom-v0``: U users uniform in the region, then the RIS, from the
    env's generator; the observation carries them (``RandomUsersObservation``) and the
    served user's link is eq. (13) in the drawn layout."""
    env = gym.make("RisUavMultiUserRandom-v0", T=T, U=3, x_G_range=(-200.0, 200.0), y_G_range=(0.0, 100.0))
    u = env.unwrapped
    assert env.action_space.shape == (5,) and env.observation_space.shape == (6 + 7 * 3,)
    layouts = set()
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        users = rng.uniform((-200.0, 0.0), (200.0, 100.0), size=(3, 2))
        x_R, z_R = rng.uniform(-400.0, 400.0), rng.uniform(20.0, 60.0)
        np.testing.assert_array_equal(u.users, users)
        assert (u.scenario.w_R, u.scenario.z_R) == ((x_R, 0.0), z_R)
        names = u._observer.names
        L, (c_x, c_y) = 500.0, (0.0, 20.0)  # half of |qF - q0| and its midpoint, m
        for k in range(3):
            assert obs[names.index(f"user_x_{k}")] == np.float32((users[k, 0] - c_x) / L)
            assert obs[names.index(f"user_y_{k}")] == np.float32((users[k, 1] - c_y) / L)
        assert obs[names.index("ris_x")] == np.float32((x_R - c_x) / L)
        assert obs[names.index("ris_height")] == np.float32(z_R / 80.0)
        assert env.observation_space.contains(obs)
        layouts.add(tuple(users.ravel()))
        steps = _fly(env, seed, _actions(env, seed, T))
        for (_, k, (x, y)), (_, _, info) in zip(_served_links(u, steps), steps, strict=True):
            sc_k = u.scenario.replace(w_G=tuple(users[k]))
            theta = optimal_phases(sc_k, u.channels[k], x, y)  # eq. (12) for the served user
            assert info["rate"] == pytest.approx(float(rate(snr_full(sc_k, u.channels[k], x, y, theta))), rel=1e-10)
    assert len(layouts) == 2


def test_a_random_layout_is_pinned_by_a_reset_option():
    """``options={"scenario": {"users", "w_R", "z_R"}}`` pins the layout (any subset; the rest
    is drawn as without it); a layout outside the ranges raises before anything changes."""
    env = gym.make("RisUavMultiUserRandom-v0", T=T)
    u = env.unwrapped
    users = [[-100.0, 0.0], [0.0, 50.0], [100.0, 0.0], [200.0, 100.0]]
    env.reset(seed=4)
    drawn = (u.users.copy(), u.scenario)
    obs, _ = env.reset(seed=4, options={"scenario": {"users": users}})
    np.testing.assert_array_equal(u.users, users)
    assert u.scenario == drawn[1]  # the RIS drawn as without the pin
    envs = gym.make_vec("RisUavMultiUserRandom-v0", num_envs=2, T=T)
    vector_obs, _ = envs.reset(seed=4, options={"scenario": {"users": users}})
    assert_close(vector_obs[0], obs)
    env.reset(seed=4, options={"scenario": {"w_R": (10.0, 0.0), "z_R": 30.0}})
    np.testing.assert_array_equal(u.users, drawn[0])
    assert (u.scenario.w_R, u.scenario.z_R) == ((10.0, 0.0), 30.0)
    before = (u.users.copy(), u.scenario, u.channels)
    for bad, message in [
        ({"users": [[0.0, 0.0]]}, "U = 4"),
        ({"users": [[0.0, 0.0]] * 3 + [[900.0, 0.0]]}, "user 3: x_G = 900"),
        ({"z_R": 90.0}, "z_R"),
        ({"w_R": (0.0, 5.0)}, "y_R = 0"),
        ({"T": 100.0}, "unknown field"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(seed=5, options={"scenario": bad})
        with pytest.raises(ValueError, match=message):
            envs.reset(seed=5, options={"scenario": bad})
    assert np.array_equal(u.users, before[0]) and u.scenario == before[1] and u.channels == before[2]
    with pytest.raises(ValueError, match="sets w_R in every flight"):
        gym.make("RisUavMultiUserRandom-v0", w_R=(0.0, 0.0))
    with pytest.raises(ValueError, match="U = 0"):
        gym.make("RisUavMultiUserRandom-v0", U=0)
    with pytest.raises(ValueError, match="unknown reset option"):
        gym.make("RisUavMultiUser-v0", T=T).reset(options={"scenario": {"users": users}})


def _brute_force_on_estimate(sc, channel, estimate, x, y, L):
    """The true channel's rate under the b-bit phase vector best on the estimate: all L^M
    phase vectors (M = 4) tried on the estimate, the winner's eq. (5) on the true channel."""
    thetas = np.array(list(itertools.product(range(L), repeat=sc.M))) * (2 * np.pi / L)
    xs, ys = np.full(len(thetas), x), np.full(len(thetas), y)
    best = thetas[np.argmax(snr_full(sc, estimate, xs, ys, thetas))]
    return float(rate(snr_full(sc, channel, x, y, best)))


@pytest.mark.parametrize("env_id", ["RisUav-v0", *MULTIUSER_IDS])
def test_a_b_bit_ris_set_on_the_estimate_by_brute_force(env_id):
    """``phase_bits`` with ``csi_error``: the b-bit optimum on the estimate (the same estimate
    as ``csi_error`` alone draws), the true channel's rate with it; the vector env equals the
    single envs; a fresh estimate every slot is refused with one line."""
    bits, eps, seed = 1, 0.2, 3
    env = gym.make(env_id, T=T, M=4, phase_bits=bits, csi_error=eps)
    u = env.unwrapped
    assert u.phase_model.name == "1-bit optimal on csi 0.2"
    actions = _actions(env, seed, T)
    steps = _fly(env, seed, actions)
    csi = gym.make(env_id, T=T, M=4, csi_error=eps)
    csi_steps = _fly(csi, seed, actions)
    for (obs, _, _), (csi_obs, _, _) in zip(steps, csi_steps, strict=True):
        np.testing.assert_array_equal(obs[:4], csi_obs[:4])  # the same estimate observed, the same moves
    if env_id == "RisUav-v0":
        trajectory = steps[-1][2]["trajectory"]
        links = [(n + 1, 0, trajectory[n]) for n in range(T)]
        scenarios, channels, states = [u.scenario], [u.channel], [u.theta]
    else:
        links = _served_links(u, steps)
        scenarios, channels, states = u.user_scenarios, u.channels, u.theta
    for (n, k, (x, y)), (_, _, info) in zip(links, steps, strict=True):
        e = states[k]
        estimate = Channel(h_tilde=channels[k].h_tilde + e[0], h_rg=channels[k].h_rg + e[1:])
        expected = _brute_force_on_estimate(scenarios[k], channels[k], estimate, x, y, 2**bits)
        assert info["rate"] == pytest.approx(expected, rel=1e-9), (n, k)
    K = 2
    envs = gym.make_vec(env_id, num_envs=K, T=T, M=4, phase_bits=bits, csi_error=eps)
    singles = [gym.make(env_id, T=T, M=4, phase_bits=bits, csi_error=eps) for _ in range(K)]
    envs.reset(seed=seed)
    for i, single in enumerate(singles):
        single.reset(seed=seed + i)
    for n in range(T):
        a = np.stack([actions[n]] * K)
        _, reward, _, _, info = envs.step(a)
        for i, single in enumerate(singles):
            _, r, _, _, inf = single.step(a[i])
            assert info["rate"][i] == pytest.approx(inf["rate"], rel=1e-12) and reward[i] == pytest.approx(r, rel=1e-9)
    with pytest.raises(ValueError, match='csi_refresh = "slot" is not supported'):
        gym.make(env_id, phase_bits=bits, csi_error=eps, csi_refresh="slot")
    from ris_uav_env.phases import phase_model

    assert phase_model(u.phase_model.name).name == u.phase_model.name  # the name reads back


def test_the_random_layout_composition_records_first_draw_is_reproduced():
    """``results/multiuser/composition/random_layouts``: the hover heuristic's design for the
    first validation draw's layout, flown continuous and quantised after to 1 bit."""
    import json
    from pathlib import Path

    from baselines import composition

    path = Path(__file__).resolve().parents[1] / "results/multiuser/composition/random_layouts/composition.json"
    record = json.loads(path.read_text())
    first = record["draws_records"][0]
    env_id, seed, T = record["env_id"], first["seed"], first["T"]
    assert env_id == "RisUavMultiUserRandom-v0"
    design = composition.hover_heuristic(composition.flight_of(composition.make_env(env_id, T=T), seed))
    flown = composition.fly(composition.make_env(env_id, T=T), seed, design)
    assert flown.min_rate == pytest.approx(first["continuous"]["hover heuristic"]["min_rate"], rel=1e-12)
    flown = composition.fly(composition.make_env(env_id, T=T, phase_bits=1), seed, design)
    assert flown.min_rate == pytest.approx(first["bits"]["1"]["hover heuristic"]["min_rate"], rel=1e-12)


@pytest.mark.parametrize("env_id", MULTIUSER_IDS)
def test_the_observed_rates_of_one_flight_are_eq13_bit_for_bit(env_id):
    """``UserFlight.observed_shares`` (one loop over the users, the single env's hot path)
    gives the SNRs of ``user_snr`` exactly and r_k / (1 + r_k) of ``channel.rate``'s rates."""
    from ris_uav_env.multiuser import user_snr

    env = gym.make(env_id, T=T).unwrapped
    for seed in (0, 1):
        env.reset(seed=seed)
        flight = env._observer._rates.__self__
        A, B = gains_of(
            env.scenario, np.array([c.h_tilde for c in env.channels]), np.stack([c.h_rg for c in env.channels])
        )
        for x, y in [env.scenario.q_0, (120.0, -35.0), (0.1, 400.0)]:
            shares = flight.observed_shares(x, y)
            expected = user_snr(env.scenario, env.users.tolist(), A.tolist(), B.tolist(), x, y)
            assert flight._snr_at[2] == expected
            assert shares == [r / (1.0 + r) for r in (rate(g) for g in expected)]


@pytest.mark.parametrize("env_id", MULTIUSER_IDS)
def test_multiuser_observation_reads_each_slots_estimate_under_slot_refresh(env_id):
    """``csi_refresh="slot"`` with several users: in slot n the observation's gains and the
    users' rates r_k are those of each user's slot-n estimate (as with one user), never the
    true channel; the vector env observes the same."""
    from ris_uav_env.observation import channel_features

    eps, seed = 0.2, 11
    env = gym.make(env_id, T=T, csi_error=eps, csi_refresh="slot")
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    scenarios, channels, errors = _estimates(env_id, u, seed, eps, "slot")
    names = u._observer.names
    envs = gym.make_vec(env_id, num_envs=1, T=T, csi_error=eps, csi_refresh="slot")
    vector_obs, _ = envs.reset(seed=seed)
    actions = _actions(env, seed, T)
    for n in range(1, T + 1):
        q = u.trajectory[-1]
        for k, sc_k in enumerate(scenarios):
            e = errors[k][n - 1]
            estimate = Channel(h_tilde=channels[k].h_tilde + e[0], h_rg=channels[k].h_rg + e[1:])
            c_A, c_B = channel_features(sc_k, estimate.h_tilde, estimate.h_rg)
            assert obs[names.index(f"gain_A_{k}")] == pytest.approx(c_A, rel=1e-6)
            assert obs[names.index(f"gain_B_{k}")] == pytest.approx(c_B, rel=1e-6)
            theta = optimal_phases(sc_k, estimate, *q)  # eq. (12): the estimate's own rate, eq. (13)
            r = float(rate(snr_full(sc_k, estimate, *q, theta)))
            assert obs[names.index(f"rate_{k}")] == pytest.approx(r / (1 + r), rel=1e-6)
        np.testing.assert_allclose(vector_obs[0], obs, rtol=1e-6, atol=1e-7)
        if n < T:
            obs, *_ = env.step(actions[n - 1])
            vector_obs, *_ = envs.step(actions[n - 1][None])
