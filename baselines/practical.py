"""Baselines of the practical RIS (``phase_mode="practical"``: amplitude beta(theta), see
``ris_uav_env.practical``), registered as the setting "practical RIS" of ``RisUav-v0``.

Every design is flown through the practical phase model (``average_rate`` with the env's
``PracticalPhases``: per slot the phases that maximise the rate under beta), so the designs
differ only in their trajectory:

* **SCA, ideal model** (the mismatched optimiser): the paper's Algorithm 1 (``baselines.sca``),
  which assumes unit amplitude (eqs. 12-13), its trajectory then flown on the practical RIS.
* **SCA, matched** (``solve``): alternates the per-slot practical phase step with the SCA
  trajectory step. Given the trajectory, the practical phases of slot n fix the reflected sum
  ``B_n e^{j chi_n} / d_UR`` (``B_n`` complex amplitude times m, chi_n its angle to the direct
  path's); eq. (5) is then ``gamma0 |A d_UG^(-kappa/2) + B_n e^{j chi_n} / d_UR|^2``, which is
  Lemma 1's ``f(u, v)`` with per-slot ``K1 = gamma0 A^2``, ``K2 = gamma0 |B_n|^2``,
  ``K3 = 2 gamma0 A |B_n| max(cos chi_n, 0)`` (``practical_lemma``; the max keeps Lemma 1's
  convexity). SCA runs on that rate model
  (``baselines.sca.run``), each iterate accepted only if the *practical* R-bar (phases
  re-optimised at the new positions) does not fall; then the phases are recomputed, and so on
  until a round gains less than epsilon. It runs from three starts (``starts``: the mismatched
  design, the heuristic, and the flight to the best hover point under the practical phases) and
  keeps the best, the mismatched design's run unless another beats it by more than epsilon, so
  it is at least the mismatched optimiser on every draw, by construction (the tests check it);
  with unit amplitude its rate model is the ideal one and it returns the paper's SCA trajectory.
* **HT**: the heuristic (fly to the user, hover, leave) under the practical phases.
* **upper bound** (``baselines.bounds.upper_bound``): certified for the practical RIS too. For
  any phases, ``|a0 + sum_i c_i beta(theta_i) e^{j theta_i}| <= |a0| + sum_i |c_i| beta(theta_i)
  <= |a0| + sum_i |c_i|`` since 0 <= beta <= 1: each slot's practical SNR is at most the ideal
  aligned SNR of eq. (13) at the same position, which the bound maximises over each slot's
  reachable set.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines import heuristic, sca
from baselines.compare import HeuristicMethod, ScaMethod
from ris_uav_env.channel import Channel, cascade_polar, distances
from ris_uav_env.phases import (
    PHASE_ARGUMENTS,
    PRACTICAL,
    PracticalPhases,
    average_rate,
    make_phase_model,
    phase_model,
    slot_snr,
)
from ris_uav_env.scenario import Scenario

MISMATCHED = "SCA, ideal model"
MATCHED = "SCA, matched"
HEURISTIC = "HT"
METHODS: tuple[str, ...] = (MISMATCHED, MATCHED, HEURISTIC)
DEFAULT_ROUNDS = 10
"""Phase-step / trajectory-step rounds of the matched SCA at most."""
START_NAMES: tuple[str, ...] = ("ideal SCA", "heuristic", "practical hover")
"""The matched SCA's starts (``starts``)."""
HOVER_STEP = 20.0
"""Spacing of the coarse grid of ``best_hover_point``, m."""
HOVER_MARGIN = 50.0
"""How far the grid of ``best_hover_point`` reaches beyond q0, qF, w_G and w_R, m."""


