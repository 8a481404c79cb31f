"""The parts of a flight under the functional JAX backend (``ris_uav_env.functional``).

The functional env's counterpart of ``ris_uav_env.parts``: one object per setting choice, each
owning its piece of the explicit state and its hook in ``reset`` and ``step``, so that
``FunctionalRisUav`` calls every hook on every setting and holds no branch on which setting it
runs. Each hook is a pure function of arrays (jit- and vmap-able); the choices are Python
values fixed at ``make``:

* the instances (``instances``): one fixed instance, or one drawn per flight from
  ``EnvParams.ranges`` (``instances.UniformInstances``);
* the population (``population``): one user, several users at fixed positions, or several
  users whose layout each flight draws (``multiuser.RandomUsers``): the channel draw, the
  served link, what the observation reads and the summary's entries;
* the acceleration bound (``acceleration``): the velocity entries of the observation, the last
  move ``motion.bounded_move`` is bounded about and ``info["accel_violated"]``;
* the users' motion (``motion``): users that stay put, or that move or fade slot by slot
  (``mobility``): their per-slot links, the served link and the users' observed entries;
* the phase model's per-flight state: ``PhaseModel.functional_state`` (in ``phases``, beside
  the NumPy draw), through this module's ``Draw``.
"""

from __future__ import annotations

import copy
import functools
import math
from types import SimpleNamespace
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from gymnasium import spaces

from ris_uav_env.channel import ChannelBatch, gains_of, rate, rg_channel
from ris_uav_env.mobility import (
    gauss_markov_step,
    links_along,
    user_entries,
    velocities,
    waypoint_step,
    with_users,
)
from ris_uav_env.multiuser import user_snr
from ris_uav_env.objectives import Objective
from ris_uav_env.observation import FlightConstants
from ris_uav_env.parts import with_velocity
from ris_uav_env.phases import _snr_aligned_at


class Ranges(NamedTuple):
    """``instances.InstanceRanges`` as arrays: the flight time in whole slots (low, high) and the
    (low, high) of x_G, y_G, x_R and z_R in m; ``RisUavRandom-v0`` draws uniformly in them."""

    slots: tuple[Any, Any]
    x_G: tuple[Any, Any]
    y_G: tuple[Any, Any]
    x_R: tuple[Any, Any]
    z_R: tuple[Any, Any]


class Seen(NamedTuple):
    """What the observation of a slot reads: the scenario it binds, the users' positions (U, 2) m
    (None for one user), what it reads of the channel and, where a part computed them already,
    the observation's constant entries (None: the population computes them)."""

    scenario: Any
    users: Any
    values: Any
    constant: Any = None


class UserLinks(NamedTuple):
    """What every slot of a flight with moving (or fading) users serves and observes
    (``mobility.links_along``), per slot (N_max, ...) and user k.

    Attributes:
        path: the users' positions w_k[n], (N_max, U, 2) in m.
        velocity: their observed velocities (``mobility.velocities``), (N_max, U, 2) in m/s.
        A, B: eq. (13)'s gains in slot n, (N_max, U).
        h_abs, g_mean: ``observation.channel_features`` of slot n's channel, (N_max, U).
        gains: with several users, the observation's constant entries of slot n
            (``MultiUserObservation.user_constants``), (N_max, 3 U); None for one user.
    """

    path: Any
    velocity: Any
    A: Any
    B: Any
    h_abs: Any
    g_mean: Any
    gains: Any = None


def at_users(scenario: SimpleNamespace, x_G: Any, y_G: Any) -> SimpleNamespace:
    """``scenario`` with the user(s) at (x_G, y_G): ``mobility.at_users`` for the functional views."""
    return SimpleNamespace(**{**vars(scenario), "w_G": (x_G, y_G)})


