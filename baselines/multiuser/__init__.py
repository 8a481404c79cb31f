"""Max-min baselines of ``RisUavMultiUser-v0``: BCD-SCA, a cyclic hover heuristic, an upper bound.

The problem (U users, TDMA, the RIS aligned to the served user by eq. 12): choose a trajectory
q (N, 2) m meeting constraint (1) and a schedule a_k[n] in {0, 1}, sum_k a_k[n] = 1, to

    maximise eta = min_k Rbar_k,   Rbar_k = (1/N) sum_n a_k[n] R_k(q[n])   (bps/Hz),

with ``R_k(q) = f_k(d_UG,k, d_UR)`` Lemma 1's function of user k's distances (eq. 13 with
user k's gains; ``multiuser.user_rates``).

* **BCD-SCA** (``bcd_sca``; Wu, Zeng and Zhang, IEEE TWC 2018, Sec. III): the schedule is
  relaxed to a_k[n] in [0, 1], sum_k a_k[n] <= 1. Block 1, fixed q: (a, eta) by an LP
  (``schedule_lp``, HiGHS). Block 2, fixed a: each f_k is jointly convex in (u, v)
  (Lemma 1), so its first-order expansion at the current distances is a global
  under-estimator, and with ``d_UG,k[n] <= u_k[n]``, ``d_UR[n] <= v[n]`` kept as cones
  (f_k decreases in both) the step ``max eta s.t. (1/N) sum_n a_k[n] (lower bound of
  f_k) >= eta for all k, (1)`` is an SOCP (``TrajectoryStep``, Clarabel on its conic form
  built with sparse arrays, km units as in ``baselines.sca``). Its optimum is at least the
  current eta (the current q is feasible and the bound is tight there) and the true rates
  are at least the bound, so the relaxed min rate never decreases: ``history`` is
  monotone. The alternation stops when its relative gain falls below ``epsilon``. The LP's
  optimum (a vertex, from HiGHS's crossover: every slot row needs a basic variable and eta
  is basic, so at most U - 1 slots hold a second one) is fractional in at most U - 1 slots
  (3 of 740 on draws 0-2), so rounding (per slot the user with the largest a_k[n]) loses
  little; the rounded schedule is then improved by moving single slots to the user with
  the smallest rate (``improve_schedule``), and trajectory steps with that binary schedule
  fixed (monotone in the exact min rate for the same reason) alternate with the slot moves
  until the exact min rate stops improving.
  Starts (``START_NAMES``): the cyclic hover heuristic below ("heuristic"), the flight at
  constant speed along the segment q0 -> qF ("straight"), and the single-user heuristic
  trajectory hovering above the RIS ("hover-RIS", ``heuristic.hover_trajectory(w_R)``).
  The heuristic's own schedule is refined as a further candidate ("heuristic schedule") and
  the best rounded result is kept, so BCD-SCA >= the heuristic on every draw by construction.
* **Cyclic hover heuristic** (``hover_heuristic``): each user's hover point is its
  single-user best point (``sca.best_hover_point``, on the segment [w_k, w_R]); every order
  of the users is tried (U! routes q0 -> p_order -> qF, flown at v_max, shrunk towards the
  segment q0 -> qF when T is too short), the hover slots are split among the users to
  equalise their average rates (``_water_fill``: each hover slot to the user with the
  smallest rate so far, optimal for this separable max-min), transit slots serve the user
  with the best rate there, then ``improve_schedule``; the best order is kept.
* **Upper bound** (``upper_bound``): see its docstring; a certified LP bound over the
  reachable sets of constraint (1).

Every trajectory returned passes ``feasibility.check_feasible``. Lengths in m, rates in
bps/Hz, times in s.

Measured (``results/multiuser``, ``ris-uav compare --env RisUavMultiUser-v0``, default users,
K = 50 draws): at T = 740 s (N = 740, U = 4) BCD-SCA takes 5.4-5.8 s per draw alone in a
process on this 2-core machine (draws 0, 1; 1.2-1.4 s from the heuristic start only), and
16.6 s on average, 27 s at most, with two draws in parallel beside other jobs. Its kept
result always came from the heuristic start (the straight and hover-RIS starts end lower),
at 1.003 x the heuristic (1.014 x at T = 200 s) and 0.995 x the upper bound (0.981 x).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sparse
from gymnasium.utils import seeding
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from baselines import bounds, heuristic
from baselines.feasibility import TOLERANCE_M, check_feasible, is_feasible
from baselines.sca import KM, MARGIN, Lemma1, best_hover_point
from ris_uav_env.channel import Channel
from ris_uav_env.multiuser import (
    check_users,
    draw_user_channels,
    schedule_rates,
    user_gains,
    user_rates,
    user_scenarios,
)
from ris_uav_env.scenario import Scenario

START_NAMES: tuple[str, ...] = ("heuristic", "straight", "hover-RIS")
DEFAULT_MAX_ITER = 10
"""Iterations per alternation (relaxed, then binary) and start at most. From the heuristic
each alternation converged in at most 5 (K = 50 draws, T = 740 s and 200 s); from the
straight line it crawls (77 relaxed iterations to epsilon at N = 740 on draw 0) towards a
worse point (at most 0.996 of the kept result after 25), so the cap bounds the time."""
DEFAULT_EPSILON = 1e-4
"""Relative gain of the min rate below which an alternation stops (the paper's epsilon)."""
_ROUNDING = 1e-12
"""Relative slack for float rounding when comparing rates that should be equal or larger."""


def draw(seed: int, scenario: Scenario, users: ArrayLike) -> tuple[Channel, ...]:
    """The users' channels that ``env.reset(seed=seed)`` of ``RisUavMultiUser-v0`` installs:
    gymnasium seeds ``np_random`` with ``seeding.np_random(seed)`` and the env draws
    ``draw_user_channels`` of the per-user scenarios from it."""
    rng = seeding.np_random(seed)[0]
    return draw_user_channels(user_scenarios(scenario, check_users(users)), rng)


@dataclass(frozen=True)
class Flight:
    """One flight's data: the scenario, the users (U, 2) m and their channels, with each
    user's gains A_k, B_k (eq. 13) and Lemma 1 coefficients (``sca.Lemma1``)."""

    scenario: Scenario
    users: NDArray[np.float64]
    channels: tuple[Channel, ...]
    scenarios: tuple[Scenario, ...] = field(init=False)
    lemmas: tuple[Lemma1, ...] = field(init=False)
    A: NDArray[np.float64] = field(init=False)
    B: NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        users = check_users(self.users)
        scenarios = user_scenarios(self.scenario, users)
        if len(self.channels) != len(users):
            raise ValueError(f"{len(self.channels)} channels for U = {len(users)} users")
        for sc, channel in zip(scenarios, self.channels, strict=True):
            channel.check(sc)
        A, B = user_gains(self.scenario, self.channels)
        object.__setattr__(self, "users", users)
        object.__setattr__(self, "scenarios", scenarios)
        lemmas = tuple(Lemma1.beamforming(s, c) for s, c in zip(scenarios, self.channels, strict=True))
        object.__setattr__(self, "lemmas", lemmas)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)

    @property
    def U(self) -> int:
        return len(self.users)

    def rates(self, q: ArrayLike) -> NDArray[np.float64]:
        """R_k(q[n]) (N, U), bps/Hz: each user's rate if served at q[n] (eq. 13)."""
        q = np.asarray(q, dtype=float)
        return user_rates(self.scenario, self.users, self.A, self.B, q[:, 0], q[:, 1])

    def distances(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """d_UG,k[n] (N, U) and d_UR[n] (N,), m (eqs. 2, 3)."""
        q = np.asarray(q, dtype=float)
        sc = self.scenario
        d_UG = np.sqrt(sc.z_U**2 + ((q[:, None, :] - self.users[None]) ** 2).sum(axis=-1))
        d_UR = np.sqrt((sc.z_U - sc.z_R) ** 2 + ((q - np.asarray(sc.w_R)) ** 2).sum(axis=-1))
        return d_UG, d_UR

    def user_rates(self, q: ArrayLike, schedule: ArrayLike) -> NDArray[np.float64]:
        """Rbar_k (U,) of a TDMA flight (``multiuser.schedule_rates``)."""
        return schedule_rates(self.scenario, self.users, self.channels, q, schedule)


@dataclass(frozen=True)
class MultiUserResult:
    """A max-min design for one flight.

    Attributes:
        method: "BCD-SCA" or "heuristic".
        start: the start (BCD-SCA) or the user order (heuristic) that gave the result.
        trajectory: (N, 2) m, feasible for (1).
        schedule: (N,) served user per slot (TDMA).
        user_rates: Rbar_k (U,) of ``trajectory`` and ``schedule``, bps/Hz.
        min_rate: min_k Rbar_k, bps/Hz.
        relaxed_min_rate: the relaxed min rate on ``trajectory``, bps/Hz: the LP value
            (``schedule_lp``) over fractional schedules, >= ``min_rate``; their gap is what
            TDMA rounding costs on this trajectory.
        history: the relaxed min rate per BCD iteration of the kept start (its start's LP
            value first), non-decreasing; empty for the heuristic and for the "heuristic
            schedule" candidate, which skip the relaxed stage.
        rounded_history: the exact min rate of the TDMA schedule per iteration of the binary
            refinement (after rounding), non-decreasing; the heuristic's is its min rate.
        iterations: BCD iterations of the kept start, its binary refinement included.
        wall_time_s: time of the whole call (every start), s.
        starts: the rounded min rate of every start (or order), bps/Hz.
    """

    method: str
    start: str
    trajectory: NDArray[np.float64]
    schedule: NDArray[np.int64]
    user_rates: NDArray[np.float64]
    min_rate: float
    relaxed_min_rate: float
    history: list[float]
    rounded_history: list[float]
    iterations: int
    wall_time_s: float
    starts: dict[str, float] = field(default_factory=dict)


def _relaxed(rates: NDArray[np.float64], a: NDArray[np.float64], received: Any = None) -> float:
    """min_k (1/N) (received_k + sum_n a_k[n] rates[n, k]), bps/Hz: the min rate of a
    (fractional) schedule; ``received`` (U,) what each user got before these N slots (rate x
    slots, bps/Hz; a re-plan in flight, ``baselines.mobility``), None for nothing."""
    totals = (a * rates).sum(axis=0)
    return float(((totals if received is None else totals + received) / rates.shape[0]).min())


def _received(flight: Any) -> Any:
    """What each user of ``flight`` received before its slots (``_relaxed``): a re-plan's
    ``received`` attribute, None for a whole flight."""
    return getattr(flight, "received", None)


def _lp(rates: NDArray[np.float64], received: Any = None) -> Any:
    """HiGHS's result of ``schedule_lp``'s LP; x = [a[:, 0], ..., a[:, U-1], eta] (column
    k N + n is a_k[n]), the first U inequality rows the users' rate constraints."""
    N, U = rates.shape
    rows_k = np.repeat(np.arange(U), N)
    cols = np.arange(U * N)
    user_rows = sparse.csr_matrix((-rates.T.ravel() / N, (rows_k, cols)), shape=(U, U * N + 1))
    user_rows = user_rows + sparse.csr_matrix((np.ones(U), (np.arange(U), np.full(U, U * N))), shape=(U, U * N + 1))
    slot_rows = sparse.csr_matrix((np.ones(U * N), (np.tile(np.arange(N), U), cols)), shape=(N, U * N + 1))
    A_ub = sparse.vstack([user_rows, slot_rows]).tocsc()
    b_ub = np.concatenate([np.zeros(U) if received is None else np.asarray(received) / N, np.ones(N)])
    c = np.zeros(U * N + 1)
    c[-1] = -1.0
    bounds_ = [(0.0, 1.0)] * (U * N) + [(0.0, None)]
    # Interior point + crossover (a basic, vertex solution): 3x faster than dual simplex here.
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds_, method="highs-ipm")
    if res.status != 0:
        raise RuntimeError(f"schedule LP failed: {res.message}")
    return res


