"""Moving ground users (``ris_uav_env.mobility``): motion models, per-slot geometry against a
direct computation, ``user_speed = 0`` equal to today's env, the ``user_path`` option, the
single/vector equivalence and the baselines of ``baselines.mobility`` (no peeking included)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_close
from gymnasium.utils.env_checker import check_env

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines import mobility as bm
from ris_uav_env.channel import Channel, optimal_phases, snr_full
from ris_uav_env.mobility import (
    SPEED_CAP,
    UserMotion,
    draw_paths,
    evolve_fading,
    gauss_markov_path,
    random_waypoint_path,
    velocities,
)
from ris_uav_env.scenario import Scenario

IDS = {
    "RisUav-v0": {"T": 60},
    "RisUavRandom-v0": {"T_range": (50, 70)},
    "RisUavMultiUser-v0": {"T": 60},
}


def _make(env_id: str, **kwargs: object) -> gym.Env:
    return gym.make(env_id, **IDS[env_id], **kwargs)


def _actions(env: gym.Env, steps: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, env.action_space.shape) for _ in range(steps)]


# ------------------------------------------------------------------ motion models
def test_gauss_markov_stays_in_region_under_the_cap_and_has_the_mean_speed() -> None:
    motion = UserMotion(user_speed=3.0, motion_memory=0.8, user_region=((-100.0, 100.0), (-50.0, 50.0)))
    path = gauss_markov_path(motion, np.array([0.0, 0.0]), 20000, 1.0, np.random.default_rng(1))
    assert path.shape == (20000, 2) and np.array_equal(path[0], [0.0, 0.0])
    assert motion.inside(path)
    speed = np.hypot(*np.diff(path, axis=0).T)
    assert speed.max() <= SPEED_CAP * 3.0 + 1e-9
    # Reflections fold some steps, so the mean step is at most the stationary mean speed.
    assert 0.9 * 3.0 < speed.mean() <= 3.0 * 1.02


def test_gauss_markov_velocity_has_the_memory() -> None:
    # A region too large to reach: no reflections, so the steps are the AR(1) velocities.
    a = 0.7
    motion = UserMotion(user_speed=1.0, motion_memory=a, user_region=((-1e7, 1e7), (-1e7, 1e7)))
    v = np.diff(gauss_markov_path(motion, np.zeros(2), 40000, 1.0, np.random.default_rng(2)), axis=0)
    lag1 = np.mean(v[1:] * v[:-1]) / np.mean(v * v)
    assert lag1 == pytest.approx(a, abs=0.02)
    # Stationary per-axis variance sigma^2 = (2 / pi) v^2.
    assert np.mean(v * v) == pytest.approx(2 / math.pi, rel=0.05)


def test_random_waypoint_moves_at_the_speed_towards_uniform_waypoints() -> None:
    motion = UserMotion(user_speed=4.0, user_motion="random_waypoint", user_region=((0.0, 50.0), (0.0, 30.0)))
    path = random_waypoint_path(motion, np.array([10.0, 10.0]), 3000, 0.5, np.random.default_rng(3))
    assert motion.inside(path)
    step = np.hypot(*np.diff(path, axis=0).T)
    assert step.max() <= 4.0 * 0.5 + 1e-9
    # Full-speed steps except in the slots that land on a waypoint.
    assert np.mean(np.isclose(step, 2.0)) > 0.9


def test_fixed_users_draw_nothing() -> None:
    rng = np.random.default_rng(4)
    state = rng.bit_generator.state
    starts = np.array([[0.0, 70.0], [5.0, 5.0]])
    path = draw_paths(UserMotion(), starts, 7, 1.0, rng)
    assert path.shape == (7, 2, 2) and np.all(path == starts)
    assert rng.bit_generator.state == state
    h = np.array([1 + 1j, 2j])
    assert np.array_equal(evolve_fading(h, 1.0, rng, 5), np.broadcast_to(h, (5, 2)))
    assert rng.bit_generator.state == state


def test_fading_is_the_ar1_of_its_innovations() -> None:
    corr = 0.6
    h = np.array([0.3 - 0.2j, 1.1 + 0.5j])
    out = evolve_fading(h, corr, np.random.default_rng(5), 6)
    rng = np.random.default_rng(5)
    w = (rng.standard_normal((5, 2)) + 1j * rng.standard_normal((5, 2))) / np.sqrt(2)
    expected = [h]
    for n in range(5):
        expected.append(corr * expected[-1] + math.sqrt(1 - corr**2) * w[n])
    np.testing.assert_allclose(out, np.array(expected), rtol=1e-14)


def test_velocities_are_backward_differences() -> None:
    path = np.array([[[0.0, 0.0]], [[1.0, 2.0]], [[4.0, 2.0]]])
    np.testing.assert_array_equal(velocities(path, 0.5)[:, 0], [[0, 0], [2, 4], [6, 0]])


def test_bad_motion_arguments_raise() -> None:
    for kwargs in (
        {"user_speed": -1.0},
        {"user_speed": float("nan")},
        {"user_motion": "levy"},
        {"motion_memory": 1.0},
        {"fading_corr": 1.5},
        {"user_region": ((0, 0), (0, 1))},
        {"user_speed": True},
    ):
        with pytest.raises(ValueError):
            gym.make("RisUav-v0", **kwargs)
    with pytest.raises(ValueError, match="optimal phases"):
        gym.make("RisUav-v0", user_speed=1.0, phase_bits=1)
    with pytest.raises(ValueError, match="outside"):
        gym.make("RisUav-v0", user_speed=1.0, user_region=((100, 200), (0, 100)))


# --------------------------------------------------------- per-slot geometry, direct
def _eq4(sc: Scenario, w: np.ndarray, nlos: np.ndarray) -> np.ndarray:
    """Eq. (4) written out at the user position w."""
    d_RG = math.sqrt((sc.w_R[0] - w[0]) ** 2 + (sc.w_R[1] - w[1]) ** 2 + sc.z_R**2)
    phi = (w[0] - sc.w_R[0]) / d_RG
    a = np.exp(-2j * np.pi * sc.d_over_lambda * phi * np.arange(sc.M))
    return math.sqrt(sc.rho * d_RG**-sc.alpha) * (
        math.sqrt(sc.beta / (1 + sc.beta)) * a + math.sqrt(1 / (1 + sc.beta)) * nlos
    )


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavRandom-v0"])
def test_slot_rates_follow_the_user(env_id: str) -> None:
    """Each slot's reward is eq. (5) in full, with the phases of eq. (12), for the channel of
    eq. (4) at the user's current position (NLoS part as drawn: fading frozen)."""
    env = _make(env_id, user_speed=6.0)
    env.reset(seed=11)
    u = env.unwrapped
    sc = u.scenario
    h_rg0 = u.channel.h_rg
    d_RG0 = math.dist(sc.w_R, sc.w_G)
    d_RG0 = math.hypot(d_RG0, sc.z_R)
    phi0 = (sc.w_G[0] - sc.w_R[0]) / d_RG0
    a0 = np.exp(-2j * np.pi * sc.d_over_lambda * phi0 * np.arange(sc.M))
    nlos = (h_rg0 / math.sqrt(sc.rho * d_RG0**-sc.alpha) - math.sqrt(sc.beta / (1 + sc.beta)) * a0) / math.sqrt(
        1 / (1 + sc.beta)
    )
    path = u.user_path
    assert path.shape == (sc.N, 2) and np.array_equal(path[0], sc.w_G)
    assert np.max(np.abs(np.diff(path, axis=0))) > 0
    for n, action in enumerate(_actions(env, sc.N)):
        q = u.trajectory[-1]
        _, reward, _, _, info = env.step(action)
        np.testing.assert_array_equal(info["user_position"], path[n])
        sc_n = sc.replace(w_G=(float(path[n, 0]), float(path[n, 1])))
        channel_n = Channel(h_tilde=u.channel.h_tilde, h_rg=_eq4(sc, path[n], nlos))
        theta = optimal_phases(sc_n, channel_n, q[0], q[1])
        expected = math.log2(1 + float(snr_full(sc_n, channel_n, q[0], q[1], theta)))
        assert reward == pytest.approx(expected, rel=1e-9)
        assert info["d_UG"] == pytest.approx(math.sqrt(sc.z_U**2 + (q[0] - path[n, 0]) ** 2 + (q[1] - path[n, 1]) ** 2))