def cn(key: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    """CN(0, 1) samples (``channel._cn``'s distribution), complex."""
    re, im = jax.random.normal(key, (2, *shape), dtype=dtype)
    return (re + 1j * im) / math.sqrt(2.0)


def complex_of(dtype: Any) -> Any:
    """The complex dtype of a real ``dtype``."""
    return (jnp.zeros((), dtype) + 0j).dtype


def row(channel: ChannelBatch, k: Any) -> ChannelBatch:
    """User k's channel of a flight's (U, ...) channels."""
    return ChannelBatch(channel.h_tilde[k], channel.h_rg[k])


class Draw:
    """One flight's sampler for ``PhaseModel.functional_state``: the draws of ``key`` in
    ``dtype``, and the link axes of the population."""

    xp = jnp

    def __init__(self, key: Any, dtype: Any, M: int, N_max: int, population: Any, sc: Any, params: Any) -> None:
        self.key, self.dtype, self.M, self.N_max = key, dtype, M, N_max
        self.links = population.links
        self.link_scenario = population.link_scenario(sc, params)
        self._per_link = functools.partial(population.per_link, sc, params)

    def uniform(self, shape: tuple[int, ...], low: float, high: float) -> Any:
        return jax.random.uniform(self.key, shape, dtype=self.dtype, minval=low, maxval=high)

    def cn(self, shape: tuple[int, ...]) -> Any:
        return cn(self.key, shape, self.dtype)

    def real(self, value: Any) -> Any:
        return jnp.asarray(value, dtype=self.dtype)

    def complex(self, value: Any) -> Any:
        return jnp.asarray(value, dtype=complex_of(self.dtype))

    def per_link(self, f: Any, channel: ChannelBatch, values: Any) -> Any:
        """``f(scenario, channel, values)`` of each link, stacked along the link axes."""
        return self._per_link(f, channel, values)


def _pair(bounds: tuple[float, float], dtype: Any) -> tuple[Any, Any]:
    return jnp.asarray(bounds[0], dtype=dtype), jnp.asarray(bounds[1], dtype=dtype)


# --------------------------------------------------------------- instances
class FixedInstance:
    """One instance for every flight: ``EnvParams.instance``."""

    def ranges(self, dtype: Any) -> None:
        return None

    def draw(self, key: Any, params: Any, pinned: dict[str, Any] | None) -> None:
        return None

    def pick(self, params: Any, instance: Any) -> Any:
        """The flight's instance, from its params and its drawn ``instance`` (None here)."""
        return params.instance

    def of(self, params: Any, state: Any) -> Any:
        """The instance of a flight's state."""
        return self.pick(params, state.instance)


class DrawnInstances(FixedInstance):
    """``instances.UniformInstances.sample`` from ``params.ranges``: T in whole slots, then x_G,
    y_G, x_R, z_R uniform; kept in ``EnvState.instance``."""

    def __init__(self, sampler: Any) -> None:
        self.sampler = sampler
        self.delta_t = sampler.base.delta_t

    def ranges(self, dtype: Any) -> Ranges:
        r = self.sampler.ranges
        slots = tuple(jnp.asarray(round(T / self.delta_t), dtype=jnp.int32) for T in r.T)
        pair = functools.partial(_pair, dtype=dtype)
        return Ranges(slots, pair(r.x_G), pair(r.y_G), pair(r.x_R), pair(r.z_R))  # type: ignore[arg-type]

    def draw(self, key: Any, params: Any, pinned: dict[str, Any] | None) -> Any:
        """The drawn instance; ``pinned`` fields replace the drawn ones."""
        r = params.ranges
        dtype = params.instance.gamma0.dtype
        keys = jax.random.split(key, 5)
        slots = jax.random.randint(keys[0], (), r.slots[0], r.slots[1] + 1, dtype=jnp.int32)

        def uniform(k: Any, bounds: tuple[Any, Any]) -> Any:
            return jax.random.uniform(k, (), dtype=dtype, minval=bounds[0], maxval=bounds[1])

        x_G, y_G, x_R, z_R = (uniform(k, b) for k, b in zip(keys[1:], (r.x_G, r.y_G, r.x_R, r.z_R), strict=True))
        drawn = params.instance._replace(
            T=slots * self.delta_t, N=slots, w_G=(x_G, y_G), w_R=(x_R, jnp.zeros((), dtype)), z_R=z_R
        )
        pinned = pinned or {}
        changes: dict[str, Any] = {}
        if "T" in pinned:
            T = jnp.asarray(pinned["T"], dtype=dtype)
            changes.update(T=T, N=jnp.round(T / self.delta_t).astype(jnp.int32))
        for name in ("w_G", "w_R"):
            if name in pinned:
                changes[name] = tuple(jnp.asarray(pinned[name], dtype=dtype)[i] for i in range(2))
        if "z_R" in pinned:
            changes["z_R"] = jnp.asarray(pinned["z_R"], dtype=dtype)
        return drawn._replace(**changes)

    def pick(self, params: Any, instance: Any) -> Any:
        return instance


def instances(sampler: Any) -> FixedInstance:
    """The instances part of a sampler: drawn where it varies them."""
    return DrawnInstances(sampler) if sampler.varying else FixedInstance()


# -------------------------------------------------------------- population
class OneUser:
    """The paper's population: one user at the instance's w_G."""

    links: tuple[int, ...] = ()
    """The link axes of the channel and the phase state: none for one user."""

    def __init__(self, sampler: Any, model: Any, observer: Any, objective: Objective) -> None:
        self.sampler, self.model, self.observer, self.objective = sampler, model, observer, objective
        self.M = sampler.base.M
        self.slotwise = model.slotwise

    def params_users(self, dtype: Any) -> Any:
        """``EnvParams.users``: the fixed users' positions, None where there are none."""
        return None

    def draw_layout(self, key: Any, params: Any, pinned: dict[str, Any] | None, dtype: Any) -> Any:
        """The users of a flight that draws its layout; None where they are fixed."""
        return None

    def with_layout(self, params: Any, layout: Any) -> Any:
        """``params`` with the flight's own users where it draws its ``layout``."""
        return params

    def flight_params(self, params: Any, state: Any) -> Any:
        """``with_layout`` of a flight's state."""
        return self.with_layout(params, state.layout)

    def starts(self, sc: Any, params: Any) -> Any:
        """The users' positions (U, 2) m, where their motion starts."""
        return jnp.stack([jnp.stack(sc.w_G)])

    def draw_channel(self, key: Any, sc: Any, params: Any, given: Any, dtype: Any) -> ChannelBatch:
        """h_tilde ~ CN(0, 1) (eq. 2) and h_RG of eq. (4) (``channel.rg_channel``), or ``given``."""
        if given is not None:
            return _given_channel(given, dtype)
        k_tilde, k_nlos = jax.random.split(key)
        h_rg = rg_channel(sc, cn(k_nlos, (self.M,), dtype))
        return ChannelBatch(cn(k_tilde, (), dtype), h_rg)

    def link_scenario(self, sc: Any, params: Any) -> Any:
        """The scenario the phase model binds the flight's links on."""
        return sc

    def per_link(self, sc: Any, params: Any, f: Any, channel: ChannelBatch, values: Any) -> Any:
        return f(sc, channel, values)

    def seen(self, sc: Any, params: Any, channel: ChannelBatch, phase: Any, n: Any) -> Seen:
        """What the observation reads in slot n of users that stay put: ``FlightConstants``
        (of slot n's estimate under a fresh estimate every slot)."""
        model = self.model
        if self.slotwise:
            return Seen(sc, None, model.slot_constants(phase, n))
        return Seen(sc, None, model.observed_constants(sc, channel, phase))

    def moving_seen(self, sc: Any, links: UserLinks, j: Any) -> Seen:
        """What the observation reads in slot j + 1 of users that move: the slot's links, at the
        users' positions then (``mobility.MovingUsers.bind``)."""
        w = links.path[j, 0]
        constants = FlightConstants(links.A[j, 0], links.B[j, 0], links.h_abs[j, 0], links.g_mean[j, 0])
        return Seen(at_users(sc, w[0], w[1]), None, constants)

    def bound_observer(self, seen: Seen, S: Any, constant: Any) -> Any:
        """A copy of the setting's ``ObservationModel`` bound to this flight."""
        observer = copy.copy(self.observer)
        observer.bind(seen.scenario, seen.values)
        return observer

    def constant(self, seen: Seen) -> tuple[Any, ...]:
        """The observation's constant entries."""
        return tuple(self.bound_observer(seen, None, None).constant_features())

    def channel_rows(self, channel: ChannelBatch) -> tuple[Any, Any]:
        """The channel with a user axis (U, ...), as ``mobility.links_along`` takes it."""
        return channel.h_tilde[None], channel.h_rg[None]

    def moving_gains(self, sc: Any, path: Any, links: Any) -> Any:
        """The observation's per-slot constant entries of moving users; None for one user
        (the observation computes them from the slot's links)."""
        return None

    def served_index(self, served: Any) -> Any:
        """The served user: the one user."""
        return jnp.asarray(0)

    def served(self, shell: Any, sc: Any, params: Any, state: Any, served: Any) -> tuple[Any, Any]:
        """The scenario and SNR function of the served link (users that stay put)."""
        return sc, shell.snr_of(sc, state.link)

    def annotate(self, info: dict[str, Any], served: Any) -> None:
        return None

    def shaped(self, w: Any) -> Any:
        """Users' positions (U, 2) as the env reports them: (2,) for the one user."""
        return w[0]

    def summary(self, out: dict[str, Any], state: Any, instance: Any) -> None:
        # R-bar (eq. 8) of every one-user flight, whatever its objective; what the user
        # received where the objective reads it.
        out["average_rate"] = state.total_rate / instance.N
        if not self.objective.per_slot:
            out["user_rates"] = state.S
            out["objective"] = self.objective.score(state.S, state.E, instance.T)


class SeveralUsers(OneUser):
    """U users at fixed positions (``EnvParams.users``), served by TDMA."""

    def __init__(self, sampler: Any, model: Any, observer: Any, objective: Objective) -> None:
        super().__init__(sampler, model, observer, objective)
        self.U = sampler.U
        self.links = (self.U,)
        self.users = sampler.users

    def params_users(self, dtype: Any) -> Any:
        return jnp.asarray(self.users, dtype=dtype)

    def starts(self, sc: Any, params: Any) -> Any:
        return params.users

    def _user(self, sc: Any, params: Any, k: Any) -> SimpleNamespace:
        """The scenario of user k's link (``multiuser.user_scenarios``): w_G = users[k]."""
        return SimpleNamespace(**{**vars(sc), "w_G": (params.users[k, 0], params.users[k, 1])})

    def draw_channel(self, key: Any, sc: Any, params: Any, given: Any, dtype: Any) -> ChannelBatch:
        if given is not None:
            return _given_channel(given, dtype)
        k_tilde, k_nlos = jax.random.split(key)
        h_nlos = cn(k_nlos, (self.U, self.M), dtype)
        h_rg = jnp.stack([rg_channel(self._user(sc, params, k), h_nlos[k]) for k in range(self.U)])
        return ChannelBatch(cn(k_tilde, (self.U,), dtype), h_rg)

    def link_scenario(self, sc: Any, params: Any) -> Any:
        """The scenario with one w_G per user, (U,) arrays: every link at once."""
        return SimpleNamespace(**{**vars(sc), "w_G": (params.users[:, 0], params.users[:, 1])})

    def per_link(self, sc: Any, params: Any, f: Any, channel: ChannelBatch, values: Any) -> Any:
        per_user = [f(self._user(sc, params, k), row(channel, k), values[k]) for k in range(self.U)]
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *per_user)

    def seen(self, sc: Any, params: Any, channel: ChannelBatch, phase: Any, n: Any) -> Seen:
        """The observed channels (the first estimate under imperfect CSI, as
        ``multiuser.UserFlight``) and their gains A, B of eq. (13), or under a fresh estimate
        every slot that slot's mapped gains and A, B, (U,) each (``UserFlight.observe_slot``)."""
        model = self.model
        if self.slotwise:
            c = model.slot_constants(phase, n)
            return Seen(sc, params.users, (c.h_abs, c.g_mean, c.A, c.B))
        seen = model.observed(channel, phase)
        return Seen(sc, params.users, (seen.h_tilde, seen.h_rg, *gains_of(sc, seen.h_tilde, seen.h_rg)))

    def moving_seen(self, sc: Any, links: UserLinks, j: Any) -> Seen:
        return Seen(sc, links.path[j], (links.gains[j], links.A[j], links.B[j]), tuple(links.gains[j]))

    def bound_observer(self, seen: Seen, S: Any, constant: Any) -> Any:
        observer = copy.copy(self.observer)
        sc = seen.scenario
        A_seen, B_seen = seen.values[-2:]
        users = seen.users

        def observed_rates(x: Any, y: Any) -> Any:
            # ``UserFlight.observed_rates``: each user's rate if served at (x, y), eq. (13).
            return rate(user_snr(sc, users, A_seen, B_seen, x, y))

        # ``batch``: the array path of ``MultiUserObservation`` (a traced position is never a float).
        observer.bind(sc, SimpleNamespace(gains=constant, observed_rates=observed_rates, S=S, batch=True))
        return observer

    def constant(self, seen: Seen) -> tuple[Any, ...]:
        if seen.constant is not None:
            return seen.constant  # the slot's ``UserLinks.gains``
        sc = seen.scenario
        scenarios = [at_users(sc, seen.users[k, 0], seen.users[k, 1]) for k in range(self.U)]
        # The channels' entries (``user_constants``), or a slot's estimate's (``link_entries``).
        entries = self.observer.link_entries if self.slotwise else self.observer.user_constants
        return tuple(entries(scenarios, seen.users, *seen.values))

    def channel_rows(self, channel: ChannelBatch) -> tuple[Any, Any]:
        return channel.h_tilde, channel.h_rg

    def moving_gains(self, sc: Any, path: Any, links: Any) -> Any:
        per_user = [at_users(sc, path[:, k, 0], path[:, k, 1]) for k in range(self.U)]
        return self.observer.user_constants(per_user, path, links.h_tilde, links.h_rg, links.A, links.B)

    def served_index(self, served: Any) -> Any:
        return served

    def served(self, shell: Any, sc: Any, params: Any, state: Any, served: Any) -> tuple[Any, Any]:
        """``multiuser.UserFlight.served``: the phase model bound to the served user's link."""
        sc_k = self._user(sc, params, served)
        if not self.model.state_per_user:
            # One state for every user (random phases): the model bound to the served user's link.
            return sc_k, self.model.bind(sc_k, row(state.channel, served), state.phase)
        link = jax.tree_util.tree_map(lambda a: a[served], state.link)
        return sc_k, shell.snr_of(sc_k, link)

    def annotate(self, info: dict[str, Any], served: Any) -> None:
        info["served"] = served

    def shaped(self, w: Any) -> Any:
        return w

    def summary(self, out: dict[str, Any], state: Any, instance: Any) -> None:
        if self.objective.per_slot:
            out["average_rate"] = state.total_rate / instance.N
        out["user_rates"] = state.S
        out["objective"] = self.objective.score(state.S, state.E, instance.T)


