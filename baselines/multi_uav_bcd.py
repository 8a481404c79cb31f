"""BCD-SCA of several UAVs sharing one RIS (``RisUavMultiUav-v0``) and a certified upper bound.

The problem (Wu, Zeng and Zhang, "Joint trajectory and communication design for multi-UAV enabled
wireless networks", IEEE TWC 2018, Sec. III, on the RIS downlink of ``ris_uav_env.multi_uav``):
choose the trajectories q_k (N, 2) m of the K UAVs, the user s_k[n] each serves in slot n and the
UAV k*[n] whose served link the RIS is aligned to (eq. 12), to

    maximise eta = min_u Rbar_u,  Rbar_u = (1/N) sum_n sum_k [s_k[n] = u] R_{k,u}[n]  (bps/Hz),

subject to constraint (1) for each UAV (|q_k[n+1] - q_k[n]| <= D, q_k[1] = q0_k,
|q_k[N] - qF_k| <= D) and the separation |q_k[n] - q_j[n]| >= d_min. R_{k,u}[n] is eq. (6) of
eq. (5) under the slot's phases: eq. (13) for the RIS link, the exact sum for the others
(``multi_uav.link_snr``). BCD alternates two blocks, as Wu-Zeng-Zhang's algorithm does:

* **(a) scheduling and the RIS link, q fixed.** A slot's *configuration* c = (s_1 .. s_K, k*) gives
  user u the exact rate r_{n,c,u} = sum_k [s_k = u] R_{k,u}[n] under the phases of link
  (k*, s_k*) (``configuration_rates``, the env's own functions). The schedule is relaxed to
  x_{n,c} >= 0, sum_c x_{n,c} <= 1 (time sharing within a slot), and ``max eta s.t.
  (1/N) sum_{n,c} x_{n,c} r_{n,c,u} >= eta`` is an LP (``schedule_lp``, HiGHS; U^K K columns per
  slot). Its vertex optimum is fractional in at most U - 1 slots (U user rows and eta), so it is
  rounded to the largest x per slot, one user per UAV and one RIS link, then improved by moving
  single slots to another configuration while that raises the exact min rate
  (``improve_configurations``). The previous design, improved the same way, is the other
  candidate, so the block never lowers the min rate.
* **(b) the trajectories, the schedule fixed, by SCA** (``TrajectoryStep``, cvxpy with Clarabel,
  km inside): the RIS link's rate is Lemma 1's f(d_UG, d_UR), jointly convex and decreasing, so
  its first-order expansion with ``d_UG <= t``, ``d_UR <= v`` kept as cones is a global
  under-estimator (as ``baselines.multiuser``). A served link not aligned sees phases made for
  another link; its exact rate at the current iterate plus the first-order change of its direct
  part log2(1 + gamma0 A^2 d_UG^-kappa) is the model (a surrogate, not a bound). The separation
  ``|q_k[n] - q_j[n]|^2 >= d_min^2`` is replaced by its first-order expansion at the previous
  iterate q^r, ``2 (q_k^r - q_j^r) . (q_k - q_j) - |q_k^r - q_j^r|^2 >= d_min^2``, as Wu-Zeng-Zhang
  linearise their collision constraint: |x|^2 is convex, so the expansion is below it and every
  point that meets it meets the separation. The step is accepted by the *exact* min rate: a backtracking line search on
  q^r + alpha (q* - q^r), alpha = 1, 1/2, 1/4, whose points keep constraint (1) and the linearised
  separation (both convex, met at q^r and q*), and so the separation.

Starts (``START_NAMES``): the cyclic hover heuristic (``baselines.multi_uav``); each UAV
serving its group by the several-users hover heuristic (``group_hover_design``); and the same with
the groups read off the configuration bound's LP (``bound_groups``: the users each UAV serves in the
bound's optimal fractional schedule, which a fixed grouping by x misses), each flown through the
env. Every accepted iterate raises the exact min rate of the plan (``history``). The design of each BCD iteration is
flown through the env in closed loop (``multi_uav.fly``), and the best flown one is returned, with
the env's score, the one reported. The env's separation keeps more than d_min: it turns a commanded
joint move from which the UAVs' straight dashes to their qF would come closer than d_min
(``multi_uav.separate``), so a plan whose UAVs meet near a shared user can be flown a little off
(``separations``, and ``model_min_rate`` against ``min_rate``). The flown heuristic is a candidate
(``start`` = "heuristic"), so BCD-SCA >= the heuristic on every draw by construction.

The aligned bound (``upper_bound``) is in its docstring; the setting's tighter bound is
``baselines.multi_uav_bound``'s. Lengths in m, rates in bps/Hz, times in s.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import gymnasium as gym
import numpy as np
import scipy.sparse as sparse
from numpy.typing import NDArray
from scipy.optimize import linprog

from baselines import bounds, multi_uav_bound
from baselines.multi_uav import Design, fly, heuristic_design, plan
from baselines.multi_uav_bound import Draw, aligned_bound, aligned_caps, configurations
from baselines.multiuser.flight import Flight
from baselines.multiuser.heuristics import hover_heuristic
from baselines.multiuser.schedule import _ROUNDING
from baselines.sca import KM, MARGIN, Lemma1
from ris_uav_env.channel import Channel, distances, rate
from ris_uav_env.multi_uav import ENV_ID, Fleet, link_coefficients, link_snr, pair_distances, ris_phases

DEFAULT_MAX_ITER = 10
"""BCD iterations (block a, then block b) at most."""
DEFAULT_EPSILON = 1e-3
"""Relative gain of the exact min rate below which BCD stops."""
SCA_STEPS = 3
"""Trajectory steps (block b) per BCD iteration at most."""
LINE_SEARCH = (1.0, 0.5, 0.25)
"""Fractions of a trajectory step tried, in order, until the exact min rate rises."""
SEPARATION_SLACK = 1e-3
"""Relative margin over d_min that the trajectory step keeps (where the previous iterate has it), so
that the solver's tolerance never takes a planned pair below d_min."""
START_NAMES: tuple[str, ...] = ("heuristic", "group hover", "bound groups")
"""BCD's starts: the cyclic hover heuristic, each UAV's group served by the several-users hover
heuristic, and the groups of the bound's LP served so (one start per distinct grouping of
``BOUND_SHARES``)."""
BOUND_SHARES: tuple[float, ...] = (0.15, 0.05)
"""The shares of the slots above which ``bound_groups`` gives a user to a UAV: a grouping close to a
partition, and one where a user may be served by several UAVs (chosen on validation draws)."""
BCD_RUNS = 2
"""BCD runs from this many starts, those of the largest flown min rate (the time of K = 3, U = 6
kept within minutes; chosen on validation draws)."""
MAX_COLUMNS = 400_000
"""The most LP columns (N U^K K) block (a) builds; a larger instance is refused in one line."""


