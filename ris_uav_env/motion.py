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


def move(x: Any, y: Any, a_x: Any, a_y: Any, D: float, x_F: Any, y_F: Any, reach: Any) -> tuple[Any, Any, Any]:
    """Next position q[n+1] from q[n] = (x, y) and the action a = (a_x, a_y), in m.

    The commanded move is ``D * a``, with ``a`` scaled back to the unit disk when
    ``|a| > 1`` (eq. 1a: ``|q[n+1] - q[n]| <= D``). ``reach`` is ``(N - n) * D``, the
    largest distance from qF from which the remaining moves still meet
    ``|q[N] - qF| <= D`` (eq. 1b). A commanded point farther than ``reach`` from qF is
    replaced by its Euclidean projection onto the feasible set
    ``disk(q[n], D) ∩ disk(qF, reach)``: the projection onto ``disk(qF, reach)`` when that
    stays within D of q[n], else the nearer corner of the lens.

    qF = (x_F, y_F) is one point, or per UAV (arrays of x's shape: several UAVs, each to its own).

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
        _rows(x_F, rows),
        _rows(y_F, rows),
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

    # Intersection of the circles |z - q[n]| = D and |z - qF| = reach, at ``along`` from q[n]
    # towards qF and ``half`` to either side. Written through the overlap s = reach + D - d, which
    # is small where the corner is ill-conditioned: D - along = s (reach + d - D) / (2 d), and
    # half^2 = (D - along)(D + along), with no difference of the large squares reach^2 and d^2.
    g_x = x_F - x
    g_y = y_F - y
    d = xp.maximum(xp.sqrt(g_x * g_x + g_y * g_y), _TINY)
    overlap = reach + D - d
    short = overlap * (reach + d - D) / (2 * d)
    along = D - short
    # A UAV projected onto disk(qF, reach) in the last slot is at reach + D = d from qF up to the
    # rounding of its coordinates: the circles are tangent and the lens is one point. There the
    # square root would turn that rounding e into sqrt(2 D e) (4 cm in float32 at 500 m, the
    # float32 drift of the functional backend; 1e-7 m in float64), so within a few units of d's
    # last place the corner is the tangent point.
    tangent = overlap <= _TANGENT_ULPS * _eps(d) * d
    half = xp.where(tangent, 0.0, xp.sqrt(xp.maximum(short * (2 * D - short), 0.0)))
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


_TANGENT_ULPS = 4.0
"""How many units in the last place of d an overlap of the lens's circles may be and count as
tangent (``_project``)."""


def _eps(d: Any) -> float:
    """The machine epsilon of ``d``'s float type (a Python float's is float64's)."""
    return float(np.finfo(getattr(d, "dtype", np.float64)).eps)


_DISK_SLACK = 1e-10
"""How far outside a disk (m) a point may lie and count as inside it, for rounding."""


def ramp_slots(D: float, a_bound: float) -> int:
    """M = ceil(4 D / a_bound - 1) (at least 1): the slots over which ``reach_disks`` lets the
    velocity ramp; the smallest whole M with alpha = (M - 1) / 2 >= 2 D / a_bound - 1, so that
    one slot can turn any velocity onto the lookahead's course (``reach_disks``)."""
    return max(1, math.ceil(4.0 * D / a_bound - 1.0 - 1e-9))