class DrawnLayouts(SeveralUsers):
    """U users whose layout each flight draws (``multiuser.RandomUsers.layout``): (U, 2) m uniform
    in ``params.ranges``' x_G x y_G, or ``pinned["users"]``; kept in ``EnvState.layout``."""

    def params_users(self, dtype: Any) -> Any:
        return None

    def draw_layout(self, key: Any, params: Any, pinned: dict[str, Any] | None, dtype: Any) -> Any:
        if pinned is not None and "users" in pinned:
            return jnp.asarray(pinned["users"], dtype=dtype)
        r = params.ranges
        low, high = jnp.stack([r.x_G[0], r.y_G[0]]), jnp.stack([r.x_G[1], r.y_G[1]])
        return jax.random.uniform(key, (self.U, 2), dtype=dtype, minval=low, maxval=high)

    def with_layout(self, params: Any, layout: Any) -> Any:
        return params._replace(users=layout)


def population(sampler: Any, model: Any, observer: Any, objective: Objective) -> OneUser:
    """The population part of a sampler: one user, several at fixed positions, or several in a
    layout drawn per flight."""
    if sampler.U is None:
        return OneUser(sampler, model, observer, objective)
    kind = SeveralUsers if sampler.users is not None else DrawnLayouts
    return kind(sampler, model, observer, objective)