def draw(seed: int, **env_kwargs: Any) -> Draw:
    """The ``Draw`` of ``gym.make(RisUavMultiUav-v0, **env_kwargs).reset(seed=seed)``.

    Raises:
        ValueError: for ``interference=True``: BCD-SCA and the bound model each link by its SNR
            (orthogonal bands), not by the SINR of one shared band.
    """
    if env_kwargs.get("interference", False) is not False:
        raise ValueError(
            f"interference = {env_kwargs['interference']!r}: BCD-SCA and its bound model orthogonal bands (each"
            " link's SNR); fly the heuristic (baselines.multi_uav.fly) for one band with SINR"
        )
    env = gym.make(ENV_ID, **env_kwargs)
    env.reset(seed=seed)
    flight = env.unwrapped.flight
    return Draw(dict(env_kwargs), int(seed), env.unwrapped.fleet, flight.h_tilde, flight.h_rg)


@dataclass(frozen=True)
class MultiUavResult:
    """A design flown through the env.

    Attributes:
        method: "BCD-SCA" or "heuristic".
        start: what the flown design came from ("heuristic", "group hover", "bound groups (share >=
            s)", or "BCD from S, iteration i" for the start S).
        design: the commanded ``Design``.
        trajectory: the flown trajectories (K, N, 2) m (the env's ``info["trajectory"]``).
        user_rates: the flown users' average rates (U,) bps/Hz; ``min_rate`` their min, the env's
            objective.
        model_min_rate: the min rate of ``design`` by ``configuration_rates`` (equal to the flown
            one when the env flew every move as commanded).
        separations: the env's separation status per slot ("commanded" where it flew the move).
        history: the exact min rate of the start and after each BCD iteration (non-decreasing).
        iterations: BCD iterations run; ``wall_time_s`` the time of the whole design, s.
    """

    method: str
    start: str
    design: Design
    trajectory: NDArray[np.float64]
    user_rates: NDArray[np.float64]
    min_rate: float
    model_min_rate: float
    separations: list[str]
    history: list[float] = field(default_factory=list)
    iterations: int = 0
    wall_time_s: float = 0.0