def reach_disks(x: Any, y: Any, D: float, x_F: float, y_F: float, k: Any, a_bound: float) -> tuple[Any, ...]:
    """The two disks that keep qF reachable under the acceleration bound, for q[n+1] (m).

    q[n] = (x, y); ``k = N - n`` moves are left after this one (u[n+1], ..., u[N], the last to
    qF); ``a_bound = a_max delta_t^2``. With u = q[n+1] - q[n] the move and g = qF - q[n+1],
    the remaining moves must sum to g, each ``|u[j]| <= D`` (eq. 1a) with
    ``|u[j+1] - u[j]| <= a_bound``. Sufficient: the plan that ramps the velocity linearly from u
    to a cruise move w over m = min(k, M) slots and cruises at w after (M = ``ramp_slots``),
    u[n+j] = u + min(1, j / m) (w - u). It covers (k - S) u + S w with S = k - alpha,
    alpha = (m - 1) / 2, so w = (g - alpha u) / S, and it is flyable iff |w| <= D and
    |w - u| <= m a_bound:

        (A)  |qF - q[n+1] - alpha (q[n+1] - q[n])| <= S D,
        (B)  |qF - q[n+1] - k (q[n+1] - q[n])| <= S m a_bound,

    two disks in q[n+1]: A about (qF + alpha q[n]) / (1 + alpha) of radius S D / (1 + alpha),
    B about (qF + k q[n]) / (1 + k) of radius S m a_bound / (1 + k). A says that the lookahead
    point q[n+1] + alpha u, where the UAV would be after alpha more slots at its velocity, is
    within (k - alpha) D of qF: a braking distance. At k = 1 they are constraint (1b),
    |q[N] - qF| <= D, and the last slot's bound |qF - 2 q[N] + q[N-1]| <= a_bound.

    The invariant carries from slot to slot, so a flight that starts inside never has to break
    the bound: for k <= M (m = k) the plan's first move u[n+1] = u + (w - u) / k is within D of
    q[n+1] and a_bound of u, and leaves the same plan over k - 1 slots (A and B at k - 1). For
    k > M (alpha = (M - 1) / 2 >= 2 D / a_bound - 1), let h = g - alpha u (|h| <= S D) and take
    u[n+1] = (alpha u + D h / |h|) / (1 + alpha): |u[n+1]| <= D, |u[n+1] - u| <= 2 D / (1 + alpha)
    <= a_bound, and the new lookahead error is h - D h / |h|, of norm at most (k - 1 - alpha) D,
    which is A at k - 1; B is then implied (|w - u| <= 2 D <= M a_bound). The price is
    conservatism: a hovering UAV leaves when |g| = (k - alpha) D (alpha = 9 at D = 25 m,
    a_bound = 5 m), where a dash at a_bound per slot would need (k - 2) D.

    Returns ``(A_x, A_y, A_r, B_x, B_y, B_r)``. Floats, or arrays of one shape (``k`` may be an
    array); no branching on values, so NumPy and JAX arrays serve too.
    """
    xp = ops(x * k)
    M = ramp_slots(D, a_bound)
    m = xp.where(k < M, k, M)
    alpha = 0.5 * (m - 1)
    S = k - alpha
    return (
        (x_F + alpha * x) / (1 + alpha),
        (y_F + alpha * y) / (1 + alpha),
        S * D / (1 + alpha),
        (x_F + k * x) / (1 + k),
        (y_F + k * y) / (1 + k),
        S * m * a_bound / (1 + k),
    )


def bounded_move(
    x: Any,
    y: Any,
    a_x: Any,
    a_y: Any,
    D: float,
    x_F: float,
    y_F: float,
    k: Any,
    previous: tuple[Any, Any] | None,
    free: Any,
    a_bound: float,
) -> tuple[Any, Any, Any, Any]:
    """``move`` under the acceleration bound as well: one UAV (floats) or K ((K,) NumPy or
    JAX arrays), m.

    ``a_bound = a_max delta_t^2`` (m) bounds the change of the move,
    ``|(q[n+1] - q[n]) - (q[n] - q[n-1])| <= a_bound``, i.e. ``|v[n] - v[n-1]| <= a_max delta_t``.
    ``k = N - n``: the moves left after this one (the last, slot N's, to qF), an int or a (K,)
    array (>= 1). ``previous``: the last move ``q[n] - q[n-1]`` as ``(m_x, m_y)``, None in
    slot 1 (the first move is free); ``free``: where the move is free anyway (slot 1 of flights
    that do not advance in lockstep), a bool or a (K,) mask.

    The commanded point (as in ``move``) is projected onto the intersection of the disks:
    ``disk(q[n], D)`` (eq. 1a), the acceleration disk about ``q[n] + previous``, and
    ``reach_disks``, from whose intersection qF stays reachable under the bound in every later
    slot. Where that intersection is empty (a flight that started where it could not make qF
    under the bound), the bound yields: the move is ``move``'s with reach ``k D`` (constraint
    (1) always holds). The projection is the nearest feasible point of a fixed candidate set
    (``_nearest_common_point``), with no branching on values: one function for the single
    env's floats, the vector env's arrays and JAX (``jax.jit``, ``jax.vmap``).

    Returns ``(x_next, y_next, projected, violated)``: whether the projection acted, and
    whether the bound had to yield.
    """
    xp = ops(x)
    norm = xp.sqrt(a_x * a_x + a_y * a_y)
    step = D / xp.maximum(norm, 1.0)
    p_x = x + step * a_x
    p_y = y + step * a_y
    A_x, A_y, A_r, B_x, B_y, B_r = reach_disks(x, y, D, x_F, y_F, k, a_bound)
    # A free move's acceleration disk is disk(q[n], D) again, which constrains nothing more.
    if previous is None:
        c_x, c_y, c_r = x, y, D
    else:
        c_x = xp.where(free, x, x + previous[0])
        c_y = xp.where(free, y, y + previous[1])
        c_r = xp.where(free, D, a_bound)
    disks = ((x, y, D), (A_x, A_y, A_r), (B_x, B_y, B_r), (c_x, c_y, c_r))
    z_x, z_y, found = _nearest_common_point(xp, p_x, p_y, disks)
    projected = (z_x != p_x) | (z_y != p_y)
    if xp is SCALAR and found:
        return z_x, z_y, projected, False
    f_x, f_y, f_projected = move(x, y, a_x, a_y, D, x_F, y_F, k * D)
    return (
        xp.where(found, z_x, f_x),
        xp.where(found, z_y, f_y),
        xp.where(found, projected, f_projected),
        xp.where(found, False, True),
    )


