"""SCA (Algorithm 1): feasibility, monotone history, beats the heuristic, failure handling."""

import warnings

import cvxpy as cp
import numpy as np
import pytest
from conftest import assert_feasible

from baselines import heuristic, npb, sca
from ris_uav_env import Scenario, average_rate, draw_flight, slot_rates
from ris_uav_env.channel import distances


@pytest.fixture(scope="module")
def flights() -> list:
    out = []
    for T, seed in [(60, 0), (60, 1), (100, 2), (100, 3)]:
        sc = Scenario(T=T)
        channel, theta = draw_flight(sc, seed, "random")
        out.append((sc, channel, theta, sca.solve(sc, channel)))
    return out


def test_feasible_monotone_and_better_than_heuristic(flights: list) -> None:
    for sc, channel, _, result in flights:
        assert_feasible(sc, result.trajectory)
        assert result.status == "converged", result.stop_reason
        assert np.all(np.diff(result.history) >= 0)
        for run in result.runs:
            assert_feasible(sc, run.trajectory)
            assert np.all(np.diff(run.history) >= 0)
        starts = sca.starts(sc, sca.Lemma1.beamforming(sc, channel))
        assert [run.start for run in result.runs] == list(starts)
        for run in result.runs:
            assert run.history[0] == average_rate(sc, channel, starts[run.start])
        assert result.average_rate == average_rate(sc, channel, result.trajectory)
        assert result.average_rate == max(run.rate for run in result.runs)
        assert result.average_rate > average_rate(sc, channel, heuristic.trajectory(sc)) + 1e-3
        assert result.wall_time_s > 0 and result.iterations >= 1


def test_forms_and_dpp_reach_the_same_optimum(flights: list) -> None:
    sc, channel, _, reference = flights[1]
    for form in sca.FORMS:
        for dpp in (False, True):
            result = sca.solve(sc, channel, form=form, dpp=dpp)
            assert_feasible(sc, result.trajectory)
            assert result.average_rate == pytest.approx(reference.average_rate, rel=1e-4)


def test_single_start_from_init() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 4)
    start = heuristic.trajectory(sc)
    result = sca.solve(sc, channel, init=start)
    assert [run.start for run in result.runs] == ["init"]
    assert result.history[0] == average_rate(sc, channel, start)
    assert result.average_rate > result.history[0]


def test_iteration_cap_of_zero_returns_the_start() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 5)
    start = heuristic.trajectory(sc)
    result = sca.solve(sc, channel, init=start, max_iter=0)
    assert result.status == "max_iter" and "max_iter" in result.stop_reason
    assert result.max_iter_stopped == ["init"]
    np.testing.assert_array_equal(result.trajectory, start)
    assert result.history == [average_rate(sc, channel, start)]
    capped = sca.solve(sc, channel, max_iter=1)
    assert capped.status == "max_iter" and len(capped.history) == 2
    assert_feasible(sc, capped.trajectory)


def test_solver_limit_keeps_the_last_feasible_iterate() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 6)
    start = heuristic.trajectory(sc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result = sca.solve(sc, channel, init=start, solver_options={"max_iter": 1})
    assert result.status == "solver_failed"
    assert "user_limit" in result.stop_reason and result.solver_status == "user_limit"
    np.testing.assert_array_equal(result.trajectory, start)


class _Faulty(sca.Subproblem):
    """A subproblem that solves correctly ``good`` times, then misbehaves as ``mode`` says."""

    def __init__(self, scenario: Scenario, mode: str, good: int) -> None:
        super().__init__(scenario)
        self.mode = mode
        self.good = good

    def solve(self, w, c, u0, v0):  # type: ignore[no-untyped-def]
        if self.good > 0:
            self.good -= 1
            return super().solve(w, c, u0, v0)
        if self.mode == "error":
            raise cp.SolverError("injected failure")
        q = heuristic.trajectory(self.scenario)
        if self.mode == "infeasible":
            q[3] += 100.0
        return "optimal", q


@pytest.mark.parametrize(
    ("mode", "status"),
    [("error", "solver_failed"), ("infeasible", "infeasible_iterate"), ("worse", "rate_decreased")],
)
def test_injected_failures_return_the_last_good_iterate(mode: str, status: str) -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 7)
    lemma = sca.Lemma1.beamforming(sc, channel)

    def objective(q: np.ndarray) -> float:
        return average_rate(sc, channel, q)

    start = heuristic.trajectory(sc)
    first = sca.run(sc, lemma, objective, start, max_iter=1)
    result = sca.run(sc, lemma, objective, start, subproblem=_Faulty(sc, mode, good=1))
    assert result.status == status, result.stop_reason
    assert result.iterations == 2
    np.testing.assert_allclose(result.trajectory, first.trajectory, atol=1e-7)
    assert_feasible(sc, result.trajectory)
    assert result.history == pytest.approx(first.history)


