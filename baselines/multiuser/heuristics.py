"""The cyclic hover heuristic of several users (``hover_heuristic``) and its fixed-order forms.

Each user's hover point is its single-user best point (``sca.best_hover_point``, on the segment
[w_k, w_R]); every order of the users is tried (U! routes q0 -> p_order -> qF, flown at v_max,
shrunk towards the segment q0 -> qF when T is too short), the hover slots are split among the
users to equalise their average rates (``_water_fill``: each hover slot to the user with the
smallest rate so far, optimal for this separable max-min), transit slots serve the user with the
best rate there, then ``improve_schedule``; the best order is kept. ``ordered_heuristic``: one
order given (``sweep_order``: west to east), for an expert of one mode to imitate.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.multiuser.flight import Flight, MultiUserResult, _result, straight
from baselines.multiuser.schedule import _ROUNDING, improve_schedule
from baselines.sca import best_hover_point
from ris_uav_env.multiuser import check_users
from ris_uav_env.scenario import Scenario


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