def _nearest_common_point(xp: Any, p_x: Any, p_y: Any, disks: tuple[tuple[Any, Any, Any], ...]) -> tuple[Any, ...]:
    """The projection of p onto the intersection of the disks, without branching on values: the
    nearest to p of the candidates that lie in every disk (p, its projection onto each disk, the
    crossings of each pair of circles), and whether any does. The projection onto the (convex) intersection is one of
    them; the extra candidates lie in the intersection too, so none is nearer.

    Returns ``(z_x, z_y, found)``; z is p where nothing is found.
    """

    def inside(z_x: Any, z_y: Any) -> Any:
        if xp is SCALAR:  # one UAV: stop at the first disk that leaves z out
            return all((z_x - c_x) ** 2 + (z_y - c_y) ** 2 <= (r + _DISK_SLACK) ** 2 for c_x, c_y, r in disks)
        ok = True
        for c_x, c_y, r in disks:
            ok = ok & ((z_x - c_x) ** 2 + (z_y - c_y) ** 2 <= (r + _DISK_SLACK) ** 2)
        return ok

    found = inside(p_x, p_y)
    if xp is SCALAR and found:
        return p_x, p_y, True  # one UAV whose command is feasible: nothing to search
    candidates = []
    for c_x, c_y, r in disks:
        e_x = p_x - c_x
        e_y = p_y - c_y
        scale = r / xp.maximum(xp.sqrt(e_x * e_x + e_y * e_y), _TINY)
        candidates.append((c_x + scale * e_x, c_y + scale * e_y, True))
    for i, (c1_x, c1_y, r1) in enumerate(disks):
        for c2_x, c2_y, r2 in disks[i + 1 :]:
            g_x = c2_x - c1_x
            g_y = c2_y - c1_y
            d_true = xp.sqrt(g_x * g_x + g_y * g_y)
            # Within the slack, so that circles that touch (a one-point intersection, where a
            # flight rides the reach's boundary) still offer their touching point.
            crossing = (d_true > _TINY) & (d_true <= r1 + r2 + _DISK_SLACK) & (d_true >= abs(r1 - r2) - _DISK_SLACK)
            # Centres that (nearly) coincide have no crossing: 1 stands in, so nothing overflows.
            d = xp.where(crossing, d_true, 1.0)
            along = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
            half = xp.sqrt(xp.maximum(r1 * r1 - along * along, 0.0))
            b_x = c1_x + along * g_x / d
            b_y = c1_y + along * g_y / d
            candidates.append((b_x - half * g_y / d, b_y + half * g_x / d, crossing))
            candidates.append((b_x + half * g_y / d, b_y - half * g_x / d, crossing))
    z_x, z_y = p_x, p_y
    best = xp.where(found, 0.0, math.inf)
    for k_x, k_y, valid in candidates:
        if xp is SCALAR and not valid:
            continue  # one UAV: a pair of circles that do not cross offers nothing
        dist = (k_x - p_x) ** 2 + (k_y - p_y) ** 2
        better = valid & inside(k_x, k_y) & (dist < best)
        z_x = xp.where(better, k_x, z_x)
        z_y = xp.where(better, k_y, z_y)
        best = xp.where(better, dist, best)
        found = found | better
    return z_x, z_y, found