# ------------------------------------------------------------------ exact rates
def link_table(d: Draw, trajectory: NDArray[np.float64]) -> NDArray[np.float64]:
    """R[n, k, u, k', u']: the rate (bps/Hz) of link (k, u) in slot n with the RIS aligned to link
    (k', u') (eq. 12), at the positions ``trajectory`` (K, N, 2) m: eq. (5) under those phases
    (``multi_uav.link_snr``), eq. (13) where (k, u) = (k', u'). Shape (N, K, U, K, U)."""
    fleet = d.fleet
    q = np.ascontiguousarray(np.asarray(trajectory, dtype=np.float64).transpose(1, 0, 2))  # (N, K, 2)
    a0, c = link_coefficients(fleet, d.h_tilde, d.h_rg, q)
    N, K, U = q.shape[0], fleet.K, fleet.U
    table = np.empty((N, K, U, K, U))
    for k, u in itertools.product(range(K), range(U)):
        theta = ris_phases(fleet, d.h_tilde, d.h_rg, q, (k, u))  # (N, M)
        table[..., k, u] = rate(link_snr(fleet.scenario, a0, c, theta[:, None, None, :]))
    return table


def configuration_rates(table: NDArray[np.float64], served: NDArray[np.int64], ris_uav: NDArray[np.int64]) -> NDArray:
    """r[n, c, u]: what user u receives in slot n under configuration c, from ``link_table``:
    sum_k [s_k = u] R[n, k, s_k, k*, s_k*] (bps/Hz), (N, C, U). ``served`` (C, K) and ``ris_uav``
    (C,) are the same configurations for every slot (``configurations``), or (N, C, K) and (N, C)
    each slot's own."""
    N, K, U = table.shape[:3]
    served = np.broadcast_to(served, (N, *np.shape(served)[-2:]))
    C = served.shape[1]
    ris_uav = np.broadcast_to(ris_uav, (N, C))
    n = np.arange(N)[:, None]
    c = np.arange(C)[None, :]
    ris_user = np.take_along_axis(served, ris_uav[..., None], axis=-1)[..., 0]
    out = np.zeros((N, C, U))
    for k in range(K):
        out[n, c, served[..., k]] += table[n, k, served[..., k], ris_uav, ris_user]
    return out


def design_rates(d: Draw, design: Design) -> NDArray[np.float64]:
    """The users' average rates Rbar_u (U,) bps/Hz of ``design`` flown exactly as commanded."""
    table = link_table(d, design.trajectory)
    rates = configuration_rates(table, design.schedule[:, None, :], design.ris_uav[:, None])
    return rates.sum(axis=(0, 1)) / table.shape[0]


