"""T/NPB: the trajectory optimised without passive beamforming (Sec. IV benchmarks).

Without beamforming (NPB) the RIS is present but its phases are not optimised: they are
i.i.d. uniform on [0, 2 pi), drawn once per flight (the paper is silent; this project's
definition, with zero phases offered as ``phase_mode="zero"``), so the design cannot align
the two paths. The trajectory maximises the rate of the
*expected* received power over the phases,
``E|h_UG + h_RG^H Theta h_UR|^2 = rho |h_tilde|^2 d_UG^-kappa + rho sum_i |h_RG,i|^2 d_UR^-2``
(the cross terms have zero mean), which is Lemma 1's function with ``K1 = gamma0 A^2``,
``K2 = gamma0 rho sum_i |h_RG,i|^2`` and ``K3 = 0``; SCA (``baselines.sca``) optimises it
in the same way. The flown trajectory is then scored with the drawn random phases.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.sca import Lemma1, ScaResult, solve_lemma1
from ris_uav_env.channel import Channel, check_trajectory, distances, gains
from ris_uav_env.phases import average_rate
from ris_uav_env.scenario import Scenario


def lemma1_random_phases(scenario: Scenario, channel: Channel) -> Lemma1:
    """Lemma 1's coefficients of the expected-power SNR with random phases (K3 = 0)."""
    A, _ = gains(scenario, channel)
    g0 = scenario.gamma0
    K2 = g0 * scenario.rho * float(np.sum(np.abs(channel.h_rg) ** 2))
    return Lemma1(g0 * A**2, K2, 0.0, scenario.kappa)


def expected_power_rate(scenario: Scenario, channel: Channel, trajectory: ArrayLike) -> float:
    """R-bar of ``trajectory`` (N, 2) with the expected received power over random phases, bps/Hz.

    This is T/NPB's design objective, not an achieved rate; score a flight with
    ``ris_uav_env.average_rate(..., "random", theta)``.
    """
    q = check_trajectory(scenario, trajectory)
    d_UG, d_UR = distances(scenario, q[:, 0], q[:, 1])
    return float(np.mean(lemma1_random_phases(scenario, channel).rate(d_UG, d_UR)))


def solve(scenario: Scenario, channel: Channel, theta: NDArray[np.float64] | None = None, **options: Any) -> ScaResult:
    """T/NPB's trajectory: SCA on the expected-power rate, from the same starts as JT&PB.

    ``options`` are those of ``baselines.sca.solve`` (``init``, ``max_iter``, ``form``, ...).
    ``history`` holds the expected-power R-bar (non-decreasing). ``average_rate`` is R-bar
    with the random phases ``theta`` (M,) when given, else the expected-power R-bar.
    """
    channel.check(scenario)
    lemma = lemma1_random_phases(scenario, channel)

    def objective(q: NDArray[np.float64]) -> float:
        return expected_power_rate(scenario, channel, q)

    best, runs, wall = solve_lemma1(scenario, lemma, objective, **options)
    q = best.trajectory
    achieved = objective(q) if theta is None else average_rate(scenario, channel, q, "random", theta)
    return ScaResult.of_best(best, runs, wall, achieved)
