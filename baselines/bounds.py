"""A certified upper bound on R-bar over every feasible trajectory and every phase choice.

Slot n's position lies in the reachable set ``R_n = disk(q0, (n-1) D) ∩ disk(qF, (N-n+1) D)``
(constraint 1), and with any phases the slot's SNR is at most the aligned SNR of eq. (13)
(triangle inequality; eq. 12 attains it). So

    R-bar <= (1/N) sum_n max_{p in R_n} g(p),    g(p) = log2(1 + snr_aligned(d_UG(p), d_UR(p))).

``g`` depends on p only through the horizontal distances to w_G and w_R and decreases in
both, which makes the maxima 1-D problems:

* its gradient is a negative combination of the unit vectors from w_G and from w_R, so it
  vanishes only on the segment [w_G, w_R]; an interior maximiser of ``R_n`` therefore lies
  on that segment, and any other maximiser lies on the boundary of ``R_n`` (two circular
  arcs, or one circle);
* on a piece of such a curve, g is at most g at the *smallest* distances to w_G and to w_R
  over the piece, which are exact closed forms (point to segment, point to arc). That is a
  rigorous upper bound per piece; g at the piece's ends is a lower bound.

A vectorised branch and bound splits the pieces until every piece's upper bound is within
``rtol`` (relative) of the best lower bound of its slot; the bound returned is the largest
upper bound left, so it is certified up to floating-point rounding. Slots whose reachable
set contains the best hover point share the global maximum, bounded once over the segment.

The bound treats the slots independently, so it is tight when the optimal trajectory can be
at each slot's best reachable point, as in the paper's geometry (SCA reaches > 0.999 of it).
When the best hover point lies far off the route (e.g. a user far from q0 -> qF), the late
slots' reachable sets contain points that no trajectory coming from the hover point can
reach in time, and the bound is valid but looser.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from baselines.feasibility import TOLERANCE_M
from ris_uav_env.channel import Channel, distances, gains, rate, snr_aligned
from ris_uav_env.scenario import Scenario

RTOL = 1e-6
"""Relative gap left between a slot's bound and the best rate found in its reachable set."""
MIN_RTOL = 1e-10
"""The finest ``rtol`` accepted: near float rounding the pieces would split without end."""
MAX_PIECES = 2_000_000
"""Open pieces at most; beyond, the open pieces' upper bounds are taken as they are (valid,
looser), so memory stays bounded whatever the geometry."""
_ROUNDING = 1e-12
"""Relative margin for float rounding: the rate evaluated in another operation order."""
_INITIAL_PIECES = 16
_MAX_ROUNDS = 80
_SEGMENT, _ARC = 0, 1