def test_several_users_rates_follow_each_user() -> None:
    env = _make("RisUavMultiUser-v0", user_speed=6.0, user_motion="random_waypoint")
    env.reset(seed=12)
    u = env.unwrapped
    sc = u.scenario
    path = u.user_path
    assert path.shape == (sc.N, u.U, 2)
    for n, action in enumerate(_actions(env, sc.N)):
        q = u.trajectory[-1]
        _, _, _, _, info = env.step(action)
        k = info["served"]
        # The served user's link as a one-user flight drawn at its first position, then moved.
        single = sc.replace(w_G=tuple(path[0, k]))
        d_RG0 = math.hypot(math.dist(sc.w_R, path[0, k]), sc.z_R)
        a0 = np.exp(-2j * np.pi * sc.d_over_lambda * (path[0, k, 0] - sc.w_R[0]) / d_RG0 * np.arange(sc.M))
        h_rg0 = u.channels[k].h_rg
        nlos = (h_rg0 / math.sqrt(sc.rho * d_RG0**-sc.alpha) - math.sqrt(sc.beta / (1 + sc.beta)) * a0) / math.sqrt(
            1 / (1 + sc.beta)
        )
        sc_n = single.replace(w_G=tuple(path[n, k]))
        channel_n = Channel(h_tilde=u.channels[k].h_tilde, h_rg=_eq4(sc, path[n, k], nlos))
        theta = optimal_phases(sc_n, channel_n, q[0], q[1])
        expected = math.log2(1 + float(snr_full(sc_n, channel_n, q[0], q[1], theta)))
        assert info["rate"] == pytest.approx(expected, rel=1e-9)


