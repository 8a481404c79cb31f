"""UAV motion under constraint (1): one slot's move, with the final constraint enforced.

Like ``channel``, these functions take Python floats (one UAV) or NumPy arrays (a batch).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ris_uav_env._xp import SCALAR, may_hold, ops

_TINY = 1e-300
_CORNER_MARGIN = 1.0 + 1e-12


def move(x: Any, y: Any, a_x: Any, a_y: Any, D: float, x_F: float, y_F: float, reach: Any) -> tuple[Any, Any, Any]:
    """Next position q[n+1] from q[n] = (x, y) and the action a = (a_x, a_y), in m.

    The commanded move is ``D * a``, with ``a`` scaled back to the unit disk when
    ``|a| > 1`` (eq. 1a: ``|q[n+1] - q[n]| <= D``). ``reach`` is ``(N - n) * D``, the
    largest distance from qF from which the remaining moves still meet
    ``|q[N] - qF| <= D`` (eq. 1b). A commanded point farther than ``reach`` from qF is
    replaced by its Euclidean projection onto the feasible set
    ``disk(q[n], D) ∩ disk(qF, reach)``: the projection onto ``disk(qF, reach)`` when that
    stays within D of q[n], else the nearer corner of the lens.

    Returns ``(x_next, y_next, projected)``, ``projected`` true where the projection acted.
    """
    xp = ops(x)
    norm = xp.sqrt(a_x * a_x + a_y * a_y)
    step = D / xp.maximum(norm, 1.0)
    p_x = x + step * a_x
    p_y = y + step * a_y
    e_x = p_x - x_F
    e_y = p_y - y_F
    dist = xp.sqrt(e_x * e_x + e_y * e_y)
    outside = dist > reach
    if xp is SCALAR:
        if not outside:
            return p_x, p_y, False
        n_x, n_y = _project(xp, x, y, p_x, p_y, e_x, e_y, dist, D, x_F, y_F, reach)
        return n_x, n_y, True
    if xp is not np:
        # JAX (traced values): every UAV pays for the projection and ``where`` picks.
        n_x, n_y = _project(xp, x, y, p_x, p_y, e_x, e_y, dist, D, x_F, y_F, reach)
        return xp.where(outside, n_x, p_x), xp.where(outside, n_y, p_y), outside
    if not outside.any():
        return p_x, p_y, outside
    # Only the few UAVs that must turn for qF pay for the projection.
    rows = np.flatnonzero(outside)
    n_x, n_y = _project(
        xp,
        _rows(x, rows),
        _rows(y, rows),
        p_x[rows],
        p_y[rows],
        e_x[rows],
        e_y[rows],
        dist[rows],
        D,
        x_F,
        y_F,
        _rows(reach, rows),
    )
    x_next = p_x.copy()
    y_next = p_y.copy()
    x_next[rows] = n_x
    y_next[rows] = n_y
    return x_next, y_next, outside


def _rows(value: Any, rows: Any) -> Any:
    """``value[rows]`` for a per-UAV array; a shared scalar as it is."""
    return value[rows] if np.ndim(value) else value


def _project(
    xp: Any,
    x: Any,
    y: Any,
    p_x: Any,
    p_y: Any,
    e_x: Any,
    e_y: Any,
    dist: Any,
    D: float,
    x_F: float,
    y_F: float,
    reach: Any,
) -> tuple[Any, Any]:
    """Euclidean projection of the commanded points p (outside ``disk(qF, reach)``) onto
    ``disk(q, D) ∩ disk(qF, reach)``; ``e = p - qF`` and ``dist = |e|``."""
    shrink = reach / xp.maximum(dist, _TINY)
    c_x = x_F + shrink * e_x
    c_y = y_F + shrink * e_y
    # The margin keeps rounding from sending a point of the disk's boundary to the corner
    # branch, whose circle intersection degenerates when q[n] is at (or next to) qF.
    corner = (c_x - x) ** 2 + (c_y - y) ** 2 > D * D * _CORNER_MARGIN
    if not may_hold(xp, corner):
        return c_x, c_y

    # Intersection of the circles |z - q[n]| = D and |z - qF| = reach.
    g_x = x_F - x
    g_y = y_F - y
    d = xp.maximum(xp.sqrt(g_x * g_x + g_y * g_y), _TINY)
    along = (D * D - reach * reach + d * d) / (2 * d)
    half = xp.sqrt(xp.maximum(D * D - along * along, 0.0))
    b_x = x + along * g_x / d
    b_y = y + along * g_y / d
    k1_x = b_x - half * g_y / d
    k1_y = b_y + half * g_x / d
    k2_x = b_x + half * g_y / d
    k2_y = b_y - half * g_x / d
    first = (k1_x - p_x) ** 2 + (k1_y - p_y) ** 2 <= (k2_x - p_x) ** 2 + (k2_y - p_y) ** 2
    k_x = xp.where(first, k1_x, k2_x)
    k_y = xp.where(first, k1_y, k2_y)
    return xp.where(corner, k_x, c_x), xp.where(corner, k_y, c_y)


_DISK_SLACK = 1e-10
"""How far outside a disk (m) a point may lie and count as inside it, for rounding."""


def bounded_move(
    x: float,
    y: float,
    a_x: float,
    a_y: float,
    D: float,
    x_F: float,
    y_F: float,
    reach: float,
    previous: tuple[float, float] | None,
    a_bound: float,
    final: bool,
) -> tuple[float, float, bool, bool]:
    """``move`` for one UAV under the acceleration bound as well (Python floats, m).

    ``a_bound = a_max delta_t^2`` (m) bounds the change of the move,
    ``|(q[n+1] - q[n]) - (q[n] - q[n-1])| <= a_bound``, i.e. ``|v[n] - v[n-1]| <= a_max delta_t``;
    ``previous`` is the last move ``q[n] - q[n-1]``, None in slot 1 (the first move is free).
    ``final`` says that q[n+1] is q[N] (n = N - 1): slot N flies to qF
    (``v[N] = (qF - q[N]) / delta_t``), so q[N] must also meet ``|qF - 2 q[N] + q[n]| <= a_bound``,
    the disk of radius ``a_bound / 2`` about ``(qF + q[n]) / 2``.

    The commanded point (as in ``move``) is projected onto the intersection of the disks:
    ``disk(q[n], D)`` (eq. 1a), ``disk(qF, reach)`` (eq. 1b) and the acceleration disks.
    Where that intersection is empty (the UAV cannot brake or turn in time for qF), the
    acceleration bound yields: the move is ``move``'s (constraint (1) always holds).

    Returns ``(x_next, y_next, projected, violated)``: whether the projection acted, and
    whether the bound had to yield.
    """
    norm = math.sqrt(a_x * a_x + a_y * a_y)
    step = D / max(norm, 1.0)
    p = (x + step * a_x, y + step * a_y)
    disks = [(x, y, D), (x_F, y_F, reach)]
    if previous is not None:
        disks.append((x + previous[0], y + previous[1], a_bound))
    if final:
        disks.append((0.5 * (x_F + x), 0.5 * (y_F + y), 0.5 * a_bound))
    z = project_onto_disks(p, disks)
    if z is None:
        x_next, y_next, projected = move(x, y, a_x, a_y, D, x_F, y_F, reach)
        return x_next, y_next, projected, True
    return z[0], z[1], z != p, False


def project_onto_disks(p: tuple[float, float], disks: list[tuple[float, float, float]]) -> tuple[float, float] | None:
    """The Euclidean projection of the point ``p`` onto the intersection of the disks
    ``(c_x, c_y, r)``, or None where the intersection is empty (within ``_DISK_SLACK``).

    The intersection is convex, so its projection is ``p`` itself, or the projection onto one
    disk where that lies in the others, or a point where two boundary circles cross: the
    nearest of the candidates that lie in every disk.
    """

    def inside(z: tuple[float, float]) -> bool:
        return all(math.hypot(z[0] - c_x, z[1] - c_y) <= r + _DISK_SLACK for c_x, c_y, r in disks)

    if inside(p):
        return p
    candidates = []
    for c_x, c_y, r in disks:
        d = math.hypot(p[0] - c_x, p[1] - c_y)
        if d > r:
            candidates.append((c_x + r * (p[0] - c_x) / d, c_y + r * (p[1] - c_y) / d))
    for i, (c1_x, c1_y, r1) in enumerate(disks):
        for c2_x, c2_y, r2 in disks[i + 1 :]:
            g_x, g_y = c2_x - c1_x, c2_y - c1_y
            d = math.hypot(g_x, g_y)
            if d < _TINY or d > r1 + r2 or d < abs(r1 - r2):
                continue
            along = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
            half = math.sqrt(max(r1 * r1 - along * along, 0.0))
            b_x, b_y = c1_x + along * g_x / d, c1_y + along * g_y / d
            candidates.append((b_x - half * g_y / d, b_y + half * g_x / d))
            candidates.append((b_x + half * g_y / d, b_y - half * g_x / d))
    feasible = [z for z in candidates if inside(z)]
    if not feasible:
        return None
    return min(feasible, key=lambda z: (z[0] - p[0]) ** 2 + (z[1] - p[1]) ** 2)