def _given_channel(given: Any, dtype: Any) -> ChannelBatch:
    complex_dtype = complex_of(dtype)
    h_tilde, h_rg = (jnp.asarray(given[key], dtype=complex_dtype) for key in ("h_tilde", "h_rg"))
    return ChannelBatch(h_tilde, h_rg)


# ------------------------------------------------------------ acceleration
class Unbounded:
    """No acceleration bound: the move is constraint (1)'s alone."""

    def space(self, space: spaces.Box) -> spaces.Box:
        return space

    def check(self, dtype: Any) -> None:
        return None

    def previous(self, state: Any) -> None:
        return None

    def features(self, state: Any, D: float) -> list[Any]:
        return []

    def annotate(self, info: dict[str, Any], violated: Any) -> None:
        return None


class Bounded(Unbounded):
    """``|v[n] - v[n-1]| <= a_max`` (``motion.bounded_move``) about the last move ``(state.dx,
    state.dy)`` (0 in slot 1, where the move is free), observed as v[n-1] / v_max."""

    def __init__(self, a_max: float) -> None:
        self.a_max = a_max

    def space(self, space: spaces.Box) -> spaces.Box:
        return with_velocity(space)

    def check(self, dtype: Any) -> None:
        if dtype != jnp.float64:
            # Its projection tests the disks to 1e-10 m (``motion._DISK_SLACK``): float32 positions
            # (1e-5 m at 500 m) fail it, and the bound would yield where it need not.
            raise ValueError(f"a_max = {self.a_max:g} m/s^2 needs float64 in the functional env: enable jax_enable_x64")

    def previous(self, state: Any) -> tuple[Any, Any]:
        return state.dx, state.dy

    def features(self, state: Any, D: float) -> list[Any]:
        # The current velocity v[n-1] / v_max (``parts.with_velocity``; 0 in slot 1 and at the end).
        return [jnp.stack([state.dx / D, state.dy / D])]

    def annotate(self, info: dict[str, Any], violated: Any) -> None:
        info["accel_violated"] = violated


