"""b-bit phases and imperfect CSI: the phase models, their env arguments and their baselines."""

import itertools

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines import discrete, heuristic
from baselines.bounds import upper_bound
from baselines.compare import HeuristicMethod, ScaMethod, compare
from ris_uav_env import RisUavEnv, RisUavVectorEnv, Scenario, average_rate, draw_flight, slot_rates
from ris_uav_env.channel import amplitude_with, cascade_coefficients, distances, rate, received_amplitude, snr_full
from ris_uav_env.observation import channel_features
from ris_uav_env.phases import (
    DiscretePhases,
    EstimatedCsiPhases,
    SlotEstimates,
    draw_estimation_error,
    make_phase_model,
    nearest_levels,
    optimal_levels,
    phase_model,
    slot_snr,
)

SC = Scenario(T=60)


def _brute_force(a0: complex, c: np.ndarray, L: int) -> float:
    levels = np.array(list(itertools.product(range(L), repeat=c.size)))
    return float(np.max(np.abs(a0 + np.exp(2j * np.pi * levels / L) @ c)))


def _amplitude(a0: complex, c: np.ndarray, levels: np.ndarray, L: int) -> float:
    return float(np.abs(amplitude_with(a0, c, levels * (2 * np.pi / L))))


@settings(max_examples=60, deadline=None)
@given(
    M=st.integers(1, 8),
    bits=st.sampled_from([1, 2]),
    seed=st.integers(0, 2**32 - 1),
    direct=st.floats(0.0, 3.0),
)
def test_optimal_rule_is_the_brute_force_maximum_and_beats_nearest(M, bits, seed, direct):
    L = 2**bits
    if M * bits > 12:  # L^M assignments: keep the brute force small
        M = 12 // bits
    rng = np.random.default_rng(seed)
    a0 = direct * np.exp(2j * np.pi * rng.uniform())
    c = rng.standard_normal(M) + 1j * rng.standard_normal(M)
    best = _brute_force(a0, c, L)
    optimal = _amplitude(a0, c, optimal_levels(a0, c, L), L)
    nearest = _amplitude(a0, c, nearest_levels(a0, c, L), L)
    assert optimal == pytest.approx(best, rel=1e-12)
    assert nearest <= optimal


def test_optimal_rule_matches_brute_force_in_a_batch():
    rng = np.random.default_rng(3)
    L, M, K = 4, 6, 40
    a0 = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    c = rng.standard_normal((K, M)) + 1j * rng.standard_normal((K, M))
    levels = optimal_levels(a0, c, L)
    for k in range(K):
        assert _amplitude(a0[k], c[k], levels[k], L) == pytest.approx(_brute_force(a0[k], c[k], L), rel=1e-12)


def test_nearest_rounds_eq12():
    m = make_phase_model(phase_bits=2, phase_rule="nearest")
    channel, _ = draw_flight(SC, 0)
    x, y = np.linspace(-500, 500, 7), np.full(7, 30.0)
    theta12 = phase_model("optimal").phases(SC, channel, x, y, None)
    theta = m.phases(SC, channel, x, y, None)
    step = np.pi / 2
    assert np.all(np.isclose(np.mod(theta / step, 1.0), 0.0) | np.isclose(np.mod(theta / step, 1.0), 1.0))
    # Circular distance to the eq. (12) phase is at most half a step.
    gap = np.angle(np.exp(1j * (theta - theta12)))
    assert np.max(np.abs(gap)) <= step / 2 + 1e-9


@pytest.mark.parametrize("bits", [1, 2, 3])
@pytest.mark.parametrize("rule", ["optimal", "nearest"])
def test_env_reward_is_eq5_with_the_chosen_phases(bits, rule):
    env = gym.make("RisUav-v0", T=60, phase_bits=bits, phase_rule=rule).unwrapped
    assert isinstance(env.phase_model, DiscretePhases) and env.phase_mode == f"{bits}-bit {rule}"
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(60):
        x, y = env._x, env._y
        _, reward, done, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        theta = env.phase_model.phases(SC, env.channel, np.array([x]), np.array([y]), None)[0]
        assert set(np.round(theta / (2 * np.pi / 2**bits), 9)) <= set(range(2**bits))
        snr = float(snr_full(SC, env.channel, x, y, theta))
        assert reward == pytest.approx(float(rate(snr)), rel=1e-10)
        # Not the closed form (13): eq. (12) phases give strictly more.
        assert snr < float(snr_full(SC, env.channel, x, y, phase_model("optimal").phases(SC, env.channel, x, y, None)))
    assert done
    assert info["average_rate"] == pytest.approx(
        average_rate(SC, env.channel, info["trajectory"], env.phase_model), rel=1e-12
    )


