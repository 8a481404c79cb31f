"""BCD-SCA, the cyclic hover heuristic and the upper bound of ``baselines.multiuser`` (issue 13)."""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ris_uav_env  # noqa: F401  (registers the envs)
from baselines import multiuser as mu
from baselines.feasibility import is_feasible
from baselines.heuristic import hover_trajectory
from ris_uav_env.multiuser import DEFAULT_USERS, draw_user_channels, schedule_rates
from ris_uav_env.scenario import Scenario

T_VALUES = (50.0, 60.0)
SEEDS = (0, 1, 2)
USERS = np.array(DEFAULT_USERS)


@functools.cache
def solved(T: float, seed: int) -> tuple[mu.Flight, mu.MultiUserResult, mu.MultiUserResult, float]:
    sc = Scenario(T=T)
    flight = mu.Flight(sc, USERS, mu.draw(seed, sc, USERS))
    return flight, mu.bcd_sca(flight), mu.hover_heuristic(flight), mu.upper_bound(flight)


CASES = [(T, seed) for T in T_VALUES for seed in SEEDS]


@pytest.mark.parametrize(("T", "seed"), CASES)
def test_feasible_and_consistent(T: float, seed: int) -> None:
    flight, bcd, heur, _ = solved(T, seed)
    for result in (bcd, heur):
        assert is_feasible(flight.scenario, result.trajectory)
        assert result.schedule.shape == (flight.scenario.N,)
        assert set(np.unique(result.schedule)) <= set(range(flight.U))
        expected = schedule_rates(flight.scenario, USERS, flight.channels, result.trajectory, result.schedule)
        np.testing.assert_allclose(result.user_rates, expected, rtol=0, atol=0)
        assert result.min_rate == pytest.approx(expected.min(), abs=0)
        assert result.relaxed_min_rate >= result.min_rate * (1 - 1e-9)


@pytest.mark.parametrize(("T", "seed"), CASES)
def test_histories_are_monotone(T: float, seed: int) -> None:
    _, bcd, _, _ = solved(T, seed)
    for history in (bcd.history, bcd.rounded_history):
        assert np.all(np.diff(history) >= -1e-12 * np.abs(history[1:]))
    assert bcd.rounded_history[-1] == pytest.approx(bcd.min_rate, rel=1e-12)


def test_relaxed_history_of_a_start_is_monotone() -> None:
    flight, *_ = solved(60.0, 0)
    result = mu.bcd_sca(flight, start_names=("straight",))
    assert len(result.history) >= 3
    assert np.all(np.diff(result.history) >= -1e-12 * np.abs(result.history[1:]))
    assert result.history[-1] > result.history[0]


@pytest.mark.parametrize(("T", "seed"), CASES)
def test_bcd_at_least_heuristic_and_bound_above_all(T: float, seed: int) -> None:
    _, bcd, heur, bound = solved(T, seed)
    assert bcd.min_rate >= heur.min_rate
    assert bound >= bcd.relaxed_min_rate
    assert bound >= heur.relaxed_min_rate
    assert bound >= bcd.min_rate and bound >= heur.min_rate


def test_bound_against_schedules_on_random_trajectories() -> None:
    """Mixtures of feasible trajectories are feasible (constraint (1) is convex); with the best
    fractional schedule on each, the min rate stays below the bound."""
    flight, bcd, heur, bound = solved(50.0, 1)
    sc = flight.scenario
    corners = np.stack([bcd.trajectory, heur.trajectory, mu.straight(sc), hover_trajectory(sc, sc.w_R)])
    rng = np.random.default_rng(0)
    for weights in rng.dirichlet(np.ones(len(corners)), size=8):
        q = np.tensordot(weights, corners, axes=1)
        assert is_feasible(sc, q)
        assert mu.schedule_lp(flight.rates(q))[1] <= bound


def test_draw_reproduces_the_env() -> None:
    for seed in (0, 7):
        env = gym.make("RisUavMultiUser-v0", T=40)
        env.reset(seed=seed)
        expected = env.unwrapped.channels
        got = mu.draw(seed, env.unwrapped.scenario, env.unwrapped.users)
        for a, b in zip(got, expected, strict=True):
            np.testing.assert_array_equal(a.h_tilde, b.h_tilde)
            np.testing.assert_array_equal(a.h_rg, b.h_rg)