def schedule_lp(rates: NDArray[np.float64], received: Any = None) -> tuple[NDArray[np.float64], float]:
    """Block 1 of BCD: ``max eta s.t. (1/N) sum_n a_k[n] rates[n, k] >= eta, sum_k a_k[n] <= 1,
    0 <= a <= 1`` for the per-slot rates (N, U) bps/Hz (plus ``received``, see ``_relaxed``).
    Returns a (N, U) and eta (bps/Hz)."""
    N, U = rates.shape
    a = np.clip(_lp(rates, received).x[:-1].reshape(U, N).T, 0.0, 1.0)
    # The reported eta is that of the clipped a, exactly: min_k (1/N) sum_n a_k[n] R_k[n].
    return a, _relaxed(rates, a, received)


def dual_bound(rates: NDArray[np.float64]) -> float:
    """An upper bound on ``schedule_lp``'s optimum (bps/Hz) that holds whatever the LP
    solver's accuracy: for any weights lambda >= 0 with sum_k lambda_k = 1 and any feasible
    a, eta <= sum_k lambda_k (1/N) sum_n a_k[n] r_k[n] <= (1/N) sum_n max_k lambda_k r_k[n]
    (as sum_k a_k[n] <= 1); lambda is HiGHS's dual of the users' rows, normalised, at which
    the two sides meet (strong duality)."""
    res = _lp(rates)
    lam = np.maximum(-np.asarray(res.ineqlin.marginals[: rates.shape[1]]), 0.0)
    lam = lam / lam.sum() if lam.sum() > 0 else np.full(rates.shape[1], 1.0 / rates.shape[1])
    return float((lam * rates).max(axis=1).mean())


