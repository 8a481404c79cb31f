"""The practical RIS (phase-dependent amplitude): the model, its optimal phases, its env keywords."""

import itertools

import gymnasium as gym
import numpy as np
import pytest

from ris_uav_env import Scenario, draw_flight
from ris_uav_env.channel import distances, ula_response
from ris_uav_env.phases import PracticalPhases, make_phase_model, phase_model, slot_rates, slot_snr
from ris_uav_env.practical import Reflection, best_levels, best_phases, stationarity, support_phase

SC = Scenario(T=60)
PAPER = Reflection()


def _beta(theta, beta_min=0.2, phi=0.43 * np.pi, alpha=1.6):
    """Abeywickrama et al.'s eq. (5), written out again."""
    return (1 - beta_min) * ((np.sin(theta - phi) + 1) / 2) ** alpha + beta_min


def test_fit_matches_the_papers_element_circuit():
    """Abeywickrama et al.'s element circuit (their eq. 3, with the values of Wang et al.'s public
    code: L1 = 2.5 nH, L2 = 0.7 nH, R = 2.5 Ohm, C = 0.47-2.35 pF at 2.4 GHz): its reflection
    coefficient v = (Z - Z0) / (Z + Z0) has |v| close to beta(arg v) with the fitted values."""
    omega = 2 * np.pi * 2.4e9
    C = np.linspace(0.47, 2.35, 2000) * 1e-12
    branch = 1j * omega * 0.7e-9 + 1 / (1j * omega * C) + 2.5
    Z = 1j * omega * 2.5e-9 * branch / (1j * omega * 2.5e-9 + branch)
    v = (Z - 377) / (Z + 377)
    assert np.abs(v).min() == pytest.approx(0.2, abs=0.005)
    assert np.angle(v[np.argmin(np.abs(v))]) == pytest.approx(0.43 * np.pi - np.pi / 2, abs=0.02 * np.pi)
    error = PAPER.amplitude(np.angle(v)) - np.abs(v)
    assert np.abs(error).max() < 0.035 and np.sqrt(np.mean(error**2)) < 0.01


def _independent_snr(sc, channel, q, theta, **beta):
    """gamma0 |h_d + sum_m g_m beta(theta_m) e^{j theta_m}|^2 from eqs. (2)-(4): h_d = sqrt(rho
    d_UG^-kappa) h_tilde, g_m = conj(h_RG,m) h_UR,m with h_UR = sqrt(rho) / d_UR a(phi_UR)."""
    d_UG, d_UR = distances(sc, q[:, 0], q[:, 1])
    h_d = np.sqrt(sc.rho * d_UG**-sc.kappa) * channel.h_tilde
    phi_UR = (sc.w_R[0] - q[:, 0]) / d_UR
    h_UR = np.sqrt(sc.rho) / d_UR[:, None] * ula_response(phi_UR, sc.M, sc.d_over_lambda)
    g = np.conj(channel.h_rg) * h_UR
    return sc.gamma0 * np.abs(h_d + np.sum(g * _beta(theta, **beta) * np.exp(1j * theta), axis=-1)) ** 2


