"""Energy-efficient trajectories: Dinkelbach's method over an SCA of the trajectory, and heuristics.

Energy efficiency (EE) of a trajectory q (N, 2) under the optimal phases of eq. (12):

    EE = sum_n R[n] delta_t / sum_n E[n],   bit/Hz/J,

with R[n] the rate of slot n (eq. 7, ``ris_uav_env.slot_rates``) and E[n] = P(V[n]) delta_t
the propulsion energy of eq. (12) of Zeng et al. 2019 (``ris_uav_env.energy.flight_energy``;
V[n] = |q[n+1] - q[n]| / delta_t with q[N+1] = q_F). Every trajectory meets constraint (1)
and, unless ``a_max=None``, the acceleration bound ``|v[n+1] - v[n]| <= a_max delta_t``:
without it the optimum of this steady-flight model reverses every slot (see
``ris_uav_env.energy``). By default the bound is the env's for ``objective="energy_efficiency"``
(``acceleration_bound``): ``Scenario.a_max``, or the objective's 5 m/s^2 where the scenario has none.

Dinkelbach: EE is a ratio, so for a fixed lambda maximise ``F(q) = sum R - lambda sum P``
(an SCA, below), set lambda = EE of the result and repeat. F(q_k) = 0 at lambda = EE(q_k) and
SCA never lowers F, so EE(q_{k+1}) = lambda + F(q_{k+1}) / sum P >= EE(q_k): EE never
decreases over the Dinkelbach iterations (and the code refuses an iterate that lowers F
beyond rounding). Stop when EE's relative gain is below epsilon.

SCA of F for a fixed lambda, a global under-estimator tight at the current iterate q_k:
* the rate: Lemma 1's f(u, v), jointly convex and decreasing, replaced by its first-order
  expansion at (d_UG, d_UR) of q_k with u >= d_UG(q), v >= d_UR(q) as cones (the "soc" form
  of ``baselines.sca``);
* the energy, over-estimated (Zeng et al. 2019, Section III): the blade term is convex in
  the speed and the parasite term V^3 convex for V >= 0, both with a slack V >= |dq| / delta_t;
  the induced term is Pi y with a slack y > 0 and ``y^2 + |dq|^2 / (v0 delta_t)^2 >= 1 / y^2``
  (at equality y is the induced factor), whose convex left side is replaced by its
  first-order expansion at (y_k, dq_k), a lower bound, so the constraint is tighter and
  y over-estimates the induced factor of the new speed.
* the acceleration bound ``|dq[n+1] - dq[n]| <= a_max delta_t^2`` (second differences of q,
  q[N+1] = q_F) and constraint (1) are convex as they stand.

Scaling, as in ``baselines.sca``: lengths in km inside the subproblem, the objective per
slot (bps/Hz), so Clarabel sees O(1) data.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from baselines import heuristic
from baselines.feasibility import TOLERANCE_M, is_feasible
from baselines.sca import KM, MARGIN, Lemma1, best_hover_point
from ris_uav_env.channel import Channel, distances
from ris_uav_env.energy import (
    TABLE_I,
    RotaryWing,
    check_a_max,
    flight_energy,
    induced_factor,
    meets_acceleration,
    propulsion_power,
    slot_velocities,
)
from ris_uav_env.objectives import get_objective
from ris_uav_env.phases import slot_rates
from ris_uav_env.scenario import Scenario

FROM_SCENARIO = "scenario"
"""The default ``a_max`` of every function here: ``acceleration_bound(scenario)``."""
START_NAMES: tuple[str, ...] = ("straight", "loiter", "hover")
DEFAULT_STARTS: tuple[str, ...] = ("straight", "loiter")
DEFAULT_MAX_ITER = 100
DEFAULT_INNER_MAX_ITER = 1
"""SCA steps per lambda; 1 updates lambda after every step (still monotone in EE, and at a
fixed point the SCA step is stationary for F at lambda = EE, hence for EE)."""
SPEED = 10.0
"""Speed unit of the subproblem, m/s (O(1) speeds and power coefficients)."""
ACCEL_MARGIN = 1e-5
"""Relative shrink of a_max inside the subproblems, so that the solver's feasibility
tolerance never lets a returned trajectory exceed the bound."""


@dataclass(frozen=True)
class EnergyResult:
    """A trajectory and its energy efficiency: a heuristic, one Dinkelbach-SCA run, or the best run.

    Attributes:
        name: the method ("straight", "hover", "loiter") or, for an optimised run, "dinkelbach:" and its start.
        trajectory: (N, 2) in m; meets constraint (1) and the acceleration bound ``a_max``.
        energy_efficiency: sum_n R[n] delta_t / sum_n E[n], bit/Hz/J.
        average_rate: R-bar of eq. (8), bps/Hz.
        energy_total: sum_n E[n], J.
        a_max: the acceleration bound met, m/s^2 (None: unbounded).
        history: EE (bit/Hz/J) of the start and after each Dinkelbach iteration; non-decreasing.
        iterations: subproblems solved (0 for a heuristic).
        status: "heuristic", "converged", "max_iter", "solver_failed", "objective_decreased"
            or "infeasible_iterate".
        stop_reason: a sentence saying why the run stopped.
        wall_time_s: time of the run (of all runs, for the best of several), s.
        runs: for the best of several runs, every run.
    """

    name: str
    trajectory: NDArray[np.float64]
    energy_efficiency: float
    average_rate: float
    energy_total: float
    a_max: float | None
    history: list[float]
    iterations: int
    status: str
    stop_reason: str
    wall_time_s: float
    runs: tuple[EnergyResult, ...] = field(default=())


def acceleration_bound(scenario: Scenario, a_max: float | str | None = FROM_SCENARIO) -> float | None:
    """The acceleration bound (m/s^2; None: none) a flight of ``scenario`` meets: ``a_max``
    itself (validated) unless it is ``FROM_SCENARIO``, then ``scenario.a_max``, or where that is
    None the energy-efficiency objective's bound (5 m/s^2), as ``gym.make("RisUav-v0",
    objective="energy_efficiency", scenario=scenario)`` flies it."""
    if isinstance(a_max, str) and a_max == FROM_SCENARIO:
        return scenario.a_max if scenario.a_max is not None else get_objective("energy_efficiency").a_max
    return check_a_max(a_max)  # type: ignore[arg-type]


def efficiency(
    scenario: Scenario, channel: Channel, trajectory: ArrayLike, params: RotaryWing = TABLE_I
) -> tuple[float, float, float]:
    """(EE in bit/Hz/J, R-bar in bps/Hz, total energy in J) of ``trajectory`` (N, 2) in m."""
    rates = slot_rates(scenario, channel, trajectory)
    energy = flight_energy(trajectory, scenario.q_F, scenario.delta_t, params)
    total = float(np.sum(energy))
    return float(np.sum(rates) * scenario.delta_t / total), float(np.mean(rates)), total


def minimum_power_speed(params: RotaryWing = TABLE_I, v_max: float = np.inf) -> float:
    """The speed (m/s) of least propulsion power P(V) on [0, v_max] (10.21 m/s for Table I)."""
    upper = min(float(v_max), 4.0 * params.U_tip)
    found = minimize_scalar(lambda V: float(propulsion_power(V, params)), bounds=(0.0, upper), method="bounded")
    return float(found.x)


def is_flyable(scenario: Scenario, trajectory: ArrayLike, a_max: float | None) -> bool:
    """Constraint (1) and the acceleration bound, within rounding."""
    return is_feasible(scenario, trajectory) and meets_acceleration(trajectory, scenario.q_F, scenario.delta_t, a_max)


def _feasible_set(scenario: Scenario, q: cp.Variable, a_max: float | None) -> tuple[list[Any], Any]:
    """Constraint (1) and the acceleration bound on ``q`` (km), and the moves dq (N, 2) in km
    with q[N+1] = q_F (the last move lands on q_F, so |dq[N]| <= D is eq. 1b)."""
    D = scenario.D * (1 - MARGIN) / KM
    q_F = np.asarray(scenario.q_F)[None, :] / KM
    dq = cp.vstack([q[1:] - q[:-1], q_F - q[-1:]])
    constraints = [q[0] == np.asarray(scenario.q_0) / KM, cp.SOC(np.full(scenario.N, D), dq, axis=1)]
    if a_max is not None and scenario.N > 1:
        bound = a_max * scenario.delta_t**2 * (1 - ACCEL_MARGIN) / KM
        constraints.append(cp.SOC(np.full(scenario.N - 1, bound), dq[1:] - dq[:-1], axis=1))
    return constraints, dq


def flyable(scenario: Scenario, trajectory: ArrayLike, a_max: float | None) -> NDArray[np.float64]:
    """The trajectory nearest ``trajectory`` (least squares, m) that meets constraint (1) and the
    acceleration bound; ``trajectory`` itself when it already does. The set is never empty
    (the straight line at constant speed |qF - q0| / T meets both).

    Raises:
        RuntimeError: when the solver does not return an optimal, flyable trajectory.
    """
    target = np.asarray(trajectory, dtype=float)
    if is_flyable(scenario, target, a_max):
        return target
    q = cp.Variable((scenario.N, 2))
    constraints, _ = _feasible_set(scenario, q, a_max)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(q - target / KM)), constraints)
    problem.solve(solver=cp.CLARABEL)
    if problem.status != cp.OPTIMAL or q.value is None:
        raise RuntimeError(f"flyable: the projection's solver status is {problem.status!r}")
    out = np.asarray(q.value) * KM
    out[0] = scenario.q_0
    if not is_flyable(scenario, out, a_max):
        raise RuntimeError("flyable: the projection returned a trajectory outside constraint (1) or the bound")
    return out


def straight_trajectory(scenario: Scenario) -> NDArray[np.float64]:
    """q[n] = q0 + (n - 1) (qF - q0) / N, m: the segment at the constant speed |qF - q0| / T, so
    every move (the last lands on qF) is |qF - q0| / N <= D and the velocity never changes."""
    q0 = np.asarray(scenario.q_0)
    return q0 + np.arange(scenario.N)[:, None] / scenario.N * (np.asarray(scenario.q_F) - q0)


def loiter_trajectory(scenario: Scenario, target: ArrayLike, speed: float, a_max: float | None) -> NDArray[np.float64]:
    """Fly-hover-fly at v_max to ``target`` (``heuristic.hover_trajectory``) with the hover
    replaced by a loiter about the turning point at ``speed`` (m/s), on the smallest circle the
    bound allows; not yet flyable (see ``flyable``).

    On a circle flown at speed V, consecutive moves of V delta_t turn by theta, so the velocity
    changes by 2 V sin(theta / 2) per slot; ``sin(theta / 2) = min(1, a_max delta_t / (2 V))``
    is the tightest turn (theta = pi without a bound: back and forth), radius
    ``V delta_t / (2 sin(theta / 2))``.
    """
    base = heuristic.hover_trajectory(scenario, target)
    p = heuristic.turning_point(scenario, target)
    # The hover slots sit at p up to rounding (the outbound leg computes q0 + L1 e1).
    hover = np.flatnonzero(np.linalg.norm(base - p, axis=1) <= TOLERANCE_M)
    if hover.size < 2 or speed <= 0:
        return base
    half = 1.0 if a_max is None else min(1.0, a_max * scenario.delta_t / (2 * speed))
    theta = 2 * np.arcsin(half)
    radius = speed * scenario.delta_t / (2 * half)
    arrival = p - base[max(hover[0] - 1, 0)]
    phase0 = np.arctan2(arrival[1], arrival[0]) - np.pi / 2  # start tangent to the arrival
    angles = phase0 + theta * np.arange(hover.size)
    out = base.copy()
    out[hover] = p + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    out[0] = scenario.q_0
    return out


def _result(
    name: str,
    scenario: Scenario,
    channel: Channel,
    q: NDArray[np.float64],
    params: RotaryWing,
    a_max: float | None,
    began: float,
    **run: Any,
) -> EnergyResult:
    ee, rate, total = efficiency(scenario, channel, q, params)
    details = {"history": [ee], "iterations": 0, "status": "heuristic", "stop_reason": "a heuristic"} | run
    return EnergyResult(name, q, ee, rate, total, a_max, wall_time_s=time.perf_counter() - began, **details)


def straight_line(
    scenario: Scenario, channel: Channel, *, a_max: float | str | None = FROM_SCENARIO, params: RotaryWing = TABLE_I
) -> EnergyResult:
    """The straight line from q0 to qF at the constant speed |qF - q0| / T (no acceleration)."""
    began = time.perf_counter()
    a_max = acceleration_bound(scenario, a_max)
    return _result("straight", scenario, channel, straight_trajectory(scenario), params, a_max, began)


def fly_hover_fly(
    scenario: Scenario,
    channel: Channel,
    *,
    a_max: float | str | None = FROM_SCENARIO,
    params: RotaryWing = TABLE_I,
    target: ArrayLike | None = None,
) -> EnergyResult:
    """The paper's fly-hover-fly at v_max (``heuristic.hover_trajectory``) to ``target``, by
    default the rate-optimal hover point (``sca.best_hover_point``), made flyable for the
    acceleration bound by ``flyable`` (it brakes into and speeds out of the hover)."""
    began = time.perf_counter()
    a_max = acceleration_bound(scenario, a_max)
    point = best_hover_point(scenario, Lemma1.beamforming(scenario, channel)) if target is None else target
    q = flyable(scenario, heuristic.hover_trajectory(scenario, point), a_max)
    return _result("hover", scenario, channel, q, params, a_max, began)


def fly_loiter_fly(
    scenario: Scenario,
    channel: Channel,
    *,
    a_max: float | str | None = FROM_SCENARIO,
    params: RotaryWing = TABLE_I,
    target: ArrayLike | None = None,
    speed: float | None = None,
) -> EnergyResult:
    """Fly-hover-fly with the hover replaced by a loiter at ``speed`` (default the least-power
    speed, ``minimum_power_speed``) about ``target`` (default the rate-optimal hover point),
    made flyable by ``flyable``; see ``loiter_trajectory``."""
    began = time.perf_counter()
    a_max = acceleration_bound(scenario, a_max)
    point = best_hover_point(scenario, Lemma1.beamforming(scenario, channel)) if target is None else target
    V = minimum_power_speed(params, scenario.v_max) if speed is None else float(speed)
    if not (np.isfinite(V) and 0 <= V <= scenario.v_max):
        raise ValueError(f"speed = {speed!r}: the loiter speed must lie in [0, v_max = {scenario.v_max:g}] m/s")
    q = flyable(scenario, loiter_trajectory(scenario, point, V, a_max), a_max)
    return _result("loiter", scenario, channel, q, params, a_max, began)


HEURISTICS = {"straight": straight_line, "hover": fly_hover_fly, "loiter": fly_loiter_fly}
"""The heuristics by name; each is also a start of ``dinkelbach_sca``."""


def _subproblem(
    scenario: Scenario,
    lemma: Lemma1,
    params: RotaryWing,
    a_max: float | None,
    q_k: NDArray[np.float64],
    lam: float,
) -> tuple[str, NDArray[np.float64] | None]:
    """Maximise the SCA under-estimator of ``F = sum R - lam sum P`` (per slot) at ``q_k`` (m).
    Returns cvxpy's status and the new trajectory in m (None unless optimal or
    optimal_inaccurate)."""
    sc = scenario
    N, dt = sc.N, sc.delta_t
    d_UG, d_UR = distances(sc, q_k[:, 0], q_k[:, 1])
    g_u, g_v = lemma.gradient(d_UG, d_UR)  # bps/Hz per m, <= 0
    dq_k = slot_velocities(q_k, sc.q_F, dt) * dt / KM  # moves, km
    y_k = induced_factor(np.linalg.norm(dq_k, axis=1) * KM / dt, params)

    q = cp.Variable((N, 2), name="q")  # km
    u = cp.Variable(N, name="u")  # km
    v = cp.Variable(N, name="v")  # km
    V = cp.Variable(N, name="V")  # units of SPEED m/s
    y = cp.Variable(N, name="y")  # induced factor
    constraints, dq = _feasible_set(sc, q, a_max)
    ones = np.ones((N, 1))
    to_G = q - ones @ (np.asarray(sc.w_G)[None, :] / KM)
    to_R = q - ones @ (np.asarray(sc.w_R)[None, :] / KM)
    speed = KM / (params.v0 * dt)  # |dq| in km -> |dq| / (v0 delta_t)
    constraints += [
        cp.SOC(u, cp.hstack([to_G, ones * (sc.z_U / KM)]), axis=1),  # d_UG <= u
        cp.SOC(v, cp.hstack([to_R, ones * ((sc.z_U - sc.z_R) / KM)]), axis=1),  # d_UR <= v
        cp.SOC(V * (SPEED * dt / KM), dq, axis=1),  # V SPEED >= |dq| / delta_t
        # 1 / y^2 <= y^2 + |dq|^2 / (v0 dt)^2, the right side by its first-order lower bound.
        cp.power(y, -2)
        <= y_k**2
        + 2 * cp.multiply(y_k, y - y_k)
        + speed**2 * (np.sum(dq_k**2, axis=1) + 2 * cp.sum(cp.multiply(dq_k, dq - dq_k), axis=1)),
    ]
    power = (
        params.P0 * 3 * SPEED**2 / params.U_tip**2 * cp.square(V)
        + params.Pi * y
        + params.parasite * SPEED**3 * cp.power(V, 3)
    )
    rate = g_u * KM @ u + g_v * KM @ v  # the expansion's variable part, bps/Hz
    problem = cp.Problem(cp.Maximize((rate - lam * cp.sum(power)) / N), constraints)
    with warnings.catch_warnings():
        # "optimal_inaccurate" (Clarabel's AlmostSolved: it stalled near 1e-8) is accepted
        # here because the caller keeps an iterate only after checking it against constraint
        # (1), the bound and the exact objective; cvxpy's warning about it would be noise.
        warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
        problem.solve(solver=cp.CLARABEL)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or q.value is None:
        return str(problem.status), None
    out = np.asarray(q.value) * KM
    out[0] = sc.q_0
    return str(problem.status), out


def _dinkelbach_run(
    scenario: Scenario,
    channel: Channel,
    lemma: Lemma1,
    start: EnergyResult,
    params: RotaryWing,
    a_max: float | None,
    max_iter: int,
    inner_max_iter: int,
    epsilon: float,
    price: float | None = None,
) -> EnergyResult:
    """Dinkelbach iterations from the flyable ``start``; see the module docstring. With
    ``price`` (bit/Hz/J), lambda stays at it: the SCA of ``F = sum R - price sum P`` alone,
    up to ``max_iter`` steps (``weighted_sca``)."""
    began = time.perf_counter()
    sc = scenario
    name = f"{'dinkelbach' if price is None else 'weighted'}:{start.name}"
    q = start.trajectory
    if sc.N * sc.D - sc.span <= TOLERANCE_M:
        reason = "no slack (N D = |qF - q0|): the straight flight at v_max is the only feasible trajectory"
        q = straight_trajectory(sc)
        return _result(name, sc, channel, q, params, a_max, began, status="converged", stop_reason=reason)

    def objective(q: NDArray[np.float64], lam: float) -> tuple[float, float]:
        """(F = sum R - lam sum P in bps/Hz, sum R for the relative test)."""
        rates = float(np.sum(slot_rates(sc, channel, q)))
        return rates - lam * float(np.sum(flight_energy(q, sc.q_F, sc.delta_t, params))) / sc.delta_t, rates

    history = [start.energy_efficiency]
    status, reason = "max_iter", f"max_iter = {max_iter} subproblems solved before epsilon"
    iterations = 0
    stop = False
    while iterations < max_iter and not stop:
        lam, q_lam = (history[-1], q) if price is None else (price, q)
        F, _ = objective(q, lam)  # Dinkelbach: 0 up to rounding, lam is EE(q)
        for _ in range(inner_max_iter if price is None else max_iter):
            if iterations >= max_iter:
                break
            iterations += 1
            try:
                solver_status, q_new = _subproblem(sc, lemma, params, a_max, q, lam)
            except cp.SolverError as exc:
                status, reason, stop = "solver_failed", f"solver error in iteration {iterations}: {exc}", True
                break
            if q_new is None:
                status, reason, stop = "solver_failed", f"iteration {iterations}: solver status {solver_status!r}", True
                break
            if not is_flyable(sc, q_new, a_max):
                status, reason = "infeasible_iterate", f"iteration {iterations} left constraint (1) or the bound"
                stop = True
                break
            F_new, rates = objective(q_new, lam)
            gain = (F_new - F) / rates
            if gain < 0:
                # The under-estimator is tight at q, so only rounding may lower F.
                if -gain < epsilon:
                    status, reason = (
                        "converged",
                        f"iteration {iterations} changed F by {gain:.2e} (rounding); the previous iterate kept",
                    )
                else:
                    status, reason = "objective_decreased", f"iteration {iterations} lowered F by {-gain:.2e}"
                stop = True
                break
            q, F = q_new, F_new
            if gain < epsilon:
                if price is not None:
                    status, reason, stop = "converged", f"relative gain of F {gain:.2e} < epsilon = {epsilon:g}", True
                break
        if q is q_lam:
            break  # no step accepted for this lambda (a failure or rounding: stop is set)
        ee = efficiency(sc, channel, q, params)[0]
        if price is not None:
            history.append(ee)  # the weighted run's end (F, not EE, rose over its steps)
            break
        if ee < history[-1]:
            # F(q) >= F(q_lam) = 0 at lam = EE(q_lam) implies EE(q) >= lam, up to rounding.
            drop = (history[-1] - ee) / history[-1]
            status = "converged" if drop < epsilon else "objective_decreased"
            reason = f"iteration {iterations} lowered EE by {drop:.2e} (relative); the previous iterate kept"
            q = q_lam
            break
        relative = (ee - history[-1]) / ee
        history.append(ee)
        if not stop and relative < epsilon:
            status, reason = "converged", f"relative EE gain {relative:.2e} < epsilon = {epsilon:g}"
            stop = True
    return _result(
        name,
        sc,
        channel,
        q,
        params,
        a_max,
        began,
        history=history,
        iterations=iterations,
        status=status,
        stop_reason=reason,
    )


def dinkelbach_sca(
    scenario: Scenario,
    channel: Channel,
    *,
    a_max: float | str | None = FROM_SCENARIO,
    params: RotaryWing = TABLE_I,
    starts: Sequence[str] = DEFAULT_STARTS,
    max_iter: int = DEFAULT_MAX_ITER,
    inner_max_iter: int = DEFAULT_INNER_MAX_ITER,
    epsilon: float | None = None,
) -> EnergyResult:
    """The most energy-efficient trajectory found by Dinkelbach-SCA from each of ``starts``.

    Args:
        scenario: the problem's parameters.
        channel: the channel realisation, fixed for the flight (optimal phases, eq. 12).
        a_max: acceleration bound, m/s^2; None for none (the optimum then reverses every slot);
            default ``acceleration_bound(scenario)``.
        params: the rotary-wing parameters of eq. (12) of Zeng et al. 2019.
        starts: names of the heuristics (``HEURISTICS``) to start from; the best run is kept.
        max_iter: subproblems per start at most.
        inner_max_iter: SCA steps per lambda at most.
        epsilon: stopping tolerance on the relative gains; default ``scenario.epsilon``.

    Returns:
        the best run as an ``EnergyResult``, every run in ``runs``; its trajectory meets
        constraint (1) and the bound whatever the status.
    """
    began = time.perf_counter()
    channel.check(scenario)
    a_max = acceleration_bound(scenario, a_max)
    unknown = sorted(set(starts) - set(START_NAMES))
    if unknown or not starts:
        raise ValueError(f"starts = {list(starts)!r}: expected a non-empty subset of {START_NAMES}")
    if max_iter < 0 or inner_max_iter < 1:
        raise ValueError(f"max_iter = {max_iter}, inner_max_iter = {inner_max_iter}: need >= 0 and >= 1")
    eps = scenario.epsilon if epsilon is None else float(epsilon)
    if not eps > 0:
        raise ValueError(f"epsilon = {epsilon}: must be positive")
    lemma = Lemma1.beamforming(scenario, channel)
    runs = []
    for name in starts:
        start = HEURISTICS[name](scenario, channel, a_max=a_max, params=params)
        runs.append(_dinkelbach_run(scenario, channel, lemma, start, params, a_max, max_iter, inner_max_iter, eps))
    best = max(runs, key=lambda r: r.energy_efficiency)
    # The best run as it is, timed and listed as the whole multi-start.
    return dataclasses.replace(best, wall_time_s=time.perf_counter() - began, runs=tuple(runs))


def weighted_sca(
    scenario: Scenario,
    channel: Channel,
    price: float,
    *,
    a_max: float | str | None = FROM_SCENARIO,
    params: RotaryWing = TABLE_I,
    starts: Sequence[str] = DEFAULT_STARTS,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float | None = None,
    initial: ArrayLike | None = None,
) -> EnergyResult:
    """The rate-energy trade-off: maximise ``sum_n R[n] delta_t - price sum_n E[n]`` (bit/Hz),
    i.e. ``R-bar - w E`` with the weight ``w = price / T`` (bps/Hz per J), by SCA from each of
    ``starts``; the run with the largest weighted objective is kept.

    This is Dinkelbach's subproblem with lambda held at ``price`` (bit/Hz/J): ``price = 0``
    maximises R-bar alone (under the acceleration bound), and at ``price`` = the optimal EE its
    maximiser is the EE-optimal trajectory (Dinkelbach's fixed point), so sweeping ``price``
    traces the Pareto curve of R-bar against E through ``dinkelbach_sca``'s point.
    ``history`` holds the EE of the start and of the end; the arguments are ``dinkelbach_sca``'s,
    and ``initial`` (N, 2) in m, made flyable (``flyable``), replaces ``starts`` by one start:
    the optimum of a nearby price, so that a sweep follows the curve in a few steps.
    """
    began = time.perf_counter()
    channel.check(scenario)
    a_max = acceleration_bound(scenario, a_max)
    if not (isinstance(price, int | float) and not isinstance(price, bool) and np.isfinite(price) and price >= 0):
        raise ValueError(f"price = {price!r}: expected a finite weight >= 0, bit/Hz/J")
    unknown = sorted(set(starts) - set(START_NAMES))
    if unknown or not starts:
        raise ValueError(f"starts = {list(starts)!r}: expected a non-empty subset of {START_NAMES}")
    if max_iter < 0:
        raise ValueError(f"max_iter = {max_iter}: need >= 0")
    eps = scenario.epsilon if epsilon is None else float(epsilon)
    if not eps > 0:
        raise ValueError(f"epsilon = {epsilon}: must be positive")
    lemma = Lemma1.beamforming(scenario, channel)
    if initial is None:
        first = [HEURISTICS[name](scenario, channel, a_max=a_max, params=params) for name in starts]
    else:
        q = np.asarray(initial, dtype=float)
        if q.shape != (scenario.N, 2) or not np.all(np.isfinite(q)):
            raise ValueError(f"initial: expected a finite ({scenario.N}, 2) trajectory in m; got shape {q.shape}")
        first = [_result("initial", scenario, channel, flyable(scenario, q, a_max), params, a_max, began)]
    runs = [
        _dinkelbach_run(scenario, channel, lemma, start, params, a_max, max_iter, 1, eps, float(price))
        for start in first
    ]
    best = max(runs, key=lambda r: r.average_rate * scenario.T - price * r.energy_total)
    return dataclasses.replace(best, wall_time_s=time.perf_counter() - began, runs=tuple(runs))