@pytest.mark.parametrize("bits", [1, 2, 3])
def test_optimal_is_never_below_nearest_on_any_slot(bits):
    sc = Scenario(T=100)
    q = heuristic.trajectory(sc)
    for seed in range(5):
        channel, _ = draw_flight(sc, seed)
        best = slot_rates(sc, channel, q, make_phase_model(phase_bits=bits))
        near = slot_rates(sc, channel, q, make_phase_model(phase_bits=bits, phase_rule="nearest"))
        cont = slot_rates(sc, channel, q)
        assert np.all(near <= best) and np.all(best <= cont)


def test_rate_kept_grows_with_bits():
    sc = Scenario(T=60, M=90)
    q = heuristic.trajectory(sc)
    channel, _ = draw_flight(sc, 0)
    continuous = average_rate(sc, channel, q)
    kept = [average_rate(sc, channel, q, make_phase_model(phase_bits=b)) / continuous for b in (1, 2, 3, 4)]
    assert 0.5 < kept[0] < kept[1] < kept[2] < kept[3] < 1.0


def test_cascade_coefficients_build_eq5():
    channel, theta = draw_flight(SC, 1, "random")
    x, y = np.array([-300.0, 10.0]), np.array([40.0, -20.0])
    a0, c = cascade_coefficients(SC, channel, x, y)
    d_UG, d_UR = distances(SC, x, y)
    h_UR = (
        np.sqrt(SC.rho)
        / d_UR[:, None]
        * np.exp(-2j * np.pi * SC.d_over_lambda * np.outer((SC.w_R[0] - x) / d_UR, np.arange(SC.M)))
    )
    np.testing.assert_allclose(c, np.conj(channel.h_rg) * h_UR, rtol=1e-12)
    np.testing.assert_allclose(a0, np.sqrt(SC.rho * d_UG**-SC.kappa) * channel.h_tilde, rtol=1e-14)
    np.testing.assert_allclose(received_amplitude(SC, channel, x, y, theta), a0 + (c * np.exp(1j * theta)).sum(-1))


def _csi_env(eps=0.1, **kw):
    return gym.make("RisUav-v0", T=60, csi_error=eps, **kw).unwrapped


def test_csi_reward_is_true_channel_eq5_with_estimate_phases():
    env = _csi_env()
    assert isinstance(env.phase_model, EstimatedCsiPhases)
    env.reset(seed=5)
    estimate = env.phase_model.observed(env.channel, env.theta)
    assert estimate != env.channel
    rng = np.random.default_rng(1)
    rewards = []
    for _ in range(60):
        x, y = env._x, env._y
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        theta = phase_model("optimal").phases(SC, estimate, x, y, None)  # eq. (12) on the estimate
        assert reward == pytest.approx(float(rate(snr_full(SC, env.channel, x, y, theta))), rel=1e-10)
        rewards.append(reward)
    q = info["trajectory"]
    assert np.mean(rewards) == pytest.approx(info["average_rate"], rel=1e-12)
    assert info["average_rate"] < average_rate(SC, env.channel, q)  # perfect CSI does better