def _trajectory(sc, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([np.linspace(-400, 400, sc.N), 30 * rng.standard_normal(sc.N)])


@pytest.mark.parametrize(
    "kwargs",
    [{"phase_mode": "practical"}, {"beta_min": 0.5, "beta_alpha": 2.5}, {"phase_mode": "practical", "phase_bits": 2}],
)
def test_rates_equal_an_independent_eq5_under_beta(kwargs):
    model = make_phase_model(**kwargs)
    channel, state = draw_flight(SC, 4, model)
    q = _trajectory(SC)
    theta = model.phases(SC, channel, q[:, 0], q[:, 1], state)
    r = model.reflection
    expected = _independent_snr(SC, channel, q, theta, beta_min=r.beta_min, phi=r.phi, alpha=r.alpha)
    np.testing.assert_allclose(slot_snr(SC, channel, q[:, 0], q[:, 1], model, state), expected, rtol=1e-12)


def test_csi_rates_are_the_true_channels_with_phases_designed_on_the_estimate():
    model = make_phase_model(phase_mode="practical", csi_error=0.2)
    channel, error = draw_flight(SC, 5, model)
    q = _trajectory(SC, 1)
    estimate = model.observed(channel, error)
    assert estimate != channel
    theta = PracticalPhases().phases(SC, estimate, q[:, 0], q[:, 1], None)
    np.testing.assert_allclose(model.phases(SC, channel, q[:, 0], q[:, 1], error), theta, rtol=0, atol=0)
    np.testing.assert_allclose(
        slot_snr(SC, channel, q[:, 0], q[:, 1], model, error), _independent_snr(SC, channel, q, theta), rtol=1e-12
    )


def test_env_rewards_are_the_rates_of_the_flown_slots():
    env = gym.make("RisUav-v0", T=60, phase_mode="practical").unwrapped
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    rewards = []
    for _ in range(SC.N):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        rewards.append(reward)
        if terminated or truncated:
            break
    q = info["trajectory"]
    rates = slot_rates(env.scenario, env.channel, q, env.phase_model)
    np.testing.assert_allclose(rewards, rates[: len(rewards)], rtol=1e-12)


def _brute_force(a0, c, reflection, size):
    """The best of every element's phase on a grid of ``size`` phases: its modulus and phases."""
    grid = np.arange(size) * (2 * np.pi / size)
    P = reflection.coefficient(grid)
    total = np.full((size,) * c.size, a0, dtype=complex)
    for m in range(c.size):
        total = total + (c[m] * P).reshape((size,) + (1,) * (c.size - 1 - m))
    k = np.unravel_index(np.argmax(np.abs(total)), total.shape)
    return float(np.abs(total[k])), grid[list(k)]


def _alternating(reflection, a0, c, theta, sweeps=30):
    """The paper's AO: each element's phase maximises |a + c_m beta e^{j theta}| with the others
    fixed (a grid of 2^14 phases, then golden-section search to 1e-12 rad), element by element."""
    grid = np.arange(2**14) * (2 * np.pi / 2**14)
    P = reflection.coefficient(grid)
    theta = np.array(theta, dtype=float)
    golden = (np.sqrt(5) - 1) / 2
    for _ in range(sweeps):
        for m in range(c.size):
            rest = a0 + np.sum(c * reflection.coefficient(theta)) - c[m] * reflection.coefficient(theta[m])

            def value(t, rest=rest, m=m):
                return abs(rest + c[m] * reflection.coefficient(t))

            k = int(np.argmax(np.abs(rest + c[m] * P)))
            lo, hi = grid[k] - 2 * np.pi / 2**14, grid[k] + 2 * np.pi / 2**14
            while hi - lo > 1e-12:
                x1, x2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
                lo, hi = (lo, x2) if value(x1) > value(x2) else (x1, hi)
            theta[m] = 0.5 * (lo + hi)
    return float(abs(a0 + np.sum(c * reflection.coefficient(theta))))


@pytest.mark.parametrize("reflection", [PAPER, Reflection(beta_min=0.0, alpha=3.0), Reflection(0.5, 0.0, 1.0)])
@pytest.mark.parametrize("M", [2, 3, 4])
def test_phases_match_brute_force_at_small_M(reflection, M):
    rng = np.random.default_rng(10 + M)
    for _ in range(5):
        a0 = rng.uniform(0, 2) * np.exp(2j * np.pi * rng.uniform())
        c = rng.standard_normal(M) + 1j * rng.standard_normal(M)
        theta, modulus = best_phases(reflection, a0, c)
        assert modulus == pytest.approx(abs(a0 + np.sum(c * reflection.coefficient(theta))), rel=1e-12)
        # No grid point beats it, and the AO started from the grid's best stops at the same value.
        grid_best, start = _brute_force(a0, c, reflection, {2: 720, 3: 120, 4: 40}[M])
        assert modulus >= grid_best * (1 - 1e-12)
        assert _alternating(reflection, a0, c, start, sweeps=6) <= modulus * (1 + 1e-10)


@pytest.mark.slow
def test_phases_beat_multistart_alternating_optimisation_at_M90():
    """On the paper's channel (M = 90), the element-wise AO from eq. (12)'s phases and from 3
    random starts never ends above the scan over psi (results/practical/optimality.md records
    the gaps on test draws: AO 2e-8 to 1.5e-7 below it)."""
    channel, _ = draw_flight(SC, 7)
    model = PracticalPhases()
    from ris_uav_env.channel import cascade_coefficients, optimal_phases

    rng = np.random.default_rng(0)
    for x, y in ((-300.0, 20.0), (0.0, 60.0), (40.0, 10.0)):
        a0, c = cascade_coefficients(SC, channel, x, y)
        _, modulus = model.design(a0, c)
        starts = [optimal_phases(SC, channel, x, y)] + [rng.uniform(0, 2 * np.pi, SC.M) for _ in range(3)]
        best_ao = max(_alternating(PAPER, complex(a0), c, s, sweeps=8) for s in starts)
        assert best_ao <= modulus * (1 + 1e-10)


def test_inner_problem_is_solved_to_rounding():
    delta = np.linspace(0, 2 * np.pi, 20001)
    for reflection in (PAPER, Reflection(beta_min=0.0, alpha=3.0), Reflection(0.5, -1.0, 0.7)):
        theta = support_phase(reflection, delta)
        assert np.abs(stationarity(reflection, theta, delta)).max() < 1e-10
        # A global maximum over a fine grid of phases is never above it.
        grid = np.arange(4096) * (2 * np.pi / 4096)
        fine = (reflection.amplitude(grid)[None] * np.cos(grid[None] - delta[::40, None])).max(-1)
        mine = reflection.amplitude(theta[::40]) * np.cos(theta[::40] - delta[::40])
        assert np.all(mine >= fine - 1e-12)


@pytest.mark.parametrize("L", [2, 4, 8])
@pytest.mark.parametrize("reflection", [PAPER, Reflection(beta_min=0.0, alpha=3.0)])
def test_levels_are_the_exact_discrete_optimum(L, reflection):
    rng = np.random.default_rng(L)
    P = reflection.coefficient(np.arange(L) * (2 * np.pi / L))
    for M in (1, 2, 3, 4):
        for _ in range(6):
            a0 = rng.uniform(0, 2) * np.exp(2j * np.pi * rng.uniform())
            c = rng.standard_normal(M) + 1j * rng.standard_normal(M)
            levels, modulus = best_levels(reflection, L, a0, c)
            best = max(abs(a0 + sum(c[m] * P[k[m]] for m in range(M))) for k in itertools.product(range(L), repeat=M))
            assert modulus == pytest.approx(best, rel=1e-12)
            assert modulus == pytest.approx(abs(a0 + np.sum(c * P[levels])), rel=1e-12)


def _rewards(env_id, kwargs, seed=3, steps=60):
    env = gym.make(env_id, **kwargs).unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        _, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(reward)
        if terminated or truncated:
            break
    return np.array(out)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "ideal"),
    [
        ("RisUav-v0", {"T": 60}, {}),
        ("RisUavRandom-v0", {"T_range": (40, 60)}, {}),
        ("RisUavMultiUser-v0", {"T": 60}, {}),
        ("RisUav-v0", {"T": 60, "phase_bits": 2}, {"phase_bits": 2}),
        ("RisUav-v0", {"T": 60, "csi_error": 0.1}, {"csi_error": 0.1}),
    ],
)
def test_unit_amplitude_is_the_ideal_setting(env_id, kwargs, ideal):
    ideal_kwargs = {**kwargs, **ideal}
    for practical in ({"phase_mode": "practical", "beta_min": 1.0}, {"beta_alpha": 0.0}):
        np.testing.assert_allclose(
            _rewards(env_id, {**kwargs, **practical}), _rewards(env_id, ideal_kwargs), rtol=1e-12, atol=0
        )


