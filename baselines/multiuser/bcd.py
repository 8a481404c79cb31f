"""BCD-SCA of several users (``bcd_sca``; Wu, Zeng and Zhang, IEEE TWC 2018, Sec. III).

The schedule is relaxed to a_k[n] in [0, 1], sum_k a_k[n] <= 1. Block 1, fixed q: (a, eta) by an
LP (``schedule.schedule_lp``, HiGHS). Block 2, fixed a: each f_k is jointly convex in (u, v)
(Lemma 1), so its first-order expansion at the current distances is a global under-estimator, and
with ``d_UG,k[n] <= u_k[n]``, ``d_UR[n] <= v[n]`` kept as cones (f_k decreases in both) the step
``max eta s.t. (1/N) sum_n a_k[n] (lower bound of f_k) >= eta for all k, (1)`` is an SOCP
(``TrajectoryStep``, Clarabel on its conic form built with sparse arrays, km units as in
``baselines.sca``). Its optimum is at least the current eta (the current q is feasible and the
bound is tight there) and the true rates are at least the bound, so the relaxed min rate never
decreases: ``history`` is monotone. The alternation stops when its relative gain falls below
``epsilon``. The LP's optimum (a vertex, from HiGHS's crossover: every slot row needs a basic
variable and eta is basic, so at most U - 1 slots hold a second one) is fractional in at most
U - 1 slots (3 of 740 on draws 0-2), so rounding (per slot the user with the largest a_k[n])
loses little; the rounded schedule is then improved by moving single slots to the user with the
smallest rate (``improve_schedule``), and trajectory steps with that binary schedule fixed
(monotone in the exact min rate for the same reason) alternate with the slot moves until the
exact min rate stops improving.

Starts (``START_NAMES``): the cyclic hover heuristic (``heuristics.hover_heuristic``,
"heuristic"), the flight at constant speed along the segment q0 -> qF ("straight"), and the
single-user heuristic trajectory hovering above the RIS ("hover-RIS",
``heuristic.hover_trajectory(w_R)``). The heuristic's own schedule is refined as a further
candidate ("heuristic schedule") and the best rounded result is kept, so BCD-SCA >= the heuristic
on every draw by construction. The same binary refinement from one design:
``refined_ordered_heuristic`` (from ``heuristics.ordered_heuristic``) and ``refine`` (from any
trajectory, users that move included).

Measured (``results/multiuser``, ``ris-uav compare --env RisUavMultiUser-v0``, default users,
K = 50 draws): at T = 740 s (N = 740, U = 4) BCD-SCA takes 5.4-5.8 s per draw alone in a
process on this 2-core machine (draws 0, 1; 1.2-1.4 s from the heuristic start only), and
16.6 s on average, 27 s at most, with two draws in parallel beside other jobs. Its kept
result always came from the heuristic start (the straight and hover-RIS starts end lower),
at 1.003 x the heuristic (1.014 x at T = 200 s) and 0.995 x the upper bound (0.981 x).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sparse
from numpy.typing import ArrayLike, NDArray

from baselines import heuristic
from baselines.feasibility import check_feasible, is_feasible
from baselines.multiuser.flight import Flight, MultiUserResult, _no_slack, _result, straight
from baselines.multiuser.heuristics import hover_heuristic, ordered_heuristic
from baselines.multiuser.schedule import _ROUNDING, _relaxed, improve_schedule, schedule_lp
from baselines.sca import KM, MARGIN
from ris_uav_env.scenario import Scenario

START_NAMES: tuple[str, ...] = ("heuristic", "straight", "hover-RIS")
DEFAULT_MAX_ITER = 10
"""Iterations per alternation (relaxed, then binary) and start at most. From the heuristic
each alternation converged in at most 5 (K = 50 draws, T = 740 s and 200 s); from the
straight line it crawls (77 relaxed iterations to epsilon at N = 740 on draw 0) towards a
worse point (at most 0.996 of the kept result after 25), so the cap bounds the time."""
DEFAULT_EPSILON = 1e-4
"""Relative gain of the min rate below which an alternation stops (the paper's epsilon)."""


def _received(flight: Any) -> Any:
    """What each user of ``flight`` received before its slots (``_relaxed``): a re-plan's
    ``received`` attribute, None for a whole flight."""
    return getattr(flight, "received", None)


class TrajectoryStep:
    """Block 2 of BCD: ``max eta`` over q s.t. the Lemma-1 lower bound of every user's average
    rate is >= eta, and constraint (1); an SOCP solved by Clarabel, built directly in its
    conic form ``A x + s = b, s in K`` (sparse, vectorised), in km.

    Variables: q (N, 2), v[n] >= d_UR[n] (eq. 3) for every slot, u_k[n] >= d_UG,k[n] (eq. 2)
    only for the pairs (k, n) with a_k[n] > 0 (the others have no weight in any bound, so
    their cones would only cost time: after the LP most slots serve one user), and eta.
    User k's bound is ``c0_k - sum_n cu_k[n] u_k[n] - sum_n cv_k[n] v[n] >= eta`` with
    ``cu = -a_k g_u / N >= 0`` and ``cv = -a_k g_v / N >= 0`` (g the gradient of f_k per km,
    <= 0 since f_k decreases in both distances), ``c0`` the rest of the expansion.
    (A cvxpy DPP form of the same problem took 22 s to compile at N = 740, U = 4.)
    """

    def __init__(self, scenario: Scenario, users: NDArray[np.float64]) -> None:
        self.scenario = scenario
        self.users = users
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False

    def solve(self, flight: Flight, a: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The step from trajectory q (N, 2) m with schedule a (N, U); the new q in m, or None
        when Clarabel does not report an optimum."""
        sc = self.scenario
        N, U = a.shape
        d_UG, d_UR = flight.distances(q)
        f0 = flight.rates(q)
        g_u = np.empty_like(d_UG)
        g_v = np.empty_like(d_UG)
        for k, lemma in enumerate(flight.lemmas):
            g_u[:, k], g_v[:, k] = lemma.gradient(d_UG[:, k], d_UR)
        cu = np.maximum(-a * g_u * KM / N, 0.0)  # (N, U), per km
        cv = np.maximum(-a * g_v * KM / N, 0.0)
        c0 = (a * (f0 - g_u * d_UG - g_v * d_UR[:, None])).sum(axis=0)
        received = _received(flight)
        c0 = (c0 if received is None else c0 + received) / N
        slot, user = np.nonzero(a > 0)
        P = len(slot)
        # Columns: q_x (N), q_y (N), v (N), u of the active pairs (P), eta.
        QX, QY, V, UU, ETA = 0, N, 2 * N, 3 * N, 3 * N + P
        n_var = ETA + 1
        rows: list[NDArray] = []
        cols: list[NDArray] = []
        vals: list[NDArray] = []
        b_parts: list[NDArray] = []
        at = 0

        def put(r: ArrayLike, c: ArrayLike, v: ArrayLike) -> None:
            r, c, v = np.broadcast_arrays(np.asarray(r), np.asarray(c), np.asarray(v, dtype=float))
            rows.append(at + r.ravel())
            cols.append(c.ravel())
            vals.append(v.ravel())

        # Zero cone: q[1] = q0 (eq. 1b).
        put([0, 1], [QX, QY], 1.0)
        b_parts.append(np.asarray(sc.q_0) / KM)
        at += 2
        # Nonnegative cone: eta + sum cu u + sum cv v <= c0, one row per user.
        put(user, UU + np.arange(P), cu[slot, user])
        put(np.repeat(np.arange(U), N), V + np.tile(np.arange(N), U), cv.T.ravel())
        put(np.arange(U), ETA, 1.0)
        b_parts.append(c0)
        at += U
        # SOC (D; q[n+1] - q[n]) for n = 1..N-1 (eq. 1a), then (D; q[N] - qF) (eq. 1b): s = b - A x.
        D = sc.D * (1 - MARGIN) / KM
        n = np.arange(N - 1)
        put(3 * n + 1, QX + n + 1, -1.0)
        put(3 * n + 1, QX + n, 1.0)
        put(3 * n + 2, QY + n + 1, -1.0)
        put(3 * n + 2, QY + n, 1.0)
        last = 3 * (N - 1)
        put([last + 1, last + 2], [QX + N - 1, QY + N - 1], -1.0)
        b_steps = np.zeros((N, 3))
        b_steps[:, 0] = D
        b_steps[-1, 1:] = -np.asarray(sc.q_F) / KM
        b_parts.append(b_steps.ravel())
        at += 3 * N
        # SOC (v[n]; q[n] - w_R; z_U - z_R) >= d_UR[n] (eq. 3), then (u; q[n] - w_k; z_U) (eq. 2).
        for cone_slots, t_cols, centres, height in (
            (np.arange(N), V + np.arange(N), np.broadcast_to(np.asarray(sc.w_R), (N, 2)), sc.z_U - sc.z_R),
            # Users that move (``baselines.mobility``) have one position per slot, (N, U, 2).
            (slot, UU + np.arange(P), self.users[slot, user] if self.users.ndim == 3 else self.users[user], sc.z_U),
        ):
            m = len(cone_slots)
            base = 4 * np.arange(m)
            put(base, t_cols, -1.0)
            put(base + 1, QX + cone_slots, -1.0)
            put(base + 2, QY + cone_slots, -1.0)
            b_cone = np.zeros((m, 4))
            b_cone[:, 1:3] = -centres / KM
            b_cone[:, 3] = height / KM
            b_parts.append(b_cone.ravel())
            at += 4 * m
        A = sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(at, n_var))
        b = np.concatenate(b_parts)
        cones = [clarabel.ZeroConeT(2), clarabel.NonnegativeConeT(U)]
        cones += [clarabel.SecondOrderConeT(3)] * N + [clarabel.SecondOrderConeT(4)] * (N + P)
        objective = np.zeros(n_var)
        objective[ETA] = -1.0  # maximise eta
        P_zero = sparse.csc_matrix((n_var, n_var))
        solution = clarabel.DefaultSolver(P_zero, objective, A, b, cones, self.settings).solve()
        if solution.status != clarabel.SolverStatus.Solved:
            return None
        x = np.asarray(solution.x)
        out = np.stack([x[QX:QY], x[QY:V]], axis=1) * KM
        out[0] = sc.q_0  # q[1] = q0 holds to solver precision; make it exact
        return out


def _refine(
    flight: Flight,
    step: TrajectoryStep | None,
    a: NDArray[np.float64],
    q: NDArray[np.float64],
    history: list[float],
    max_iter: int,
    epsilon: float,
    relax: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Alternate the trajectory step with the schedule update (the LP if ``relax``, else
    ``improve_schedule`` on a binary a) from (a, q), appending the min rate to ``history``
    after each accepted iteration; returns (a, q, iterations). A step that fails, leaves (1)
    or lowers the min rate (solver inaccuracy) ends the run at the last accepted iterate."""
    U = flight.U
    received = _received(flight)
    iterations = 0
    while step is not None and iterations < max_iter:
        iterations += 1
        q_new = step.solve(flight, a, q)
        if q_new is None or not is_feasible(flight.scenario, q_new):
            break
        rates = flight.rates(q_new)
        if relax:
            a_new, value = schedule_lp(rates, received)
        else:
            s = improve_schedule(rates, np.argmax(a, axis=1), received)
            a_new = (s[:, None] == np.arange(U)).astype(float)
            value = _relaxed(rates, a_new, received)
        if value < history[-1] * (1 - _ROUNDING):
            break
        gain = (value - history[-1]) / max(value, 1e-300)
        a, q = a_new, q_new
        history.append(value)
        if gain < epsilon:
            break
    return a, q, iterations


def _bcd_run(
    flight: Flight,
    step: TrajectoryStep | None,
    q: NDArray[np.float64],
    max_iter: int,
    epsilon: float,
    schedule: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64], list[float], list[float], int]:
    """One BCD-SCA run from the feasible q: the relaxed alternation and its rounding (skipped
    when a TDMA ``schedule`` is given), then the binary refinement. Returns (trajectory,
    schedule, relaxed history, rounded history, iterations)."""
    history: list[float] = []
    iterations = 0
    received = _received(flight)
    if schedule is None:
        a, value = schedule_lp(flight.rates(q), received)
        history.append(value)
        a, q, iterations = _refine(flight, step, a, q, history, max_iter, epsilon, relax=True)
        schedule = np.argmax(a, axis=1)
    rates = flight.rates(q)
    schedule = improve_schedule(rates, schedule, received)
    one_hot = (schedule[:, None] == np.arange(flight.U)).astype(float)
    exact = [_relaxed(rates, one_hot, received)]
    one_hot, q, binary_iterations = _refine(flight, step, one_hot, q, exact, max_iter, epsilon, relax=False)
    return q, np.argmax(one_hot, axis=1), history, exact, iterations + binary_iterations


def bcd_sca(
    flight: Flight,
    *,
    start_names: Sequence[str] = START_NAMES,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float = DEFAULT_EPSILON,
) -> MultiUserResult:
    """BCD-SCA (module docstring) from each of ``start_names``; the best rounded result.

    The "heuristic" start gives two candidates: the relaxed BCD from the heuristic's
    trajectory, and the binary refinement of the heuristic's own trajectory and schedule
    ("heuristic schedule"), which is monotone from the heuristic's min rate: so BCD-SCA is
    never below ``hover_heuristic``. ``max_iter`` bounds each alternation (relaxed, then
    binary) per start; ``epsilon`` is the relative gain that stops one. With no slack in (1)
    the straight flight is the only trajectory and only the schedule is optimised.
    """
    began = time.perf_counter()
    unknown = sorted(set(start_names) - set(START_NAMES))
    if unknown or not start_names:
        raise ValueError(f"start_names = {list(start_names)!r}: expected a non-empty subset of {START_NAMES}")
    if max_iter < 0 or not epsilon > 0:
        raise ValueError(f"max_iter = {max_iter} must be >= 0 and epsilon = {epsilon} positive")
    sc = flight.scenario
    step = None if _no_slack(sc) else TrajectoryStep(sc, flight.users)
    candidates: list[tuple[str, NDArray[np.float64], NDArray[np.int64] | None]] = []
    if "heuristic" in start_names:
        h = hover_heuristic(flight)
        candidates += [("heuristic", h.trajectory, None), ("heuristic schedule", h.trajectory, h.schedule)]
    if "straight" in start_names:
        candidates.append(("straight", straight(sc), None))
    if "hover-RIS" in start_names:
        candidates.append(("hover-RIS", heuristic.hover_trajectory(sc, sc.w_R), None))
    best: tuple[float, str, Any] | None = None
    scores: dict[str, float] = {}
    for name, q0, schedule in candidates:
        q0 = check_feasible(sc, q0, f"start {name!r}")
        run = _bcd_run(flight, step, q0, max_iter, epsilon, schedule)
        value = float(flight.user_rates(run[0], run[1]).min())
        scores[name] = value
        if best is None or value > best[0]:
            best = (value, name, run)
    assert best is not None
    _, name, (q, schedule, history, exact, iterations) = best
    return _result(flight, "BCD-SCA", name, q, schedule, (history, exact), iterations, began, scores)


def refined_ordered_heuristic(
    flight: Flight, order: Sequence[int], max_iter: int = DEFAULT_MAX_ITER, epsilon: float = DEFAULT_EPSILON
) -> MultiUserResult:
    """``ordered_heuristic``'s design refined as BCD-SCA refines its "heuristic schedule" start:
    the binary refinement (the TDMA schedule by ``improve_schedule``, the trajectory by the SCA
    step with the schedule fixed, alternated), so never below the ordered heuristic's min rate.
    One user order for every draw, as ``ordered_heuristic``: an expert of one mode to imitate."""
    began = time.perf_counter()
    design = ordered_heuristic(flight, order)
    step = None if _no_slack(flight.scenario) else TrajectoryStep(flight.scenario, flight.users)
    q, schedule, history, exact, iterations = _bcd_run(
        flight, step, design.trajectory, max_iter, epsilon, design.schedule
    )
    return _result(flight, "BCD-SCA", f"refined {design.start}", q, schedule, (history, exact), iterations, began, {})


def refine(
    flight: Any,
    q: NDArray[np.float64],
    schedule: NDArray[np.int64] | None = None,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float = DEFAULT_EPSILON,
) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """One BCD-SCA run (``bcd_sca``'s, from one start) on any object with ``Flight``'s
    ``scenario``, ``users``, ``U``, ``lemmas``, ``rates``, ``distances`` (and, for a re-plan in
    flight, ``received``): users that move (``baselines.mobility``) included. From the feasible
    q, with the TDMA ``schedule`` given (only the binary refinement) or not (relaxed first).
    Returns (trajectory, schedule, iterations)."""
    step = None if _no_slack(flight.scenario) else TrajectoryStep(flight.scenario, flight.users)
    q, schedule, _, _, iterations = _bcd_run(flight, step, q, max_iter, epsilon, schedule)
    return q, schedule, iterations
