"""The parts of a flight that the NumPy shells hold, one object per setting choice.

A setting is a set of parts (``variants.Variant.build``: sampler, action model, phase model,
objective, observation model), plus the users' motion (``mobility.UserMotion``) and the
acceleration bound (``Scenario.a_max``). Each part owns its piece of a flight's state and its
hook in the step, so that the shells (``env.RisUavEnv``, ``vector.RisUavVectorEnv``) call every
hook on every setting and hold no branch on which setting they run:

* the population (``population``): one user (the paper's) or several served by TDMA. It
  validates the reset options, starts a flight (its scenario, channels, phase states, links
  and what each user has received), records the schedule, points the observation at a
  slot's estimate under a ``slotwise`` phase model and writes the summary's entries;
* the acceleration bound (``acceleration``): the velocity entries of the observation
  (``env.with_velocity``), the last move ``motion.bounded_move`` is bounded about and
  ``info["accel_violated"]``; without a bound, none of them;
* the users' motion (``mobility.MovingUsers``): the served link of a slot, the users'
  entries of the observation and ``info["user_position"]``; with users that stay put, the
  population's links.

The single env's parts work on Python floats, the vector env's on (K,) arrays; the
conformance suite (``tests/test_conformance.py``) holds the two shells equal on every
registered setting.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ris_uav_env.channel import Channel, ChannelBatch, draw_channels
from ris_uav_env.flight import ResetPlan, check_options, plan_reset, reset_options, start_flight
from ris_uav_env.multiuser import UserFlight, draw_user_channels, stack_layouts, start_user_flight
from ris_uav_env.objectives import Objective
from ris_uav_env.observation import FlightConstants
from ris_uav_env.phases import PhaseModel
from ris_uav_env.scenario import Scenario, ScenarioBatch


def with_velocity(space: spaces.Box) -> spaces.Box:
    """``space`` with two more entries, the current velocity v[n-1] / v_max in [-1, 1] (x, y):
    the observation of a flight under an acceleration bound (``Scenario.a_max``)."""
    low = np.concatenate([space.low, np.full(2, -1.0, dtype=space.dtype)])
    high = np.concatenate([space.high, np.full(2, 1.0, dtype=space.dtype)])
    return spaces.Box(low=low, high=high, dtype=space.dtype)  # type: ignore[arg-type]


def path_slots(sampler: Any, pinned: dict[str, Any] | None) -> int:
    """The slot count N a ``"user_path"`` reset option must have: the variant's, or the pinned T's."""
    if sampler.U is not None and sampler.users is None:
        raise ValueError('options["user_path"]: users that move are not modelled on random user layouts yet')
    if "N" not in sampler.varying:
        return int(sampler.base.N)
    if pinned is None or "T" not in pinned:
        raise ValueError('options["user_path"]: this variant draws T; pin it with options["scenario"] = {"T": ...}')
    return int(sampler.base.replace(T=pinned["T"]).N)


def _ignore(*_: Any) -> None:
    """The hook of a part that has nothing to do."""


# ------------------------------------------------------------ acceleration
class Unbounded:
    """No acceleration bound: the move is constraint (1)'s alone (``motion.move``), and the
    observation and info carry no velocity."""

    width = 0

    def space(self, space: spaces.Box) -> spaces.Box:
        return space

    def features(self, previous: tuple[float, float] | None, D: float) -> tuple[float, ...]:
        return ()

    def columns(self, dx: NDArray, dy: NDArray, D: float) -> tuple[NDArray, ...]:
        return ()

    def annotate(self, info: dict[str, Any], violated: Any) -> None:
        return None

    def previous(self, dx: Any, dy: Any, first: bool) -> None:
        return None

    def track(self, dx: Any, dy: Any, moved: Any, x: Any, y: Any, x_n: Any, y_n: Any) -> tuple[Any, Any]:
        """The last move (dx, dy) after flights moved from (x_n, y_n) to (x, y), m: kept where
        nothing reads it."""
        return dx, dy


class Bounded(Unbounded):
    """``|v[n] - v[n-1]| <= a_max`` (``motion.bounded_move``): the move is bounded about the last
    one, which the observation carries as v[n-1] / v_max (x, y; 0 in slot 1) and the vector
    env keeps per flight; ``info["accel_violated"]`` says where the bound yielded to keep qF
    reachable."""

    width = 2

    def space(self, space: spaces.Box) -> spaces.Box:
        return with_velocity(space)

    def features(self, previous: tuple[float, float] | None, D: float) -> tuple[float, ...]:
        dx, dy = (0.0, 0.0) if previous is None else previous
        return (dx / D, dy / D)

    def columns(self, dx: NDArray, dy: NDArray, D: float) -> tuple[NDArray, ...]:
        return (dx / D, dy / D)

    def annotate(self, info: dict[str, Any], violated: Any) -> None:
        info["accel_violated"] = violated

    def previous(self, dx: Any, dy: Any, first: bool) -> Any:
        # Flights in lockstep make their first move together, free of the bound.
        return None if first else (dx, dy)

    def track(self, dx: Any, dy: Any, moved: Any, x: Any, y: Any, x_n: Any, y_n: Any) -> tuple[Any, Any]:
        return np.where(moved, x - x_n, 0.0), np.where(moved, y - y_n, 0.0)


def acceleration(a_max: float | None) -> Unbounded:
    """The acceleration part of a scenario's ``a_max`` (m/s^2; None: no bound)."""
    return Unbounded() if a_max is None else Bounded()