def test_csi_slot_refresh_follows_each_slots_estimate():
    """csi_refresh="slot": in slot n the phases are eq. (12) on h + e_n (a fresh error), the
    reward is the true channel's eq. (5) with them, and the observation reads the features of
    that estimate only."""
    eps = 0.3
    channel, _ = draw_flight(SC, 11)
    env = _csi_env(eps, csi_refresh="slot")
    assert env.phase_model.slotwise and env.phase_model.name == "csi 0.3 per slot"
    obs, _ = env.reset(seed=21, options={"channel": channel})
    # What reset(seed=21) draws after an installed channel: N independent errors.
    errors = draw_estimation_error(SC, eps, np.random.default_rng(21), slots=SC.N)
    assert isinstance(env.theta, SlotEstimates) and np.array_equal(env.theta.first, errors[0])
    rng = np.random.default_rng(3)
    rewards = []
    for n in range(SC.N):
        estimate = type(channel)(h_tilde=channel.h_tilde + errors[n, 0], h_rg=channel.h_rg + errors[n, 1:])
        np.testing.assert_allclose(obs[4:6], channel_features(SC, estimate.h_tilde, estimate.h_rg), rtol=1e-6)
        x, y = env._x, env._y
        obs, reward, *_, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        theta = phase_model("optimal").phases(SC, estimate, x, y, None)
        assert reward == pytest.approx(float(rate(snr_full(SC, channel, x, y, theta))), rel=1e-10)
        rewards.append(reward)
    q = info["trajectory"]
    # The baselines' path (average_rate with the flight's state) scores the flight the same.
    assert average_rate(SC, channel, q, env.phase_model, env.theta) == pytest.approx(np.mean(rewards), rel=1e-12)
    flight_env = _csi_env(eps)
    flight_env.reset(seed=21, options={"channel": channel})
    assert flight_env.theta.shape == (SC.M + 1,)  # "flight" draws one error, as before
    with pytest.raises(ValueError, match="in order"):
        slot_snr(SC, channel, q[:-1, 0], q[:-1, 1], env.phase_model, env.theta)


def test_csi_error_statistics():
    sc = Scenario(T=60)
    model = make_phase_model(csi_error=0.2)
    rng = np.random.default_rng(0)
    errors = np.array([model.draw(sc, rng) for _ in range(4000)])
    assert np.mean(np.abs(errors[:, 0]) ** 2) == pytest.approx(0.2, rel=0.1)
    channels = [draw_flight(sc, s)[0] for s in range(300)]
    nlos_power = np.mean([np.abs(ch.h_rg - np.mean([c.h_rg for c in channels], axis=0)) ** 2 for ch in channels])
    assert np.mean(np.abs(errors[:, 1:]) ** 2) == pytest.approx(0.2 * nlos_power, rel=0.15)


def test_csi_observation_does_not_leak_the_true_channel():
    """Two true channels with the same estimate give the same observations, step for step."""
    model = make_phase_model(csi_error=0.3)
    channel_1, _ = draw_flight(SC, 11)
    e_1 = model.draw(SC, np.random.default_rng(21))  # what reset(seed=21) draws after an installed channel
    e_2 = model.draw(SC, np.random.default_rng(22))
    channel_2 = type(channel_1)(h_tilde=channel_1.h_tilde + e_1[0] - e_2[0], h_rg=channel_1.h_rg + e_1[1:] - e_2[1:])
    runs = []
    for seed, channel in ((21, channel_1), (22, channel_2)):
        env = _csi_env(0.3)
        obs, _ = env.reset(seed=seed, options={"channel": channel})
        assert env.channel == channel
        seen = [obs]
        rewards = []
        for a in np.random.default_rng(0).uniform(-1, 1, (60, 2)).astype(np.float32):
            obs, r, *_ = env.step(a)
            seen.append(obs)
            rewards.append(r)
        runs.append((np.array(seen), rewards, env.phase_model.observed(env.channel, env.theta)))
    np.testing.assert_allclose(runs[0][2].h_rg, runs[1][2].h_rg, rtol=1e-12)
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] != runs[1][1]  # the rewards are the true channels' rates
    # The channel entries are the estimate's features, not the true channel's.
    est = runs[0][2]
    np.testing.assert_allclose(runs[0][0][0, 4:6], channel_features(SC, est.h_tilde, est.h_rg), rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"phase_bits": 2},
        {"phase_bits": 1, "phase_rule": "nearest"},
        {"csi_error": 0.1},
        {"csi_error": 0.1, "csi_refresh": "slot"},
    ],
)
@pytest.mark.parametrize("env_id", ["RisUav-v0", "RisUavRandom-v0"])
def test_vector_env_matches_single_envs_and_seeding_is_deterministic(kwargs, env_id):
    K = 3
    kw = {"T": 60, **kwargs} if env_id == "RisUav-v0" else {"T_range": (60, 80), **kwargs}
    envs = gym.make_vec(env_id, num_envs=K, **kw)
    assert isinstance(envs, RisUavVectorEnv)
    singles = [gym.make(env_id, **kw).unwrapped for _ in range(K)]
    again = gym.make(env_id, **kw).unwrapped
    obs, _ = envs.reset(seed=30)
    np.testing.assert_allclose(obs, np.stack([e.reset(seed=30 + i)[0] for i, e in enumerate(singles)]), rtol=1e-6)
    again.reset(seed=30)
    rng = np.random.default_rng(2)
    for _ in range(60):
        actions = rng.uniform(-1, 1, (K, 2)).astype(np.float32)
        obs, reward, *_ = envs.step(actions)
        results = [env.step(actions[i]) for i, env in enumerate(singles)]
        repeat = again.step(actions[0])
        np.testing.assert_allclose(reward, [r[1] for r in results], rtol=1e-10)
        np.testing.assert_allclose(obs, np.stack([r[0] for r in results]), rtol=1e-5, atol=1e-6)
        assert repeat[1] == results[0][1] and np.array_equal(repeat[0], results[0][0])