def improve_schedule(rates: NDArray[np.float64], schedule: ArrayLike, received: Any = None) -> NDArray[np.int64]:
    """Greedy slot moves on a TDMA schedule (N,) for the per-slot rates (N, U): while moving one
    slot from its user to the user with the smallest average rate raises the min rate, make
    the move that raises it most. Each move strictly raises the min, so it ends. ``received``:
    see ``_relaxed``."""
    s = np.asarray(schedule, dtype=np.int64).copy()
    N, U = rates.shape
    slots = np.arange(N)
    totals = np.bincount(s, weights=rates[slots, s], minlength=U)
    totals = (totals if received is None else totals + received) / N
    for _ in range(N * U):
        k = int(np.argmin(totals))
        current = totals[k]
        # Every candidate slot n (not k's): the totals after moving it from s[n] to k.
        after = np.broadcast_to(totals, (N, U)).copy()
        after[slots, s] -= rates[slots, s] / N
        after[:, k] += rates[:, k] / N
        new_min = after.min(axis=1)
        new_min[s == k] = -np.inf
        n = int(np.argmax(new_min))
        if not new_min[n] > current * (1 + _ROUNDING):
            break
        totals = after[n]
        s[n] = k
    return s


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


def _no_slack(scenario: Scenario) -> bool:
    """N D = |qF - q0|: the straight flight at v_max is the only feasible trajectory (the
    conic step has no interior then, as in ``baselines.sca``)."""
    return scenario.N * scenario.D - scenario.span <= TOLERANCE_M