# ------------------------------------------------------------ user_speed = 0 is today's
@pytest.mark.parametrize("env_id", list(IDS))
def test_speed_zero_is_todays_env(env_id: str) -> None:
    today = _make(env_id)
    still = _make(env_id, user_speed=0.0, fading_corr=1.0, user_motion="random_waypoint")
    assert still.observation_space == today.observation_space
    for seed in (0, 1):
        o1, i1 = today.reset(seed=seed)
        o2, i2 = still.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        assert i1 == i2
        for action in _actions(today, 200, seed):
            s1 = today.step(action)
            s2 = still.step(action)
            np.testing.assert_array_equal(s1[0], s2[0])
            assert s1[1:4] == s2[1:4]
            assert s1[4].keys() == s2[4].keys()
            if s1[2]:
                break
        # The same stream consumed: the next draws agree.
        assert today.unwrapped.np_random.random() == still.unwrapped.np_random.random()


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavMultiUser-v0"])
def test_a_still_path_through_the_moving_machinery_gives_todays_rewards(env_id: str) -> None:
    today = _make(env_id)
    today.reset(seed=3)
    path = today.unwrapped.user_path
    moved = _make(env_id)
    moved.reset(seed=3, options={"user_path": path})
    today.reset(seed=3)
    for action in _actions(today, 60):
        o1, r1, *_ = today.step(action)
        o2, r2, _, _, info = moved.step(action)
        assert r2 == pytest.approx(r1, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(o2, o1, rtol=1e-6, atol=1e-7)
        assert "user_position" in info


# ---------------------------------------------------------------- observation, option
@pytest.mark.parametrize("env_id", list(IDS))
def test_observation_carries_current_positions_and_velocities(env_id: str) -> None:
    env = _make(env_id, user_speed=4.0, fading_corr=0.95)
    base = _make(env_id)
    U = env.unwrapped.U
    assert env.observation_space.shape[0] == base.observation_space.shape[0] + 4 * U
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=7)
    u = env.unwrapped
    path = u.user_path.reshape(u.scenario.N, U, 2)
    L = 0.5 * u.scenario.span
    c = 0.5 * (np.array(u.scenario.q_0) + np.array(u.scenario.q_F))
    v_max = u.scenario.v_max
    for n, action in enumerate(_actions(env, u.scenario.N)):
        assert env.observation_space.contains(obs)
        users = obs[-4 * U :].reshape(U, 4)
        np.testing.assert_allclose(users[:, :2], (path[n] - c) / L, rtol=1e-6, atol=1e-6)
        v = (path[n] - path[n - 1]) if n > 0 else np.zeros((U, 2))
        np.testing.assert_allclose(users[:, 2:], np.clip(v / u.scenario.delta_t / v_max, -1, 1), rtol=1e-6, atol=1e-6)
        obs, _, term, _, _ = env.step(action)
        if term:
            break


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavMultiUser-v0"])
def test_the_observation_never_reads_the_future_path(env_id: str) -> None:
    env = _make(env_id, user_speed=3.0)
    env.reset(seed=2)
    path = env.unwrapped.user_path
    other = path.copy()
    other[30:] += 5.0
    runs = []
    for p in (path, other):
        obs, _ = env.reset(seed=2, options={"user_path": p})
        seen = [obs]
        for action in _actions(env, 30):
            seen.append(env.step(action)[0])
        runs.append(np.array(seen))
    np.testing.assert_array_equal(runs[0][:30], runs[1][:30])  # up to slot 30's observation
    assert not np.array_equal(runs[0][30], runs[1][30])