def acceleration(a_max: float | None) -> Unbounded:
    """The acceleration part of a scenario's ``a_max`` (m/s^2; None: no bound)."""
    return Unbounded() if a_max is None else Bounded(a_max)


# ------------------------------------------------------------------ motion
class StaticUsers:
    """Users that stay put: the population's links in every slot."""

    refreshes = False
    """Whether the observation's constant entries change from slot to slot."""

    def space(self, space: spaces.Box) -> spaces.Box:
        return space

    def links(self, key: Any, sc: Any, params: Any, channel: ChannelBatch, options: dict[str, Any], dtype: Any) -> None:
        if "user_path" in options or "fading" in options:
            raise ValueError('options "user_path" and "fading" need user_speed > 0 or fading_corr < 1')
        return None

    def seen(self, sc: Any, params: Any, channel: ChannelBatch, phase: Any, n: Any, links: Any) -> Seen:
        return self.population.seen(sc, params, channel, phase, n)

    def served(self, shell: Any, sc: Any, params: Any, state: Any, served: Any) -> tuple[Any, Any]:
        return self.population.served(shell, sc, params, state, served)

    def features(self, state: Any, sc: Any) -> list[Any]:
        return []

    def annotate(self, info: dict[str, Any], state: Any, n: Any, N: Any) -> None:
        return None

    def __init__(self, motion: Any, population: OneUser, base: Any, N_max: int) -> None:
        self.motion, self.population, self.base, self.N_max = motion, population, base, N_max
        self.U = getattr(population, "U", 1)


