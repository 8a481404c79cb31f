"""UAV motion under constraint (1): one slot's move, with the final constraint enforced.

Like ``channel``, these functions take Python floats (one UAV) or NumPy arrays (a batch).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ris_uav_env._xp import SCALAR, ops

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
    if not (corner if xp is SCALAR else corner.any()):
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