def practical_lemma(
    scenario: Scenario, channel: Channel, trajectory: NDArray[np.float64], model: PracticalPhases
) -> sca.Lemma1:
    """Lemma 1's coefficients per slot with the reflected sum of ``model``'s phases at
    ``trajectory`` (N, 2) in m held fixed (module docstring): K1, K2, K3 (N,) each."""
    q = np.asarray(trajectory, dtype=float)
    x, y = q[:, 0], q[:, 1]
    _, d_UR = distances(scenario, x, y)
    theta = model.phases(scenario, channel, x, y, None)
    magnitude, angle, slope = cascade_polar(scenario, channel)
    phi_UR = (scenario.w_R[0] - x) / d_UR
    # d_UR times the reflected sum of eq. (5), rotated by -arg h_tilde (the direct path's phase).
    B = np.sum(
        magnitude * np.exp(1j * (angle + slope * phi_UR[:, None] - np.angle(channel.h_tilde)))
        * model.reflection.coefficient(theta),
        axis=-1,
    )  # fmt: skip
    A = np.sqrt(scenario.rho) * abs(channel.h_tilde)
    g0 = scenario.gamma0
    # Lemma 1 needs K3 >= 0 (f convex and decreasing in u and v, the SCA's weights >= 0); a
    # reflected sum opposing the direct path (cos chi_n < 0) is clipped to orthogonal. Every
    # step is still accepted only on the practical R-bar itself.
    return sca.Lemma1(g0 * A**2, g0 * np.abs(B) ** 2, 2 * g0 * A * np.maximum(B.real, 0.0), scenario.kappa)


def best_hover_point(scenario: Scenario, channel: Channel, model: PracticalPhases) -> NDArray[np.float64]:
    """The position (m) where one slot's SNR under ``model``'s phases is largest, on a grid: every
    ``HOVER_STEP`` m over the box around q0, qF, w_G and w_R (``HOVER_MARGIN`` m wider), then every
    ``HOVER_STEP / 10`` m within a step of the best. Unlike the ideal RIS's (``sca.best_hover_point``)
    it need not lie on [w_G, w_R]: the amplitude of each element depends on the phase it must take,
    which depends on the direction to the RIS, so the practical SNR is not a function of the two
    distances alone."""
    corners = np.array([scenario.q_0, scenario.q_F, scenario.w_G, scenario.w_R], dtype=float)
    lo, hi = corners.min(axis=0) - HOVER_MARGIN, corners.max(axis=0) + HOVER_MARGIN
    best = _best_on_grid(scenario, channel, model, lo, hi, HOVER_STEP)
    return _best_on_grid(scenario, channel, model, best - HOVER_STEP, best + HOVER_STEP, HOVER_STEP / 10)


def _best_on_grid(
    scenario: Scenario, channel: Channel, model: PracticalPhases, lo: NDArray, hi: NDArray, step: float
) -> NDArray[np.float64]:
    x, y = (np.arange(lo[i], hi[i] + step / 2, step) for i in (0, 1))
    X, Y = np.meshgrid(x, y)
    k = int(np.argmax(slot_snr(scenario, channel, X.ravel(), Y.ravel(), model)))
    return np.array([X.ravel()[k], Y.ravel()[k]])


def starts(
    scenario: Scenario, channel: Channel, model: PracticalPhases, ideal: NDArray[np.float64] | None = None
) -> dict[str, NDArray[np.float64]]:
    """The matched SCA's starts (``START_NAMES``): the paper's SCA trajectory (``ideal``, solved
    here if None: the mismatched design), the heuristic, and the flight to the best hover point
    under the practical phases (``best_hover_point``), hover, leave."""
    if ideal is None:
        ideal = sca.solve(scenario, channel, dpp=True).trajectory
    return {
        START_NAMES[0]: np.asarray(ideal, dtype=float),
        START_NAMES[1]: heuristic.trajectory(scenario),
        START_NAMES[2]: heuristic.hover_trajectory(scenario, best_hover_point(scenario, channel, model)),
    }