# ------------------------------------------------------------------ block (a)
def schedule_lp(rates: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Block (a)'s LP: ``max eta s.t. (1/N) sum_{n,c} x_{n,c} rates[n, c, u] >= eta for all u,
    sum_c x_{n,c} <= 1, x >= 0`` (HiGHS, interior point then crossover: a vertex). ``rates``
    (N, C, U) from ``configuration_rates``; returns x (N, C) and eta (bps/Hz) of the clipped x."""
    N, C, U = rates.shape
    n_x = N * C
    user_rows = sparse.hstack([sparse.csr_matrix(-rates.reshape(n_x, U).T / N), sparse.csr_matrix(np.ones((U, 1)))])
    slot_rows = sparse.csr_matrix((np.ones(n_x), (np.repeat(np.arange(N), C), np.arange(n_x))), shape=(N, n_x + 1))
    A_ub = sparse.vstack([user_rows, slot_rows]).tocsc()
    b_ub = np.concatenate([np.zeros(U), np.ones(N)])
    objective = np.zeros(n_x + 1)
    objective[-1] = -1.0
    res = linprog(objective, A_ub=A_ub, b_ub=b_ub, bounds=[(0.0, None)] * (n_x + 1), method="highs-ipm")
    if res.status != 0:
        raise RuntimeError(f"multi-UAV schedule LP failed: {res.message}")
    x = np.clip(res.x[:-1].reshape(N, C), 0.0, 1.0)
    return x, float(np.einsum("nc,ncu->u", x, rates).min() / N)


def improve_configurations(rates: NDArray[np.float64], choice: NDArray[np.int64]) -> NDArray[np.int64]:
    """Greedy slot moves on one configuration per slot, choice (N,) into ``rates`` (N, C, U): while
    giving one slot another configuration raises the min rate, make the move that raises it most
    (``multiuser.improve_schedule``'s rule over configurations). Each move strictly raises it."""
    N, _, U = rates.shape
    slots = np.arange(N)
    choice = np.asarray(choice, dtype=np.int64).copy()
    totals = rates[slots, choice].sum(axis=0) / N
    for _ in range(N * U):
        current = float(totals.min())
        after = totals[None, None, :] - rates[slots, choice][:, None, :] / N + rates / N  # (N, C, U)
        new_min = after.min(axis=2)
        n, c = np.unravel_index(int(np.argmax(new_min)), new_min.shape)
        if not new_min[n, c] > current * (1 + _ROUNDING):
            break
        totals = after[n, c]
        choice[n] = c
    return choice


def _check_size(fleet: Fleet) -> None:
    columns = fleet.scenario.N * fleet.U**fleet.K * fleet.K
    if columns > MAX_COLUMNS:
        raise ValueError(
            f"K = {fleet.K}, U = {fleet.U}, N = {fleet.scenario.N}: block (a)'s LP would have {columns} columns"
            f" (N U^K K), more than MAX_COLUMNS = {MAX_COLUMNS}"
        )


def schedule_step(d: Draw, design: Design) -> tuple[Design, float]:
    """Block (a) at ``design``'s trajectory: the LP, rounded and improved, against ``design``'s own
    configurations improved; the better. Returns (design, its exact min rate)."""
    fleet = d.fleet
    served, ris = configurations(fleet.K, fleet.U)
    rates = configuration_rates(link_table(d, design.trajectory), served, ris)
    N = rates.shape[0]
    x, _ = schedule_lp(rates)
    # ``configurations``' order: c = k* U^K + sum_k s_k U^(K-1-k) (itertools.product's).
    own = design.ris_uav * fleet.U**fleet.K + design.schedule @ (fleet.U ** np.arange(fleet.K - 1, -1, -1))
    best_choice, best_value = own, -np.inf
    for start in (np.argmax(x, axis=1), own):
        choice = improve_configurations(rates, start)
        value = float(rates[np.arange(N), choice].sum(axis=0).min() / N)
        if value > best_value:
            best_choice, best_value = choice, value
    new = Design(design.trajectory, served[best_choice], ris[best_choice])
    return new, best_value


# ------------------------------------------------------------------ block (b)
class TrajectoryStep:
    """Block (b): ``max eta`` over the K trajectories, the schedule fixed, s.t. each user's model
    average rate (module docstring) >= eta, constraint (1) per UAV and the linearised separation;
    cvxpy with Clarabel, lengths in km."""

    def __init__(self, d: Draw) -> None:
        self.draw = d
        fleet = d.fleet
        self.scenario = fleet.scenario
        # eq. (13)'s gains of every link: A (K, U), B (U,) (``MultiUavFlight``'s).
        sqrt_rho = np.sqrt(fleet.scenario.rho)
        self.A = sqrt_rho * np.abs(d.h_tilde)
        self.B = sqrt_rho * np.abs(d.h_rg).sum(axis=-1)

    def solve(self, design: Design, table: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The step from ``design`` (its trajectory q^r, schedule and RIS links fixed), ``table`` the
        ``link_table`` at q^r; the new trajectories (K, N, 2) m, or None when Clarabel reports no
        optimum."""
        fleet, sc = self.draw.fleet, self.scenario
        K, N, U = fleet.K, sc.N, fleet.U
        qr = design.trajectory
        slots = np.arange(N)
        D = sc.D * (1 - MARGIN) / KM
        Q = [cp.Variable((N, 2), name=f"q{k}") for k in range(K)]
        t = cp.Variable((K, N), name="t")
        v = cp.Variable((K, N), name="v")
        eta = cp.Variable(name="eta")
        constraints: list[Any] = []
        user_rate: list[Any] = [0.0] * U
        ones = np.ones((N, 1))
        for k in range(K):
            s = design.schedule[:, k]
            aligned = design.ris_uav == k
            users = fleet.users[s]  # (N, 2)
            us = fleet.user_scenarios
            d_UG = np.empty(N)
            for u in np.unique(s):
                d_UG[s == u] = distances(us[u], qr[k, s == u, 0], qr[k, s == u, 1])[0]
            d_UR = distances(us[0], qr[k, :, 0], qr[k, :, 1])[1]
            exact = table[slots, k, s, design.ris_uav, design.schedule[slots, design.ris_uav]]
            full = Lemma1.of_gains(sc, self.A[k, s], self.B[s])
            direct = Lemma1.of_gains(sc, self.A[k, s], 0.0)
            g_u_full, g_v_full = full.gradient(d_UG, d_UR)
            g_u_direct, _ = direct.gradient(d_UG, d_UR)
            # Per km; f0 is the exact rate at q^r (eq. 13 for the RIS link, eq. 5 for the others).
            g_u = np.where(aligned, g_u_full, g_u_direct) * KM
            g_v = np.where(aligned, g_v_full, 0.0) * KM
            constant = exact - g_u * d_UG / KM - g_v * d_UR / KM
            constraints += [
                Q[k][0] == fleet.q0s[k] / KM,  # eq. (1b)
                cp.SOC(np.full(N - 1, D), Q[k][1:] - Q[k][:-1], axis=1),  # eq. (1a)
                cp.norm(Q[k][N - 1] - fleet.qFs[k] / KM) <= D,  # eq. (1b)
                cp.SOC(t[k], cp.hstack([Q[k] - users / KM, ones * (sc.z_U / KM)]), axis=1),  # d_UG <= t (eq. 2)
                cp.SOC(
                    v[k],
                    cp.hstack([Q[k] - ones @ (np.asarray(sc.w_R)[None] / KM), ones * ((sc.z_U - sc.z_R) / KM)]),
                    axis=1,
                ),
            ]
            for u in range(U):
                mine = (s == u).astype(float) / N
                if mine.any():
                    user_rate[u] = user_rate[u] + mine @ constant + (mine * g_u) @ t[k] + (mine * g_v) @ v[k]
        for k, j in zip(*np.triu_indices(K, k=1), strict=True):
            e0 = (qr[k] - qr[j]) / KM  # (N, 2)
            gap0 = np.hypot(e0[:, 0], e0[:, 1])
            target = np.minimum(fleet.d_min * (1 + SEPARATION_SLACK) / KM, gap0)
            # |x|^2 >= 2 x^r . x - |x^r|^2 >= target^2 (Wu-Zeng-Zhang's linearised collision constraint).
            constraints.append(2 * cp.sum(cp.multiply(e0, Q[k] - Q[j]), axis=1) - np.sum(e0**2, axis=1) >= target**2)
        constraints += [user_rate[u] >= eta for u in range(U)]
        problem = cp.Problem(cp.Maximize(eta), constraints)
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or Q[0].value is None:
            return None
        out = np.stack([np.asarray(Qk.value) for Qk in Q]) * KM
        out[:, 0] = fleet.q0s  # q_k[1] = q0_k holds to solver precision; make it exact
        return out


def feasible(fleet: Fleet, trajectory: NDArray[np.float64], d_min_tolerance: float = 0.0) -> bool:
    """Whether ``trajectory`` (K, N, 2) m meets constraint (1) for every UAV (moves of at most D,
    q_k[1] = q0_k, |q_k[N] - qF_k| <= D, to 1e-9 relative) and the separation d_min in every slot."""
    D = fleet.scenario.D * (1 + 1e-9)
    steps = np.hypot(*np.diff(trajectory, axis=1).transpose(2, 0, 1))
    final = np.hypot(*(trajectory[:, -1] - fleet.qFs).T)
    ok = bool(np.all(trajectory[:, 0] == fleet.q0s) and steps.max(initial=0.0) <= D and final.max() <= D)
    if fleet.K > 1:
        ok = ok and bool(pair_distances(trajectory.transpose(1, 0, 2)).min() >= fleet.d_min * (1 - d_min_tolerance))
    return ok


def trajectory_step(d: Draw, step: TrajectoryStep, design: Design, value: float) -> tuple[Design, float]:
    """One SCA step with its line search (module docstring); (design, exact min rate), unchanged
    when no fraction of the step raises the exact min rate."""
    table = link_table(d, design.trajectory)
    new = step.solve(design, table)
    if new is None:
        return design, value
    for alpha in LINE_SEARCH:
        q = design.trajectory + alpha * (new - design.trajectory)
        if not feasible(d.fleet, q):
            continue
        candidate = Design(q, design.schedule, design.ris_uav)
        rates = design_rates(d, candidate)
        if rates.min() > value * (1 + _ROUNDING):
            return candidate, float(rates.min())
    return design, value


# ------------------------------------------------------------------ the method
def _flown(method: str, start: str, d: Draw, design: Design, model: float, **extra: Any) -> MultiUavResult:
    info = fly(d.seed, design, **d.env_kwargs)
    return MultiUavResult(
        method,
        start,
        design,
        info["trajectory"],
        np.asarray(info["user_rates"]),
        float(info["user_rates"].min()),
        model,
        list(info["separations"]),
        **extra,
    )


def heuristic(d: Draw) -> MultiUavResult:
    """The cyclic hover heuristic (``baselines.multi_uav``) flown through the env."""
    began = time.perf_counter()
    design = heuristic_design(d.fleet)
    result = _flown("heuristic", "heuristic", d, design, float(design_rates(d, design).min()))
    return _with_time(result, time.perf_counter() - began)


def _with_time(result: MultiUavResult, seconds: float) -> MultiUavResult:
    return MultiUavResult(**{**result.__dict__, "wall_time_s": seconds})


def group_design(d: Draw, groups: tuple[tuple[int, ...], ...]) -> Design:
    """Each UAV k serves ``groups[k]`` (user indices) as one UAV serves several users:
    ``multiuser.hover_heuristic`` on UAV k's endpoints and its links to its group (the users' best
    hover points in the best order, the hover slots water-filled); the RIS link rotates over the
    UAVs, UAV (n - 1) mod K in slot n."""
    fleet = d.fleet
    N = fleet.scenario.N
    trajectory = np.empty((fleet.K, N, 2))
    schedule = np.empty((N, fleet.K), dtype=np.int64)
    for k, group in enumerate(groups):
        channels = tuple(Channel(complex(d.h_tilde[k, u]), d.h_rg[u]) for u in group)
        result = hover_heuristic(Flight(fleet.uav_scenarios[k], fleet.users[list(group)], channels))
        trajectory[k] = result.trajectory
        schedule[:, k] = np.asarray(group)[np.asarray(result.schedule)]
    return Design(trajectory, schedule, np.arange(N) % fleet.K)


def group_hover_design(d: Draw) -> Design:
    """``group_design`` with the groups of the cyclic heuristic (``multi_uav.plan``)."""
    return group_design(d, plan(d.fleet).groups)


def bound_shares(d: Draw) -> NDArray[np.float64]:
    """tau (K, U): the share of the slots in which UAV k serves user u in the optimal fractional
    schedule of the configuration bound's LP (``multi_uav_bound``; HiGHS's vertex)."""
    fleet = d.fleet
    x, _ = schedule_lp(multi_uav_bound.configuration_rates(*multi_uav_bound.configuration_caps(d)))
    served, _ = configurations(fleet.K, fleet.U)
    per_configuration = x.sum(axis=0) / fleet.scenario.N
    return np.stack([np.bincount(served[:, k], weights=per_configuration, minlength=fleet.U) for k in range(fleet.K)])


def bound_groups(tau: NDArray[np.float64], share: float) -> tuple[tuple[int, ...], ...]:
    """UAV k's group: the users u with tau[k, u] >= ``share`` (``bound_shares``); a user in no
    group joins the UAV of its largest share, and a UAV with no user keeps the user of its own
    largest share."""
    K, U = tau.shape
    groups = [[u for u in range(U) if tau[k, u] >= share] or [int(np.argmax(tau[k]))] for k in range(K)]
    for u in range(U):
        if not any(u in group for group in groups):
            groups[int(np.argmax(tau[:, u]))].append(u)
    return tuple(tuple(sorted(group)) for group in groups)


def _bcd_run(d: Draw, name: str, start: MultiUavResult, max_iter: int, epsilon: float) -> MultiUavResult:
    """BCD from the flown ``start`` (it meets constraint (1) and d_min as the env keeps them): the
    best flown iterate, ``start`` itself included."""
    design = Design(start.trajectory, start.design.schedule, start.design.ris_uav)
    value = float(design_rates(d, design).min())
    history = [value]
    best = start
    step = TrajectoryStep(d)
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        design, value = schedule_step(d, design)
        for _ in range(SCA_STEPS):
            moved, new_value = trajectory_step(d, step, design, value)
            if new_value <= value:
                break
            design, value = moved, new_value
        flown = _flown("BCD-SCA", f"BCD from {name}, iteration {iterations}", d, design, value)
        if flown.min_rate > best.min_rate:
            best = flown
        gain = (value - history[-1]) / max(value, 1e-300)
        history.append(value)
        if gain < epsilon:
            break
    return MultiUavResult(**{**best.__dict__, "method": "BCD-SCA", "history": history, "iterations": iterations})


def bcd_sca(
    d: Draw,
    *,
    start_names: tuple[str, ...] | list[str] = START_NAMES,
    max_iter: int = DEFAULT_MAX_ITER,
    epsilon: float = DEFAULT_EPSILON,
) -> MultiUavResult:
    """BCD-SCA (module docstring) from each start of ``start_names`` flown through the env (the
    cyclic hover heuristic, "heuristic"; ``group_hover_design``, "group hover"; ``group_design`` of
    each distinct ``bound_groups`` of ``BOUND_SHARES``, "bound groups"), run from the ``BCD_RUNS``
    starts of the largest flown min rate; the best flown result, every start included (``start``
    names it, ``history`` and ``iterations`` are its run's)."""
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise ValueError(f"max_iter = {max_iter!r}: expected a whole number of BCD iterations >= 0")
    if not (isinstance(epsilon, (int, float)) and np.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon = {epsilon!r}: expected a finite number > 0")
    unknown = sorted(set(start_names) - set(START_NAMES))
    if unknown or not start_names:
        raise ValueError(f"start_names = {list(start_names)!r}: expected a non-empty subset of {START_NAMES}")
    began = time.perf_counter()
    _check_size(d.fleet)
    best: MultiUavResult | None = None
    starts: list[tuple[str, MultiUavResult]] = []
    for name in start_names:
        if name == "heuristic":
            starts.append((name, heuristic(d)))
            continue
        if name == "group hover":
            designs = {name: group_hover_design(d)}
        else:
            tau = bound_shares(d)
            groupings = {bound_groups(tau, share): share for share in reversed(BOUND_SHARES)}
            designs = {f"bound groups (share >= {share:g})": group_design(d, g) for g, share in groupings.items()}
        for label, design in designs.items():
            starts.append((label, _flown(label, label, d, design, float(design_rates(d, design).min()))))
    # BCD from the best starts only; every start stays a candidate (the heuristic's included).
    starts.sort(key=lambda start: -start[1].min_rate)
    for rank, (label, start) in enumerate(starts):
        run = (
            _bcd_run(d, label, start, max_iter, epsilon)
            if rank < BCD_RUNS
            else MultiUavResult(**{**start.__dict__, "method": "BCD-SCA", "history": [start.min_rate]})
        )
        if best is None or run.min_rate > best.min_rate:
            best = run
    assert best is not None
    return _with_time(best, time.perf_counter() - began)


# ------------------------------------------------------------------ the bound
def upper_bound(d: Draw, rtol: float = bounds.RTOL) -> float:
    """The *aligned* bound (``multi_uav_bound.configuration_bound``, the setting's, is tighter): an
    upper bound on min_u Rbar_u (bps/Hz) of every flight of the draw: any trajectories meeting
    constraint (1) (the separation dropped), any schedule (fractional ones included), any RIS
    phases.

    Why it bounds: in slot n UAV k lies in its reachable set R_{k,n} = disk(q0_k, (n-1) D) ∩
    disk(qF_k, (N-n+1) D), and whatever the phases, link (k, u)'s amplitude |a0 + sum_i c_i
    e^{j theta_i}| is at most |a0| + sum_i |c_i|, which eq. (12) attains; so its rate is at most
    g_{k,u}[n] = max over R_{k,n} of the aligned rate (eq. 13), certified by
    ``bounds.slot_bounds`` (branch and bound, UAV k's endpoints with user u's position and
    channel). So any flight has Rbar_u <= (1/N) sum_n sum_k a_{k,u}[n] g_{k,u}[n] with
    sum_u a_{k,u}[n] <= 1: the (UAV, slot) pairs are KN slots of a one-UAV schedule, and the bound is
    K times that schedule's LP optimum, taken through its dual (``multiuser.dual_bound``, an upper
    bound whatever the LP's accuracy). It lets every UAV's link have the RIS aligned to it in every
    slot, where the env aligns it to one link per slot; so it is loose where a user's rate comes
    mostly through the RIS.
    """
    return aligned_bound(aligned_caps(d, rtol))
