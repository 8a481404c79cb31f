"""Propulsion energy (Zeng et al. 2019, eq. 12, Table I) and the energy-efficiency baselines."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import assert_feasible
from scipy.optimize import minimize_scalar

from baselines import energy as be
from ris_uav_env import Scenario, average_rate, draw_flight, slot_rates
from ris_uav_env.energy import (
    TABLE_I,
    RotaryWing,
    acceleration_excess,
    flight_energy,
    induced_factor,
    meets_acceleration,
    propulsion_power,
    slot_speeds,
    slot_velocities,
)
from ris_uav_env.objectives import get_objective

A_MAX = get_objective("energy_efficiency").a_max


def power(V: float) -> float:
    return float(propulsion_power(V))


def test_table_I_numbers() -> None:
    assert round(TABLE_I.P0, 2) == 79.86
    assert round(TABLE_I.Pi, 2) == 88.63
    assert round(TABLE_I.v0, 2) == 4.03
    assert round(power(0.0), 2) == 168.48
    assert round(power(25.0), 2) == 248.95
    least = minimize_scalar(power, bounds=(0.0, 40.0), method="bounded", options={"xatol": 1e-8})
    assert (round(least.x, 2), round(least.fun, 2)) == (10.21, 125.99)
    per_metre = minimize_scalar(lambda V: power(V) / V, bounds=(1.0, 40.0), method="bounded", options={"xatol": 1e-8})
    assert (round(per_metre.x, 2), round(per_metre.fun, 2)) == (18.29, 8.83)
    assert be.minimum_power_speed() == pytest.approx(least.x, abs=1e-3)


def test_power_is_vectorised_and_the_induced_factor_solves_its_quartic() -> None:
    V = np.linspace(0.0, 30.0, 60).reshape(3, 20)
    P = propulsion_power(V)
    assert P.shape == V.shape
    np.testing.assert_array_equal(P.ravel(), [power(v) for v in V.ravel()])
    y = induced_factor(V)
    np.testing.assert_allclose(y**4 + y**2 * V**2 / TABLE_I.v0**2, 1.0, rtol=1e-12)
    with pytest.raises(ValueError, match="speeds"):
        propulsion_power([1.0, -0.1])
    with pytest.raises(ValueError, match="speeds"):
        propulsion_power(np.nan)


@pytest.mark.parametrize("name, value", [("W", -1.0), ("rho", 0.0), ("U_tip", np.inf), ("d0", "0.6"), ("k", True)])
def test_parameters_are_validated_by_name(name: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"RotaryWing\.{name} "):
        RotaryWing(**{name: value})


def test_slot_convention_lands_on_qF() -> None:
    q = np.array([[0.0, 0.0], [3.0, 4.0]])
    q_F = np.array([3.0, 10.0])
    np.testing.assert_array_equal(slot_velocities(q, q_F, 2.0), [[1.5, 2.0], [0.0, 3.0]])
    np.testing.assert_array_equal(slot_speeds(q, q_F, 2.0), [2.5, 3.0])
    np.testing.assert_array_equal(flight_energy(q, q_F, 2.0), propulsion_power([2.5, 3.0]) * 2.0)
    # |v[2] - v[1]| = |(-1.5, 1)| = 1.803 m/s against a_max delta_t.
    assert acceleration_excess(q, q_F, 2.0, 1.0) == pytest.approx(np.hypot(1.5, 1.0) - 2.0)
    assert meets_acceleration(q, q_F, 2.0, 1.0) and not meets_acceleration(q, q_F, 2.0, 0.5)
    assert meets_acceleration(q, q_F, 2.0, None)
    with pytest.raises(ValueError, match="a_max"):
        acceleration_excess(q, q_F, 2.0, 0.0)
    with pytest.raises(ValueError, match="q_F"):
        slot_speeds(q, [1.0], 2.0)
    with pytest.raises(ValueError, match="delta_t"):
        slot_speeds(q, q_F, -1.0)


def test_loiter_circle_turns_as_tightly_as_the_bound_allows() -> None:
    sc = Scenario(T=120)
    V = be.minimum_power_speed(TABLE_I, sc.v_max)
    for a_max, target in ((A_MAX, sc.w_G), (None, sc.w_G), (A_MAX, (37.3, -12.9)), (A_MAX, (-123.4, 56.7))):
        q = be.loiter_trajectory(sc, target, V, a_max)
        speeds = slot_speeds(q, sc.q_F, sc.delta_t)
        loiter = np.isclose(speeds, V, rtol=1e-9)
        assert loiter.sum() > 20
        v = slot_velocities(q, sc.q_F, sc.delta_t)
        turn = np.linalg.norm(np.diff(v, axis=0), axis=1)[loiter[:-1] & loiter[1:]]
        expected = 2 * V if a_max is None else a_max * sc.delta_t
        np.testing.assert_allclose(turn, expected, rtol=1e-9)


@pytest.fixture(scope="module")
def flights() -> list:
    out = []
    for T, seed, a_max in [(60, 0, A_MAX), (90, 1, A_MAX), (90, 2, A_MAX), (60, 3, None)]:
        sc = Scenario(T=T)
        channel, _ = draw_flight(sc, seed)
        out.append((sc, channel, a_max, be.dinkelbach_sca(sc, channel, a_max=a_max)))
    return out


def assert_flyable(sc: Scenario, q: np.ndarray, a_max: float | None) -> None:
    assert_feasible(sc, q)
    assert meets_acceleration(q, sc.q_F, sc.delta_t, a_max), acceleration_excess(q, sc.q_F, sc.delta_t, a_max)


def test_every_trajectory_is_flyable_and_EE_never_decreases(flights: list) -> None:
    for sc, channel, a_max, result in flights:
        assert result.a_max == a_max
        assert_flyable(sc, result.trajectory, a_max)
        assert result.status == "converged", result.stop_reason
        assert len(result.runs) == len(be.DEFAULT_STARTS)
        for run in result.runs:
            assert_flyable(sc, run.trajectory, a_max)
            assert np.all(np.diff(run.history) >= 0), run.history
            assert run.history[-1] == run.energy_efficiency
            assert run.iterations >= 1
        for method in be.HEURISTICS.values():
            assert_flyable(sc, method(sc, channel, a_max=a_max).trajectory, a_max)


def test_dinkelbach_beats_every_heuristic(flights: list) -> None:
    for sc, channel, a_max, result in flights:
        assert result.energy_efficiency == max(run.energy_efficiency for run in result.runs)
        for name, method in be.HEURISTICS.items():
            heuristic = method(sc, channel, a_max=a_max)
            assert heuristic.status == "heuristic" and heuristic.iterations == 0
            assert result.energy_efficiency > heuristic.energy_efficiency, name


def test_EE_recomputed_from_the_physics(flights: list) -> None:
    for sc, channel, _, result in flights:
        q = result.trajectory
        energy = flight_energy(q, sc.q_F, sc.delta_t)
        ee = np.sum(slot_rates(sc, channel, q)) * sc.delta_t / np.sum(energy)
        assert result.energy_efficiency == pytest.approx(ee, rel=1e-12)
        assert result.average_rate == pytest.approx(average_rate(sc, channel, q), rel=1e-12)
        assert result.energy_total == pytest.approx(np.sum(energy), rel=1e-12)


def test_unbounded_flight_jitters_at_the_least_power_speed(flights: list) -> None:
    """Without a_max the optimiser exploits the free reversals of the steady-flight model."""
    sc, _, a_max, result = flights[-1]
    assert a_max is None
    v = slot_velocities(result.trajectory, sc.q_F, sc.delta_t)
    turns = np.linalg.norm(np.diff(v, axis=0), axis=1)
    assert turns.max() > 4 * A_MAX * sc.delta_t


def test_bad_arguments_are_refused() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 0)
    for a_max in (0.0, -1.0, np.nan, "5"):
        with pytest.raises(ValueError, match="a_max"):
            be.dinkelbach_sca(sc, channel, a_max=a_max)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="starts"):
        be.dinkelbach_sca(sc, channel, starts=["nowhere"])
    with pytest.raises(ValueError, match="speed"):
        be.fly_loiter_fly(sc, channel, speed=sc.v_max + 1)


def test_no_slack_leaves_the_straight_flight() -> None:
    sc = Scenario(T=40)  # 1000 m at 25 m/s: N D = |qF - q0|
    channel, _ = draw_flight(sc, 0)
    result = be.dinkelbach_sca(sc, channel)
    assert_flyable(sc, result.trajectory, A_MAX)
    np.testing.assert_allclose(slot_speeds(result.trajectory, sc.q_F, sc.delta_t), sc.v_max)


def test_the_energy_model_stays_in_the_core_layer() -> None:
    """``ris_uav_env.energy`` imports neither the layers above nor their solvers."""
    code = (
        "import sys, ris_uav_env.energy; "
        "bad = sorted(m for m in ('baselines', 'agents', 'cvxpy', 'scipy') if m in sys.modules); "
        "sys.exit(f'imported {bad}' if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


def test_the_bound_is_the_scenarios_or_the_objectives() -> None:
    """``baselines.energy`` flies the bound ``gym.make(..., objective="energy_efficiency")`` flies."""
    import gymnasium as gym

    for fields, expected in (({}, A_MAX), ({"a_max": 2.0}, 2.0)):
        sc = Scenario(T=60, **fields)
        env = gym.make("RisUav-v0", objective="energy_efficiency", scenario=sc)
        assert be.acceleration_bound(sc) == env.unwrapped.scenario.a_max == expected
    sc = Scenario(T=60, a_max=2.0)
    assert be.acceleration_bound(sc, None) is None and be.acceleration_bound(sc, 3.0) == 3.0
    with pytest.raises(ValueError, match="a_max"):
        be.acceleration_bound(sc, "5")  # type: ignore[arg-type]
    channel, _ = draw_flight(sc, 0)
    result = be.dinkelbach_sca(sc, channel)
    assert result.a_max == 2.0 and all(run.a_max == 2.0 for run in result.runs)
    assert_flyable(sc, result.trajectory, 2.0)
    # The tighter bound is felt: the default-bounded optimum breaks it.
    free = be.dinkelbach_sca(Scenario(T=60), channel)
    assert free.a_max == A_MAX and not meets_acceleration(free.trajectory, sc.q_F, sc.delta_t, 2.0)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_weighted_sca_traces_the_trade_off(flights: list) -> None:
    """Price 0 maximises R-bar; the price EE* lands on Dinkelbach-SCA's EE; a dearer joule
    spends fewer of them. Every point is flyable."""
    sc, channel, a_max, best = flights[0]
    points = [be.weighted_sca(sc, channel, f * best.energy_efficiency, a_max=a_max) for f in (0.0, 1.0, 2.0)]
    for p in points:
        assert_flyable(sc, p.trajectory, a_max)
        assert p.status == "converged", p.stop_reason
        assert p.energy_efficiency <= best.energy_efficiency * (1 + 1e-3)
    rate_max, at_ee, dear = points
    assert rate_max.average_rate > at_ee.average_rate > dear.average_rate
    assert rate_max.energy_total > at_ee.energy_total > dear.energy_total
    assert at_ee.energy_efficiency == pytest.approx(best.energy_efficiency, rel=2e-3)
    with pytest.raises(ValueError, match="price"):
        be.weighted_sca(sc, channel, -1.0)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_energy_scores_resume_keeps_the_scored_draws_and_scores_the_rest(tmp_path, capsys) -> None:
    """``ris-uav compare`` of the energy setting: one record per T, resumable, never written over."""
    import json

    from agents.cli import main

    setting = ["compare", "--env", "RisUav-v0", "--env-kwargs", "objective=energy_efficiency"]
    args = [*setting, "--T", "60", "--draws", "2", "--seed-range", "validation"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert main([*args, "--out", str(full)]) == 0
    record = json.loads((full / "scores_T60_validation.json").read_text())
    assert record["T"] == 60 and record["seeds"] == [10000, 10001] and record["complete"]
    # A run stopped after its first draw, then resumed.
    part.mkdir()
    stopped = part / "scores_T60_validation.json"
    stopped.write_text(json.dumps({**record, "draws": record["draws"][:1], "complete": False}))
    assert main([*args, "--out", str(part), "--resume"]) == 0
    resumed = json.loads(stopped.read_text())
    assert resumed["complete"] and resumed["earlier_runs"] == [record["meta"]]
    assert resumed["draws"][0] == record["draws"][0]
    for key in ("seed", "beats_all", "a_max"):
        assert resumed["draws"][1][key] == record["draws"][1][key]
    for name, scored in record["draws"][1]["methods"].items():
        assert resumed["draws"][1]["methods"][name]["energy_efficiency"] == pytest.approx(
            scored["energy_efficiency"], rel=1e-9
        )
    assert resumed["summary"]["methods"].keys() == record["summary"]["methods"].keys()
    capsys.readouterr()
    # Other draws' record is refused, unchanged; so is a run over it without --overwrite, and
    # env kwargs the report does not take.
    before = stopped.read_text()
    assert main([*args, "--first", "1", "--out", str(part), "--resume"]) == 2
    assert "not a record of these draws" in capsys.readouterr().err and stopped.read_text() == before
    assert main([*args, "--out", str(part)]) == 2
    assert "--overwrite" in capsys.readouterr().err and stopped.read_text() == before
    # ``a_max=None`` is the env's unbounded flight, not the objective's default bound.
    free = [*setting, "a_max=None", "--T", "60", "--draws", "1", "--seed-range", "validation"]
    free += ["--out", str(tmp_path / "free")]
    assert main(free) == 0
    assert json.loads((tmp_path / "free" / "scores_T60_validation.json").read_text())["draws"][0]["a_max"] is None
    bad = [*setting, "T=60", "--draws", "2", "--out", str(tmp_path / "bad")]
    assert main(bad) == 2
    assert "but T (--T)" in capsys.readouterr().err and not (tmp_path / "bad").exists()
