"""BCD-SCA of several UAVs and its upper bound (``baselines.multi_uav_bcd``), flown through
``RisUavMultiUav-v0``: the exact rates it optimises against the env's, feasibility, BCD-SCA above
the heuristic, the bound above both, and the compare report."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from test_multi_uav import check_flight

from baselines import multi_uav_bcd as mb
from baselines import multi_uav_bound as mbb
from baselines.multi_uav import Design
from baselines.multi_uav_report import LAYOUTS, parse_fleet
from baselines.multi_uav_report import configure as report_configure
from baselines.multi_uav_report import run as report_run
from baselines.sca import Lemma1
from baselines.settings import setting_of
from ris_uav_env.channel import distances
from ris_uav_env.multi_uav import ENV_ID, link_rates, pair_distances


def _random_flight(seed: int, **kwargs):
    """A flight of random actions: its draw and last info."""
    env = gym.make(ENV_ID, **kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        _, _, done, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
    return mb.draw(seed, **kwargs), info


def test_the_link_table_is_the_envs_rates():
    d, info = _random_flight(3, K=3, T=50.0)
    q = info["trajectory"]
    table = mb.link_table(d, q)
    for n in (0, 20, 49):
        for link in ((0, 1), (2, 3), (1, 0)):
            np.testing.assert_allclose(
                table[n, :, :, link[0], link[1]], link_rates(d.fleet, d.h_tilde, d.h_rg, q[:, n], link), rtol=1e-9
            )
    # The flown schedule and RIS links scored by the table: the env's users' rates.
    design = Design(q, info["schedule"], info["ris_links"][:, 0])
    np.testing.assert_allclose(mb.design_rates(d, design), info["user_rates"], rtol=1e-9)


def test_the_aligned_link_attains_the_coherent_sum_that_the_bound_assumes():
    d, info = _random_flight(4, K=2, T=40.0)
    table = mb.link_table(d, info["trajectory"])
    fleet, sc = d.fleet, d.fleet.scenario
    A = np.sqrt(sc.rho) * np.abs(d.h_tilde)
    B = np.sqrt(sc.rho) * np.abs(d.h_rg).sum(axis=-1)
    K, U = fleet.K, fleet.U
    for k in range(K):
        for u in range(U):
            q = info["trajectory"][k]
            d_UG, d_UR = distances(fleet.user_scenarios[u], q[:, 0], q[:, 1])
            aligned = Lemma1.of_gains(sc, A[k, u], B[u]).rate(d_UG, d_UR)
            np.testing.assert_allclose(table[:, k, u, k, u], aligned, rtol=1e-9)
            # Any other phases give the link at most its aligned rate.
            assert np.all(table[:, k, u] <= aligned[:, None, None] * (1 + 1e-12))


def test_the_configuration_lp_is_at_least_its_rounding():
    d, info = _random_flight(5, K=2, T=40.0)
    served, ris = mb.configurations(d.fleet.K, d.fleet.U)
    assert len(served) == d.fleet.U**d.fleet.K * d.fleet.K
    rates = mb.configuration_rates(mb.link_table(d, info["trajectory"]), served, ris)
    x, eta = mb.schedule_lp(rates)
    assert np.all(x.sum(axis=1) <= 1 + 1e-9)
    N = rates.shape[0]
    choice = mb.improve_configurations(rates, np.argmax(x, axis=1))
    rounded = rates[np.arange(N), choice].sum(axis=0).min() / N
    assert rounded <= eta * (1 + 1e-6)
    # The improvement never lowers the min rate of where it starts.
    start = np.zeros(N, dtype=np.int64)
    improved = mb.improve_configurations(rates, start)
    assert rates[np.arange(N), improved].sum(axis=0).min() >= rates[np.arange(N), start].sum(axis=0).min()


def test_the_trajectory_step_keeps_the_separation_of_close_uavs():
    # Two UAVs 12 m apart whose users lie between their lanes' ends: the step must keep d_min = 10 m.
    kwargs = {"K": 2, "T": 60.0, "q0s": [[-500, 14], [-500, 26]], "qFs": [[500, 14], [500, 26]]}
    d = mb.draw(6, **kwargs)
    start = mb.heuristic(d)
    design = Design(start.trajectory, start.design.schedule, start.design.ris_uav)
    new = mb.TrajectoryStep(d).solve(design, mb.link_table(d, design.trajectory))
    assert new is not None
    assert pair_distances(new.transpose(1, 0, 2)).min() >= d.fleet.d_min * (1 - 1e-6)
    assert mb.feasible(d.fleet, new, d_min_tolerance=1e-6)


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])  # seed 1: the slow tier
def test_bcd_sca_is_feasible_beats_the_heuristic_and_stays_below_the_bound(seed):
    d = mb.draw(seed, K=2, T=50.0)
    bcd, heur = mb.bcd_sca(d), mb.heuristic(d)
    for result in (bcd, heur):
        check_flight(d.fleet, result.trajectory)
        assert mb.feasible(d.fleet, result.trajectory)
        # The reported score is the env's of the flown flight.
        flown = Design(result.trajectory, result.design.schedule, result.design.ris_uav)
        np.testing.assert_allclose(result.user_rates, mb.design_rates(d, flown), rtol=1e-9)
    assert bcd.min_rate > heur.min_rate
    assert np.all(np.diff(bcd.history) >= 0)
    assert mb.upper_bound(d) >= bcd.min_rate


@pytest.mark.slow
@pytest.mark.parametrize(("K", "U", "T"), [(3, 6, 100.0), (4, 4, 60.0)])
def test_bcd_sca_on_larger_fleets(K, U, T):
    # One draw each: the committed records (results/multi_uav/) score 8 test draws at K = 3, U = 6.
    d = mb.draw(0, K=K, T=T, users=[list(p) for p in LAYOUTS[U]])
    bcd, heur = mb.bcd_sca(d), mb.heuristic(d)
    check_flight(d.fleet, bcd.trajectory)
    assert bcd.min_rate > heur.min_rate
    assert mb.upper_bound(d) >= bcd.min_rate


def test_bad_input_is_one_line():
    d = mb.draw(0, K=2, T=40.0)
    with pytest.raises(ValueError, match="max_iter"):
        mb.bcd_sca(d, max_iter=-1)
    with pytest.raises(ValueError, match="epsilon"):
        mb.bcd_sca(d, epsilon=0.0)
    with pytest.raises(ValueError, match="start_names"):
        mb.bcd_sca(d, start_names=["straight"])
    with pytest.raises(ValueError, match="MAX_COLUMNS"):
        mb.bcd_sca(mb.draw(0, K=4, T=200.0, users=[list(p) for p in LAYOUTS[6]]))
    with pytest.raises(ValueError, match="--fleets"):
        parse_fleet("3y6")
    with pytest.raises(ValueError, match="U = 5"):
        parse_fleet("2x5")


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_the_setting_reports_bcd_sca_the_heuristic_and_the_bound(tmp_path):
    setting = setting_of(ENV_ID)
    assert setting.compare == "multi-uav"
    assert [m.name for m in setting.baselines({}, {})] == ["BCD-SCA", "heuristic"]
    parser = argparse.ArgumentParser()
    report_configure(parser)
    args = parser.parse_args(
        ["--draws", "2", "--seed-range", "validation", "--fleets", "2x4", "--T", "40", "--out", str(tmp_path)]
    )
    args.env_kwargs = {}
    assert report_run(args) == 0
    record = json.loads((tmp_path / "bcd.json").read_text())
    (row,) = record["summary"]
    assert row["all feasible"] and row["bound >= every method on every draw"]
    assert row["bound <= aligned bound on every draw"]
    assert "BCD-SCA" in (tmp_path / "bcd.md").read_text()
    args.env_kwargs = {"K": 3}
    with pytest.raises(ValueError, match="--env-kwargs"):
        report_run(args)


def test_the_committed_record_recomputes_on_its_first_draw():
    # The heuristic is NumPy physics of a fixed plan (rel 1e-9); the bound's dual weights come from
    # HiGHS, whose last bits may differ on another CPU (rel 1e-6).
    path = Path(__file__).resolve().parents[1] / "results" / "multi_uav" / "bcd.json"
    first = json.loads(path.read_text())["records"][0]
    d = mb.draw(first["seed"], K=first["K"], T=first["T"], users=[list(p) for p in LAYOUTS[first["U"]]])
    assert mb.heuristic(d).min_rate == pytest.approx(first["heuristic"]["min_rate"], rel=1e-9)
    assert mb.upper_bound(d) == pytest.approx(first["upper bound"], rel=1e-6)


@pytest.mark.slow  # seconds of optimiser or sweep time: the slow tier
def test_the_bound_groups_record_recomputes_its_bounds_on_its_first_draw():
    # The bounds' dual weights come from HiGHS, whose last bits may differ on another CPU (rel 1e-6).
    path = Path(__file__).resolve().parents[1] / "results" / "multi_uav" / "bound_groups" / "bcd.json"
    first = json.loads(path.read_text())["records"][0]
    d = mb.draw(first["seed"], K=first["K"], T=first["T"], users=[list(p) for p in LAYOUTS[first["U"]]])
    assert mb.heuristic(d).min_rate == pytest.approx(first["heuristic"]["min_rate"], rel=1e-9)
    assert mbb.configuration_bound(d) == pytest.approx(first["upper bound"], rel=1e-6)
    assert mb.upper_bound(d) == pytest.approx(first["aligned bound"], rel=1e-6)