class MovingUsers(StaticUsers):
    """Users that move or whose fading evolves (``mobility``): their ``UserLinks`` of every slot
    in ``EnvState.users``; the served link is eq. (13) at the served user's slot-n position with
    its slot-n gains (``mobility.MovingUsers.link``), and with ``user_speed > 0`` the observation
    carries their positions and velocities (``mobility.user_entries``)."""

    refreshes = True

    def space(self, space: spaces.Box) -> spaces.Box:
        return with_users(space, self.base, self.motion, self.U) if self.motion.moving else space

    def links(self, key: Any, sc: Any, params: Any, channel: ChannelBatch, options: dict[str, Any], dtype: Any) -> Any:
        """The users' path over N_max slots (``options["user_path"]``, (N_max, U, 2) or (N_max, 2)
        m, or drawn from ``key``: ``_draw_path``), the fading's CN(0, 1) innovations
        (``options["fading"]``: {"h_tilde": (N_max - 1, U), "h_nlos": (N_max - 1, U, M)}, or
        drawn) and the per-slot links they give (``mobility.links_along``). Slots after a
        flight's own N are never read."""
        U, N = self.U, self.N_max
        starts = self.population.starts(sc, params)
        k_path, k_tilde, k_nlos = jax.random.split(key, 3)
        path = options.get("user_path")
        if path is not None:
            path = jnp.asarray(path, dtype=dtype).reshape(N, U, 2)
        elif self.motion.moving:
            path = self._draw_path(k_path, starts)
        else:
            path = jnp.broadcast_to(starts, (N, U, 2))
        innovations = None
        if self.motion.fading_corr < 1.0:
            given = options.get("fading")
            complex_dtype = complex_of(dtype)
            if given is not None:
                innovations = (
                    jnp.asarray(given["h_tilde"], dtype=complex_dtype),
                    jnp.asarray(given["h_nlos"], dtype=complex_dtype),
                )
            else:
                innovations = (cn(k_tilde, (N - 1, U), dtype), cn(k_nlos, (N - 1, U, self.base.M), dtype))
        h_tilde, h_rg = self.population.channel_rows(channel)
        links = links_along(sc, at_users, starts, h_tilde, h_rg, path, self.motion.fading_corr, innovations)
        gains = self.population.moving_gains(sc, path, links)
        velocity = velocities(path, self.base.delta_t)
        return UserLinks(path, velocity, links.A, links.B, links.h_abs, links.g_mean, gains)

    def _draw_path(self, key: Any, starts: Any) -> Any:
        """The users' positions w[1..N_max], (N_max, U, 2) m, from ``starts`` (U, 2): the slots of
        ``mobility``'s motion model (``gauss_markov_step``, ``waypoint_step``) under ``lax.scan``,
        its draws from ``key`` (the same laws as ``mobility.draw_paths``, not the same numbers)."""
        motion, delta_t = self.motion, self.base.delta_t
        N, U = self.N_max, self.U
        dtype = starts.dtype
        if motion.user_motion == "gauss_markov":
            noise = jax.random.normal(key, (N, U, 2), dtype=dtype)
            # v[1] from the stationary law (sigma = v sqrt(2 / pi)), then one innovation per slot.
            v = motion.user_speed * math.sqrt(2.0 / math.pi) * noise[0]

            def slot(carry: Any, noise_n: Any) -> tuple[Any, Any]:
                p, v = gauss_markov_step(motion, delta_t, *carry, noise_n)
                return (p, v), p

            _, positions = jax.lax.scan(slot, (starts, v), noise[1:])
        else:
            # One waypoint per slot at most is reached: N + 1 drawn cover every flight.
            (x_lo, x_hi), (y_lo, y_hi) = motion.user_region
            low, high = jnp.asarray([x_lo, y_lo], dtype=dtype), jnp.asarray([x_hi, y_hi], dtype=dtype)
            waypoints = jax.random.uniform(key, (N + 1, U, 2), dtype=dtype, minval=low, maxval=high)
            rows = jnp.arange(U)

            def slot(carry: Any, _: Any) -> tuple[Any, Any]:
                p, target, drawn = carry
                p, arrived = waypoint_step(motion, delta_t, p, target)
                drawn = drawn + arrived
                target = jnp.where(arrived[:, None], waypoints[drawn, rows], target)
                return (p, target, drawn), p

            carry = (starts, waypoints[0], jnp.ones(U, dtype=jnp.int32))
            _, positions = jax.lax.scan(slot, carry, None, length=N - 1)
        return jnp.concatenate([starts[None], positions])

    def seen(self, sc: Any, params: Any, channel: ChannelBatch, phase: Any, n: Any, links: Any) -> Seen:
        return self.population.moving_seen(sc, links, n - 1)

    def served(self, shell: Any, sc: Any, params: Any, state: Any, served: Any) -> tuple[Any, Any]:
        links = state.users
        j = jnp.minimum(state.n, sc.N) - 1
        w = links.path[j, served]
        sc_k = at_users(sc, w[0], w[1])
        return sc_k, functools.partial(_snr_aligned_at, sc_k, links.A[j, served], links.B[j, served])

    def features(self, state: Any, sc: Any) -> list[Any]:
        if not self.motion.moving:
            return []
        j = jnp.minimum(state.n, sc.N) - 1
        return [user_entries(self.base, state.users.path[j], state.users.velocity[j])]

    def annotate(self, info: dict[str, Any], state: Any, n: Any, N: Any) -> None:
        info["user_position"] = self.population.shaped(state.users.path[jnp.minimum(n, N) - 1])


def motion(motion: Any, population: OneUser, base: Any, N_max: int) -> StaticUsers:
    """The motion part: users that move or fade (``UserMotion.active``), or that stay put."""
    return (MovingUsers if motion.active else StaticUsers)(motion, population, base, N_max)


def constants_update(population: OneUser, users: StaticUsers) -> Any:
    """``f(constant, seen)``: the observation's constant entries after a step, recomputed where
    they change from slot to slot (a fresh estimate every slot, or users that move), else kept."""
    return functools.partial(_recomputed, population) if population.slotwise or users.refreshes else _kept


def _recomputed(population: OneUser, constant: Any, seen: Seen) -> Any:
    return population.constant(seen)


def _kept(constant: Any, seen: Seen) -> Any:
    return constant