@pytest.mark.parametrize("method", ["bcd", "heuristic"])
def test_flown_in_the_env_the_return_is_the_min_rate(method: str) -> None:
    T, seed = 60.0, 2
    flight, bcd, heur, _ = solved(T, seed)
    result = bcd if method == "bcd" else heur
    env = gym.make("RisUavMultiUser-v0", T=T)
    env.reset(seed=seed)
    sc = flight.scenario
    total = 0.0
    q = result.trajectory
    for n in range(sc.N):
        here = env.unwrapped.trajectory[-1]
        move = (q[n + 1] - here) / sc.D if n + 1 < sc.N else np.zeros(2)
        scores = np.eye(flight.U)[result.schedule[n]]
        _, reward, terminated, _, info = env.step(np.concatenate([move, scores]))
        total += reward
        assert not info["projected"]
    assert terminated
    np.testing.assert_allclose(info["trajectory"], q, atol=1e-9)
    np.testing.assert_array_equal(info["schedule"], result.schedule)
    assert total == pytest.approx(result.min_rate, rel=1e-9)
    np.testing.assert_allclose(info["user_rates"], result.user_rates, rtol=1e-9)


def test_no_slack_flies_the_straight_line() -> None:
    sc = Scenario(T=40.0)  # N D = 1000 m = |qF - q0|
    flight = mu.Flight(sc, USERS, mu.draw(3, sc, USERS))
    bcd, heur = mu.bcd_sca(flight), mu.hover_heuristic(flight)
    assert is_feasible(sc, bcd.trajectory) and is_feasible(sc, heur.trajectory)
    assert bcd.min_rate >= heur.min_rate


def test_report_writes_the_tables_and_every_draw(tmp_path: Path) -> None:
    from agents.cli import main

    out = tmp_path / "multiuser"
    argv = ["--draws", "2", "--T", "50", "--jobs", "1", "--figure-draws", "1", "--out", str(out)]
    assert main(["compare", "--env", "RisUavMultiUser-v0", *argv]) == 0
    record = json.loads((out / "baselines.json").read_text())
    summary = record["summary"]["50"]
    assert summary["all feasible"] and summary["BCD-SCA >= heuristic on every draw"]
    assert summary["bound >= every method on every draw"]
    first, second = record["draws_records"]
    assert len(first["BCD-SCA"]["trajectory"]) == Scenario(T=50.0).N and "trajectory" not in second["BCD-SCA"]
    assert first["BCD-SCA"]["min_rate"] == pytest.approx(solved(50.0, 0)[1].min_rate, rel=1e-9)
    assert "# Max-min baselines" in (out / "baselines.md").read_text()


def test_committed_first_draw_at_T_200_is_reproduced() -> None:
    committed = Path(__file__).resolve().parents[1] / "results" / "multiuser" / "baselines.json"
    record = next(r for r in json.loads(committed.read_text())["draws_records"] if r["T"] == 200)
    sc = Scenario(T=200.0)
    flight = mu.Flight(sc, USERS, mu.draw(record["seed"], sc, USERS))
    assert mu.hover_heuristic(flight).min_rate == pytest.approx(record["heuristic"]["min_rate"], rel=1e-9)
    assert mu.bcd_sca(flight).min_rate == pytest.approx(record["BCD-SCA"]["min_rate"], rel=1e-6)
    assert mu.upper_bound(flight) == pytest.approx(record["upper bound"], rel=1e-9)


# Issue 22: the baselines under a b-bit RIS and imperfect CSI (``baselines.composition``).

COMPOSITION_T = 60.0
COMPOSITION_SEED = 10003


@functools.cache
def continuous_designs() -> dict[str, mu.MultiUserResult]:
    from baselines import composition

    flight = composition.flight_of(composition.make_env(T=COMPOSITION_T), COMPOSITION_SEED)
    return {name: method(flight) for name, method in composition.METHODS.items()}


