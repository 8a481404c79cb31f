"""The configuration upper bound of several UAVs sharing one RIS (``RisUavMultiUav-v0``): certified,
and at most ``multi_uav_bcd.upper_bound`` (the *aligned* bound, kept for comparison).

The aligned bound lets every UAV's served link have the RIS aligned to it in every slot. The env
aligns the RIS (eq. 12) to one (UAV, user) link per slot, the RIS link, and every other link sees
those phases (eq. 5). This bound keeps that: a slot's *configuration* c = (s_1 .. s_K, k*) is the
user s_k each UAV serves and the UAV k* whose link is the RIS link, as in BCD-SCA's block (a).

**The cross-link cap.** Let the RIS be aligned to link (k*, u*), UAV k* at p*, and let UAV k != k*
at p serve user u. With ``c_{k,u,i} = conj(h_RG,u,i) h_UR,k,i`` in the polar form of
``channel.cascade_polar`` (magnitude sqrt(rho) |h_RG,u,i| / d_UR(p), phase -arg h_RG,u,i
- 2 pi (d/lambda) i phi(p), phi(p) = (x_R - x) / d_UR(p)) and eq. (12)'s theta_i = arg
h_tilde_{k*,u*} + arg h_RG,u*,i + 2 pi (d/lambda) i phi(p*),

    |sum_i c_{k,u,i} e^{j theta_i}| = sqrt(rho) F_{u,u*}(phi(p) - phi(p*)) / d_UR(p),
    F_{u,u*}(Delta) = |sum_{i=0}^{M-1} |h_RG,u,i| e^{j (arg h_RG,u*,i - arg h_RG,u,i)} e^{-j 2 pi (d/lambda) i Delta}|,

so by the triangle inequality link (k, u)'s amplitude is at most ``|a0| + sqrt(rho) Fmax_{u,u*} /
d_UR(p)`` with ``Fmax_{u,u*} >= max over all real Delta of F_{u,u*}`` (``cross_array_factors``):
the aligned amplitude of eq. (13) with B replaced by B'_{u,u*} = sqrt(rho) Fmax_{u,u*} <= B_u (F
is at most sum_i |h_RG,u,i|, and equal to it at Delta = 0 when u = u*). Its per-slot max over
UAV k's reachable set is certified by the same branch and bound as the aligned one
(``bounds.slot_bounds`` on a channel of gains (A_{k,u}, B'_{u,u*})).

Fmax is certified on a grid: F(Delta) is |W(Delta)| for the trigonometric polynomial W of period
1 / (d/lambda), whose values at Delta_m = m / ((d/lambda) P), m = 0 .. P-1, are the length-P FFT of
the zero-padded weights. Every Delta lies within half a grid step delta = 1 / ((d/lambda) P) of a
grid point (mod the period), and |W'(Delta)| <= 2 pi (d/lambda) sum_i i |w_i|; so
``max F <= max_m F(Delta_m) + pi sum_i i |w_i| / P``, and also <= sum_i |w_i|.

**The LP and its dual.** In slot n, configuration c gives user u at most
``r[n, c, u] = sum_k [s_k = u] cap_k`` with cap_{k*} the aligned cap g_{k*,n,s_k*} and cap_k the
cross cap x_{k,n,s_k,s_k*} for k != k* (``configuration_caps``): every flight's slot n is one
configuration, whatever the positions in the reachable sets (constraint 1; the separation is
dropped, which only loosens). So any flight has Rbar_u <= (1/N) sum_n r[n, c_n, u], and for any
lambda >= 0 with sum_u lambda_u = 1,

    min_u Rbar_u <= sum_u lambda_u Rbar_u <= (1/N) sum_n max_c sum_u lambda_u r[n, c, u].

lambda is HiGHS's dual of the users' rows of ``max eta s.t. (1/N) sum_{n,c} x_{n,c} r[n, c, u] >=
eta, sum_c x_{n,c} <= 1`` (the fractional schedules over configurations), normalised; at the
exact dual the right side is the LP's optimum (strong duality), and whatever the solver's
accuracy it is an upper bound. With every cross cap replaced by its aligned cap the right side's
best lambda gives the aligned bound, so this bound is at most it (to the LP's accuracy; the
module returns the smaller of the two, both certified).

Lengths in m, rates in bps/Hz.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sparse
from numpy.typing import NDArray
from scipy.optimize import linprog

from baselines import bounds
from baselines.multiuser.schedule import dual_bound
from ris_uav_env.channel import Channel
from ris_uav_env.multi_uav import Fleet

_ROUNDING = 1e-12
"""Relative margin for float rounding (``bounds``'s)."""
FFT_POINTS = 2**18
"""Grid points P of ``cross_array_factors`` per period: the certificate's margin is pi sum_i i |w_i| /
P, at most pi (M - 1) / P of sum_i |w_i| (1e-3 of it for M = 90)."""


@dataclass(frozen=True)
class Draw:
    """One flight of ``RisUavMultiUav-v0``: the env kwargs and seed that make it, the fleet and the
    links' random parts of ``reset(seed=seed)`` (``multi_uav.draw_links``)."""

    env_kwargs: dict[str, Any]
    seed: int
    fleet: Fleet
    h_tilde: NDArray[np.complex128]
    h_rg: NDArray[np.complex128]


def configurations(K: int, U: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every configuration of a slot: the users served (C, K) and the RIS UAV (C,), C = U^K K;
    configuration c = (s, k*) is ``served[c], ris_uav[c]``."""
    served = np.array(list(itertools.product(range(U), repeat=K)), dtype=np.int64).reshape(-1, K)
    C0 = len(served)
    return np.tile(served, (K, 1)), np.repeat(np.arange(K), C0)


def aligned_caps(d: Draw, rtol: float = bounds.RTOL) -> NDArray[np.float64]:
    """g (K, N, U): the certified cap (bps/Hz) on link (k, u)'s rate in slot n with the RIS aligned
    to it, over UAV k's reachable set (``bounds.slot_bounds``; ``multi_uav_bcd.upper_bound``)."""
    fleet = d.fleet
    g = np.empty((fleet.K, fleet.scenario.N, fleet.U))
    for k, sc in enumerate(fleet.uav_scenarios):
        for u in range(fleet.U):
            link_scenario = sc.replace(w_G=tuple(fleet.users[u]))
            g[k, :, u] = bounds.slot_bounds(link_scenario, Channel(complex(d.h_tilde[k, u]), d.h_rg[u]), rtol)
    return g


def aligned_bound(g: NDArray[np.float64]) -> float:
    """``multi_uav_bcd.upper_bound`` from the caps g (K, N, U) of ``aligned_caps``: K times the dual bound of the
    one-UAV schedule over the KN (UAV, slot) pairs, bps/Hz."""
    return g.shape[0] * dual_bound(g.reshape(-1, g.shape[2]))


def cross_array_factors(h_rg: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Fmax[u, u*] >= max over real Delta of F_{u,u*}(Delta) (module docstring), (U, U), in the
    units of |h_RG| (so that sqrt(rho) Fmax is the B' of eq. 13); Fmax[u, u] = sum_i |h_RG,u,i|. The
    grid max and its margin do not depend on d/lambda (it sets only the period's length); a relative
    1e-12 more covers float rounding."""
    U, M = h_rg.shape
    magnitude = np.abs(h_rg)
    i = np.arange(M)
    out = np.empty((U, U))
    for u in range(U):
        for v in range(U):
            w = magnitude[u] * np.exp(1j * (np.angle(h_rg[v]) - np.angle(h_rg[u])))
            # W(Delta_m) = sum_i w_i exp(-j 2 pi i m / P) at Delta_m = m / ((d/lambda) P): numpy's FFT.
            grid_max = float(np.abs(np.fft.fft(w, FFT_POINTS)).max())
            out[u, v] = min(grid_max + np.pi * float(i @ magnitude[u]) / FFT_POINTS, float(magnitude[u].sum()))
    np.fill_diagonal(out, magnitude.sum(axis=1))
    # F evaluated in another operation order (the env's sum over i) may differ in the last bits.
    return out * (1 + _ROUNDING)


def configuration_caps(d: Draw, rtol: float = bounds.RTOL) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The certified per-slot caps (bps/Hz): g (K, N, U), link (k, u)'s rate with the RIS aligned
    to it, and x (K, N, U, U*), its rate with the RIS aligned to another UAV's link to user u*
    (x[..., u, u] = g[..., u]); both over UAV k's reachable set of slot n (``bounds.slot_bounds``)."""
    fleet = d.fleet
    K, N, U, M = fleet.K, fleet.scenario.N, fleet.U, fleet.scenario.M
    F = cross_array_factors(d.h_rg)
    g = aligned_caps(d, rtol)
    x = np.empty((K, N, U, U))
    for k, sc in enumerate(fleet.uav_scenarios):
        for u in range(U):
            link = sc.replace(w_G=tuple(fleet.users[u]))
            h = complex(d.h_tilde[k, u])
            for v in range(U):
                # A channel whose sum_i |h_RG,i| is Fmax[u, v]: eq. (13)'s B' (module docstring).
                x[k, :, u, v] = (
                    g[k, :, u]
                    if v == u
                    else bounds.slot_bounds(link, Channel(h, np.full(M, F[u, v] / M, dtype=np.complex128)), rtol)
                )
    return g, x


def configuration_rates(g: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """r[n, c, u] (N, C, U) bps/Hz: what configuration c (``configurations``) can give
    user u in slot n at most, from the caps of ``configuration_caps``."""
    K, N, U = g.shape
    served, ris = configurations(K, U)
    C = len(ris)
    ris_user = served[np.arange(C), ris]
    r = np.zeros((N, C, U))
    for k in range(K):
        s = served[:, k]
        cap = np.where((ris == k)[None, :], g[k][:, s], x[k][:, s, ris_user])  # (N, C)
        for u in range(U):
            r[:, :, u] += np.where(s == u, cap, 0.0)
    return r


def dual_weights(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """lambda (U,): the normalised dual of the users' rows of the configuration LP (module
    docstring; HiGHS), any point of the simplex being valid."""
    N, C, U = r.shape
    n_x = N * C
    user_rows = sparse.hstack([sparse.csr_matrix(-r.reshape(n_x, U).T / N), sparse.csr_matrix(np.ones((U, 1)))])
    slot_rows = sparse.csr_matrix((np.ones(n_x), (np.repeat(np.arange(N), C), np.arange(n_x))), shape=(N, n_x + 1))
    objective = np.zeros(n_x + 1)
    objective[-1] = -1.0
    res = linprog(
        objective,
        A_ub=sparse.vstack([user_rows, slot_rows]).tocsc(),
        b_ub=np.concatenate([np.zeros(U), np.ones(N)]),
        bounds=[(0.0, None)] * (n_x + 1),
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"multi-UAV configuration bound LP failed: {res.message}")
    lam = np.maximum(-np.asarray(res.ineqlin.marginals[:U]), 0.0)
    return lam / lam.sum() if lam.sum() > 0 else np.full(U, 1.0 / U)


def weighted_bound(r: NDArray[np.float64], lam: NDArray[np.float64]) -> float:
    """(1/N) sum_n max_c sum_u lambda_u r[n, c, u], bps/Hz: an upper bound on min_u Rbar_u for any
    lambda of the simplex (module docstring)."""
    return float((r @ lam).max(axis=1).mean())


def configuration_bound(d: Draw, rtol: float = bounds.RTOL) -> float:
    """The configuration upper bound (module docstring) on min_u Rbar_u (bps/Hz) of every flight of
    the draw, capped by the aligned bound ``multi_uav_bcd.upper_bound`` (both certified)."""
    g, x = configuration_caps(d, rtol)
    r = configuration_rates(g, x)
    return min(weighted_bound(r, dual_weights(r)), aligned_bound(g))