def test_user_path_option_is_validated_and_leaves_the_env_unchanged() -> None:
    env = _make("RisUav-v0", user_speed=2.0)
    env.reset(seed=0)
    env.step(np.zeros(2))
    N = env.unwrapped.scenario.N
    good = env.unwrapped.user_path
    state = env.unwrapped.np_random.bit_generator.state
    trajectory = env.unwrapped.trajectory
    bad = [
        np.zeros((N - 1, 2)),
        np.zeros((N, 3)),
        np.full((N, 2), np.nan),
        "path",
        good + np.array([1000.0, 0.0]),  # outside the region
        np.stack([np.arange(N) * 10.0 - 300.0, np.full(N, 70.0)], axis=1),  # 10 m/s, above the cap of 8
    ]
    for value in bad:
        with pytest.raises(ValueError, match="user_path"):
            env.reset(seed=5, options={"user_path": value})
        assert env.unwrapped.np_random.bit_generator.state == state
        np.testing.assert_array_equal(env.unwrapped.trajectory, trajectory)
    with pytest.raises(ValueError, match="pin it"):
        _make("RisUavRandom-v0").reset(options={"user_path": np.zeros((60, 2))})
    env = _make("RisUavRandom-v0", user_speed=1.0)
    env.reset(seed=1, options={"scenario": {"T": 55, "w_G": (0.0, 0.0)}, "user_path": np.zeros((55, 2))})
    assert env.unwrapped.user_path.shape == (55, 2)
    env.unwrapped.user_path[:] = 1.0  # a copy
    assert np.all(env.unwrapped.user_path == 0.0)


def test_installed_path_keeps_the_fading_draws() -> None:
    env = _make("RisUav-v0", user_speed=2.0, fading_corr=0.5)
    env.reset(seed=4)
    drawn = env.unwrapped.user_path
    rewards = [env.step(a)[1] for a in _actions(env, 60)]
    env.reset(seed=4, options={"user_path": drawn})
    again = [env.step(a)[1] for a in _actions(env, 60)]
    assert rewards == again