@pytest.mark.parametrize("method", ["BCD-SCA", "hover heuristic"])
def test_quantised_after_is_the_envs_return_and_the_phase_models_rates(method: str) -> None:
    from baselines import composition

    design = continuous_designs()[method]
    env = composition.make_env(T=COMPOSITION_T, phase_bits=1)
    flown = composition.fly(env, COMPOSITION_SEED, design)
    np.testing.assert_allclose(flown.trajectory, design.trajectory, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(flown.schedule, design.schedule)
    recomputed = composition.served_rates(env, flown)
    # The users' rates are those of the served user's exact 1-bit optimum per slot.
    np.testing.assert_allclose(flown.user_rates, recomputed, rtol=1e-9)
    assert flown.min_rate == pytest.approx(recomputed.min(), rel=1e-9)
    assert flown.min_rate == composition.quantised_after(COMPOSITION_SEED, 1, method, T=COMPOSITION_T)
    # A discrete RIS never beats the continuous one (eq. 12 maximises |eq. 5| per slot).
    assert flown.min_rate < design.min_rate


def test_the_envs_return_equals_the_min_rate_it_reports() -> None:
    from baselines import composition

    design = continuous_designs()["BCD-SCA"]
    env = composition.make_env(T=COMPOSITION_T, phase_bits=2)
    env.reset(seed=COMPOSITION_SEED)
    total = 0.0
    for n in range(env.unwrapped.scenario.N):
        q = design.trajectory
        move = (q[n + 1] - env.unwrapped.trajectory[-1]) / env.unwrapped.scenario.D if n + 1 < len(q) else np.zeros(2)
        _, reward, _, _, _ = env.step(np.concatenate([move, np.eye(env.unwrapped.U)[design.schedule[n]]]))
        total += reward
    assert total == pytest.approx(composition.fly(env, COMPOSITION_SEED, design).min_rate, rel=1e-9)


def test_eight_bits_and_a_perfect_estimate_approach_the_continuous_design() -> None:
    from baselines import composition

    design = continuous_designs()["BCD-SCA"]
    continuous = composition.fly(composition.make_env(T=COMPOSITION_T), COMPOSITION_SEED, design).min_rate
    assert continuous == pytest.approx(design.min_rate, rel=1e-9)
    eight = composition.quantised_after(COMPOSITION_SEED, 8, T=COMPOSITION_T)
    assert continuous * (1 - 1e-3) < eight < continuous
    assert composition.on_estimate(COMPOSITION_SEED, 0.0, T=COMPOSITION_T) == pytest.approx(continuous, rel=1e-12)
    tiny = composition.on_estimate(COMPOSITION_SEED, 1e-8, T=COMPOSITION_T)
    assert tiny == pytest.approx(continuous, rel=1e-3)
    # A coarse RIS loses more: 1 bit below 2 bits below 8.
    assert composition.quantised_after(COMPOSITION_SEED, 1, T=COMPOSITION_T) < eight


@pytest.mark.parametrize("refresh", ["flight", "slot"])
def test_on_the_estimate_is_designed_on_h_plus_e_and_rated_on_the_true_channel(refresh: str) -> None:
    from baselines import composition
    from ris_uav_env.phases import draw_estimation_error

    eps = 0.1
    env = composition.make_env(T=COMPOSITION_T, csi_error=eps, csi_refresh=refresh)
    flight = composition.flight_of(env, COMPOSITION_SEED, estimate=True)
    # The estimate drawn again from the stream of reset(seed): the channels, then each user's error.
    rng = np.random.default_rng(COMPOSITION_SEED)
    true = draw_user_channels(env.unwrapped.sampler.scenarios, rng)
    for k, (sc, channel) in enumerate(zip(env.unwrapped.sampler.scenarios, true, strict=True)):
        e = draw_estimation_error(sc, eps, rng, slots=None if refresh == "flight" else sc.N)
        e = e if refresh == "flight" else e[0]
        np.testing.assert_array_equal(flight.channels[k].h_rg, channel.h_rg + e[1:])
        assert flight.channels[k].h_tilde == channel.h_tilde + e[0]
    design = mu.bcd_sca(flight)
    flown = composition.fly(env, COMPOSITION_SEED, design)
    np.testing.assert_allclose(flown.user_rates, composition.served_rates(env, flown), rtol=1e-9)
    assert flown.min_rate == composition.on_estimate(COMPOSITION_SEED, eps, csi_refresh=refresh, T=COMPOSITION_T)
    # Phases set on an estimate never beat eq. (12) on the true channel along the same flight,
    # and the rates the design expected (on the estimate) are not what the UAV gets.
    exact = composition.fly(composition.make_env(T=COMPOSITION_T), COMPOSITION_SEED, design)
    assert np.all(flown.rates <= exact.rates * (1 + 1e-12))
    assert flown.min_rate != pytest.approx(design.min_rate, rel=1e-6)


def test_a_design_the_env_cannot_fly_is_refused() -> None:
    from baselines import composition

    design = continuous_designs()["hover heuristic"]
    env = composition.make_env(T=COMPOSITION_T)
    with pytest.raises(ValueError, match="slots"):
        composition.fly(composition.make_env(T=COMPOSITION_T + 10), COMPOSITION_SEED, design)
    q = design.trajectory.copy()
    q[5:] += 3 * env.unwrapped.scenario.D  # a jump no move of at most D can make
    jumped = dataclasses.replace(design, trajectory=q)
    with pytest.raises(RuntimeError, match="off the design"):
        composition.fly(env, COMPOSITION_SEED, jumped)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_composition_report_writes_its_files_and_refuses_a_used_out(tmp_path: Path, capsys) -> None:
    """``ris-uav compare`` of the multi-user b-bit setting runs ``baselines.composition``."""
    from agents.cli import main

    out = tmp_path / "composition"
    setting = ["compare", "--env", "RisUavMultiUser-v0", "--env-kwargs", "phase_bits=1"]
    argv = [*setting, "--draws", "2", "--T", "45", "--bits", "1", "--csi-errors", "0", "0.1", "--out", str(out)]
    assert main(argv) == 0
    record = json.loads((out / "composition.json").read_text())
    assert record["seeds"] == [10000, 10001] and record["env_id"] == "RisUavMultiUser-v0"
    assert set(record["summary"]["bits"]) == {"1", "continuous"} and set(record["summary"]["csi"]) == {"0", "0.1"}
    assert record["summary"]["largest relative gap env vs recomputed"] < 1e-9
    first = record["draws_records"][0]
    # eps = 0 is the paper's RIS: the design on the estimate is the continuous one.
    continuous = first["continuous"]["BCD-SCA"]["min_rate"]
    assert first["csi"]["0"]["BCD-SCA"]["min_rate"] == pytest.approx(continuous, rel=1e-9)
    assert first["bits"]["1"]["BCD-SCA"]["min_rate"] < first["continuous"]["BCD-SCA"]["min_rate"]
    assert "BCD-SCA" in (out / "composition.md").read_text()
    assert (out / "composition.png").read_bytes()[:4] == b"\x89PNG"
    before = (out / "composition.json").read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "composition.json").read_bytes() == before
    bad_cases = (["--draws", "1"], ["--first", "19999"], ["--bits", "9"], ["--csi-errors", "-0.1"], ["--T", "45", "60"])
    for bad in bad_cases:
        assert main([*argv[:-2], "--out", str(tmp_path / "bad"), *bad]) == 2
    assert main([*setting, "T=45", "--draws", "2", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == len(bad_cases) + 1 and all(line.startswith("ris-uav compare: error:") for line in err), err
    assert "its env kwargs only pick it" in err[-1]
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_committed_composition_first_draw_is_reproduced() -> None:
    from baselines import composition

    committed = Path(__file__).resolve().parents[1] / "results" / "multiuser" / "composition" / "composition.json"
    doc = json.loads(committed.read_text())
    record = doc["draws_records"][0]
    again = composition.draw_task(record["seed"], doc["T"], [1], [0.1])
    for method in composition.METHODS:
        for part, key in (("bits", "1"), ("csi", "0.1")):
            assert again[part][key][method]["min_rate"] == pytest.approx(
                record[part][key][method]["min_rate"], rel=1e-6
            )
