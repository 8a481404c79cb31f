"""The TDMA schedule of a multi-user flight for fixed per-slot rates R_k(q[n]) (N, U), bps/Hz.

``schedule_lp``: block 1 of BCD-SCA (``baselines.multiuser.bcd``), the schedule relaxed to
a_k[n] in [0, 1], sum_k a_k[n] <= 1, by an LP (HiGHS); ``dual_bound``: an upper bound on its
optimum whatever the solver's accuracy (``baselines.multiuser.bound``); ``improve_schedule``:
greedy single-slot moves on a TDMA schedule towards the user with the smallest rate.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sparse
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

_ROUNDING = 1e-12
"""Relative slack for float rounding when comparing rates that should be equal or larger."""


def _relaxed(rates: NDArray[np.float64], a: NDArray[np.float64], received: Any = None) -> float:
    """min_k (1/N) (received_k + sum_n a_k[n] rates[n, k]), bps/Hz: the min rate of a
    (fractional) schedule; ``received`` (U,) what each user got before these N slots (rate x
    slots, bps/Hz; a re-plan in flight, ``baselines.mobility``), None for nothing."""
    totals = (a * rates).sum(axis=0)
    return float(((totals if received is None else totals + received) / rates.shape[0]).min())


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
