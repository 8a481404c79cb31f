"""The upper bound on the max-min rate of several users (``upper_bound``): a certified LP bound
over the reachable sets of constraint (1)."""

from __future__ import annotations

import numpy as np

from baselines import bounds
from baselines.multiuser.flight import Flight
from baselines.multiuser.schedule import dual_bound


def upper_bound(flight: Flight, rtol: float = bounds.RTOL) -> float:
    """An upper bound on min_k Rbar_k (bps/Hz) over every trajectory meeting (1) and every
    schedule, fractional ones included.

    In slot n the UAV lies in the reachable set ``R_n = disk(q0, (n-1) D) ∩ disk(qF, (N-n+1) D)``
    of constraint (1), so serving user k there gives at most ``g_k[n] = max_{p in R_n} R_k(p)``,
    certified by ``bounds.slot_bounds`` (branch and bound, user k's scenario and channel).
    Then any (q, a) has Rbar_k <= (1/N) sum_n a_k[n] g_k[n], and the bound is the LP
    ``max eta s.t. (1/N) sum_n a_k[n] g_k[n] >= eta, sum_k a_k[n] <= 1``, evaluated through
    its dual (``dual_bound``, so the value is an upper bound whatever the LP's accuracy):
    every user may sit at its own best point of every slot. When every slot can reach every
    user's best point it equals ``1 / sum_k (1 / r_k)`` with r_k user k's best hover rate.
    It ignores that one UAV cannot be at U points at once in a slot nor travel between them
    for free. Tightness on the default layout (``results/multiuser``, K = 50 draws): BCD-SCA
    reaches 0.995 of it on average at T = 740 s (at least 0.9925), 0.981 at T = 200 s (at
    least 0.973), where the travel between the users' points takes a larger share of T.
    """
    g = np.stack([bounds.slot_bounds(s, c, rtol) for s, c in zip(flight.scenarios, flight.channels, strict=True)], 1)
    return dual_bound(g)