def straight(scenario: Scenario) -> NDArray[np.float64]:
    """q[n] = q0 + (n - 1) (qF - q0) / N, m: the constant-speed flight along the segment that
    ends one step of |qF - q0| / N <= D short of qF (feasible for every valid T)."""
    if _no_slack(scenario):
        return heuristic.straight_line(scenario)
    q0 = np.asarray(scenario.q_0)
    step = (np.asarray(scenario.q_F) - q0) / scenario.N
    return q0 + np.arange(scenario.N)[:, None] * step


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


def _result(
    flight: Flight,
    method: str,
    start: str,
    q: NDArray[np.float64],
    schedule: NDArray[np.int64],
    histories: tuple[list[float], list[float]],
    iterations: int,
    began: float,
    starts: dict[str, float],
) -> MultiUserResult:
    q = check_feasible(flight.scenario, q, f"{method} trajectory ({start})")
    rates = flight.user_rates(q, schedule)
    return MultiUserResult(
        method=method,
        start=start,
        trajectory=q,
        schedule=np.asarray(schedule, dtype=np.int64),
        user_rates=rates,
        min_rate=float(rates.min()),
        relaxed_min_rate=schedule_lp(flight.rates(q))[1],
        history=histories[0],
        rounded_history=histories[1],
        iterations=iterations,
        wall_time_s=time.perf_counter() - began,
        starts=starts,
    )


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


