"""The cyclic hover heuristic of several UAVs sharing one RIS (``RisUavMultiUav-v0``), flown
through the env.

The users, sorted by x (then by index), are cut into K contiguous groups of sizes as equal as
``numpy.array_split`` makes them (where U < K, the empty groups take user k mod U). The groups go
to the UAVs by the assignment that minimises the total path length sum_k |q0_k - h_k| +
|h_k - qF_k|, h_k the centroid of UAV k's group (the first in ``itertools.permutations`` order on
a tie), so that the UAVs do not cut across each other's lanes to reach their groups (K <= 4: at
most 24 assignments). Each UAV flies the paper's heuristic trajectory HT
(``baselines.heuristic.hover_trajectory``: straight to a point at v_max, hover, leave just in
time for qF_k) to the centroid of its group, m, and serves the users of its group in turn, one a
slot (slot n: the ((n - 1) mod G_k)-th of its G_k users). The RIS link rotates over the UAVs
with a fixed period: in slot n the RIS is aligned (eq. 12) to the link of UAV (n - 1) mod K.

The plan is flown in closed loop: in every slot each UAV commands the move to its plan's next
point from where it is, and the env's projections (constraint 1, the separation d_min) act on
it as on any action, so the flight is the env's and every constraint holds. ``fly`` flies any
``Design`` (trajectories, schedule, RIS links) this way: BCD-SCA's (``baselines.multi_uav_bcd``) too.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from baselines.heuristic import hover_trajectory
from ris_uav_env.multi_uav import ENV_ID, Fleet, action_size


@dataclass(frozen=True)
class CyclicHover:
    """The heuristic's plan for a fleet: each UAV's users (indices), hover point (m) and
    trajectory (N, 2) m."""

    groups: tuple[tuple[int, ...], ...]
    hover_points: NDArray[np.float64]
    plans: NDArray[np.float64]


@dataclass(frozen=True)
class Design:
    """A flight plan of the K UAVs, what ``fly`` commands: ``trajectory`` (K, N, 2) m, q_k[n];
    ``schedule`` (N, K), the user UAV k serves in slot n; ``ris_uav`` (N,), the UAV whose served
    link the RIS is aligned to in slot n (eq. 12)."""

    trajectory: NDArray[np.float64]
    schedule: NDArray[np.int64]
    ris_uav: NDArray[np.int64]


def plan(fleet: Fleet) -> CyclicHover:
    """The groups, hover points and HT trajectories of ``fleet`` (see the module docstring)."""
    order = np.lexsort((np.arange(fleet.U), fleet.users[:, 0]))
    cut = [tuple(int(u) for u in group) or (k % fleet.U,) for k, group in enumerate(np.array_split(order, fleet.K))]
    centroids = np.array([fleet.users[list(group)].mean(axis=0) for group in cut])

    def length(assignment: tuple[int, ...]) -> float:
        h = centroids[list(assignment)]
        return float(np.sum(np.hypot(*(h - fleet.q0s).T)) + np.sum(np.hypot(*(fleet.qFs - h).T)))

    best = min(itertools.permutations(range(fleet.K)), key=length)
    groups = tuple(cut[g] for g in best)
    hover = centroids[list(best)]
    plans = np.stack([hover_trajectory(sc, hover[k]) for k, sc in enumerate(fleet.uav_scenarios)])
    return CyclicHover(groups, hover, plans)


def heuristic_design(fleet: Fleet, heuristic: CyclicHover | None = None) -> Design:
    """The heuristic's ``Design``: its HT plans; in slot n (1-based) UAV k serves the
    ((n - 1) mod G_k)-th user of its group and the RIS is aligned to UAV (n - 1) mod K's link."""
    heuristic = plan(fleet) if heuristic is None else heuristic
    n = np.arange(fleet.scenario.N)
    schedule = np.stack([np.array(group)[n % len(group)] for group in heuristic.groups], axis=1)
    return Design(heuristic.plans, schedule, n % fleet.K)


def actions(fleet: Fleet, design: Design, q: NDArray[np.float64], n: int) -> NDArray[np.float32]:
    """The joint action (``RisUavMultiUav-v0``'s Box) of slot n at the positions q = q[n] (K, 2) m:
    each UAV's move towards the design's point of slot n + 1 (units of D, at most one), a score of
    1 for the user it serves and 0 for the others, and a bid of 1 for the design's RIS UAV, 0 else."""
    K, U, N, D = fleet.K, fleet.U, fleet.scenario.N, fleet.scenario.D
    a = np.zeros((K, action_size(U)), dtype=np.float64)
    target = design.trajectory[:, min(n, N - 1)]
    move = (target - q) / D
    a[:, :2] = move / np.maximum(np.hypot(move[:, 0], move[:, 1]), 1.0)[:, None]
    a[np.arange(K), 2 + design.schedule[n - 1]] = 1.0
    a[design.ris_uav[n - 1], 2 + U] = 1.0
    return a.ravel().astype(np.float32)


def fly(seed: int, design: Design | None = None, **env_kwargs: Any) -> dict[str, Any]:
    """Fly ``design`` (default: the heuristic's, ``heuristic_design``) through
    ``RisUavMultiUav-v0`` made with ``env_kwargs``, on the draw of ``reset(seed=seed)``, in closed
    loop (module docstring); returns the last info (``trajectory``, ``schedule``, ``ris_links``,
    ``user_rates`` bps/Hz and ``objective``) with each slot's separation status under
    ``"separations"``."""
    env = gym.make(ENV_ID, **env_kwargs)
    core = env.unwrapped
    design = heuristic_design(core.fleet) if design is None else design
    env.reset(seed=seed)
    statuses = []
    n, done = 0, False
    while not done:
        n += 1
        _, _, done, _, info = env.step(actions(core.fleet, design, core.flight.q, n))
        statuses.append(info["separation"])
    return {**info, "separations": statuses}
