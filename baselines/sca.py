"""Algorithm 1 of the paper: closed-form phases (eq. 12), then SCA on the trajectory (problem 14).

With the phases of eq. (12) the rate of slot n is Lemma 1's function of the distances,
``f(u, v) = log2(1 + K1 u^-kappa + K2 v^-2 + K3 u^(-kappa/2) v^-1)`` at ``u = d_UG[n]``,
``v = d_UR[n]``, jointly convex in (u, v). Each SCA iteration maximises its first-order
expansion at the current trajectory, a global under-estimator, so R-bar never decreases
(minorise-maximise). Two forms of the subproblem are offered:

* ``form="soc"`` (default, measured faster): ``d_UG[n] <= u[n]`` and ``d_UR[n] <= v[n]``
  kept as the second-order cones they are. The constraints then do not depend on the
  iterate; only the objective's weights change.
* ``form="linear"``: the paper's problem (14), with ``u^2`` and ``v^2`` linearised
  (constraints 14b, 14c), a tighter restriction of the same step.

Numerical scaling: the subproblem's coefficients are tiny in SI units (1e-10 and below);
unscaled, Clarabel stopped with ``InsufficientProgress`` / ``optimal_inaccurate`` and the
iterates stalled, even below the heuristic start. So lengths are in km inside the
subproblem and the objective weights are normalised to a largest value of 1, so Clarabel
sees O(1) data.

Defaults, from ``results/sca_scaling.md`` (``ris-uav sca-scaling``): the cone form is faster
than the linearised one at every N measured, with one iteration fewer. Rebuilding the
problem each iteration (``dpp=False``) is the faster *single* solve, since the DPP compile
costs more than the whole rebuilt solve; a compiled DPP problem (``dpp=True``, cached per
scenario in the process) is faster per draw once it is reused, so batch runs over many
draws of one scenario (``ris-uav reproduce``) use it.

Several starts (``starts``) are run and the best kept: from the heuristic (fly to the
user) the iterates can crawl through hundreds of tiny iterations when the best hover point
is far from the user (near the RIS when the RIS link dominates), while the flight to the
best hover point, hover and leave starts next to the optimum and converges in a few.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines import heuristic
from baselines.feasibility import TOLERANCE_M, check_feasible, is_feasible
from ris_uav_env.channel import Channel, check_trajectory, distances, gains
from ris_uav_env.phases import average_rate
from ris_uav_env.scenario import Scenario

Form = Literal["soc", "linear"]
FORMS: tuple[str, ...] = ("soc", "linear")
START_NAMES: tuple[str, ...] = ("heuristic", "hover")

KM = 1000.0
"""Length unit of the subproblem, m."""
MARGIN = 1e-6
"""Relative shrink of D inside the subproblem, so that the solver's feasibility tolerance
never lets a returned step exceed D (the iterate is also checked against constraint (1))."""
DEFAULT_MAX_ITER = 200

_LN2 = float(np.log(2.0))
_HOVER_SAMPLES = 2001


@dataclass(frozen=True)
class Lemma1:
    """Coefficients of Lemma 1's ``f(u, v) = log2(1 + K1 u^-kappa + K2 v^-2 + K3 u^(-kappa/2) v^-1)``.

    ``u`` and ``v`` are the U-G and U-R distances in m; ``K1``, ``K2``, ``K3`` are in the
    matching powers of m (``K1``: m^kappa, ``K2``: m^2, ``K3``: m^(kappa/2 + 1)).
    """

    K1: float
    K2: float
    K3: float
    kappa: float

    @classmethod
    def beamforming(cls, scenario: Scenario, channel: Channel) -> Lemma1:
        """JT&PB: ``gamma0 |A u^(-kappa/2) + B / v|^2`` of eq. (13) expanded."""
        A, B = gains(scenario, channel)
        return cls.of_gains(scenario, A, B)

    @classmethod
    def of_gains(cls, scenario: Any, A: Any, B: Any) -> Lemma1:
        """``beamforming`` from the gains A, B of eq. (13); arrays (one entry per slot, for
        users that move: ``baselines.mobility``) give per-slot coefficients."""
        g0 = scenario.gamma0
        return cls(g0 * A**2, g0 * B**2, 2 * g0 * A * B, scenario.kappa)

    def rate(self, u: ArrayLike, v: ArrayLike) -> NDArray:
        """``f(u, v)``, bps/Hz."""
        return np.log1p(self._snr(u, v)) / _LN2

    def gradient(self, u: ArrayLike, v: ArrayLike) -> tuple[NDArray, NDArray]:
        """``(df/du, df/dv)`` in bps/Hz per m: ``B0 / (A0 ln 2)`` and ``C0 / (A0 ln 2)`` of (14)."""
        k = self.kappa
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        A0 = 1.0 + self._snr(u, v)
        B0 = -(k * self.K1 * u ** (-k - 1) + 0.5 * k * self.K3 * u ** (-0.5 * k - 1) / v)
        C0 = -(2 * self.K2 * v**-3 + self.K3 * u ** (-0.5 * k) * v**-2)
        return B0 / (A0 * _LN2), C0 / (A0 * _LN2)

    def _snr(self, u: ArrayLike, v: ArrayLike) -> NDArray:
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        k = self.kappa
        return self.K1 * u**-k + self.K2 * v**-2 + self.K3 * u ** (-0.5 * k) / v


@dataclass(frozen=True)
class ScaRun:
    """One SCA run from one start.

    Attributes:
        start: the start's name ("heuristic", "hover" or "init").
        trajectory: the last accepted iterate, (N, 2) in m; always feasible for (1).
        history: R-bar (bps/Hz) of the start and of each accepted iterate; non-decreasing.
        iterations: subproblems solved (accepted or not).
        status: "converged" (the paper's test with epsilon), "max_iter", "solver_failed"
            (status not optimal, or a solver error), "rate_decreased" or "infeasible_iterate".
        stop_reason: a sentence saying why the run stopped.
        solver_status: cvxpy's status of the last subproblem ("" when none was solved).
        wall_time_s: time of the run, problem construction included, s.
    """

    start: str
    trajectory: NDArray[np.float64]
    history: list[float]
    iterations: int
    status: str
    stop_reason: str
    solver_status: str
    wall_time_s: float

    @property
    def rate(self) -> float:
        return self.history[-1]


@dataclass(frozen=True)
class ScaResult:
    """The best of the runs of ``solve``.

    Attributes:
        trajectory: the best run's trajectory, (N, 2) in m, feasible for (1).
        average_rate: R-bar of eq. (8) of ``trajectory``, bps/Hz (``ris_uav_env.average_rate``
            with the phases of eq. 12; for ``baselines.npb`` see there).
        history: R-bar per iteration of the best run, non-decreasing.
        iterations: the best run's subproblem count.
        status, stop_reason, solver_status: the best run's (see ``ScaRun``).
        wall_time_s: time of all runs together, problem construction included, s.
        runs: every run, best or not.
    """

    trajectory: NDArray[np.float64]
    average_rate: float
    history: list[float]
    iterations: int
    status: str
    stop_reason: str
    solver_status: str
    wall_time_s: float
    runs: list[ScaRun] = field(default_factory=list)

    @classmethod
    def of_best(cls, best: ScaRun, runs: list[ScaRun], wall_time_s: float, achieved: float) -> ScaResult:
        """The result of the best run of a multi-start, whose trajectory achieves ``achieved``."""
        return cls(
            trajectory=best.trajectory,
            average_rate=achieved,
            history=best.history,
            iterations=best.iterations,
            status=best.status,
            stop_reason=best.stop_reason,
            solver_status=best.solver_status,
            wall_time_s=wall_time_s,
            runs=runs,
        )

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def max_iter_stopped(self) -> list[str]:
        """Names of the starts whose run ``max_iter`` stopped before epsilon did."""
        return [run.start for run in self.runs if run.status == "max_iter"]


class Subproblem:
    """Problem (14), or its cone form, for one scenario, solved for new weights each call.

    ``dpp=True`` compiles the problem once with cvxpy Parameters (DPP) and only updates
    their values; ``dpp=False`` rebuilds it with constants at each call.
    """

    def __init__(self, scenario: Scenario, form: Form = "soc", dpp: bool = False, **solver_options: Any) -> None:
        if form not in FORMS:
            raise ValueError(f"form = {form!r}: expected one of {', '.join(FORMS)}")
        self.scenario = scenario
        self.form = form
        self.dpp = dpp
        self.solver_options = solver_options
        self._problem: cp.Problem | None = None

    def solve(self, w: NDArray, c: NDArray, u0: NDArray, v0: NDArray) -> tuple[str, NDArray[np.float64] | None]:
        """Minimise ``sum w u + c v`` (weights >= 0: minus the gradient of R-bar, normalised)
        around the expansion point ``(u0, v0)`` (km). Returns cvxpy's status and q in m."""
        if self.dpp:
            if self._problem is None:
                self._params = self._make_params()
                self._problem, self._q = self._build(self._params)
            self._params["w"].value = w
            self._params["c"].value = c
            if self.form == "linear":
                self._params["u0"].value = u0
                self._params["v0"].value = v0
                self._params["u0sq"].value = u0**2
                self._params["v0sq"].value = v0**2
            problem, q = self._problem, self._q
        else:
            problem, q = self._build({"w": w, "c": c, "u0": u0, "v0": v0, "u0sq": u0**2, "v0sq": v0**2})
        problem.solve(solver=cp.CLARABEL, **self.solver_options)
        if problem.status != cp.OPTIMAL or q.value is None:
            return str(problem.status), None
        trajectory = np.asarray(q.value) * KM
        trajectory[0] = self.scenario.q_0  # q[1] = q0 holds to solver precision; make it exact
        return str(problem.status), trajectory

    def _make_params(self) -> dict[str, cp.Parameter]:
        N = self.scenario.N
        names = ["w", "c"] + (["u0", "v0", "u0sq", "v0sq"] if self.form == "linear" else [])
        return {name: cp.Parameter(N, nonneg=True, name=name) for name in names}

    def _build(self, p: dict[str, Any]) -> tuple[cp.Problem, cp.Variable]:
        sc = self.scenario
        N = sc.N
        D = sc.D * (1 - MARGIN) / KM
        q = cp.Variable((N, 2), name="q")
        u = cp.Variable(N, name="u")
        v = cp.Variable(N, name="v")
        ones = np.ones((N, 1))
        to_G = q - ones @ (np.asarray(sc.w_G)[None, :] / KM)
        to_R = q - ones @ (np.asarray(sc.w_R)[None, :] / KM)
        constraints = [
            q[0] == np.asarray(sc.q_0) / KM,  # eq. (1b): q[1] = q0
            cp.SOC(np.full(N - 1, D), q[1:] - q[:-1], axis=1),  # eq. (1a)
            cp.norm(q[N - 1] - np.asarray(sc.q_F) / KM) <= D,  # eq. (1b)
        ]
        if self.form == "soc":
            # d_UG[n] <= u[n], d_UR[n] <= v[n] (problem 14 before linearisation) as cones.
            constraints += [
                cp.SOC(u, cp.hstack([to_G, ones * (sc.z_U / KM)]), axis=1),
                cp.SOC(v, cp.hstack([to_R, ones * ((sc.z_U - sc.z_R) / KM)]), axis=1),
            ]
        else:
            # (14b), (14c): d^2 + u0^2 - 2 u0 u <= 0, the first-order bound on -u^2.
            constraints += [
                cp.sum(cp.square(to_G), axis=1) + (sc.z_U / KM) ** 2 + p["u0sq"] - 2 * cp.multiply(p["u0"], u) <= 0,
                cp.sum(cp.square(to_R), axis=1)
                + ((sc.z_U - sc.z_R) / KM) ** 2
                + p["v0sq"]
                - 2 * cp.multiply(p["v0"], v)
                <= 0,
            ]
        objective = cp.Minimize(p["w"] @ u + p["c"] @ v)  # (14a), sign flipped
        return cp.Problem(objective, constraints), q


@functools.lru_cache(maxsize=8)
def _compiled(scenario: Scenario, form: Form, solver_options: tuple[tuple[str, Any], ...]) -> Subproblem:
    """One DPP subproblem per (scenario, form, options), compiled at its first solve and
    reused by later ``solve`` calls in this process (the channel enters only as parameters)."""
    return Subproblem(scenario, form, dpp=True, **dict(solver_options))


def clear_compiled() -> None:
    """Forget the compiled DPP subproblems (to time the compile, or free memory)."""
    _compiled.cache_clear()


def _segment_rates(
    scenario: Scenario, lemma: Lemma1, lo: float, hi: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``_HOVER_SAMPLES`` points ``w_G + t (w_R - w_G)``, t in [lo, hi]: t, the points (m) and
    one slot's rate above each (bps/Hz)."""
    w_G = np.asarray(scenario.w_G)
    w_R = np.asarray(scenario.w_R)
    t = np.linspace(lo, hi, _HOVER_SAMPLES)
    points = w_G + np.multiply.outer(t, w_R - w_G)
    d_UG, d_UR = distances(scenario, points[:, 0], points[:, 1])
    return t, points, lemma.rate(d_UG, d_UR)


def best_hover_point(scenario: Scenario, lemma: Lemma1) -> NDArray[np.float64]:
    """The position (m) where one slot's rate ``f(d_UG, d_UR)`` is largest.

    ``f`` decreases in both distances, so moving any point onto the segment [w_G, w_R]
    (projection onto the line, then clipping) shortens both: the maximiser lies on that
    segment. It is found by sampling the segment, then resampling around the best sample.
    """
    lo, hi = 0.0, 1.0
    for _ in range(3):
        t, points, rates = _segment_rates(scenario, lemma, lo, hi)
        k = int(np.argmax(rates))
        step = (hi - lo) / (_HOVER_SAMPLES - 1)
        lo, hi = max(0.0, t[k] - step), min(1.0, t[k] + step)
    return points[k]


def hover_modes(scenario: Scenario, lemma: Lemma1, most: int = 3) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The local maxima of one slot's rate along [w_G, w_R], best first, at most ``most``:
    their positions (m, 2) in m and rates (m,) in bps/Hz, on the segment's first sampling
    (spacing |w_R - w_G| / 2000). When hovering above the user and above the RIS give
    nearly the same rate, the rate has one maximum near each and a dip between them."""
    _, points, rates = _segment_rates(scenario, lemma, 0.0, 1.0)
    up = np.concatenate(([True], rates[1:] > rates[:-1]))
    not_down = np.concatenate((rates[:-1] >= rates[1:], [True]))
    peaks = np.flatnonzero(up & not_down)
    peaks = peaks[np.argsort(-rates[peaks], kind="stable")][:most]
    return points[peaks], rates[peaks]


def starts(scenario: Scenario, lemma: Lemma1) -> dict[str, NDArray[np.float64]]:
    """The default starts: the heuristic (hover over the user) and the flight to the best
    hover point (``best_hover_point``), hover, leave (see the module docstring: the start
    decides how many iterations SCA needs)."""
    return {
        "heuristic": heuristic.trajectory(scenario),
        "hover": heuristic.hover_trajectory(scenario, best_hover_point(scenario, lemma)),
    }


def check_arguments(
    max_iter: Any, epsilon: Any, form: Any = "soc", dpp: Any = False, solver_options: Any = None
) -> None:
    """Raise ``ValueError`` naming the first bad argument of ``solve`` / ``run``, before any work:
    ``max_iter`` a whole number >= 0, ``epsilon`` None or a finite number > 0, ``form`` one of
    ``FORMS``, ``dpp`` a bool, ``solver_options`` None or a dict with string keys."""
    if isinstance(max_iter, (bool, np.bool_)) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise ValueError(f"max_iter = {max_iter!r}: expected a whole number of subproblems >= 0 (0 returns the start)")
    if epsilon is not None and (
        isinstance(epsilon, (bool, np.bool_))
        or not isinstance(epsilon, (int, float, np.integer, np.floating))
        or not (np.isfinite(epsilon) and epsilon > 0)
    ):
        raise ValueError(f"epsilon = {epsilon!r}: expected None (the scenario's) or a finite number > 0")
    if not isinstance(form, str) or form not in FORMS:
        raise ValueError(f"form = {form!r}: expected one of {', '.join(FORMS)}")
    if not isinstance(dpp, (bool, np.bool_)):
        raise ValueError(f"dpp = {dpp!r}: expected True or False")
    if solver_options is not None and (
        not isinstance(solver_options, dict) or not all(isinstance(k, str) for k in solver_options)
    ):
        raise ValueError(f"solver_options = {solver_options!r}: expected None or a dict of Clarabel settings")


def run(
    scenario: Scenario,
    lemma: Lemma1,
    objective: Callable[[NDArray[np.float64]], float],
    start: ArrayLike,
    *,
    start_name: str = "init",
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float | None = None,
    subproblem: Subproblem | None = None,
) -> ScaRun:
    """One SCA run of Algorithm 1 from the feasible trajectory ``start`` (N, 2), m.

    ``objective(q)`` is R-bar of a trajectory (bps/Hz); ``lemma`` gives its per-slot
    gradient. Stops when ``(R_k - R_{k-1}) / R_k < epsilon`` (the scenario's epsilon by
    default), after ``max_iter`` subproblems, or at the first failed iteration (solver
    status not optimal, an iterate outside (1), or a drop in R-bar beyond rounding); the
    last accepted iterate is returned in every case.
    """
    began = time.perf_counter()
    check_arguments(max_iter, epsilon)
    eps = scenario.epsilon if epsilon is None else float(epsilon)
    q = check_feasible(scenario, start, f"start {start_name!r}").copy()
    if scenario.N * scenario.D - scenario.span <= TOLERANCE_M:
        # Without slack the feasible set is one point per slot (tangent disks): the conic
        # subproblem has no interior and Clarabel fails on it, yet there is nothing to solve.
        q = heuristic.straight_line(scenario)
        reason = "no slack (N D = |qF - q0|): the straight flight at v_max is the only feasible trajectory"
        return ScaRun(start_name, q, [objective(q)], 0, "converged", reason, "", time.perf_counter() - began)
    sub = subproblem if subproblem is not None else Subproblem(scenario)
    history = [objective(q)]
    status, reason, solver_status = "max_iter", f"max_iter = {max_iter} subproblems solved before epsilon", ""
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        d_UG, d_UR = distances(scenario, q[:, 0], q[:, 1])
        g_u, g_v = lemma.gradient(d_UG, d_UR)
        scale = max(float(np.max(-g_u)), float(np.max(-g_v)))
        if not (np.isfinite(scale) and scale > 0):
            status, reason = "converged", "the rate gradient vanishes: no trajectory change can help"
            break
        try:
            solver_status, q_new = sub.solve(-g_u / scale, -g_v / scale, d_UG / KM, d_UR / KM)
        except cp.SolverError as exc:
            status, reason, solver_status = "solver_failed", f"solver error in iteration {iterations}: {exc}", "error"
            break
        if q_new is None:
            status, reason = "solver_failed", f"iteration {iterations}: solver status {solver_status!r}"
            break
        if not is_feasible(scenario, q_new):
            status, reason = "infeasible_iterate", f"iteration {iterations} returned a trajectory outside (1)"
            break
        rate_new = objective(q_new)
        gain = (rate_new - history[-1]) / rate_new
        if gain < 0:
            if -gain < eps:
                status, reason = "converged", f"iteration {iterations} changed R-bar by {gain:.2e} (rounding); kept"
            else:
                status, reason = "rate_decreased", f"iteration {iterations} lowered R-bar by {-gain:.2e} (relative)"
            break
        q = q_new
        history.append(rate_new)
        if gain < eps:
            status, reason = "converged", f"relative gain {gain:.2e} < epsilon = {eps:g} after {iterations} iterations"
            break
    return ScaRun(start_name, q, history, iterations, status, reason, solver_status, time.perf_counter() - began)


def solve_lemma1(
    scenario: Scenario,
    lemma: Lemma1,
    objective: Callable[[NDArray[np.float64]], float],
    *,
    init: ArrayLike | None = None,
    start_names: Sequence[str] = START_NAMES,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float | None = None,
    form: Form = "soc",
    dpp: bool = False,
    solver_options: dict[str, Any] | None = None,
) -> tuple[ScaRun, list[ScaRun], float]:
    """Run SCA from ``init`` or from each of ``start_names``; return (best, runs, wall time)."""
    began = time.perf_counter()
    check_arguments(max_iter, epsilon, form, dpp, solver_options)
    if init is not None:
        initial = {"init": check_trajectory(scenario, init)}
    else:
        unknown = sorted(set(start_names) - set(START_NAMES))
        if unknown or not start_names:
            raise ValueError(f"start_names = {list(start_names)!r}: expected a non-empty subset of {START_NAMES}")
        every = starts(scenario, lemma)
        initial = {name: every[name] for name in start_names}
    options = solver_options or {}
    sub = _compiled(scenario, form, tuple(sorted(options.items()))) if dpp else Subproblem(scenario, form, **options)
    runs = [
        run(scenario, lemma, objective, q0, start_name=name, max_iter=max_iter, epsilon=epsilon, subproblem=sub)
        for name, q0 in initial.items()
    ]
    best = max(runs, key=lambda r: r.rate)
    return best, runs, time.perf_counter() - began


def solve(
    scenario: Scenario,
    channel: Channel,
    *,
    init: ArrayLike | None = None,
    start_names: Sequence[str] = START_NAMES,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float | None = None,
    form: Form = "soc",
    dpp: bool = False,
    solver_options: dict[str, Any] | None = None,
) -> ScaResult:
    """JT&PB: Algorithm 1 for ``channel``, the best of several SCA starts.

    Args:
        scenario: the problem's parameters.
        channel: the channel realisation, fixed for the flight.
        init: a feasible start (N, 2) in m; when given, the only start.
        start_names: the default starts to run when ``init`` is None (see ``starts``).
        max_iter: subproblems per start at most; 0 returns the start itself.
        epsilon: stopping tolerance; default ``scenario.epsilon`` (the paper's 1e-4).
        form: "soc" (default) or "linear" (the paper's problem 14).
        dpp: solve a cvxpy DPP problem compiled once per scenario and form in this process
            (cached across calls) instead of rebuilding it each iteration.
        solver_options: passed to Clarabel through ``cvxpy.Problem.solve``.

    Returns:
        ``ScaResult``; its trajectory is feasible for (1) whatever the status.

    Raises:
        ValueError: one line naming ``scenario`` or ``channel`` when it is not a ``Scenario`` or
            a ``Channel`` of its M elements, or the argument that is out of range.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: a {type(scenario).__name__}, expected a ris_uav_env.scenario.Scenario")
    if not isinstance(channel, Channel):
        raise ValueError(
            f"channel: a {type(channel).__name__}, expected a ris_uav_env.channel.Channel (draw_channel, Channel(...))"
        )
    channel.check(scenario)
    lemma = Lemma1.beamforming(scenario, channel)

    def objective(q: NDArray[np.float64]) -> float:
        return average_rate(scenario, channel, q)

    best, runs, wall = solve_lemma1(
        scenario,
        lemma,
        objective,
        init=init,
        start_names=start_names,
        max_iter=max_iter,
        epsilon=epsilon,
        form=form,
        dpp=dpp,
        solver_options=solver_options,
    )
    return ScaResult.of_best(best, runs, wall, average_rate(scenario, channel, best.trajectory))