# -------------------------------------------------------------- population
class Start(NamedTuple):
    """A new flight of the single env, as its population starts it.

    Attributes:
        scenario: the flight's instance.
        channel: the one user's channel (None with several users).
        channels: each user's channel (None with one user).
        theta: the phase model's state (one per user with several).
        users: the (U, 2) user positions in m (None: the one user w_G).
        user_scenarios: each user's single-user scenario (None with one user).
        links: (scenario, SNR function) of each user: what ``flight.transition`` serves.
        S: what each user has received so far (bps/Hz), where the objective reads it; None
            where the reward is the slot's rate alone.
        starts: the users' positions (U, 2) m, where ``mobility`` starts their motion.
        user_channels: each user's channel, as ``mobility`` lets it fade.
    """

    scenario: Any
    channel: Any
    channels: Any
    theta: Any
    users: Any
    user_scenarios: Any
    links: tuple[Any, ...]
    S: Any
    starts: NDArray[np.float64]
    user_channels: tuple[Any, ...]


class OneUser:
    """The paper's population: one user at the instance's w_G. A flight is its instance,
    channel and phase state (``flight.start_flight``); the reward is the slot's rate unless
    the objective reads what the user has received (energy efficiency)."""

    def __init__(self, sampler: Any, model: PhaseModel, observer: Any, objective: Objective) -> None:
        self.sampler, self.model, self.observer, self.objective = sampler, model, observer, objective
        self.reset_options = reset_options(sampler)
        self._flight: tuple[Any, Any] = (None, None)
        # Under a fresh estimate every slot the observation reads slot n's estimate.
        self.observe_slot: Callable[[int], None] = self._observe_slot if model.slotwise else _ignore

    def plan(self, options: dict[str, Any]) -> ResetPlan:
        return plan_reset(options, self.sampler, self.model)

    def path_slots(self, plan: ResetPlan) -> int:
        return path_slots(self.sampler, plan.pinned)

    def start(self, plan: ResetPlan, rng: np.random.Generator) -> Start:
        model = self.model
        scenario, channel, theta = start_flight(plan, self.sampler, model, rng)
        snr = model.bind(scenario, channel, theta)
        self.observer.bind(scenario, model.observed_constants(scenario, channel, theta))
        self._flight = (scenario, theta)
        S = None if self.objective.per_slot else [0.0]
        starts = np.array([scenario.w_G])
        return Start(scenario, channel, None, theta, None, None, ((scenario, snr),), S, starts, (channel,))

    def _observe_slot(self, n: int) -> None:
        scenario, theta = self._flight
        self.observer.bind(scenario, self.model.slot_constants(theta, n))

    def record(self, served: int, info: dict[str, Any]) -> None:
        return None

    def summary(self, info: dict[str, Any], S: Any, E: float, T: float, average: float) -> None:
        # R-bar (eq. 8) of every one-user flight, whatever its objective.
        info["average_rate"] = average
        if S is not None:
            info["user_rates"] = np.array(S)
            info["objective"] = float(self.objective.score(S, E, T))

    def shaped(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Users' positions (..., U, 2) as the env reports them: (..., 2) for the one user."""
        return w[..., 0, :]

    def served_marker(self, path: list[tuple[float, float]]) -> None:
        return None


class SeveralUsers(OneUser):
    """U users served by TDMA (``multiuser``): a flight is a layout of users (the sampler's),
    each user's channel and phase state (``multiuser.start_user_flight``) and their links
    (``multiuser.UserFlight``); the action chooses the served user, whose rate the objective
    credits to it (``objectives.receive``), and the schedule is recorded."""

    def __init__(self, sampler: Any, model: PhaseModel, observer: Any, objective: Objective) -> None:
        super().__init__(sampler, model, observer, objective)
        self._user_flight: UserFlight | None = None
        self.schedule: list[int] = []

    def plan(self, options: dict[str, Any]) -> ResetPlan:
        sampler = self.sampler
        value = options.get("channels")
        installed = None if value is None else sampler.check_installed(value)
        pinned = sampler.check_pinned(options["scenario"]) if options.get("scenario") is not None else None
        return ResetPlan(pinned, installed, None)

    def path_slots(self, plan: ResetPlan) -> int:
        return path_slots(self.sampler, None)

    def start(self, plan: ResetPlan, rng: np.random.Generator) -> Start:
        layout = self.sampler.layout(rng, plan.pinned)
        channels, theta = start_user_flight(plan.channel, layout, self.model, rng)
        flight = UserFlight(
            self.model,
            layout,
            self.observer,
            np.array([c.h_tilde for c in channels]),
            np.stack([c.h_rg for c in channels]),
            theta,
        )
        self.observer.bind(layout.scenario, flight)
        self._user_flight = flight
        self.schedule = []
        users = layout.users
        return Start(
            layout.scenario, None, channels, theta, users, layout.scenarios, flight.links, flight.S, users, channels
        )

    def _observe_slot(self, n: int) -> None:
        assert self._user_flight is not None
        self._user_flight.observe_slot(n)  # each user's estimate

    def record(self, served: int, info: dict[str, Any]) -> None:
        self.schedule.append(served)
        info["served"] = served

    def summary(self, info: dict[str, Any], S: Any, E: float, T: float, average: float) -> None:
        if self.objective.per_slot:
            info["average_rate"] = average
        info["schedule"] = np.array(self.schedule)
        info["user_rates"] = np.array(S)
        info["objective"] = float(self.objective.score(S, E, T))

    def shaped(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        return w

    def served_marker(self, path: list[tuple[float, float]]) -> tuple[int, NDArray[np.float64]] | None:
        # Slot n served its user from q[n]: the path's last point after the last slot, the one
        # before it after a move.
        if not self.schedule:
            return None
        return self.schedule[-1], np.array(path[len(self.schedule) - 1])


def population(sampler: Any, model: PhaseModel, observer: Any, objective: Objective) -> OneUser:
    """The population part of a sampler: several users where it lays out U of them."""
    return (OneUser if sampler.U is None else SeveralUsers)(sampler, model, observer, objective)


def fixed_links(links: tuple[Any, ...]) -> Callable[[Any, Any, Any], tuple[Any, Any]]:
    """The single env's server of users that stay put: user ``served``'s (scenario, SNR) in every slot."""
    return functools.partial(_fixed_link, links)


def _fixed_link(links: tuple[Any, ...], scenario: Any, served: int, n: int) -> tuple[Any, Any]:
    return links[served]


# ------------------------------------------------------- batched population
class OneUserBatch:
    """``OneUser`` for K flights (the vector env): their channels (K,) and (K, M), phase states,
    instances (a ``ScenarioBatch`` where the sampler draws them, else the shared scenario) and
    the observation's constant entries, drawn from each flight's own generator in the single
    env's order; the SNR of every flight is one call of the bound phase model."""

    def __init__(self, sampler: Any, model: PhaseModel, observer: Any, objective: Objective, K: int) -> None:
        self.sampler, self.model, self.observer, self.objective, self.K = sampler, model, observer, objective, K
        base = sampler.base
        self.reset_options = reset_options(sampler)
        self.scenarios: Any = ScenarioBatch(base, K, sampler.varying) if sampler.varying else base
        self.instances: list[Scenario] = [base] * K
        self.users: Any = None
        self.h_tilde = np.zeros(K, dtype=np.complex128)
        self.h_rg = np.zeros((K, base.M), dtype=np.complex128)
        self.states: list[Any] = [None] * K
        self._batch_state: Any = None
        self._constants = FlightConstants(*(np.zeros(K) for _ in FlightConstants._fields))
        self._snr: Any = None
        self.S: NDArray[np.float64] | None = None if objective.per_slot else np.zeros((K, 1))
        """What each flight's user has received (bps/Hz), where the objective reads it."""
        self._first_user = np.zeros(K, dtype=np.int64)
        self.observe_slots: Callable[[Any, Callable[[], None]], None] = (
            self._observe_slots if model.slotwise else _ignore
        )
        """``observe_slots(n, then)``: under a ``slotwise`` phase model the observation reads each
        flight's estimate of slot n (its last slot once it has ended), then ``then()`` (the
        vector env rewrites its constant entries); nothing otherwise."""

    def plans(self, options: Any, known: tuple[str, ...]) -> list[ResetPlan]:
        """One validated ``ResetPlan`` per flight: a dict for all (whose ``"channel"`` and
        ``"theta"`` may hold one entry per flight), or a list of K dicts; every key ``known``."""
        K = self.K
        if isinstance(options, (list, tuple)):
            per_env = _each(options, K, known)
        else:
            common = check_options(options, known)
            per_env = [{} for _ in range(K)]
            for key, value in common.items():
                entries = _per_env(value, K) if key in ("channel", "theta") else None
                for i in range(K):
                    per_env[i][key] = value if entries is None else entries[i]
        return [plan_reset(o, self.sampler, self.model) for o in per_env]

    def path_slots(self, plan: ResetPlan) -> int:
        return path_slots(self.sampler, plan.pinned)

    def start(self, rows: NDArray[np.intp], plans: list[ResetPlan], rngs: list[np.random.Generator]) -> None:
        """New flights in ``rows`` (``plans[j]`` for row ``rows[j]``)."""
        if self.sampler.varying:
            self._start_drawn(rows, plans, rngs)
        else:
            self._start_shared(rows, plans, rngs)
        self._batch_state = states = self.model.stack(self.states)
        self._snr = self.model.bind(self.scenarios, ChannelBatch(self.h_tilde, self.h_rg), states)
        self.observer.bind(self.scenarios, self._constants)
        if self.S is not None:
            self.S[rows] = 0.0

    def _start_drawn(self, rows: NDArray[np.intp], plans: list[ResetPlan], rngs: list[np.random.Generator]) -> None:
        for i, plan in zip(rows.tolist(), plans, strict=True):
            scenario, channel, state = start_flight(plan, self.sampler, self.model, rngs[i])
            self.scenarios.set(i, scenario)
            self.instances[i] = scenario
            self.h_tilde[i] = channel.h_tilde
            self.h_rg[i] = channel.h_rg
            self.states[i] = state
            # Per flight, as the single env computes them (bit for bit).
            constants = self.model.observed_constants(scenario, channel, state)
            for array, value in zip(self._constants, constants, strict=True):
                array[i] = value

    def _start_shared(self, rows: NDArray[np.intp], plans: list[ResetPlan], rngs: list[np.random.Generator]) -> None:
        """Every flight has the same scenario: the channels of all the rows drawn in one batch
        (eq. 4 evaluated once), the phase states after them per stream."""
        sc = self.sampler.base
        drawn = [i for i, plan in zip(rows.tolist(), plans, strict=True) if plan.channel is None]
        for i, plan in zip(rows.tolist(), plans, strict=True):
            if plan.channel is not None:
                self.h_tilde[i] = plan.channel.h_tilde
                self.h_rg[i] = plan.channel.h_rg
        if drawn:
            self.h_tilde[drawn], self.h_rg[drawn] = draw_channels(sc, [rngs[i] for i in drawn])
        model = self.model
        fresh = [i for i, plan in zip(rows.tolist(), plans, strict=True) if plan.state is None]
        for i, plan in zip(rows.tolist(), plans, strict=True):
            if plan.state is not None:
                self.states[i] = plan.state
        states = model.draws([sc] * len(fresh), [rngs[i] for i in fresh], self.h_tilde[fresh], self.h_rg[fresh])
        for i, state in zip(fresh, states, strict=True):
            self.states[i] = state
        states = model.stack([self.states[i] for i in rows.tolist()])
        constants = model.observed_constants(sc, ChannelBatch(self.h_tilde[rows], self.h_rg[rows]), states)
        for array, value in zip(self._constants, constants, strict=True):
            array[rows] = value

    def serve(self, scenario: Any, served: Any, n: Any) -> tuple[Any, Any]:
        """The link of every flight's user: its instance and the bound SNR."""
        return self.scenarios, self._snr

    def _observe_slots(self, n: Any, then: Callable[[], None]) -> None:
        n = np.minimum(n, self.scenarios.N)
        self.observer.bind(self.scenarios, self.model.slot_constants(self._batch_state, n))
        then()

    def credited(self, served: Any) -> NDArray[np.int64]:
        """The users whom the objective credits: the one user of every flight."""
        return self._first_user

    def keep(self, S: Any) -> None:
        """What the users have received after a step (``flight.fly_slot``'s), kept in place: the
        observation reads the same array (several users)."""
        if self.S is not None:
            self.S[...] = S

    def record(self, n: int, served: Any) -> None:
        return None

    def annotate(self, values: dict[str, Any], served: Any) -> None:
        return None

    def summary(self, summary: dict[str, Any], E: NDArray, average: NDArray) -> None:
        summary["average_rate"] = average  # of every one-user flight, whatever its objective
        if self.S is not None:
            summary["user_rates"] = self.S.copy()
            summary["objective"] = self.objective.score(self.S, E, self.scenarios.T)

    def shaped(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        return w[..., 0, :]

    def user_start(self, i: int) -> tuple[Scenario, NDArray[np.float64], tuple[Channel, ...]]:
        """Flight i's instance, users' positions (U, 2) m and channels, where ``mobility`` starts."""
        instance = self.instances[i]
        return instance, np.array([instance.w_G]), (Channel(h_tilde=self.h_tilde[i], h_rg=self.h_rg[i]),)

    def channel(self, i: int) -> Any:
        return Channel(h_tilde=self.h_tilde[i], h_rg=self.h_rg[i])

    def users_of(self, i: int) -> NDArray[np.float64] | None:
        """Flight i's users (U, 2) m, None for the one user w_G (drawn by the render)."""
        return None

    def thetas(self) -> Any:
        return self.model.stack(self.states)

    def check_fly(self, variant: str) -> None:
        return None


class SeveralUsersBatch(OneUserBatch):
    """``SeveralUsers`` for K flights in lockstep: a ``multiuser.UserFlight`` over (K, U) arrays."""

    def __init__(self, sampler: Any, model: PhaseModel, observer: Any, objective: Objective, K: int) -> None:
        super().__init__(sampler, model, observer, objective, K)
        U, M = sampler.U, sampler.base.M
        self.scenarios = sampler.base
        self.users = sampler.users
        self.h_tilde = np.zeros((K, U), dtype=np.complex128)
        self.h_rg = np.zeros((K, U, M), dtype=np.complex128)
        self._flight: UserFlight | None = None
        self.S = None
        self.schedule = np.zeros((sampler.N_max, K), dtype=np.int64)

    def plans(self, options: Any, known: tuple[str, ...]) -> list[ResetPlan]:
        if isinstance(options, (list, tuple)):
            per_env = _each(options, self.K, known)
        else:
            per_env = [check_options(options, known)] * self.K
        sampler = self.sampler
        return [
            ResetPlan(
                None if o.get("scenario") is None else sampler.check_pinned(o["scenario"]),
                None if o.get("channels") is None else sampler.check_installed(o["channels"]),
                None,
            )
            for o in per_env
        ]

    def path_slots(self, plan: ResetPlan) -> int:
        return path_slots(self.sampler, None)

    def start(self, rows: NDArray[np.intp], plans: list[ResetPlan], rngs: list[np.random.Generator]) -> None:
        """New flights in every sub-env (they run in lockstep). Each generator draws its layout,
        then its users' channels in the single env's order (user after user), then each user's
        phase state. Where every flight has the same layout, drawing user k for all the
        generators before user k + 1 (eq. 4's LoS part evaluated once per user) gives the same
        numbers."""
        sampler = self.sampler
        layouts = [sampler.layout(rng, plan.pinned) for rng, plan in zip(rngs, plans, strict=True)]
        for i, plan in enumerate(plans):
            if plan.channel is not None:
                self.h_tilde[i] = [c.h_tilde for c in plan.channel]
                self.h_rg[i] = [c.h_rg for c in plan.channel]
        drawn = [i for i, plan in enumerate(plans) if plan.channel is None]
        if sampler.users is not None:
            layout = layouts[0]
            for k, sc_k in enumerate(layout.scenarios):
                if drawn:
                    self.h_tilde[drawn, k], self.h_rg[drawn, k] = draw_channels(sc_k, [rngs[i] for i in drawn])
            user_scenarios: list[tuple[Scenario, ...]] = [layout.scenarios] * len(rngs)
        else:
            for i in drawn:
                for k, channel in enumerate(draw_user_channels(layouts[i].scenarios, rngs[i])):
                    self.h_tilde[i, k], self.h_rg[i, k] = channel.h_tilde, channel.h_rg
            self.instances = [layout.scenario for layout in layouts]
            self.users = np.stack([layout.users for layout in layouts])
            layout = stack_layouts(sampler.base, layouts)
            user_scenarios = [f.scenarios for f in layouts]
        model = self.model
        U = sampler.U if model.state_per_user else 1  # one RIS state for all users
        states = [
            model.stack(model.draws([f[k] for f in user_scenarios], rngs, self.h_tilde[:, k], self.h_rg[:, k]))
            for k in range(U)
        ]
        if not model.state_per_user:
            states = states * sampler.U
        self.states = states
        self.scenarios = layout.scenario
        self._flight = UserFlight(model, layout, self.observer, self.h_tilde, self.h_rg, states)
        self.observer.bind(self.scenarios, self._flight)
        self.S = self._flight.S

    def serve(self, scenario: Any, served: Any, n: Any) -> tuple[Any, Any]:
        assert self._flight is not None
        return self._flight.served(served)

    def _observe_slots(self, n: Any, then: Callable[[], None]) -> None:
        assert self._flight is not None
        self._flight.observe_slot(int(np.minimum(n, self.scenarios.N)))  # each user's estimate, in lockstep
        then()

    def credited(self, served: Any) -> Any:
        return served

    def record(self, n: int, served: Any) -> None:
        self.schedule[n - 1] = served

    def annotate(self, values: dict[str, Any], served: Any) -> None:
        values["served"] = served

    def summary(self, summary: dict[str, Any], E: NDArray, average: NDArray) -> None:
        assert self.S is not None
        if self.objective.per_slot:
            summary["average_rate"] = average
        summary["schedule"] = self.schedule.T.copy()
        summary["user_rates"] = self.S.copy()
        summary["objective"] = self.objective.score(self.S, E, self.scenarios.T)

    def shaped(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        return w

    def user_start(self, i: int) -> tuple[Scenario, NDArray[np.float64], tuple[Channel, ...]]:
        channels = tuple(Channel(h_tilde=a, h_rg=b) for a, b in zip(self.h_tilde[i], self.h_rg[i], strict=True))
        return self.instances[i], self.users, channels

    def channel(self, i: int) -> Any:
        return tuple(Channel(h_tilde=self.h_tilde[i, k], h_rg=self.h_rg[i, k]) for k in range(self.sampler.U))

    def thetas(self) -> Any:
        return self.states

    def users_of(self, i: int) -> NDArray[np.float64] | None:
        return self.users if self.users.ndim == 2 else self.users[i]

    def check_fly(self, variant: str) -> None:
        raise ValueError(f"fly() computes no rates, and {variant!r} observes them: use step()")


def batch_population(sampler: Any, model: PhaseModel, observer: Any, objective: Objective, K: int) -> OneUserBatch:
    """The population part of K flights of a sampler: several users where it lays out U of them."""
    return (OneUserBatch if sampler.U is None else SeveralUsersBatch)(sampler, model, observer, objective, K)


def _each(options: Sequence[Any], K: int, known: tuple[str, ...]) -> list[dict[str, Any]]:
    """A list of K per-flight reset options, each checked."""
    if len(options) != K:
        raise ValueError(f"a list of reset options needs num_envs = {K} entries, got {len(options)}")
    return [check_options(o, known) for o in options]


def _per_env(value: Any, num_envs: int) -> list[Any] | None:
    """The entries of a per-sub-env option value (a list or tuple of ``num_envs`` items, each
    non-scalar or None, or a 2-D array), or None when ``value`` is one value for all."""
    if isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[0] == num_envs:
        return list(value)
    if isinstance(value, (list, tuple)) and len(value) == num_envs:
        if all(v is None or isinstance(v, (Channel, dict)) or np.ndim(v) >= 1 for v in value):
            return list(value)
    return None
