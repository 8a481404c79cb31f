"""Max-min baselines of ``RisUavMultiUser-v0``: BCD-SCA, a cyclic hover heuristic, an upper bound.

The problem (U users, TDMA, the RIS aligned to the served user by eq. 12): choose a trajectory
q (N, 2) m meeting constraint (1) and a schedule a_k[n] in {0, 1}, sum_k a_k[n] = 1, to

    maximise eta = min_k Rbar_k,   Rbar_k = (1/N) sum_n a_k[n] R_k(q[n])   (bps/Hz),

with ``R_k(q) = f_k(d_UG,k, d_UR)`` Lemma 1's function of user k's distances (eq. 13 with
user k's gains; ``multiuser.user_rates``).

The modules, each importing only those above it:

* ``schedule``: the schedule for fixed per-slot rates: the relaxed LP (``schedule_lp``, block 1
  of BCD-SCA), its dual bound (``dual_bound``) and the greedy slot moves (``improve_schedule``).
* ``flight``: one flight's data (``draw``, ``Flight``), a design of it (``MultiUserResult``) and
  the constant-speed flight q0 -> qF (``straight``).
* ``heuristics``: the cyclic hover heuristic (``hover_heuristic``: the users' single-user best
  hover points in the best of the U! orders, the hover slots water-filled) and its fixed-order
  forms (``ordered_heuristic``, ``sweep_order``).
* ``bcd``: BCD-SCA (``bcd_sca``; Wu, Zeng and Zhang, IEEE TWC 2018, Sec. III: the LP alternated
  with an SOCP trajectory step, ``TrajectoryStep``, on Lemma 1's lower bound, then rounded to
  TDMA and refined), started from the heuristic among others so never below it, and the same
  refinement from one design (``refined_ordered_heuristic``, ``refine``).
* ``bound``: the upper bound (``upper_bound``), a certified LP bound over the reachable sets of
  constraint (1).
* ``report``: ``ris-uav compare --env RisUavMultiUser-v0`` (the "schedule" compare family).

The names below are re-exported here: ``from baselines import multiuser; multiuser.bcd_sca(...)``.
Every trajectory returned passes ``feasibility.check_feasible``. Lengths in m, rates in
bps/Hz, times in s.
"""

from baselines.multiuser.bcd import (
    DEFAULT_EPSILON,
    DEFAULT_MAX_ITER,
    START_NAMES,
    TrajectoryStep,
    bcd_sca,
    refine,
    refined_ordered_heuristic,
)
from baselines.multiuser.bound import upper_bound
from baselines.multiuser.flight import Flight, MultiUserResult, draw, straight
from baselines.multiuser.heuristics import hover_heuristic, hover_points, ordered_heuristic, sweep_order
from baselines.multiuser.schedule import dual_bound, improve_schedule, schedule_lp

__all__ = [
    "DEFAULT_EPSILON",
    "DEFAULT_MAX_ITER",
    "START_NAMES",
    "Flight",
    "MultiUserResult",
    "TrajectoryStep",
    "bcd_sca",
    "draw",
    "dual_bound",
    "hover_heuristic",
    "hover_points",
    "improve_schedule",
    "ordered_heuristic",
    "refine",
    "refined_ordered_heuristic",
    "schedule_lp",
    "straight",
    "sweep_order",
    "upper_bound",
]