def test_defaults_are_the_paper_model():
    for kwargs in (
        {},
        {"phase_bits": None, "csi_error": 0.0},
        {"csi_error": 0, "csi_refresh": "flight"},
        {"csi_error": 0, "csi_refresh": "slot"},  # perfect CSI: nothing to refresh
    ):
        assert gym.make("RisUav-v0", **kwargs).unwrapped.phase_model is phase_model("optimal")
    assert RisUavEnv(phase_mode="random", csi_error=0).phase_mode == "random"


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"phase_bits": 0}, "phase_bits"),
        ({"phase_bits": 1.5}, "phase_bits"),
        ({"phase_bits": 2.0}, "phase_bits"),
        ({"phase_bits": True}, "phase_bits"),
        ({"phase_bits": -1}, "phase_bits"),
        ({"csi_error": -0.1}, "csi_error"),
        ({"csi_error": float("nan")}, "csi_error"),
        ({"csi_error": float("inf")}, "csi_error"),
        ({"csi_error": "0.1"}, "csi_error"),
        ({"phase_bits": 2, "phase_rule": "round"}, "phase_rule"),
        ({"phase_rule": "nearest"}, "phase_rule"),
        ({"csi_error": 0.1, "csi_refresh": "episode"}, "csi_refresh"),
        ({"csi_error": 0.1, "csi_refresh": "per-slot"}, "csi_refresh"),
        ({"phase_bits": 2, "csi_error": 0.1, "csi_refresh": "slot"}, "csi_refresh"),
        ({"phase_bits": 2, "phase_mode": "random"}, "phase_mode"),
    ],
)
def test_bad_values_raise_naming_the_argument(kwargs, name):
    for make in (
        lambda: gym.make("RisUav-v0", **kwargs),
        lambda: gym.make("RisUavRandom-v0", **kwargs),
        lambda: gym.make_vec("RisUav-v0", num_envs=2, **kwargs),
    ):
        with pytest.raises(ValueError, match=name):
            make()


@pytest.mark.parametrize(
    "model",
    [
        make_phase_model(phase_bits=1),
        make_phase_model(csi_error=0.2),
        make_phase_model(csi_error=0.2, csi_refresh="slot"),
    ],
)
def test_continuous_bound_holds_for_every_method(model):
    sc = Scenario(T=60)
    for seed in range(2):
        channel, state = draw_flight(sc, seed, model)
        methods = [
            ScaMethod("SCA", model.name),
            ScaMethod("SCA, quantisation-aware", model.name, solver="discrete", options={"bits": 1}),
            HeuristicMethod("HT", model.name),
            ScaMethod("genie", "optimal"),
        ]
        results = compare(sc, channel, methods, theta=state)
        bound = upper_bound(sc, channel)
        for r in results.values():
            assert r.average_rate <= bound
        assert results["genie"].average_rate >= results["SCA"].average_rate


def test_csi_sca_designs_on_the_estimate():
    sc = Scenario(T=60)
    model = make_phase_model(csi_error=0.5)
    channel, state = draw_flight(sc, 4, model)
    estimate = model.observed(channel, state)
    results = compare(sc, channel, [ScaMethod("SCA", model.name)], theta=state)
    from baselines import sca

    on_estimate = sca.solve(sc, estimate).trajectory
    np.testing.assert_allclose(results["SCA"].trajectory, on_estimate, atol=1e-9)
    assert results["SCA"].average_rate == pytest.approx(average_rate(sc, channel, on_estimate, model, state))
    with pytest.raises(ValueError, match="needs its per-flight state"):
        compare(sc, channel, [ScaMethod("SCA", model.name)])


