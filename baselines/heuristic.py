"""The paper's heuristic trajectory (HT), and its generalisation to any hover point.

HT (Sec. IV): fly straight to the user at v_max, hover above it as long as possible, and
leave at v_max just in time to meet ``|q[N] - qF| <= D`` (eq. 1b) with equality.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env.scenario import Scenario

_BISECTIONS = 200


def _distance(a: NDArray, b: NDArray) -> float:
    return float(np.hypot(*(a - b)))


def turning_point(scenario: Scenario, target: ArrayLike) -> NDArray[np.float64]:
    """The point where the UAV of ``hover_trajectory`` hovers (or turns), m.

    It is ``target`` when the polyline ``q0 -> target -> qF`` fits in the flight, i.e.
    ``|target - q0| + |target - qF| <= N D`` (q[1] = q0 and the final slot may end D short
    of qF, so N moves of at most D are available). Otherwise T is too short to reach the
    target and come back, and the compromise is the point nearest ``target`` on the segment
    from ``c`` (the point of the segment [q0, qF] nearest the target) to the target whose
    polyline still fits: the UAV gets as close to the target as T allows, along the
    perpendicular from the direct route.
    """
    q0 = np.asarray(scenario.q_0)
    qF = np.asarray(scenario.q_F)
    p = np.asarray(target, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"target = {target!r}: expected two finite coordinates [x, y] in metres")
    budget = scenario.N * scenario.D

    def length(point: NDArray) -> float:
        return _distance(point, q0) + _distance(point, qF)

    if length(p) <= budget:
        return p
    route = qF - q0
    span2 = float(route @ route)
    s = 0.0 if span2 == 0.0 else float(np.clip((p - q0) @ route / span2, 0.0, 1.0))
    c = q0 + s * route
    # |c - q0| + |c - qF| = |qF - q0| <= N D (the Scenario guarantees it); the polyline
    # length is convex along c + t (p - c), so the feasible t form an interval [0, t*].
    lo, hi = 0.0, 1.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if length(c + mid * (p - c)) <= budget:
            lo = mid
        else:
            hi = mid
    return c + lo * (p - c)


def hover_trajectory(scenario: Scenario, target: ArrayLike) -> NDArray[np.float64]:
    """Fly to ``target`` at v_max, hover, and leave at v_max just in time; (N, 2) in m.

    The UAV follows the polyline ``q0 -> p -> qF`` with ``p = turning_point(scenario,
    target)``, of length ``L = L1 + L2``. In slot n (n = 1..N) it is at arc length
    ``s[n] = max(min((n-1) D, L1), L - (N-n+1) D)``: the first term flies out at v_max and
    stops at p, the second is the latest schedule that still ends within D of qF. Both
    grow by at most D per slot, so every step is at most D (eq. 1a), and
    ``|q[N] - qF| = min(D, L2)`` (eq. 1b, with equality when p is farther than D from qF).
    """
    q0 = np.asarray(scenario.q_0)
    qF = np.asarray(scenario.q_F)
    p = turning_point(scenario, target)
    L1 = _distance(p, q0)
    L2 = _distance(qF, p)
    L = L1 + L2
    N, D = scenario.N, scenario.D
    n = np.arange(N)
    s = np.maximum(np.minimum(n * D, L1), L - (N - n) * D)
    s = np.clip(s, 0.0, L)
    outbound = s <= L1
    e1 = (p - q0) / L1 if L1 > 0 else np.zeros(2)
    e2 = (qF - p) / L2 if L2 > 0 else np.zeros(2)
    q = np.where(outbound[:, None], q0 + s[:, None] * e1, p + (s - L1)[:, None] * e2)
    q[0] = q0
    return q


def straight_line(scenario: Scenario) -> NDArray[np.float64]:
    """q[n] = q0 + (n - 1) D (qF - q0) / |qF - q0|, m: the flight at v_max along the segment,
    the only feasible trajectory when N D = |qF - q0| (no slack)."""
    q0 = np.asarray(scenario.q_0)
    direction = (np.asarray(scenario.q_F) - q0) / max(scenario.span, 1e-300)
    return q0 + np.arange(scenario.N)[:, None] * scenario.D * direction


def trajectory(scenario: Scenario) -> NDArray[np.float64]:
    """The paper's heuristic trajectory HT, (N, 2) in m: ``hover_trajectory`` over the user w_G.

    Feasible for every valid T; when T is too short to reach the user and return, it turns
    at the compromise point of ``turning_point``.
    """
    return hover_trajectory(scenario, scenario.w_G)