def _legs(points: NDArray[np.float64], q0: NDArray, qF: NDArray, D: float) -> tuple[list[NDArray], NDArray]:
    """The transit positions of the route q0 -> points -> qF flown at v_max with uniform steps
    of at most D that land on every hover point: per leg to a hover point, its positions after
    q0 or the previous hover point, and the final leg's positions short of qF (the last within
    D of qF, eq. 1b). Returns (legs, final leg), each (m, 2) m."""
    legs = []
    start = q0
    for p in points:
        length = float(np.hypot(*(p - start)))
        moves = math.ceil(length / D * (1 - _ROUNDING)) if length > 0 else 0
        frac = np.arange(1, moves + 1)[:, None] / max(moves, 1)
        legs.append(start + frac * (p - start))
        start = p
    length = float(np.hypot(*(qF - start)))
    moves = max(math.ceil(length / D * (1 - _ROUNDING)) - 1, 0)
    frac = np.arange(1, moves + 1)[:, None] / (moves + 1)
    return legs, start + frac * (qF - start)


def _transit_slots(legs: list[NDArray], final: NDArray) -> int:
    return sum(len(leg) for leg in legs) + len(final)


def _shrunk(scenario: Scenario, points: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``points`` moved towards their projections c onto the segment [q0, qF] by the largest
    common factor t in [0, 1] (bisection) that leaves a hover slot count >= 0; None when even
    t = 0 does not fit (an order that zig-zags along the segment in a short flight)."""
    q0, qF = np.asarray(scenario.q_0), np.asarray(scenario.q_F)
    N, D = scenario.N, scenario.D

    def fits(p: NDArray) -> bool:
        legs, final = _legs(p, q0, qF, D)
        return 1 + _transit_slots(legs, final) <= N

    if fits(points):
        return points
    route = qF - q0
    s = np.clip((points - q0) @ route / float(route @ route), 0.0, 1.0)
    c = q0 + s[:, None] * route
    if not fits(c):
        return None
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(c + mid * (points - c)) else (lo, mid)
    return c + lo * (points - c)


def _water_fill(received: NDArray[np.float64], hover: NDArray[np.float64], slots: int) -> NDArray[np.int64]:
    """Hover slots per user (U,) summing to ``slots``: each slot to the user whose total
    ``received + h hover`` (rate x slots) is smallest, optimal for max-min of these
    increasing separable totals."""
    h = np.zeros(len(hover), dtype=np.int64)
    totals = received.astype(float).copy()
    for _ in range(slots):
        k = int(np.argmin(totals))
        h[k] += 1
        totals[k] += hover[k]
    return h


def _cyclic_design(
    flight: Flight, order: tuple[int, ...], points: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]] | None:
    """The heuristic's trajectory and schedule for one user order, or None if it does not fit."""
    sc = flight.scenario
    route = _shrunk(sc, points[list(order)])
    if route is None:
        return None
    q0, qF = np.asarray(sc.q_0), np.asarray(sc.q_F)
    legs, final = _legs(route, q0, qF, sc.D)
    hover_slots = sc.N - 1 - _transit_slots(legs, final)
    transit = np.concatenate([q0[None], *legs, final])
    transit_rates = flight.rates(transit)
    transit_users = np.argmax(transit_rates, axis=1)
    received = np.bincount(
        transit_users, weights=transit_rates[np.arange(len(transit)), transit_users], minlength=flight.U
    )
    hover_rates = flight.rates(route)[np.arange(flight.U), np.asarray(order)]  # owner k at its point
    h = _water_fill(received[list(order)], hover_rates, hover_slots)
    pieces, users = [q0[None]], [transit_users[:1]]
    at = 1
    for j, leg in enumerate(legs):
        pieces += [leg, np.repeat(route[j][None], h[j], axis=0)]
        users += [transit_users[at : at + len(leg)], np.full(h[j], order[j])]
        at += len(leg)
    pieces.append(final)
    users.append(transit_users[at:])
    q = np.concatenate(pieces)
    schedule = np.concatenate(users).astype(np.int64)
    return q, improve_schedule(flight.rates(q), schedule)


def hover_points(flight: Flight) -> NDArray[np.float64]:
    """Each user's single-user best hover point (``sca.best_hover_point``), (U, 2) m."""
    return np.array([best_hover_point(s, lemma) for s, lemma in zip(flight.scenarios, flight.lemmas, strict=True)])


def hover_heuristic(flight: Flight) -> MultiUserResult:
    """The cyclic hover heuristic (module docstring): the best of the U! user orders. When no
    order fits (a flight too short to detour), the constant-speed straight flight with the
    greedy schedule (``improve_schedule`` from the best user per slot)."""
    began = time.perf_counter()
    points = hover_points(flight)
    best: tuple[float, str, NDArray, NDArray] | None = None
    scores: dict[str, float] = {}
    for order in itertools.permutations(range(flight.U)):
        design = _cyclic_design(flight, order, points)
        if design is None:
            continue
        name = "-".join(str(k) for k in order)
        value = float(flight.user_rates(*design).min())
        scores[name] = value
        if best is None or value > best[0]:
            best = (value, name, *design)
    if best is None:
        q = straight(flight.scenario)
        rates = flight.rates(q)
        best = (0.0, "straight", q, improve_schedule(rates, np.argmax(rates, axis=1)))
    _, name, q, schedule = best
    exact = [float(flight.user_rates(q, schedule).min())]
    return _result(flight, "heuristic", name, q, schedule, ([], exact), 0, began, scores)


def upper_bound(flight: Flight, rtol: float = bounds.RTOL) -> float:
    """An upper bound on min_k Rbar_k (bps/Hz) over every trajectory meeting (1) and every
    schedule, fractional ones included.

    In slot n the UAV lies in the reachable set ``R_n = disk(q0, (n-1) D) ∩ disk(qF, (N-n+1) D)``
    of constraint (1), so serving user k there gives at most ``g_k[n] = max_{p in R_n} R_k(p)``,
    certified by ``bounds.slot_bounds`` (branch and bound, user k's scenario and channel).
    Then any (q, a) has Rbar_k <= (1/N) sum_n a_k[n] g_k[n], and the bound is the LP
    ``max eta s.t. (1/N) sum_n a_k[n] g_k[n] >= eta, sum_k a_k[n] <= 1``, evaluated through
    its dual (``dual_bound``, so the value is an upper bound whatever the LP's accuracy):
    every user may sit at its own best point of every slot. When every slot can reach every
    user's best point it equals ``1 / sum_k (1 / r_k)`` with r_k user k's best hover rate.
    It ignores that one UAV cannot be at U points at once in a slot nor travel between them
    for free. Tightness on the default layout (``results/multiuser``, K = 50 draws): BCD-SCA
    reaches 0.995 of it on average at T = 740 s (at least 0.9925), 0.981 at T = 200 s (at
    least 0.973), where the travel between the users' points takes a larger share of T.
    """
    g = np.stack([bounds.slot_bounds(s, c, rtol) for s, c in zip(flight.scenarios, flight.channels, strict=True)], 1)
    return dual_bound(g)


def sweep_order(users: ArrayLike) -> tuple[int, ...]:
    """The users from west to east (x ascending; north first where x ties): the route the
    heuristic's best order follows on most draws of the default layout (1-0-3-2 or 1-3-0-2),
    used where one order for every draw is wanted (the demonstrations of
    ``ris-uav imitate --env RisUavMultiUser-v0``)."""
    u = check_users(users)
    return tuple(int(k) for k in np.lexsort((-u[:, 1], u[:, 0])))


def ordered_heuristic(flight: Flight, order: Sequence[int]) -> MultiUserResult:
    """The cyclic hover heuristic with the user order fixed to ``order`` (``hover_heuristic``
    tries them all); the straight flight with the greedy schedule when it does not fit."""
    began = time.perf_counter()
    design = _cyclic_design(flight, tuple(order), hover_points(flight))
    name = "-".join(str(k) for k in order)
    if design is None:
        q = straight(flight.scenario)
        rates = flight.rates(q)
        design, name = (q, improve_schedule(rates, np.argmax(rates, axis=1))), "straight"
    exact = [float(flight.user_rates(*design).min())]
    return _result(flight, "heuristic", name, *design, ([], exact), 0, began, {})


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