def test_quantisation_aware_sca():
    sc = Scenario(T=100)
    channel, _ = draw_flight(sc, 0)
    assert discrete.quantisation_factor(1) == pytest.approx(2 / np.pi)
    result = discrete.solve(sc, channel, bits=1)
    assert np.all(np.diff(result.history) >= -1e-12)
    model = make_phase_model(phase_bits=1)
    assert result.average_rate == pytest.approx(average_rate(sc, channel, result.trajectory, model))
    # Its design objective is the model, which it maximises over the heuristic.
    assert discrete.model_rate(sc, channel, result.trajectory, 1) >= discrete.model_rate(
        sc, channel, heuristic.trajectory(sc), 1
    )
    with pytest.raises(ValueError, match="phase_bits"):
        discrete.quantisation_factor(0)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_variants_command_writes_tables_and_figures(tmp_path):
    from agents.cli import main

    argv = "compare --draws 2 --jobs 1 --bits 1 --bits-T 60 --csi-T 60 --eps 0 0.2 --parts sweep --out"
    main([*argv.split(), str(tmp_path)])
    import json

    record = json.loads((tmp_path / "variants.json").read_text())
    assert record["command"].startswith("ris-uav compare --draws 2")
    assert record["summary"]["checks"]["bound_holds_for_every_method_and_draw"]
    assert record["summary"]["checks"]["optimal_never_below_nearest_on_any_slot"]
    ht = [r["1"]["HT"] for r in record["bits_draws"]]
    sc = Scenario(T=60)
    for r, value in zip(record["bits_draws"], ht, strict=True):
        channel, _ = draw_flight(sc, r["seed"])
        assert value == pytest.approx(
            average_rate(sc, channel, heuristic.trajectory(sc), make_phase_model(phase_bits=1))
        )
    text = (tmp_path / "variants.md").read_text()
    assert "T = 60 s" in text and "SCA on the estimate" in text
    assert (tmp_path / "bits.png").stat().st_size > 10_000 and (tmp_path / "csi.png").stat().st_size > 10_000


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_variants_figures_add_policies_on_the_sweeps_draws(tmp_path):
    import json

    from agents import load_policy
    from agents.cli import main
    from agents.evaluate import fly_batched

    argv = "compare --draws 2 --jobs 1 --bits 1 --bits-T 60 --csi-T 60 --eps 0 0.1 --parts sweep --out"
    main([*argv.split(), str(tmp_path)])
    continuous, bits1 = "agents/pretrained/ppo-RisUav-v0.zip", "agents/pretrained/ppo-RisUav-v0-bits1.zip"
    argv = ["figures", "--sweep", str(tmp_path / "variants.json"), "--T", "60", "--out", str(tmp_path)]
    argv += ["--model", continuous, "--name", "PPO", "--model", bits1, "--name", "PPO 1-bit"]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "variants_agents.json").read_text())["summary"]
    per = summary["bits"]["60"]
    # The continuous policy flies every level, the 1-bit one its own only.
    assert "PPO" in per["continuous"] and "PPO" in per["1"] and "PPO 1-bit" in per["1"]
    assert "PPO 1-bit" not in per["continuous"] and "PPO 1-bit" not in summary["csi"]["60"]["0.1"]
    seeds = [r["seed"] for r in json.loads((tmp_path / "variants.json").read_text())["bits_draws"]]
    rates, _ = fly_batched(load_policy(bits1), Scenario(T=60), seeds, phase_bits=1)
    assert per["1"]["PPO 1-bit"]["mean"] == pytest.approx(rates.mean())
    assert (tmp_path / "bits_agents.png").stat().st_size > 10_000 and (tmp_path / "csi_agents.png").exists()


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_variants_csi_sweep_with_an_estimate_per_slot(tmp_path):
    """``--csi-refresh slot``: each draw's methods are scored with the per-slot model, and a
    policy added by ``ris-uav figures`` flies that model on the same draws."""
    import json

    from agents import load_policy
    from agents.cli import main
    from agents.evaluate import fly_batched

    argv = "compare --draws 2 --jobs 1 --bits-T --csi-T 60 --eps 0.2 --csi-refresh slot --parts sweep --out"
    main([*argv.split(), str(tmp_path)])
    record = json.loads((tmp_path / "variants.json").read_text())
    assert record["csi_refresh"] == "slot" and not record["bits_draws"]
    sc = Scenario(T=60)
    model = make_phase_model(csi_error=0.2, csi_refresh="slot")
    for r in record["csi_draws"]:
        channel, state = draw_flight(sc, r["seed"], model)
        expected = average_rate(sc, channel, heuristic.trajectory(sc), model, state)
        assert r["refresh"] == "slot" and r["0.2"]["HT/PB"] == pytest.approx(expected)
    assert "estimate refreshed every slot" in (tmp_path / "variants.md").read_text()
    continuous = "agents/pretrained/ppo-RisUav-v0.zip"
    argv = ["figures", "--sweep", str(tmp_path / "variants.json"), "--T", "60", "--out", str(tmp_path)]
    assert main([*argv, "--model", continuous, "--name", "PPO"]) == 0
    summary = json.loads((tmp_path / "variants_agents.json").read_text())["summary"]
    seeds = [r["seed"] for r in record["csi_draws"]]
    rates, _ = fly_batched(load_policy(continuous), sc, seeds, csi_error=0.2, csi_refresh="slot")
    assert summary["csi"]["60"]["0.2"]["PPO"]["mean"] == pytest.approx(rates.mean())


