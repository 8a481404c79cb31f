"""Quantisation-aware SCA for a b-bit RIS: Algorithm 1 on the rate with the RIS amplitude
scaled by the mean quantisation loss.

With L = 2^b levels, eq. (12)'s phase of element i rounded to the nearest level leaves an
error delta_i in [-pi/L, pi/L]. Modelled as i.i.d. uniform there (the standard model of
uniform phase quantisation; Wu and Zhang, "Beamforming optimization for wireless network
aided by intelligent reflecting surface with discrete phase shifts", IEEE TCOM 2020), the
reflected sum ``sum_i |c_i| e^{j delta_i}`` concentrates for large M on its mean
``sinc(pi/L) sum_i |c_i|`` (E[cos delta] = sin(pi/L) / (pi/L), E[sin delta] = 0), so the slot's
SNR is about ``gamma0 |A u^(-kappa/2) + sinc(pi/L) B / v|^2``: Lemma 1 with B scaled by
``sinc(pi/L)``. This is an approximation (finite M, and the residuals of a structured
channel are not exactly uniform or independent); ``ris-uav variants`` measures at M = 90 how
the model's R-bar compares with the achieved b-bit R-bar of the same trajectory.

The design objective is the model's R-bar (so SCA's minorise-maximise applies); the flown
trajectory is scored with the b-bit phases of ``ris_uav_env.phases.DiscretePhases``. As
``baselines.npb`` does, this reuses ``baselines.sca``'s machinery with other Lemma-1
coefficients.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.sca import Lemma1, ScaResult, solve_lemma1
from ris_uav_env.channel import Channel, check_trajectory, distances, gains
from ris_uav_env.phases import average_rate, make_phase_model
from ris_uav_env.scenario import Scenario


def quantisation_factor(bits: int) -> float:
    """``sinc(pi / L) = sin(pi / L) / (pi / L)``, L = 2^b: the mean amplitude kept by uniform
    b-bit quantisation (0.637 at b = 1, 0.900 at b = 2, 0.974 at b = 3). Dimensionless."""
    x = np.pi / make_phase_model(phase_bits=bits).L  # validates bits
    return float(np.sin(x) / x)


def lemma1_quantised(scenario: Scenario, channel: Channel, bits: int) -> Lemma1:
    """Lemma 1's coefficients of ``gamma0 |A u^(-kappa/2) + s B / v|^2``, s = ``quantisation_factor``."""
    A, B = gains(scenario, channel)
    B = quantisation_factor(bits) * B
    g0 = scenario.gamma0
    return Lemma1(g0 * A**2, g0 * B**2, 2 * g0 * A * B, scenario.kappa)


def model_rate(scenario: Scenario, channel: Channel, trajectory: ArrayLike, bits: int) -> float:
    """R-bar of ``trajectory`` (N, 2) in m under the quantisation-aware model, bps/Hz: the
    design objective, not an achieved rate (score with ``average_rate`` and b-bit phases)."""
    q = check_trajectory(scenario, trajectory)
    d_UG, d_UR = distances(scenario, q[:, 0], q[:, 1])
    return float(np.mean(lemma1_quantised(scenario, channel, bits).rate(d_UG, d_UR)))


def solve(scenario: Scenario, channel: Channel, bits: int = 1, rule: str = "optimal", **options: Any) -> ScaResult:
    """SCA on the quantisation-aware rate, from the same starts as JT&PB.

    ``options`` are those of ``baselines.sca.solve``. ``history`` holds the model's R-bar
    (non-decreasing); ``average_rate`` is the achieved R-bar with b-bit phases (``rule``).
    """
    channel.check(scenario)
    lemma = lemma1_quantised(scenario, channel, bits)

    def objective(q: NDArray[np.float64]) -> float:
        return model_rate(scenario, channel, q, bits)

    best, runs, wall = solve_lemma1(scenario, lemma, objective, **options)
    model = make_phase_model(phase_bits=bits, phase_rule=rule)
    return ScaResult.of_best(best, runs, wall, average_rate(scenario, channel, best.trajectory, model))
