"""One multi-user flight's data and a design of it, shared by BCD-SCA, the heuristics and the bound.

``draw``: the users' channels of ``env.reset(seed)``; ``Flight``: the scenario, users, channels,
gains and Lemma 1 coefficients; ``MultiUserResult``: a design (trajectory, TDMA schedule, rates);
``straight``: the constant-speed flight along the segment q0 -> qF.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import ArrayLike, NDArray

from baselines import heuristic
from baselines.feasibility import TOLERANCE_M, check_feasible
from baselines.multiuser.schedule import schedule_lp
from baselines.sca import Lemma1
from ris_uav_env.channel import Channel
from ris_uav_env.multiuser import (
    check_users,
    draw_user_channels,
    schedule_rates,
    user_gains,
    user_rates,
    user_scenarios,
)
from ris_uav_env.scenario import Scenario


def draw(seed: int, scenario: Scenario, users: ArrayLike) -> tuple[Channel, ...]:
    """The users' channels that ``env.reset(seed=seed)`` of ``RisUavMultiUser-v0`` installs:
    gymnasium seeds ``np_random`` with ``seeding.np_random(seed)`` and the env draws
    ``draw_user_channels`` of the per-user scenarios from it."""
    rng = seeding.np_random(seed)[0]
    return draw_user_channels(user_scenarios(scenario, check_users(users)), rng)


@dataclass(frozen=True)
class Flight:
    """One flight's data: the scenario, the users (U, 2) m and their channels, with each
    user's gains A_k, B_k (eq. 13) and Lemma 1 coefficients (``sca.Lemma1``)."""

    scenario: Scenario
    users: NDArray[np.float64]
    channels: tuple[Channel, ...]
    scenarios: tuple[Scenario, ...] = field(init=False)
    lemmas: tuple[Lemma1, ...] = field(init=False)
    A: NDArray[np.float64] = field(init=False)
    B: NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        users = check_users(self.users)
        scenarios = user_scenarios(self.scenario, users)
        if len(self.channels) != len(users):
            raise ValueError(f"{len(self.channels)} channels for U = {len(users)} users")
        for sc, channel in zip(scenarios, self.channels, strict=True):
            channel.check(sc)
        A, B = user_gains(self.scenario, self.channels)
        object.__setattr__(self, "users", users)
        object.__setattr__(self, "scenarios", scenarios)
        lemmas = tuple(Lemma1.beamforming(s, c) for s, c in zip(scenarios, self.channels, strict=True))
        object.__setattr__(self, "lemmas", lemmas)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)

    @property
    def U(self) -> int:
        return len(self.users)

    def rates(self, q: ArrayLike) -> NDArray[np.float64]:
        """R_k(q[n]) (N, U), bps/Hz: each user's rate if served at q[n] (eq. 13)."""
        q = np.asarray(q, dtype=float)
        return user_rates(self.scenario, self.users, self.A, self.B, q[:, 0], q[:, 1])

    def distances(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """d_UG,k[n] (N, U) and d_UR[n] (N,), m (eqs. 2, 3)."""
        q = np.asarray(q, dtype=float)
        sc = self.scenario
        d_UG = np.sqrt(sc.z_U**2 + ((q[:, None, :] - self.users[None]) ** 2).sum(axis=-1))
        d_UR = np.sqrt((sc.z_U - sc.z_R) ** 2 + ((q - np.asarray(sc.w_R)) ** 2).sum(axis=-1))
        return d_UG, d_UR

    def user_rates(self, q: ArrayLike, schedule: ArrayLike) -> NDArray[np.float64]:
        """Rbar_k (U,) of a TDMA flight (``multiuser.schedule_rates``)."""
        return schedule_rates(self.scenario, self.users, self.channels, q, schedule)


@dataclass(frozen=True)
class MultiUserResult:
    """A max-min design for one flight.

    Attributes:
        method: "BCD-SCA" or "heuristic".
        start: the start (BCD-SCA) or the user order (heuristic) that gave the result.
        trajectory: (N, 2) m, feasible for (1).
        schedule: (N,) served user per slot (TDMA).
        user_rates: Rbar_k (U,) of ``trajectory`` and ``schedule``, bps/Hz.
        min_rate: min_k Rbar_k, bps/Hz.
        relaxed_min_rate: the relaxed min rate on ``trajectory``, bps/Hz: the LP value
            (``schedule_lp``) over fractional schedules, >= ``min_rate``; their gap is what
            TDMA rounding costs on this trajectory.
        history: the relaxed min rate per BCD iteration of the kept start (its start's LP
            value first), non-decreasing; empty for the heuristic and for the "heuristic
            schedule" candidate, which skip the relaxed stage.
        rounded_history: the exact min rate of the TDMA schedule per iteration of the binary
            refinement (after rounding), non-decreasing; the heuristic's is its min rate.
        iterations: BCD iterations of the kept start, its binary refinement included.
        wall_time_s: time of the whole call (every start), s.
        starts: the rounded min rate of every start (or order), bps/Hz.
    """

    method: str
    start: str
    trajectory: NDArray[np.float64]
    schedule: NDArray[np.int64]
    user_rates: NDArray[np.float64]
    min_rate: float
    relaxed_min_rate: float
    history: list[float]
    rounded_history: list[float]
    iterations: int
    wall_time_s: float
    starts: dict[str, float] = field(default_factory=dict)


def _no_slack(scenario: Scenario) -> bool:
    """N D = |qF - q0|: the straight flight at v_max is the only feasible trajectory (the
    conic step has no interior then, as in ``baselines.sca``)."""
    return scenario.N * scenario.D - scenario.span <= TOLERANCE_M


def straight(scenario: Scenario) -> NDArray[np.float64]:
    """q[n] = q0 + (n - 1) (qF - q0) / N, m: the constant-speed flight along the segment that
    ends one step of |qF - q0| / N <= D short of qF (feasible for every valid T)."""
    if _no_slack(scenario):
        return heuristic.straight_line(scenario)
    q0 = np.asarray(scenario.q_0)
    step = (np.asarray(scenario.q_F) - q0) / scenario.N
    return q0 + np.arange(scenario.N)[:, None] * step


def _result(
    flight: Flight,
    method: str,
    start: str,
    q: NDArray[np.float64],
    schedule: NDArray[np.int64],
    histories: tuple[list[float], list[float]],
    iterations: int,
    began: float,
    starts: dict[str, float],
) -> MultiUserResult:
    q = check_feasible(flight.scenario, q, f"{method} trajectory ({start})")
    rates = flight.user_rates(q, schedule)
    return MultiUserResult(
        method=method,
        start=start,
        trajectory=q,
        schedule=np.asarray(schedule, dtype=np.int64),
        user_rates=rates,
        min_rate=float(rates.min()),
        relaxed_min_rate=schedule_lp(flight.rates(q))[1],
        history=histories[0],
        rounded_history=histories[1],
        iterations=iterations,
        wall_time_s=time.perf_counter() - began,
        starts=starts,
    )