def _alternate(
    scenario: Scenario, channel: Channel, model: PracticalPhases, q: NDArray[np.float64], name: str,
    max_rounds: int, max_iter: int, eps: float, sub: sca.Subproblem,
) -> sca.ScaRun:  # fmt: skip
    """The phase step and the trajectory step alternated from ``q`` until a round gains < eps."""
    began = time.perf_counter()

    def objective(trajectory: NDArray[np.float64]) -> float:
        return average_rate(scenario, channel, trajectory, model)

    history = [objective(q)]
    status, reason, solver_status = "max_iter", f"max_rounds = {max_rounds} rounds before epsilon", ""
    rounds = 0
    for k in range(max_rounds):
        lemma = practical_lemma(scenario, channel, q, model)
        run = sca.run(scenario, lemma, objective, q, start_name=f"{name}, round {k + 1}", max_iter=max_iter,
                      epsilon=eps, subproblem=sub)  # fmt: skip
        rounds, solver_status = k + 1, run.solver_status
        gain = (run.rate - history[-1]) / run.rate
        if gain < eps:
            # Keep the round's start: with unit amplitude this returns the paper's trajectory as it is.
            status, reason = "converged", f"round {k + 1} gained {gain:.2e} < epsilon = {eps:g}"
            break
        q = run.trajectory
        history.append(run.rate)
    return sca.ScaRun(name, q, history, rounds, status, reason, solver_status, time.perf_counter() - began)


def solve(
    scenario: Scenario,
    channel: Channel,
    *,
    phase_mode: str | PracticalPhases = PRACTICAL,
    init: NDArray[np.float64] | None = None,
    start_names: tuple[str, ...] = START_NAMES,
    max_rounds: int = DEFAULT_ROUNDS,
    max_iter: int = sca.DEFAULT_MAX_ITER,
    epsilon: float | None = None,
    dpp: bool = False,
) -> sca.ScaResult:
    """The matched SCA: the phase step and the trajectory step alternated (module docstring)
    from each of ``start_names`` (``starts``; ``init`` is the "ideal SCA" start when given, else
    the paper's SCA is solved for it). The best run is kept, the "ideal SCA" one unless another
    beats it by more than epsilon (relative): so it is never below the mismatched design, and
    with unit amplitude it is the paper's trajectory. ``average_rate`` is the practical R-bar."""
    began = time.perf_counter()
    model = phase_model(phase_mode)
    if not isinstance(model, PracticalPhases) or model.estimate is not None:
        raise ValueError(f"phase_mode = {model.name!r}: the matched SCA designs for a practical RIS with perfect CSI")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)) or max_rounds < 0:
        raise ValueError(f"max_rounds = {max_rounds!r}: expected a whole number of rounds >= 0")
    unknown = sorted(set(start_names) - set(START_NAMES))
    if unknown or START_NAMES[0] not in start_names:
        raise ValueError(
            f"start_names = {list(start_names)!r}: expected a subset of {START_NAMES} with {START_NAMES[0]!r}"
        )
    sca.check_arguments(max_iter, epsilon)
    eps = scenario.epsilon if epsilon is None else float(epsilon)
    channel.check(scenario)
    every = starts(scenario, channel, model, init)
    sub = sca.Subproblem(scenario, dpp=dpp)
    runs = [_alternate(scenario, channel, model, every[n], n, max_rounds, max_iter, eps, sub) for n in START_NAMES
            if n in start_names]  # fmt: skip
    best = runs[0]
    for run in runs[1:]:
        if run.rate > best.rate * (1 + eps):
            best = run
    return sca.ScaResult.of_best(best, runs, time.perf_counter() - began, best.rate)


def _model(env_kwargs: Mapping[str, Any]) -> PracticalPhases:
    chosen = {k: v for k, v in env_kwargs.items() if k in PHASE_ARGUMENTS}
    model = make_phase_model(PRACTICAL, **chosen)
    assert isinstance(model, PracticalPhases)
    return model


def methods(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """The setting's designs as ``baselines.compare`` methods, each scored under its phase model."""

    mode = _model(env_kwargs).name
    return [
        ScaMethod(MISMATCHED, mode, options={"dpp": True, **options}),
        ScaMethod(MATCHED, mode, solver="practical", options={"phase_mode": mode, "dpp": True, **options}),
        HeuristicMethod(HEURISTIC, mode),
    ]
