"""Baselines for users that move (``ris_uav_env.mobility``): open loop, MPC, genie and track.

Each is ``f(scenario, channel, user_path) -> MobilityResult`` with ``channel`` the flight's
channel (one ``Channel``, or a tuple of one per user) drawn at the users' first positions
``user_path[0]`` (as the env draws it), and ``user_path`` the users' positions (N, 2) or
(N, U, 2) in m. The small-scale fading is frozen (``fading_corr = 1``): the links change
through the geometry only, d_UG[n] and eq. (4) at w_k[n] (``mobility.slot_links``). The
result's ``average_rate`` is R-bar (eq. 8) for one user and min_k Rbar_k for several, on the
true path; ``trajectory`` (N, 2) m meets constraint (1).

* ``open_loop``: SCA (``baselines.sca.solve``; several users: ``baselines.multiuser.bcd_sca``)
  planned on the users' first positions, flown as planned.
* ``mpc``: re-planned every k slots from the positions known then (held, or extrapolated by
  the Gauss-Markov mean: the last velocity times a + a^2 + ... per slot ahead), over the
  remaining horizon, warm-started from the last plan: the BCD-SCA trajectory step
  (``baselines.multiuser.refine``; one user: the same step with U = 1, SCA's Lemma 1 bound),
  what each user has received so far carried into the max-min. It reads ``user_path[:n]`` in
  slot n and nothing after (``tests/test_mobility.py`` changes the path after slot n).
* ``genie``: the same refinement knowing the whole path, from the best of the open-loop and
  the track designs: an upper reference, not an online method.
* ``track``: one user: every slot fly towards the current best hover point (``sca.
  best_hover_point`` for the user's current position and gains), projected as the env
  projects (``motion.move``). Several users: the cyclic hover heuristic
  (``multiuser.hover_heuristic``) planned on the first positions gives the order, the timing
  and the schedule; every slot the UAV flies towards the current best hover point of the user
  whose turn it is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines import heuristic, sca
from baselines.feasibility import TOLERANCE_M, check_feasible
from baselines.multiuser import DEFAULT_EPSILON, Flight, bcd_sca, hover_heuristic, hover_points, refine
from baselines.multiuser.heuristics import _shrunk
from ris_uav_env.channel import Channel, distances
from ris_uav_env.mobility import at_users, slot_links
from ris_uav_env.motion import move
from ris_uav_env.multiuser import user_rates
from ris_uav_env.scenario import Scenario

PREDICTIONS = ("hold", "extrapolate")
MPC_MAX_ITER = 5
"""Refinement iterations per re-plan (warm-started: the last plan is next to the new optimum)."""
GENIE_MAX_ITER = 30


@dataclass(frozen=True)
class MobilityResult:
    """One method's flight among moving users.

    Attributes:
        method: "open loop", "MPC", "genie" or "track".
        trajectory: (N, 2) m, feasible for (1).
        schedule: (N,) served user per slot (zeros for one user).
        user_rates: Rbar_k (U,) on the true path, bps/Hz.
        average_rate: R-bar (one user) or min_k Rbar_k (several), bps/Hz.
        plans: how many plans were solved (MPC: re-plans; track: one per slot).
        wall_time_s: time of the whole call, s.
    """

    method: str
    trajectory: NDArray[np.float64]
    schedule: NDArray[np.int64]
    user_rates: NDArray[np.float64]
    average_rate: float
    plans: int
    wall_time_s: float

    @property
    def time_per_decision_s(self) -> float:
        """Compute per slot flown, s."""
        return self.wall_time_s / len(self.trajectory)


class PathFlight:
    """``baselines.multiuser.Flight`` for users that move: user k at ``users[n, k]`` with gains
    ``A[n, k]``, ``B[n, k]`` in slot n (eq. 13), and Lemma 1 per slot. ``received`` (U,): what
    each user got before these slots (rate x slots, bps/Hz), for a re-plan in flight."""

    def __init__(
        self,
        scenario: Scenario,
        users: NDArray[np.float64],
        A: NDArray[np.float64],
        B: NDArray[np.float64],
        received: NDArray[np.float64] | None = None,
    ) -> None:
        self.scenario = scenario
        self.users = users
        self.A, self.B = A, B
        self.U = users.shape[1]
        self.received = received
        self.lemmas = tuple(sca.Lemma1.of_gains(scenario, A[:, k], B[:, k]) for k in range(self.U))

    def window(self, lo: int, hi: int) -> PathFlight:
        """Slots lo..hi-1 (0-based) of this flight (the same scenario: for their rates only)."""
        return PathFlight(self.scenario, self.users[lo:hi], self.A[lo:hi], self.B[lo:hi])

    def rates(self, q: ArrayLike) -> NDArray[np.float64]:
        """R_k(q[n]) (N, U), bps/Hz: each user's rate if served at q[n] in slot n (eq. 13)."""
        q = np.asarray(q, dtype=float)
        return user_rates(self.scenario, self.users, self.A, self.B, q[:, 0], q[:, 1])

    def distances(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """d_UG,k[n] (N, U) and d_UR[n] (N,), m (eqs. 2, 3)."""
        q = np.asarray(q, dtype=float)
        here = at_users(self.scenario, self.users[..., 0], self.users[..., 1])
        d_UG, d_UR = distances(here, q[:, 0, None], q[:, 1, None])
        return d_UG, d_UR[:, 0]

    def user_rates(self, q: ArrayLike, schedule: ArrayLike) -> NDArray[np.float64]:
        """Rbar_k (U,) of a TDMA flight over these slots, bps/Hz (``received`` not included)."""
        r = self.rates(q)
        s = np.asarray(schedule)
        return np.bincount(s, weights=r[np.arange(len(s)), s], minlength=self.U) / len(s)


def _inputs(
    scenario: Scenario, channel: Channel | tuple[Channel, ...], user_path: ArrayLike
) -> tuple[tuple[Channel, ...], NDArray[np.float64]]:
    """The channels as a tuple and the path as (N, U, 2), checked against each other."""
    channels = (channel,) if isinstance(channel, Channel) else tuple(channel)
    path = np.asarray(user_path, dtype=float)
    if path.ndim == 2:
        path = path[:, None, :]
    if path.shape != (scenario.N, len(channels), 2) or not np.all(np.isfinite(path)):
        raise ValueError(
            f"user_path must be finite with shape (N, 2) or (N, U, 2) = ({scenario.N}, {len(channels)}, 2),"
            f" got {np.shape(user_path)}"
        )
    return channels, path


def true_flight(scenario: Scenario, channels: tuple[Channel, ...], path: NDArray[np.float64]) -> PathFlight:
    """The flight the users really fly: eq. (4) and d_UG at every slot's position."""
    links = slot_links(scenario, path[0], channels, path)
    return PathFlight(scenario, path, links.A, links.B)


def _result(method: str, flight: PathFlight, q: NDArray, schedule: NDArray, plans: int, began: float) -> MobilityResult:
    q = check_feasible(flight.scenario, q, f"{method} trajectory")
    rates = flight.user_rates(q, schedule)
    value = float(rates[0]) if flight.U == 1 else float(rates.min())
    return MobilityResult(
        method, q, np.asarray(schedule, dtype=np.int64), rates, value, plans, time.perf_counter() - began
    )


def _plan_static(
    scenario: Scenario, channels: tuple[Channel, ...], users: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The offline plan for users fixed at ``users`` (U, 2): SCA (one user) or BCD-SCA."""
    if len(channels) == 1:
        plan = sca.solve(scenario.replace(w_G=(float(users[0, 0]), float(users[0, 1]))), channels[0])
        return plan.trajectory, np.zeros(scenario.N, dtype=np.int64)
    design = bcd_sca(Flight(scenario, users, channels))
    return design.trajectory, design.schedule


def open_loop(scenario: Scenario, channel: Channel | tuple[Channel, ...], user_path: ArrayLike) -> MobilityResult:
    """SCA / BCD-SCA on the users' first positions, flown as planned."""
    began = time.perf_counter()
    channels, path = _inputs(scenario, channel, user_path)
    q, schedule = _plan_static(scenario, channels, path[0])
    return _result("open loop", true_flight(scenario, channels, path), q, schedule, 1, began)


def genie(
    scenario: Scenario,
    channel: Channel | tuple[Channel, ...],
    user_path: ArrayLike,
    max_iter: int = GENIE_MAX_ITER,
) -> MobilityResult:
    """The BCD-SCA refinement on the whole true path, from the better of the open-loop and
    the track designs (each refined; the best kept): an upper reference."""
    began = time.perf_counter()
    channels, path = _inputs(scenario, channel, user_path)
    flight = true_flight(scenario, channels, path)
    best: tuple[float, Any, Any] | None = None
    for start in (open_loop(scenario, channels, path), track(scenario, channels, path)):
        schedule = start.schedule if flight.U == 1 else None
        q, s, _ = refine(flight, start.trajectory, schedule, max_iter, DEFAULT_EPSILON)
        rates = flight.user_rates(q, s)
        value = float(rates.min())
        for candidate, cand_s, cand_value in ((q, s, value), (start.trajectory, start.schedule, start.average_rate)):
            if best is None or cand_value > best[0]:
                best = (cand_value, candidate, cand_s)
    assert best is not None
    return _result("genie", flight, best[1], best[2], 2, began)


def predict(known: NDArray[np.float64], slots: int, how: str, memory: float, delta_t: float) -> NDArray[np.float64]:
    """The users' positions in the next ``slots`` slots (the current one first), (slots, U, 2) m,
    from the path ``known`` up to the current slot: held at the current position, or
    extrapolated by the Gauss-Markov mean (velocity v[n] a^j in slot n + j; the sum of the
    moves is v[n] delta_t (a + ... + a^j))."""
    here = known[-1]
    if how == "hold" or len(known) < 2:
        return np.broadcast_to(here, (slots, *here.shape)).copy()
    v = (known[-1] - known[-2]) / delta_t
    j = np.arange(slots)
    reach = memory * (1 - memory**j) / (1 - memory) if memory > 0 else np.zeros(slots)
    return here + reach[:, None, None] * v * delta_t


def _sub_scenario(scenario: Scenario, q_n: NDArray[np.float64], slots: int) -> Scenario | None:
    """The remaining flight from q[n]: ``slots`` slots, q0 = q[n]; None where it has no slack
    (the rest is forced) or rounds outside a valid scenario."""
    try:
        sub = scenario.replace(q_0=(float(q_n[0]), float(q_n[1])), T=slots * scenario.delta_t)
    except ValueError:
        return None
    return None if sub.N * sub.D - sub.span <= 10 * TOLERANCE_M else sub


def mpc(
    scenario: Scenario,
    channel: Channel | tuple[Channel, ...],
    user_path: ArrayLike,
    k: int = 1,
    prediction: str = "hold",
    memory: float = 0.9,
    max_iter: int = MPC_MAX_ITER,
) -> MobilityResult:
    """Re-plan every ``k`` slots over the remaining horizon from the positions known then
    (``prediction``: "hold" or "extrapolate" with Gauss-Markov ``memory``), warm-started; fly
    the plan's next k moves. The first plan is the open loop's; each re-plan refines the
    better of the last plan and a fresh hover design where the users are now (``_better_start``)."""
    if prediction not in PREDICTIONS:
        raise ValueError(f"prediction = {prediction!r}: expected one of {', '.join(PREDICTIONS)}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k = {k!r}: expected a whole number of slots >= 1")
    began = time.perf_counter()
    channels, path = _inputs(scenario, channel, user_path)
    N, U = scenario.N, len(channels)
    q, schedule = _plan_static(scenario, channels, path[0])
    q, schedule = q.copy(), schedule.copy()
    received = np.zeros(U)
    plans = 1
    truth = true_flight(scenario, channels, path)
    for n in range(k, N, k):  # 0-based: slots 0..n-1 are flown and served
        served = truth.window(n - k, n).rates(q[n - k : n])[np.arange(k), schedule[n - k : n]]
        np.add.at(received, schedule[n - k : n], served)
        sub = _sub_scenario(scenario, q[n], N - n)
        if sub is None:
            continue
        guess = predict(path[: n + 1], N - n, prediction, memory, scenario.delta_t)
        links = slot_links(scenario, path[0], channels, guess)
        flight = PathFlight(sub, guess, links.A, links.B, received if U > 1 else None)
        start, start_schedule = _better_start(flight, channels, (q[n:], schedule[n:]))
        q_sub, s_sub, _ = refine(flight, start, start_schedule if U == 1 else None, max_iter, DEFAULT_EPSILON)
        q[n:], schedule[n:] = q_sub, s_sub
        plans += 1
    return _result("MPC", truth, q, schedule, plans, began)


def _better_start(
    flight: PathFlight, channels: tuple[Channel, ...], warm: tuple[NDArray[np.float64], NDArray[np.int64]]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A re-plan's start: the last plan's rest (warm), or a fresh hover design for the users
    where they are now (one user: ``heuristic.hover_trajectory`` to its best hover point;
    several: ``multiuser.hover_heuristic`` on their current positions), whichever the predicted
    links score higher (what each user received counted). The refinement is local, so a warm
    start alone stays by the first plan's hover point after the user has left it."""
    sc = flight.scenario
    if flight.U == 1:
        point = _best_point(sc, flight, 0, 0)
        fresh = (heuristic.hover_trajectory(sc, point), np.zeros(sc.N, dtype=np.int64))
    else:
        design = hover_heuristic(Flight(sc, flight.users[0], channels))
        fresh = (design.trajectory, design.schedule)
    received = np.zeros(flight.U) if flight.received is None else flight.received

    def score(q: NDArray[np.float64], s: NDArray[np.int64]) -> float:
        return float(np.min(received + sc.N * flight.user_rates(q, s)))

    return max((warm, fresh), key=lambda c: score(*c))


def _toward(scenario: Scenario, q_n: NDArray[np.float64], target: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """q[n+1] (0-based n) flying towards ``target`` at up to v_max, projected to keep qF
    reachable as the env projects (``motion.move``)."""
    D = scenario.D
    x_F, y_F = scenario.q_F
    gap = target - q_n
    a_x, a_y = gap / max(D, math.hypot(*gap))  # the whole gap when within one move, else a full move
    x, y, _ = move(float(q_n[0]), float(q_n[1]), float(a_x), float(a_y), D, x_F, y_F, (scenario.N - n - 1) * D)
    return np.array([x, y])


def _best_point(scenario: Scenario, flight: PathFlight, n: int, k: int) -> NDArray[np.float64]:
    """User k's best hover point for its slot-n position and gains (``sca.best_hover_point``)."""
    here = at_users(scenario, float(flight.users[n, k, 0]), float(flight.users[n, k, 1]))
    return sca.best_hover_point(here, sca.Lemma1.of_gains(scenario, flight.A[n, k], flight.B[n, k]))  # type: ignore[arg-type]


def _track_plan(
    scenario: Scenario, channels: tuple[Channel, ...], path: NDArray[np.float64]
) -> tuple[PathFlight, NDArray[np.float64], NDArray[np.int64]]:
    """The true flight, track's target of every slot (N, 2) m and its schedule (N,)."""
    flight = true_flight(scenario, channels, path)
    N = scenario.N
    if flight.U == 1:
        schedule = np.zeros(N, dtype=np.int64)
        turn = np.zeros(N, dtype=np.int64)
    else:
        start = Flight(scenario, path[0], channels)
        plan = hover_heuristic(start)
        schedule = plan.schedule
        turn = _turns(scenario, plan.trajectory, plan.start, hover_points(start))
    # The user whose point the plan heads for in slot n; -1: the last leg, to qF.
    q_F = np.asarray(scenario.q_F, dtype=float)
    targets = np.array([q_F if turn[n] < 0 else _best_point(scenario, flight, n, turn[n]) for n in range(N)])
    return flight, targets, schedule


def track_targets(
    scenario: Scenario, channel: Channel | tuple[Channel, ...], user_path: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Where ``track`` heads in each slot, (N, 2) m (row n: slot n + 1's target, read from the
    users' positions and gains in that slot only), and its schedule (N,): track as a feedback
    law, the move from any q[n] being full speed towards row n, landing on it (``_toward``)."""
    channels, path = _inputs(scenario, channel, user_path)
    _, targets, schedule = _track_plan(scenario, channels, path)
    return targets, schedule


def track(scenario: Scenario, channel: Channel | tuple[Channel, ...], user_path: ArrayLike) -> MobilityResult:
    """Fly towards the current best hover point every slot (module docstring); several users:
    the cyclic hover heuristic's order, timing and schedule, its points re-aimed every slot."""
    began = time.perf_counter()
    channels, path = _inputs(scenario, channel, user_path)
    flight, targets, schedule = _track_plan(scenario, channels, path)
    q = np.empty((scenario.N, 2))
    q[0] = scenario.q_0
    for n in range(scenario.N - 1):
        q[n + 1] = _toward(scenario, q[n], targets[n], n)
    return _result("track", flight, q, schedule, scenario.N, began)


def _turns(scenario: Scenario, trajectory: NDArray[np.float64], order_name: str, points: NDArray) -> NDArray[np.int64]:
    """For each slot of the cyclic heuristic's design, the user whose hover point it heads for
    or hovers at: the design's route visits the points (``points`` (U, 2) m, moved towards the
    direct route where T is short: ``multiuser.heuristics._shrunk``) in its order, and user order[j]'s
    turn lasts until the last slot at its point; -1 afterwards (the leg to qF) and for the
    straight flight."""

    N = len(trajectory)
    turn = np.full(N, -1, dtype=np.int64)
    if order_name == "straight":
        return turn
    order = [int(k) for k in order_name.split("-")]
    route = _shrunk(scenario, points[order])
    if route is None:
        return turn
    start = 0
    for k, point in zip(order, route, strict=True):
        at = np.flatnonzero(np.hypot(*(trajectory - point).T) <= 1e-6 * scenario.D)
        end = int(at[-1]) if len(at) and at[-1] >= start else start
        turn[start : end + 1] = k
        start = end + 1
    return turn


METHODS = {"open loop": open_loop, "track": track, "MPC": mpc, "genie": genie}
"""The baselines of a sweep (``baselines.mobility.sweep``), in table and figure order."""