# ------------------------------------------------------------ single / vector equivalence
@pytest.mark.parametrize("env_id", list(IDS))
@pytest.mark.parametrize(
    "kwargs", [{"user_speed": 3.0}, {"user_speed": 2.0, "user_motion": "random_waypoint", "fading_corr": 0.9}]
)
def test_vector_env_equals_single_envs(env_id: str, kwargs: dict) -> None:
    K = 3
    vec = gym.make_vec(env_id, num_envs=K, vectorization_mode="vector_entry_point", **IDS[env_id], **kwargs)
    singles = [_make(env_id, **kwargs) for _ in range(K)]
    obs, info = vec.reset(seed=20)
    for i, env in enumerate(singles):
        o, i_info = env.reset(seed=20 + i)
        assert_close(obs[i], o)
        assert_close(info["user_position"][i], i_info["user_position"])
    paths = vec.unwrapped.user_paths
    for i, env in enumerate(singles):
        assert_close(paths[i], env.unwrapped.user_path)
    rng = np.random.default_rng(0)
    done = [False] * K
    for _ in range(75):
        actions = rng.uniform(-1, 1, (K, *vec.single_action_space.shape))
        obs, reward, _, _, info = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                continue
            o, r, term, _, i_info = env.step(actions[i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-7)
            assert reward[i] == pytest.approx(r, rel=1e-12)  # NumPy and Python float powers: an ulp
            assert_close(info["user_position"][i], i_info["user_position"])
            done[i] = term
        if all(done):
            break
    assert all(done)


def test_vector_env_installs_one_path_per_sub_env() -> None:
    vec = gym.make_vec("RisUav-v0", num_envs=2, vectorization_mode="vector_entry_point", T=60, user_speed=1.0)
    paths = [np.full((60, 2), [0.0, 70.0]), None]
    vec.reset(seed=0, options={"user_path": paths})
    got = vec.unwrapped.user_paths
    np.testing.assert_array_equal(got[0], paths[0])
    assert np.any(got[1] != got[1][0])
    with pytest.raises(ValueError, match="user_path"):
        vec.reset(seed=0, options={"user_path": np.zeros((59, 2))})


# ------------------------------------------------------------------------- baselines
def _flight(env_id: str, seed: int, speed: float = 5.0) -> tuple:
    env = gym.make(env_id, T=60, user_speed=speed)
    env.reset(seed=seed)
    u = env.unwrapped
    channel = u.channel if u.users is None else u.channels
    return env, u.scenario, channel, u.user_path


def _fly(env: gym.Env, seed: int, path: np.ndarray, result: bm.MobilityResult) -> float:
    """The result's trajectory and schedule flown in the env on the same path: its objective."""
    env.reset(seed=seed, options={"user_path": path})
    u = env.unwrapped
    q = result.trajectory
    total = 0.0
    for n in range(len(q)):
        move = (q[n + 1] - q[n]) / u.scenario.D if n + 1 < len(q) else np.zeros(2)
        action = move if u.users is None else np.concatenate([move, np.eye(u.U)[result.schedule[n]]])
        total += env.step(action)[1]
    return total / u.return_scale


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavMultiUser-v0"])
def test_baselines_score_what_the_env_pays(env_id: str) -> None:
    env, sc, channel, path = _flight(env_id, 1)
    results = {f.__name__: f(sc, channel, path) for f in (bm.open_loop, bm.track, bm.genie)}
    results["mpc"] = bm.mpc(sc, channel, path, k=1 if env_id == "RisUav-v0" else 10)
    for result in results.values():
        assert result.trajectory.shape == (sc.N, 2)
        assert _fly(env, 1, path, result) == pytest.approx(result.average_rate, rel=1e-9)
    # The genie refines the open-loop and track designs on the true path: never below them.
    assert results["genie"].average_rate >= max(results["open_loop"].average_rate, results["track"].average_rate)


# The several-users case: the slow tier (seconds of MPC).
@pytest.mark.parametrize("env_id", ["RisUav-v0", pytest.param("RisUavMultiUser-v0", marks=pytest.mark.slow)])
def test_mpc_does_not_peek(env_id: str) -> None:
    """Change the path after slot n: MPC's decisions up to slot n (positions q[1..n+1] and the
    schedule of slots 1..n) are unchanged, and it does react afterwards."""
    _, sc, channel, path = _flight(env_id, 2)
    n = 25
    other = path.copy()
    other[n:] = path[n - 1] + np.linspace(1.0, 40.0, sc.N - n).reshape(-1, *([1] * (path.ndim - 1)))
    k = 1 if env_id == "RisUav-v0" else 5
    a = bm.mpc(sc, channel, path, k=k, prediction="extrapolate")
    b = bm.mpc(sc, channel, other, k=k, prediction="extrapolate")
    np.testing.assert_array_equal(a.trajectory[: n + 1], b.trajectory[: n + 1])
    np.testing.assert_array_equal(a.schedule[:n], b.schedule[:n])
    assert not np.array_equal(a.trajectory, b.trajectory)
    t1, t2 = bm.track(sc, channel, path), bm.track(sc, channel, other)
    np.testing.assert_array_equal(t1.trajectory[: n + 1], t2.trajectory[: n + 1])
    assert not np.array_equal(t1.trajectory, t2.trajectory)


def test_track_of_still_users_is_about_the_hover_heuristic() -> None:
    """At speed 0 the re-aimed cyclic heuristic flies the heuristic's route at v_max: its min
    rate is about the heuristic's (within 2%: it arrives earlier, and its timing follows the plan)."""
    from baselines.multiuser import Flight, hover_heuristic

    _, sc, channels, path = _flight("RisUavMultiUser-v0", 3, speed=0.0)
    heuristic = hover_heuristic(Flight(sc, path[0], channels))
    assert bm.track(sc, channels, path).average_rate >= 0.98 * heuristic.min_rate


def test_baseline_inputs_are_checked() -> None:
    _, sc, channel, path = _flight("RisUav-v0", 0)
    with pytest.raises(ValueError, match="user_path"):
        bm.open_loop(sc, channel, path[:-1])
    with pytest.raises(ValueError, match="prediction"):
        bm.mpc(sc, channel, path, prediction="oracle")
    with pytest.raises(ValueError, match="k = "):
        bm.mpc(sc, channel, path, k=0)


# -------------------------------------------------------------------------- commands
@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_sweep_and_figure_commands(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    """``ris-uav compare`` and ``figures`` of a moving-users setting: the sweep's rows are the
    baselines on the env's draws; the figure flies a policy on the very same draws."""
    import json
    from pathlib import Path

    from agents.cli import main
    from agents.evaluate import fly_moving
    from agents.policy import load_policy
    from baselines.mobility.sweep import draw

    out = Path(str(tmp_path))
    env_kwargs = ["T_range=(42,42)", "user_speed=1"]
    setting = ["--env", "RisUavRandom-v0", "--env-kwargs", *env_kwargs]
    argv = ["compare", *setting, "--speeds", "0", "2", "--draws", "2", "--seed-range", "validation"]
    assert main([*argv, "--out", str(out / "sweep")]) == 0
    record = json.loads((out / "sweep" / "sweep.json").read_text())
    assert {r["method"] for r in record["rows"]} == set(bm.METHODS) and record["T"] == 42
    assert record["env_kwargs"] == {"T_range": [42, 42], "user_speed": 1}
    seed = record["seeds"][1]
    sc, channel, path = draw("RisUavRandom-v0", {"T_range": (42, 42)}, 2.0, seed)
    track = next(r for r in record["rows"] if (r["method"], r["speed"], r["seed"]) == ("track", 2.0, seed))
    assert track["average_rate"] == pytest.approx(bm.track(sc, channel, path).average_rate, rel=1e-9)
    model = "agents/pretrained/ppo-RisUavRandom-v0-moving.zip"
    figure = ["figures", *setting, "--sweep", str(out / "sweep" / "sweep.json"), "--out", str(out / "fig")]
    assert main([*figure, "--model", model, "--name", "PPO"]) == 0
    assert (out / "fig" / "speed_sweep.png").stat().st_size > 0
    flown = json.loads((out / "fig" / "speed_sweep.json").read_text())["agent_rows"]
    assert [(r["speed"], r["seed"]) for r in flown] == [(v, s) for v in (0.0, 2.0) for s in record["seeds"]]
    env = gym.make("RisUavRandom-v0", T_range=(42, 42), user_speed=2.0)
    assert flown[-1]["average_rate"] == pytest.approx(
        fly_moving(load_policy(model), env, record["seeds"][-1])[0], rel=1e-9
    )
    capsys.readouterr()
    # An earlier run's files are kept unless asked; bad input is one line and status 2.
    assert main([*argv, "--out", str(out / "sweep")]) == 2
    assert main([*argv[:-2], "--seed-range", "test", "--draws", "0", "--out", str(out / "x")]) == 2
    assert main([*figure[:-1], str(out / "fig2"), "--model", "agents/pretrained/ppo-RisUav-v0.zip", "--name", "x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("ris-uav ") and ": error:" in line for line in err), err
    assert "not a policy of RisUavRandom-v0 among moving users" in err[-1]


def test_agent_evaluation_refuses_a_policy_of_fixed_users(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path

    from agents.cli import main

    model = sorted(Path("agents/pretrained").glob("*.zip"))[0]
    argv = ["evaluate", "--model", str(model), "--env", "RisUav-v0", "--env-kwargs", "user_speed=1"]
    assert main([*argv, "--json", str(Path(str(tmp_path)) / "agent.json")]) == 2
    assert "not trained among moving users" in capsys.readouterr().err


@pytest.mark.slow
def test_timing_command_tables_the_sweeps_and_times_four_user_mpc(tmp_path: object) -> None:
    import json
    from pathlib import Path

    from baselines.mobility import timing

    out = Path(str(tmp_path)) / "timing.md"
    sweeps = ["results/mobility/paper/sweep.json", "results/mobility/four-users/sweep.json"]
    assert timing.main(["--k", "300", "--sweep", *sweeps, "--out", str(out)]) == 0
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["sweep"] == sweeps and [r["k"] for r in record["N740"]] == [300]
    text = out.read_text()
    assert "| four-users | MPC |" in text and "Smallest measured k under 5 minutes a flight" in text