def test_practical_rate_is_below_the_ideal_and_phases_beat_eq12_under_beta():
    channel, _ = draw_flight(SC, 1)
    q = _trajectory(SC, 2)
    ideal = slot_rates(SC, channel, q)
    practical = slot_rates(SC, channel, q, "practical")
    assert np.all(practical <= ideal * (1 + 1e-12)) and np.mean(practical) < np.mean(ideal)
    from ris_uav_env.channel import optimal_phases

    eq12 = _independent_snr(SC, channel, q, optimal_phases(SC, channel, q[:, 0], q[:, 1]))
    assert np.all(slot_snr(SC, channel, q[:, 0], q[:, 1], "practical") >= eq12 * (1 - 1e-12))


@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavMultiUser-v0"])
@pytest.mark.parametrize("kwargs", [{"phase_mode": "practical"}, {"phase_mode": "practical", "phase_bits": 1}])
def test_vector_env_matches_single_envs(env_id, kwargs):
    K = 3
    kw = {"T": 40, **kwargs}
    envs = gym.make_vec(env_id, num_envs=K, **kw)
    singles = [gym.make(env_id, **kw).unwrapped for _ in range(K)]
    envs.reset(seed=11)
    for i, e in enumerate(singles):
        e.reset(seed=11 + i)
    rng = np.random.default_rng(5)
    for _ in range(40):
        actions = rng.uniform(-1, 1, (K, *singles[0].action_space.shape)).astype(np.float32)
        _, reward, *_ = envs.step(actions)
        np.testing.assert_allclose(reward, [e.step(actions[i])[1] for i, e in enumerate(singles)], rtol=1e-10)