def test_lemma1_matches_the_channel_and_its_gradient() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 8)
    q = heuristic.trajectory(sc)
    d_UG, d_UR = distances(sc, q[:, 0], q[:, 1])
    lemma = sca.Lemma1.beamforming(sc, channel)
    np.testing.assert_allclose(lemma.rate(d_UG, d_UR), slot_rates(sc, channel, q), rtol=1e-12)
    g_u, g_v = lemma.gradient(d_UG, d_UR)
    h = 1e-4
    np.testing.assert_allclose(g_u, (lemma.rate(d_UG + h, d_UR) - lemma.rate(d_UG - h, d_UR)) / (2 * h), rtol=1e-5)
    np.testing.assert_allclose(g_v, (lemma.rate(d_UG, d_UR + h) - lemma.rate(d_UG, d_UR - h)) / (2 * h), rtol=1e-5)
    assert np.all(g_u < 0) and np.all(g_v < 0)


def test_best_hover_point_beats_a_grid_of_the_plane() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 9)
    lemma = sca.Lemma1.beamforming(sc, channel)
    p = sca.best_hover_point(sc, lemma)
    x, y = np.meshgrid(np.linspace(-150, 150, 301), np.linspace(-100, 170, 271))
    grid = lemma.rate(*distances(sc, x, y))
    assert lemma.rate(*distances(sc, *p)) >= grid.max()


def test_npb_optimises_the_expected_power_rate() -> None:
    sc = Scenario(T=100)
    channel, theta = draw_flight(sc, 10, "random")
    result = npb.solve(sc, channel, theta)
    assert_feasible(sc, result.trajectory)
    assert np.all(np.diff(result.history) >= 0)
    assert result.history[-1] == npb.expected_power_rate(sc, channel, result.trajectory)
    assert result.history[-1] >= npb.expected_power_rate(sc, channel, heuristic.trajectory(sc))
    assert result.average_rate == average_rate(sc, channel, result.trajectory, "random", theta)
    # Random phases average out the cascade's cross terms: the empirical mean power matches.
    rng = np.random.default_rng(0)
    from ris_uav_env.channel import snr_full

    q = result.trajectory[:5]
    draws = [snr_full(sc, channel, q[:, 0], q[:, 1], rng.uniform(0, 2 * np.pi, sc.M)) for _ in range(4000)]
    mean_snr = np.mean(draws, axis=0)
    lemma = npb.lemma1_random_phases(sc, channel)
    d_UG, d_UR = distances(sc, q[:, 0], q[:, 1])
    np.testing.assert_allclose(mean_snr, 2 ** lemma.rate(d_UG, d_UR) - 1, rtol=0.1)


def test_bad_arguments_raise() -> None:
    sc = Scenario(T=60)
    channel, _ = draw_flight(sc, 11)
    with pytest.raises(ValueError, match="form"):
        sca.solve(sc, channel, form="sdp")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_iter"):
        sca.solve(sc, channel, max_iter=-1)
    with pytest.raises(ValueError, match="start_names"):
        sca.solve(sc, channel, start_names=("nowhere",))
    bad = heuristic.trajectory(sc)
    bad[-1] = (0.0, 0.0)
    with pytest.raises(ValueError, match="constraint"):
        sca.solve(sc, channel, init=bad)
    with pytest.raises(ValueError, match="M = 10"):
        sca.solve(sc.replace(M=10), channel)