def test_evaluate_scores_a_variant_policy_against_its_variants_baselines(tmp_path):
    """``ris-uav evaluate`` on a policy of ``csi_error=0.1`` reads its setting from the zip and
    writes the "variant" family's table for it; its first test draw is the committed evaluation's."""
    import json
    from pathlib import Path

    from agents.cli import main

    model = "agents/pretrained/ppo-RisUav-v0-csi0.1.zip"
    argv = ["evaluate", "--model", model, "--name", "PPO", "--episodes", "2", "--json", str(tmp_path / "e.json")]
    assert main(argv) == 0
    record = json.loads((tmp_path / "e.json").read_text())
    assert (tmp_path / "e.md").read_text().startswith("# PPO on `RisUav-v0` with csi_error=0.1")
    assert record["variant"] == "csi_error=0.1" and record["seeds"] == [1_000_000, 1_000_001]
    committed = json.loads((Path(__file__).parents[1] / "results/test-range/variants/agent-csi0.1.json").read_text())
    name = next(n for n, path in committed["models"].items() if path == model)
    # A learned rollout across CPUs: LEARNED_REL of tests/test_pinned_results.py (the spread it measured).
    assert record["average_rate"]["PPO"][0] == pytest.approx(committed["average_rate"][name][0], rel=1e-6)
    assert record["average_rate"]["SCA on the estimate"][0] == pytest.approx(
        committed["average_rate"]["SCA on the estimate"][0], rel=1e-9
    )


def test_evaluate_flies_a_continuous_policy_on_the_setting_of_env_kwargs(tmp_path):
    """``--env-kwargs`` names the setting a model is scored on: the continuous-trained policy on
    the 1-bit RIS against the 1-bit baselines of ``baselines.settings``, the first test draw of
    the committed evaluation (``variants-agent --phase-bits 1`` before the generic commands)."""
    import json
    from pathlib import Path

    from agents.cli import main
    from baselines.settings import setting_of

    model = "agents/pretrained/ppo-RisUav-v0.zip"
    argv = ["evaluate", "--model", model, "--name", "PPO", "--env", "RisUav-v0", "--env-kwargs", "phase_bits=1"]
    assert main([*argv, "--episodes", "2", "--json", str(tmp_path / "e.json")]) == 0
    record = json.loads((tmp_path / "e.json").read_text())
    setting = setting_of("RisUav-v0", {"phase_bits": 1})
    assert record["best_sca"] == list(setting.reference) and record["phase_mode"] == "1-bit optimal"
    assert set(record["average_rate"]) == {"PPO", *(m.name for m in setting.baselines({"phase_bits": 1}, {}))}
    committed = json.loads((Path(__file__).parents[1] / "results/test-range/variants/agent-bits1.json").read_text())
    name = next(n for n, path in committed["models"].items() if path == model)
    for ours, theirs in ((n, n) for n in record["average_rate"] if n != "PPO"):
        assert record["average_rate"][ours][:2] == pytest.approx(committed["average_rate"][theirs][:2], rel=1e-9), ours
    assert record["average_rate"]["PPO"][0] == pytest.approx(committed["average_rate"][name][0], rel=1e-6)