@dataclass
class _Pieces:
    """Curve pieces: a segment ``a + t (b - a)``, t in [t0, t1], or an arc ``c + r e^{jt}``."""

    slot: NDArray[np.intp]
    kind: NDArray[np.intp]
    p: NDArray[np.float64]  # (k, 4): segment (a_x, a_y, b_x, b_y); arc (c_x, c_y, r, unused)
    t0: NDArray[np.float64]
    t1: NDArray[np.float64]

    def points(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        p = self.p
        seg = np.stack([p[:, 0] + t * (p[:, 2] - p[:, 0]), p[:, 1] + t * (p[:, 3] - p[:, 1])], axis=1)
        arc = np.stack([p[:, 0] + p[:, 2] * np.cos(t), p[:, 1] + p[:, 2] * np.sin(t)], axis=1)
        return np.where((self.kind == _SEGMENT)[:, None], seg, arc)

    def min_distance(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact smallest horizontal distance from point w to each piece, m."""
        p = self.p
        a = self.points(self.t0)
        b = self.points(self.t1)
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        s = np.clip(np.einsum("ij,ij->i", w - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        seg = np.linalg.norm(a + s[:, None] * ab - w, axis=1)
        ends = np.minimum(np.linalg.norm(a - w, axis=1), np.linalg.norm(b - w, axis=1))
        to_w = w - p[:, :2]
        psi = np.arctan2(to_w[:, 1], to_w[:, 0])
        inside = np.mod(psi - self.t0, 2 * np.pi) <= self.t1 - self.t0
        arc = np.where(inside, np.abs(np.hypot(to_w[:, 0], to_w[:, 1]) - p[:, 2]), ends)
        return np.where(self.kind == _SEGMENT, seg, arc)

    def take(self, keep: NDArray[np.bool_]) -> _Pieces:
        return _Pieces(self.slot[keep], self.kind[keep], self.p[keep], self.t0[keep], self.t1[keep])

    def split(self, parts: int) -> _Pieces:
        edges = np.linspace(0.0, 1.0, parts + 1)
        t0 = self.t0[:, None] + edges[:-1] * (self.t1 - self.t0)[:, None]
        t1 = self.t0[:, None] + edges[1:] * (self.t1 - self.t0)[:, None]
        return _Pieces(
            np.repeat(self.slot, parts),
            np.repeat(self.kind, parts),
            np.repeat(self.p, parts, axis=0),
            t0.ravel(),
            t1.ravel(),
        )


def _concat(pieces: list[_Pieces]) -> _Pieces:
    return _Pieces(
        np.concatenate([x.slot for x in pieces]),
        np.concatenate([x.kind for x in pieces]),
        np.concatenate([x.p for x in pieces]),
        np.concatenate([x.t0 for x in pieces]),
        np.concatenate([x.t1 for x in pieces]),
    )


def _slot_rate(scenario: Scenario, A: float, B: float, rho_G: NDArray, rho_R: NDArray) -> NDArray:
    """g of eq. (13) at horizontal distances rho_G from w_G and rho_R from w_R, bps/Hz."""
    x_G, y_G = scenario.w_G
    x_R, y_R = scenario.w_R
    # distances() measured from points at horizontal offset rho along x: d_UG, d_UR of eqs. (2), (3).
    d_UG = distances(scenario, x_G + rho_G, y_G)[0]
    d_UR = distances(scenario, x_R + rho_R, y_R)[1]
    return rate(snr_aligned(scenario, A, B, d_UG, d_UR))


def _branch_and_bound(
    scenario: Scenario, channel: Channel, pieces: _Pieces, slots: int, rtol: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per slot: (upper bound, best rate found, a position attaining it) over the pieces."""
    A, B = gains(scenario, channel)
    w_G = np.asarray(scenario.w_G)
    w_R = np.asarray(scenario.w_R)
    upper = np.full(slots, -np.inf)
    lower = np.full(slots, -np.inf)
    argbest = np.zeros((slots, 2))
    pieces = pieces.split(_INITIAL_PIECES)
    for _ in range(_MAX_ROUNDS):
        ends = [pieces.points(pieces.t0), pieces.points(pieces.t1)]
        rates = [
            _slot_rate(scenario, A, B, np.linalg.norm(e - w_G, axis=1), np.linalg.norm(e - w_R, axis=1)) for e in ends
        ]
        best_end = np.where(rates[0] >= rates[1], 0, 1)
        piece_lower = np.maximum(rates[0], rates[1])
        piece_upper = _slot_rate(scenario, A, B, pieces.min_distance(w_G), pieces.min_distance(w_R))
        improved = np.full(slots, -np.inf)
        np.maximum.at(improved, pieces.slot, piece_lower)
        better = improved > lower
        for k in np.flatnonzero(better):
            members = np.flatnonzero((pieces.slot == k) & (piece_lower == improved[k]))[0]
            argbest[k] = ends[best_end[members]][members]
        lower = np.maximum(lower, improved)
        open_ = piece_upper > lower[pieces.slot] * (1 + rtol)
        # A closed piece's bound is below its slot's final lower bound times (1 + rtol).
        closed_upper = np.full(slots, -np.inf)
        np.maximum.at(closed_upper, pieces.slot[~open_], piece_upper[~open_])
        upper = np.maximum(upper, closed_upper)
        pieces = pieces.take(open_)
        if pieces.slot.size == 0:
            break
        if 2 * pieces.slot.size > MAX_PIECES:
            np.maximum.at(
                upper, pieces.slot, _slot_rate(scenario, A, B, pieces.min_distance(w_G), pieces.min_distance(w_R))
            )
            break
        pieces = pieces.split(2)
    else:
        np.maximum.at(
            upper, pieces.slot, _slot_rate(scenario, A, B, pieces.min_distance(w_G), pieces.min_distance(w_R))
        )
    return upper, lower, argbest


def _arc(center: NDArray, radius: float, other: NDArray, other_radius: float) -> tuple[float, float] | None:
    """Angles [t0, t1] of the circle (center, radius) inside the disk (other, other_radius)."""
    gap = other - center
    d = float(np.hypot(*gap))
    if radius == 0.0 or d == 0.0:
        return (0.0, 2 * np.pi) if d <= other_radius + radius and radius <= other_radius + d else None
    cos_half = (radius**2 + d**2 - other_radius**2) / (2 * radius * d)
    if cos_half > 1 + 1e-12:
        return None
    half = float(np.arccos(np.clip(cos_half, -1.0, 1.0)))
    mid = float(np.arctan2(gap[1], gap[0]))
    return mid - half, mid + half


def _clip_segment(a: NDArray, b: NDArray, disks: list[tuple[NDArray, float]]) -> tuple[float, float] | None:
    """Parameters [t0, t1] of the segment a + t (b - a) inside every disk (center, radius)."""
    lo, hi = 0.0, 1.0
    e = b - a
    ee = float(e @ e)
    for center, radius in disks:
        f = a - center
        if ee == 0.0:
            if float(f @ f) > radius**2:
                return None
            continue
        half_b = float(f @ e)
        disc = half_b**2 - ee * (float(f @ f) - radius**2)
        if disc < 0:
            return None
        root = np.sqrt(disc)
        lo, hi = max(lo, (-half_b - root) / ee), min(hi, (-half_b + root) / ee)
    return (lo, hi) if lo <= hi else None


def _make(slot: int, kind: int, params: tuple[float, float, float, float], span: tuple[float, float]) -> _Pieces:
    return _Pieces(
        np.array([slot]), np.array([kind]), np.array([params], dtype=float), np.array([span[0]]), np.array([span[1]])
    )


def slot_bounds(scenario: Scenario, channel: Channel, rtol: float = RTOL) -> NDArray[np.float64]:
    """Upper bound on the rate of each slot n = 1..N over its reachable set, bps/Hz, shape (N,)."""
    channel.check(scenario)
    if not MIN_RTOL <= rtol < 1:
        raise ValueError(f"rtol = {rtol}: expected {MIN_RTOL:g} <= rtol < 1 (finer than rounding cannot converge)")
    N = scenario.N
    # Every trajectory that ``feasibility.is_feasible`` accepts (each step within D + tol)
    # stays in the reachable sets grown by tol per step. At the shortest T the sets are
    # single points (tangent disks), and a trajectory bent within that tolerance would
    # otherwise beat the bound.
    D = scenario.D + TOLERANCE_M
    q0 = np.asarray(scenario.q_0)
    qF = np.asarray(scenario.q_F)
    w_G = np.asarray(scenario.w_G)
    w_R = np.asarray(scenario.w_R)
    segment = (w_G[0], w_G[1], w_R[0], w_R[1])
    global_upper, _, best = _branch_and_bound(scenario, channel, _make(0, _SEGMENT, segment, (0.0, 1.0)), 1, rtol)
    n = np.arange(N)
    r0 = n * D  # (n - 1) D in the paper's 1-based slots
    rF = (N - n) * D  # (N - n + 1) D
    holds_best = (np.hypot(*(best[0] - q0)) <= r0) & (np.hypot(*(best[0] - qF)) <= rF)
    bounds = np.where(holds_best, global_upper[0], -np.inf)
    pieces: list[_Pieces] = []
    slots = np.flatnonzero(~holds_best)
    for k, i in enumerate(slots):
        span = _clip_segment(w_G, w_R, [(q0, r0[i]), (qF, rF[i])])
        if span is not None:
            pieces.append(_make(k, _SEGMENT, segment, span))
        for center, radius, other, other_radius in ((q0, r0[i], qF, rF[i]), (qF, rF[i], q0, r0[i])):
            arc = _arc(center, radius, other, other_radius)
            if arc is not None:
                pieces.append(_make(k, _ARC, (center[0], center[1], radius, 0.0), arc))
    if slots.size:
        upper, _, _ = _branch_and_bound(scenario, channel, _concat(pieces), slots.size, rtol)
        bounds[slots] = upper
    if not np.all(np.isfinite(bounds)):
        raise RuntimeError("a reachable set came out empty: the scenario is infeasible")
    return bounds * (1 + _ROUNDING)


def upper_bound(scenario: Scenario, channel: Channel, rtol: float = RTOL) -> float:
    """Upper bound on R-bar (eq. 8), bps/Hz, valid for every trajectory meeting (1) and any
    RIS phases: the mean of ``slot_bounds``."""
    return float(np.mean(slot_bounds(scenario, channel, rtol)))