def test_names_read_back_and_compose():
    for kwargs, name in (
        ({"phase_mode": "practical"}, "practical"),
        ({"beta_min": 0.5}, "practical beta_min=0.5"),
        ({"phase_mode": "practical", "phase_bits": 3}, "3-bit practical"),
        ({"beta_alpha": 2.0, "csi_error": 0.1}, "practical beta_alpha=2 on csi 0.1"),
        ({"beta_min": 0.3, "phase_bits": 1, "csi_error": 0.05}, "1-bit practical beta_min=0.3 on csi 0.05"),
    ):
        model = make_phase_model(**kwargs)
        assert model.name == name
        again = phase_model(name)
        assert again.name == name and again.reflection == model.reflection and again.L == model.L


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"beta_min": 1.5}, "beta_min"),
        ({"beta_min": -0.1}, "beta_min"),
        ({"beta_alpha": -1.0}, "beta_alpha"),
        ({"beta_phi": float("nan")}, "beta_phi"),
        ({"beta_min": "0.2"}, "beta_min"),
        ({"phase_mode": "random", "beta_min": 0.5}, "phase_mode"),
        ({"phase_mode": "practical", "phase_bits": 2, "phase_rule": "nearest"}, "phase_rule"),
        ({"phase_mode": "practical", "csi_error": 0.1, "csi_refresh": "slot"}, "csi_refresh"),
    ],
)
def test_bad_arguments_are_refused_at_make(kwargs, word):
    with pytest.raises(ValueError, match=word):
        gym.make("RisUav-v0", **kwargs)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_optimisers_trace_under_jit_and_vmap_as_numpy_computes_them():
    """The same functions on JAX arrays (float64) under ``jax.jit`` and ``jax.vmap``: the NumPy
    results within 1e-12, though JAX runs every outer Newton iteration and NumPy stops early."""
    jax = pytest.importorskip("jax")
    jnp = jax.numpy
    channel, _ = draw_flight(SC, 8)
    from ris_uav_env.channel import cascade_coefficients

    rng = np.random.default_rng(1)
    a0, c = cascade_coefficients(SC, channel, rng.uniform(-400, 400, 6), rng.uniform(-50, 50, 6))
    with jax.enable_x64(True):
        phases = jax.jit(jax.vmap(lambda a, b: best_phases(PAPER, a, b)))
        levels = jax.jit(jax.vmap(lambda a, b: best_levels(PAPER, 4, a, b)))
        (theta, modulus), (index, modulus_4) = (f(jnp.asarray(a0), jnp.asarray(c)) for f in (phases, levels))
    np.testing.assert_allclose(np.asarray(modulus), best_phases(PAPER, a0, c)[1], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(theta), best_phases(PAPER, a0, c)[0], rtol=0, atol=1e-9)
    expected_index, expected_modulus = best_levels(PAPER, 4, a0, c)
    np.testing.assert_array_equal(np.asarray(index), expected_index)
    np.testing.assert_allclose(np.asarray(modulus_4), expected_modulus, rtol=1e-12)


@pytest.mark.slow
def test_compare_writes_the_sweep_record(tmp_path):
    import json

    from agents.cli import main

    args = ["compare", "--env", "RisUav-v0", "--env-kwargs", "phase_mode=practical", "--draws", "2", "--T", "40"]
    assert main([*args, "--seed-range", "validation", "--out", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "practical.json").read_text())
    assert record["seeds"] == [10000, 10001] and record["command"].startswith("ris-uav compare")
    for draw in record["per_draw"]:
        for point in draw["points"]:
            assert point["SCA, matched"] >= point["SCA, ideal model"]
            assert max(point[name] for name in ("SCA, ideal model", "SCA, matched", "HT")) <= draw["upper bound"]
    assert (tmp_path / "practical.png").stat().st_size > 0
    assert main([*args, "--out", str(tmp_path)]) == 2  # no overwrite unasked
    assert main([*args[:4], "phase_mode=practical", "T=50", *args[5:], "--out", str(tmp_path / "b")]) == 2
