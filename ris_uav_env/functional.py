"""A functional JAX backend: the flight core of every setting under ``jax.jit`` and ``jax.vmap``.

``make(env_id, **kwargs) -> (env, params)`` builds the setting of a registered id exactly as
``gym.make`` does (``variants.Variant.build``: the same sampler, action model, phase model,
objective and observation model), and ``env`` runs it as pure functions over explicit state,
in the spirit of gymnax::

    env, params = make("RisUav-v0")
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, info = env.step(key, state, action, params)

Both are pure and jit- and vmap-able, ``params`` included (``EnvParams``: the link budget and
the user and RIS positions as arrays). There is no second copy of the physics: ``step`` calls
``flight.transition`` (``channel.distances``, the phase model's SNR, ``channel.rate``,
``motion.move`` or, under ``a_max``, ``motion.bounded_move``), ``objectives.received`` and
``energy.slot_energy``; moving users fly ``mobility``'s motion models slot by slot
(under ``lax.scan``) and are served on ``mobility.links_along``'s per-slot links; the
observation is the NumPy env's own ``ObservationModel``. Those functions take the array
namespace of their inputs (``_xp``), so here they trace to JAX. ``tests/test_functional.py``
checks rewards and observations against the NumPy envs on the same channels, draws and actions.

Settings: every registered id (``RisUav-v0``, ``RisUavRandom-v0``, ``RisUavMultiUser-v0``,
``RisUavMultiUserRandom-v0``) with every keyword argument their NumPy envs take: the phase
modes "optimal", "random" and "zero", ``phase_bits`` (the exact b-bit optimum, or "nearest"),
``csi_error`` with ``csi_refresh`` "flight" or "slot" (and with ``phase_bits``), the practical RIS
(``phase_mode="practical"`` and ``beta_*``, continuous or with ``phase_bits``, with ``csi_error``:
``ris_uav_env.practical``'s optimiser traced as it is), the objectives
("rate", "maxmin", "sum", "energy_efficiency"), the acceleration bound ``a_max`` (float64
only: ``FunctionalRisUav.step``) and users that move or fade (``user_speed``, ``user_motion``,
``motion_memory``, ``user_region``, ``fading_corr``). Not offered: a ``PhaseModel`` or variant
of one's own, and ``render_mode``.

Inputs are checked where they enter, by the NumPy env's rules (``validation``): ``make`` its id
and arguments, ``reset`` the options' shapes and dtypes (and, where they are concrete arrays,
their values), ``step`` the action's shape and dtype (static under ``jit``). Where the NumPy env
raises on a value (a non-finite action, a step after the last slot), a jitted function cannot:
a non-finite action moves as the zero action with ``info["non_finite_action"]`` set (the NaN
guard; ``checked_step`` refuses it instead, outside ``jit``), and a step after ``terminated``
keeps flying; ``step_autoreset`` starts a new flight instead, as gymnax does.

Needs the ``jax`` extra (``pip install ris-uav-env[jax]``); the core package never imports it.
"""

from __future__ import annotations

import copy
import functools
import math
from types import SimpleNamespace
from typing import Any, NamedTuple

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.experimental.functional import FuncEnv

from ris_uav_env._xp import is_jax
from ris_uav_env.channel import ChannelBatch, draw_channel, gains_of, rate, rg_channel
from ris_uav_env.energy import slot_energy
from ris_uav_env.env import check_motion, with_velocity
from ris_uav_env.flight import transition
from ris_uav_env.mobility import (
    gauss_markov_step,
    links_along,
    split_motion,
    user_entries,
    velocities,
    waypoint_step,
    with_users,
)
from ris_uav_env.multiuser import _aligned_at, user_snr
from ris_uav_env.objectives import received
from ris_uav_env.observation import FlightConstants
from ris_uav_env.phases import (
    EstimatedCsiPhases,
    EstimatedDiscretePhases,
    OptimalPhases,
    PracticalPhases,
    RandomPhases,
    _snr_aligned_at,
    nlos_amplitude,
)
from ris_uav_env.plugins import check_env_id
from ris_uav_env.registry import require_backend
from ris_uav_env.scenario import Scenario
from ris_uav_env.validation import check_action, check_reset_options
from ris_uav_env.validation import check_env_id as check_id_type
from ris_uav_env.variants import Variant, get_variant

PART_KINDS = ("instance sampler", "action model", "phase model", "objective", "observation model")
"""The parts of ``variants.Variant.build``, in its order."""

STATIC_FIELDS = ("q_0", "q_F", "D", "delta_t", "v_max", "M", "d_over_lambda", "a_max", "rotary_wing", "span")
"""``Scenario`` fields that stay Python values: they fix the array shapes (M), the moves and the
observation's normalisation (q0, qF, D)."""


class Instance(NamedTuple):
    """The ``Scenario`` fields the physics reads as arrays (vmappable), in the Scenario's units:
    flight time T (s) and its slot count N, the user w_G and RIS w_R (m, (x, y) pairs), the
    heights z_R and z_U (m), gamma0 = P / sigma^2, the exponents kappa and alpha, the Rician
    factor beta and the path loss rho at 1 m (linear)."""

    T: Any
    N: Any
    w_G: tuple[Any, Any]
    w_R: tuple[Any, Any]
    z_R: Any
    z_U: Any
    gamma0: Any
    kappa: Any
    alpha: Any
    beta: Any
    rho: Any

    @classmethod
    def of(cls, scenario: Scenario, dtype: Any) -> Instance:
        """The fields of ``scenario`` as arrays of ``dtype`` (N as int32)."""

        def f(value: float) -> Any:
            return jnp.asarray(value, dtype=dtype)

        return cls(
            T=f(scenario.T),
            N=jnp.asarray(scenario.N, dtype=jnp.int32),
            w_G=(f(scenario.w_G[0]), f(scenario.w_G[1])),
            w_R=(f(scenario.w_R[0]), f(scenario.w_R[1])),
            z_R=f(scenario.z_R),
            z_U=f(scenario.z_U),
            gamma0=f(scenario.gamma0),
            kappa=f(scenario.kappa),
            alpha=f(scenario.alpha),
            beta=f(scenario.beta),
            rho=f(scenario.rho),
        )


class Ranges(NamedTuple):
    """``instances.InstanceRanges`` as arrays: the flight time in whole slots (low, high) and the
    (low, high) of x_G, y_G, x_R and z_R in m; ``RisUavRandom-v0`` draws uniformly in them."""

    slots: tuple[Any, Any]
    x_G: tuple[Any, Any]
    y_G: tuple[Any, Any]
    x_R: tuple[Any, Any]
    z_R: tuple[Any, Any]


class EnvParams(NamedTuple):
    """What a flight is flown in, as arrays (vmap over it to fly other link budgets or layouts).

    Attributes:
        instance: the scenario of ``RisUav-v0`` (or the base of the drawn instances).
        ranges: where ``RisUavRandom-v0`` draws its instances; None for a fixed one.
        users: the (U, 2) user positions in m of a multi-user setting; None for one user.
    """

    instance: Instance
    ranges: Ranges | None = None
    users: Any = None


class EnvState(NamedTuple):
    """One flight (or, under vmap, a batch of flights).

    Attributes:
        x, y: the UAV position q[n], m.
        n: the slot index of q[n] (1..N; N + 1 after the last slot).
        dx, dy: the last move q[n] - q[n-1], m (0 in slot 1).
        E: propulsion energy so far, J (eq. 12 of Zeng et al. 2019).
        total_rate: the sum of the rates served so far, bps/Hz (R-bar = total_rate / N, eq. 8).
        S: what each user has received, (U,) bps/Hz (``objectives``).
        instance: the drawn ``Instance`` (``RisUavRandom-v0``); None where it is ``params``'.
        channel: ``ChannelBatch`` h_tilde and h_RG (eq. 2, 4), with a user axis (U,) where
            there are several.
        link: what the phase model's SNR reads of the channel for the whole flight.
        constant: the observation's constant entries (``ObservationModel.CONSTANT``).
        phase: the phase model's per-flight state (the channel estimates under imperfect CSI).
        reward: the last step's reward (0 at reset), for ``RisUavFuncEnv.reward``.
        users: with users that move or fade (``mobility``), their ``UserLinks`` of every slot;
            None otherwise.
        layout: the (U, 2) user positions in m of a flight that draws its layout
            (``RisUavMultiUserRandom-v0``); None where they are ``EnvParams.users``.
    """

    x: Any
    y: Any
    n: Any
    dx: Any
    dy: Any
    E: Any
    total_rate: Any
    S: Any
    instance: Any
    channel: Any
    link: Any
    constant: Any
    phase: Any
    reward: Any
    users: Any = None
    layout: Any = None

    @property
    def at(self) -> _At:
        """``state.at[rows].set(other)`` on every field, as on a JAX array: what Gymnasium's
        ``FunctionalJaxVectorEnv`` calls to reset the flights that ended."""
        return _At(self)


class _At:
    def __init__(self, state: EnvState) -> None:
        self._state = state

    def __getitem__(self, rows: Any) -> Any:
        state = self._state

        class _Setter:
            @staticmethod
            def set(other: EnvState) -> EnvState:
                return jax.tree_util.tree_map(lambda a, b: a.at[rows].set(b), state, other)

        return _Setter()


class _Seen(NamedTuple):
    """What the observation of a slot reads (``FunctionalRisUav._seen``): the scenario it binds,
    the users' positions (U, 2) m (None for one user) and what it reads of the channel."""

    scenario: Any
    users: Any
    values: Any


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


def view(base: Scenario, instance: Instance, **changes: Any) -> SimpleNamespace:
    """A ``Scenario`` for the leaf functions: ``base``'s static fields (``STATIC_FIELDS``) and
    ``instance``'s arrays, with ``changes`` (e.g. the served user's w_G)."""
    fields = {name: getattr(base, name) for name in STATIC_FIELDS}
    return SimpleNamespace(**fields, **{**instance._asdict(), **changes})


def _cn(key: Any, shape: tuple[int, ...], dtype: Any) -> Any:
    """CN(0, 1) samples (``channel._cn``'s distribution), complex."""
    re, im = jax.random.normal(key, (2, *shape), dtype=dtype)
    return (re + 1j * im) / math.sqrt(2.0)


class FunctionalRisUav:
    """The functional env of one setting (``make``). Static: the five parts of the setting
    (``variants.Variant.build``), the spaces and the array shapes; everything else is in
    ``EnvParams`` and ``EnvState``."""

    def __init__(
        self,
        variant: str | Variant = "paper",
        phase_mode: Any = None,
        scenario: Scenario | None = None,
        objective: Any = None,
        **kwargs: Any,
    ) -> None:
        if "render_mode" in kwargs:
            raise ValueError("render_mode: the functional env does not render; render the NumPy env's flight instead")
        self.variant = get_variant(variant)
        self.motion, kwargs = split_motion(kwargs)
        parts = self.variant.build(scenario, kwargs, phase_mode, objective)
        self.sampler, self.action_model, self.phase_model, self.objective, self.observer = parts
        model = self.phase_model
        # Each part says whether it traces under JAX; one that does not is refused here, in one
        # line naming it, rather than run wrongly (``registry.backends_of``).
        for kind, part in zip(PART_KINDS, parts, strict=True):
            require_backend(part, kind, "jax", f"variant {self.variant.name!r}")
        self.base = self.sampler.base
        self.bounded = self.base.a_max is not None
        """Whether the moves obey the acceleration bound a_max (``motion.bounded_move``)."""
        self.users = self.sampler.users
        """The fixed (U, 2) user positions in m; None for one user, or for layouts drawn per flight."""
        self.multi = self.sampler.U is not None
        """Whether a flight serves several users by TDMA."""
        self.layouts = self.multi and self.users is None
        """Whether each flight draws its users' layout (``multiuser.RandomUsers``): they are then
        in ``EnvState.layout``, and ``EnvParams.users`` is None."""
        check_motion(self.motion, self.sampler, model)
        self.moving = self.motion.active
        """Whether the users move or their fading evolves (``mobility``): the links change every slot."""
        self.U = self.sampler.U or 1
        self.drawn = bool(self.sampler.varying)
        self.N_max = self.sampler.N_max
        self.action_space = self.action_model.space(self.U)
        self.observation_space = self.observer.space
        if self.bounded:
            self.observation_space = with_velocity(self.observation_space)
        if self.motion.moving:
            self.observation_space = with_users(self.observation_space, self.base, self.motion, self.U)
        self.slotwise = model.slotwise
        self._order = np.argsort(self.observer.DYNAMIC + self.observer.CONSTANT)
        # The phase model's SNR function as ``PhaseModel.bind`` makes it for a batch (a partial of
        # a module function): its arguments that depend on the flight are computed once per
        # flight (``_link``) and kept in the state; the others (the scenario, constants of the
        # model) are those of this probe, bound on the base scenario.
        rng = np.random.default_rng(0)
        probe = draw_channel(self.base, rng)
        batch = ChannelBatch(np.array([probe.h_tilde]), probe.h_rg[None])
        bound = model.bind(self.base, batch, model.stack([model.draw(self.base, rng, probe)]))
        self._snr_function = bound.func
        self._snr_arguments, self._snr_tree = jax.tree_util.tree_flatten(bound.args)

    # ----------------------------------------------------------------- params
    def default_params(self, dtype: Any = None) -> EnvParams:
        """The setting's ``EnvParams`` in ``dtype`` (default JAX's float: float32, or float64
        with ``jax_enable_x64``)."""
        dtype = jnp.zeros(()).dtype if dtype is None else dtype
        ranges = None
        if self.drawn:
            r = self.sampler.ranges  # type: ignore[attr-defined]
            delta_t = self.base.delta_t
            slots = tuple(jnp.asarray(round(T / delta_t), dtype=jnp.int32) for T in r.T)
            pair = functools.partial(_pair, dtype=dtype)
            ranges = Ranges(slots, pair(r.x_G), pair(r.y_G), pair(r.x_R), pair(r.z_R))  # type: ignore[arg-type]
        users = None if self.users is None else jnp.asarray(self.users, dtype=dtype)
        return EnvParams(Instance.of(self.base, dtype), ranges, users)

    # ------------------------------------------------------------------ reset
    def reset(self, key: Any, params: EnvParams, options: dict[str, Any] | None = None) -> tuple[Any, EnvState]:
        """A new flight at q0: the instance (``RisUavRandom-v0``), the channel and the phase
        model's state drawn from ``key``, or taken from ``options``: ``"scenario"`` (any of
        ``T`` s, ``w_G``, ``w_R`` (x, y) m, ``z_R`` m), ``"channel"`` ({"h_tilde": (), "h_rg": (M,)}
        complex; (U,) and (U, M) with several users) and ``"csi_errors"`` (the estimation error
        of ``phases.draw_estimation_error``, (M + 1,), or (N, M + 1) with ``csi_refresh="slot"``;
        per user (U, ...)). Also ``"theta"`` (random phases, (M,) rad), ``"scenario": {"users":
        (U, 2)}`` (a drawn layout), and with moving users ``"user_path"`` and ``"fading"``
        (``_user_links``). Options are arrays (batched under vmap), checked as ``Raises`` says;
        the SNR bound of ``flight.channel_from_option`` is not: install only channels it accepts.

        Raises:
            ValueError: naming the option of another shape or dtype (``validation.check_reset_options``),
                or, where the options are concrete arrays (not traced under ``jit`` / ``vmap``), a
                non-finite one.
        """
        flags = {"M": self.base.M, "U": self.U, "N": self.N_max, "multi": self.multi}
        options = check_reset_options(
            options, **flags, drawn=self.drawn, layouts=self.layouts, values=_concrete(options)
        )
        dtype = params.instance.gamma0.dtype
        k_instance, k_channel, k_phase = jax.random.split(key, 3)
        instance = self._draw_instance(k_instance, params, options.get("scenario")) if self.drawn else None
        layout = None
        if self.layouts:
            layout = self._draw_layout(jax.random.fold_in(key, 5), params, options.get("scenario"), dtype)
            params = params._replace(users=layout)
        sc = view(self.base, params.instance if instance is None else instance)
        channel = self._draw_channel(k_channel, sc, params, options.get("channel"), dtype)
        given = options.get("theta") if isinstance(self.phase_model, RandomPhases) else options.get("csi_errors")
        phase = self._draw_phase(k_phase, sc, params, channel, given, dtype)
        link = self._link(sc, params, channel, phase)
        users = None
        if self.moving:
            users = self._user_links(jax.random.fold_in(key, 3), sc, params, channel, options, dtype)
        elif "user_path" in options or "fading" in options:
            raise ValueError('options "user_path" and "fading" need user_speed > 0 or fading_corr < 1')
        x, y = (jnp.asarray(v, dtype=dtype) for v in self.base.q_0)
        zero = jnp.zeros((), dtype=dtype)
        seen = self._seen(sc, params, channel, phase, 1, users)
        constant = self._constant(seen)
        state = EnvState(
            x=x,
            y=y,
            n=jnp.asarray(1, dtype=jnp.int32),
            dx=zero,
            dy=zero,
            E=zero,
            total_rate=zero,
            S=jnp.zeros(self.U, dtype=dtype),
            instance=instance,
            channel=channel,
            link=link,
            constant=constant,
            phase=phase,
            reward=zero,
            users=users,
            layout=layout,
        )
        return self._observe(sc, state, seen), state

    def _user_links(
        self,
        key: Any,
        sc: SimpleNamespace,
        params: EnvParams,
        channel: ChannelBatch,
        options: dict[str, Any],
        dtype: Any,
    ) -> UserLinks:
        """The users' path over N_max slots (``options["user_path"]``, (N_max, U, 2) or (N_max, 2) m,
        or drawn from ``key``: ``_draw_path``), the fading's CN(0, 1) innovations
        (``options["fading"]``: {"h_tilde": (N_max - 1, U), "h_nlos": (N_max - 1, U, M)}, or drawn)
        and the per-slot links they give (``mobility.links_along``). Slots after a flight's own N
        are never read."""
        U, N = self.U, self.N_max
        starts = jnp.stack([jnp.stack(sc.w_G)]) if not self.multi else params.users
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
            complex_dtype = (jnp.zeros((), dtype) + 0j).dtype
            if given is not None:
                innovations = (
                    jnp.asarray(given["h_tilde"], dtype=complex_dtype),
                    jnp.asarray(given["h_nlos"], dtype=complex_dtype),
                )
            else:
                innovations = (_cn(k_tilde, (N - 1, U), dtype), _cn(k_nlos, (N - 1, U, self.base.M), dtype))
        h_tilde = channel.h_tilde if self.multi else channel.h_tilde[None]
        h_rg = channel.h_rg if self.multi else channel.h_rg[None]
        links = links_along(sc, at_users, starts, h_tilde, h_rg, path, self.motion.fading_corr, innovations)
        gains = None
        if self.multi:
            per_user = [at_users(sc, path[:, k, 0], path[:, k, 1]) for k in range(U)]
            gains = self.observer.user_constants(  # type: ignore[attr-defined]
                per_user, path, links.h_tilde, links.h_rg, links.A, links.B
            )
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

    def _draw_layout(self, key: Any, params: EnvParams, pinned: dict[str, Any] | None, dtype: Any) -> Any:
        """The users of a flight whose layout is drawn (``multiuser.RandomUsers.layout``): (U, 2) m,
        uniform in ``params.ranges``' x_G x y_G, or ``pinned["users"]``; its RIS is the instance's."""
        if pinned is not None and "users" in pinned:
            return jnp.asarray(pinned["users"], dtype=dtype)
        r = params.ranges
        assert r is not None
        low, high = jnp.stack([r.x_G[0], r.y_G[0]]), jnp.stack([r.x_G[1], r.y_G[1]])
        return jax.random.uniform(key, (self.U, 2), dtype=dtype, minval=low, maxval=high)

    def _flight(self, params: EnvParams, state: EnvState) -> EnvParams:
        """``params`` with the flight's own users where each flight draws its layout."""
        return params._replace(users=state.layout) if self.layouts else params

    def _draw_instance(self, key: Any, params: EnvParams, pinned: dict[str, Any] | None) -> Instance:
        """``instances.UniformInstances.sample`` from ``params.ranges``: T in whole slots, then
        x_G, y_G, x_R, z_R uniform; ``pinned`` fields replace the drawn ones."""
        r = params.ranges
        assert r is not None
        dtype = params.instance.gamma0.dtype
        keys = jax.random.split(key, 5)
        slots = jax.random.randint(keys[0], (), r.slots[0], r.slots[1] + 1, dtype=jnp.int32)

        def uniform(k: Any, bounds: tuple[Any, Any]) -> Any:
            return jax.random.uniform(k, (), dtype=dtype, minval=bounds[0], maxval=bounds[1])

        x_G, y_G, x_R, z_R = (uniform(k, b) for k, b in zip(keys[1:], (r.x_G, r.y_G, r.x_R, r.z_R), strict=True))
        drawn = params.instance._replace(
            T=slots * self.base.delta_t, N=slots, w_G=(x_G, y_G), w_R=(x_R, jnp.zeros((), dtype)), z_R=z_R
        )
        pinned = pinned or {}
        changes: dict[str, Any] = {}
        if "T" in pinned:
            T = jnp.asarray(pinned["T"], dtype=dtype)
            changes.update(T=T, N=jnp.round(T / self.base.delta_t).astype(jnp.int32))
        for name in ("w_G", "w_R"):
            if name in pinned:
                changes[name] = tuple(jnp.asarray(pinned[name], dtype=dtype)[i] for i in range(2))
        if "z_R" in pinned:
            changes["z_R"] = jnp.asarray(pinned["z_R"], dtype=dtype)
        return drawn._replace(**changes)

    def _user_view(self, sc: SimpleNamespace, params: EnvParams) -> SimpleNamespace:
        """The scenario with one w_G per user, (U,) arrays: every link at once."""
        return SimpleNamespace(**{**vars(sc), "w_G": (params.users[:, 0], params.users[:, 1])})

    def _user(self, sc: SimpleNamespace, params: EnvParams, k: Any) -> SimpleNamespace:
        """The scenario of user k's link (``multiuser.user_scenarios``): w_G = users[k]."""
        return SimpleNamespace(**{**vars(sc), "w_G": (params.users[k, 0], params.users[k, 1])})

    def _draw_channel(self, key: Any, sc: SimpleNamespace, params: EnvParams, given: Any, dtype: Any) -> ChannelBatch:
        """h_tilde ~ CN(0, 1) (eq. 2) and h_RG of eq. (4) (``channel.rg_channel``), per user."""
        links = () if not self.multi else (self.U,)
        if given is not None:
            complex_dtype = (jnp.zeros((), dtype) + 0j).dtype
            return ChannelBatch(
                jnp.asarray(given["h_tilde"], dtype=complex_dtype), jnp.asarray(given["h_rg"], dtype=complex_dtype)
            )
        k_tilde, k_nlos = jax.random.split(key)
        h_nlos = _cn(k_nlos, (*links, self.base.M), dtype)
        if not self.multi:
            h_rg = rg_channel(sc, h_nlos)
        else:
            h_rg = jnp.stack([rg_channel(self._user(sc, params, k), h_nlos[k]) for k in range(self.U)])
        return ChannelBatch(_cn(k_tilde, links, dtype), h_rg)

    def _draw_phase(
        self, key: Any, sc: SimpleNamespace, params: EnvParams, channel: ChannelBatch, given: Any, dtype: Any
    ) -> Any:
        """The phase model's per-flight state: None, or under imperfect CSI the estimation error
        e of ``phases.draw_estimation_error`` ((M + 1,): e_tilde ~ CN(0, eps), e_RG ~ CN(0, eps
        sigma^2 I), sigma = ``phases.nlos_amplitude``), or with ``csi_refresh="slot"`` one per
        slot, kept as ``phases.SlotEstimates`` (``EstimatedCsiPhases.slot_estimates``)."""
        model = self.phase_model
        if isinstance(model, RandomPhases):
            # ``phases.draw_random_phases``: theta_i ~ U[0, 2 pi), one vector for the flight (the
            # RIS's own, whoever is served: ``PhaseModel.state_per_user``).
            if given is not None:
                return jnp.asarray(given, dtype=dtype)
            return jax.random.uniform(key, (self.base.M,), dtype=dtype, minval=0.0, maxval=2 * math.pi)
        if isinstance(model, (EstimatedDiscretePhases, PracticalPhases)):
            model = model.estimate  # its state is the estimate's (one per flight), or None
        if not isinstance(model, EstimatedCsiPhases):
            return None
        links = () if not self.multi else (self.U,)
        slots = (self.N_max,) if model.slotwise else ()
        M = self.base.M
        if given is not None:
            complex_dtype = (jnp.zeros((), dtype) + 0j).dtype
            errors = jnp.asarray(given, dtype=complex_dtype)
        else:
            link_sc = sc if not self.multi else self._user_view(sc, params)
            sigma = nlos_amplitude(link_sc)
            scale = math.sqrt(model.csi_error) * jnp.concatenate(
                [jnp.ones((*links, 1), dtype), jnp.broadcast_to(jnp.asarray(sigma)[..., None], (*links, M))], axis=-1
            )
            shape = (*links, *slots, M + 1)
            errors = _cn(key, shape, dtype) * (scale[..., None, :] if slots else scale)
        if not model.slotwise:
            return errors
        if not self.multi:
            return model.slot_estimates(sc, channel, errors)
        per_user = [model.slot_estimates(self._user(sc, params, k), _row(channel, k), errors[k]) for k in range(self.U)]
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *per_user)

    def _link(self, sc: SimpleNamespace, params: EnvParams, channel: ChannelBatch, phase: Any) -> tuple[Any, ...]:
        """What the SNR reads of the flight, computed once: the arguments of ``PhaseModel.bind``'s
        partial that are JAX arrays (A and B of eq. (13) with the optimal phases, A' and B' under
        imperfect CSI, the sweep's per-element terms of a b-bit RIS), None for the others; with
        several users, each with a leading user axis."""
        bound = self.phase_model.bind(sc if not self.multi else self._user_view(sc, params), channel, phase)
        arguments, tree = jax.tree_util.tree_flatten(bound.args)
        assert bound.func is self._snr_function and tree == self._snr_tree
        return tuple(a if is_jax(a) else None for a in arguments)

    def _snr(self, sc: SimpleNamespace, link: tuple[Any, ...]) -> Any:
        """The link's ``phases.SnrFunction``: ``bind``'s partial rebuilt on ``sc`` from ``link``
        and the probe's other arguments."""
        arguments = [
            sc if isinstance(probe, Scenario) else probe if value is None else value
            for value, probe in zip(link, self._snr_arguments, strict=True)
        ]
        return functools.partial(self._snr_function, *jax.tree_util.tree_unflatten(self._snr_tree, arguments))

    def _seen(
        self, sc: SimpleNamespace, params: EnvParams, channel: ChannelBatch, phase: Any, n: Any, links: Any
    ) -> _Seen:
        """What the observation reads in slot n: the scenario it binds and, with several users,
        where they are, and of the channel: ``FlightConstants`` for one user; for several users
        the observed channels (the first estimate under imperfect CSI, as ``multiuser.UserFlight``)
        and their gains A, B of eq. (13), or under a fresh estimate every slot that slot's mapped
        gains and A, B, (U,) each (``UserFlight.observe_slot``). With users that move (``links``,
        ``UserLinks``) the slot-n links, at the users' slot-n positions (``mobility.MovingUsers.bind``)."""
        model = self.phase_model
        if links is not None:
            j = n - 1
            if not self.multi:
                w = links.path[j, 0]
                constants = FlightConstants(links.A[j, 0], links.B[j, 0], links.h_abs[j, 0], links.g_mean[j, 0])
                return _Seen(at_users(sc, w[0], w[1]), None, constants)
            return _Seen(sc, links.path[j], (links.gains[j], links.A[j], links.B[j]))
        if self.multi:
            if self.slotwise:
                c = model.slot_constants(phase, n)
                return _Seen(sc, params.users, (c.h_abs, c.g_mean, c.A, c.B))
            seen = model.observed(channel, phase)
            return _Seen(sc, params.users, (seen.h_tilde, seen.h_rg, *gains_of(sc, seen.h_tilde, seen.h_rg)))
        if self.slotwise:
            return _Seen(sc, None, model.slot_constants(phase, n))
        return _Seen(sc, None, model.observed_constants(sc, channel, phase))

    def _bound_observer(self, seen: _Seen, S: Any, constant: Any) -> Any:
        """A copy of the setting's ``ObservationModel`` bound to this flight."""
        observer = copy.copy(self.observer)
        sc = seen.scenario
        if not self.multi:
            observer.bind(sc, seen.values)
            return observer
        A_seen, B_seen = seen.values[-2:]
        users = seen.users

        def observed_rates(x: Any, y: Any) -> Any:
            # ``UserFlight.observed_rates``: each user's rate if served at (x, y), eq. (13).
            return rate(user_snr(sc, users, A_seen, B_seen, x, y))

        # ``batch``: the array path of ``MultiUserObservation`` (a traced position is never a float).
        observer.bind(sc, SimpleNamespace(gains=constant, observed_rates=observed_rates, S=S, batch=True))
        return observer

    def _constant(self, seen: _Seen) -> tuple[Any, ...]:
        """The observation's constant entries."""
        if not self.multi:
            return tuple(self._bound_observer(seen, None, None).constant_features())
        if self.moving:
            return tuple(seen.values[0])  # ``UserLinks.gains`` of the slot
        sc = seen.scenario
        scenarios = [at_users(sc, seen.users[k, 0], seen.users[k, 1]) for k in range(self.U)]
        # The channels' entries (``user_constants``), or a slot's estimate's (``link_entries``).
        entries = self.observer.link_entries if self.slotwise else self.observer.user_constants  # type: ignore[attr-defined]
        return tuple(entries(scenarios, seen.users, *seen.values))

    def observation(self, state: EnvState, params: EnvParams) -> Any:
        """The observation of ``state`` (at q[n], N - n + 1 slots left: 0 after the last)."""
        params = self._flight(params, state)
        instance = params.instance if state.instance is None else state.instance
        sc = view(self.base, instance)
        seen = self._seen(sc, params, state.channel, state.phase, jnp.minimum(state.n, instance.N), state.users)
        return self._observe(sc, state, seen)

    def _observe(self, sc: SimpleNamespace, state: EnvState, seen: _Seen) -> Any:
        """The observation at q[n] with N - n + 1 slots left: the NumPy env's
        ``ObservationModel`` bound to this flight (its constant entries from ``state.constant``),
        then under an acceleration bound the current velocity, and where users move their
        positions and velocities (``mobility.user_entries``), as float32."""
        observer = self._bound_observer(seen, state.S, state.constant)
        dynamic = observer.dynamic_features(state.x, state.y, sc.N - state.n + 1)
        entries = jnp.stack([jnp.asarray(v, dtype=state.x.dtype) for v in (*dynamic, *state.constant)])[self._order]
        if self.bounded:
            # The current velocity v[n-1] / v_max (``env.with_velocity``; 0 in slot 1 and at the end).
            D = self.base.D
            entries = jnp.concatenate([entries, jnp.stack([state.dx / D, state.dy / D])])
        if self.motion.moving:
            j = jnp.minimum(state.n, sc.N) - 1
            users = user_entries(self.base, state.users.path[j], state.users.velocity[j])
            entries = jnp.concatenate([entries, users.astype(entries.dtype)])
        return entries.astype(jnp.float32)

    # ------------------------------------------------------------------- step
    def step(
        self, key: Any, state: EnvState, action: Any, params: EnvParams
    ) -> tuple[Any, EnvState, Any, Any, dict[str, Any]]:
        """Serve slot n at q[n] and move by ``action`` (``flight.transition``), as the NumPy env's
        ``step``: returns the observation at q[n+1], the new state, the reward (the objective's),
        ``terminated`` (slot N served) and the info (``rate``, ``snr``, ``d_UG``, ``d_UR``, ``slot``,
        ``projected``, ``clipped``, ``energy`` and, with several users, ``served``)."""
        dtype = state.x.dtype
        if self.bounded and dtype != jnp.float64:
            # Its projection tests the disks to 1e-10 m (``motion._DISK_SLACK``): float32 positions
            # (1e-5 m at 500 m) fail it, and the bound would yield where it need not.
            raise ValueError(
                f"a_max = {self.base.a_max:g} m/s^2 needs float64 in the functional env: enable jax_enable_x64"
            )
        params = self._flight(params, state)
        instance = params.instance if state.instance is None else state.instance
        sc = view(self.base, instance)
        check_action(action, self.action_space.shape, values=False)  # shape and dtype: static under jit
        a = jnp.asarray(action, dtype=dtype)
        # The NaN guard: a non-finite action (which ``checked_step`` refuses) moves as the zero
        # action, and ``info["non_finite_action"]`` says so; NaN never reaches the state.
        non_finite = ~jnp.all(jnp.isfinite(a))
        a = jnp.where(non_finite, 0.0, a)
        # Gymnasium's convention for Box actions (``flight.clip_action``): clip, and say so.
        clipped = jnp.any(jnp.abs(a) > 1.0)
        a = jnp.clip(a, -1.0, 1.0)
        # The setting's action model reads the move and the served user, as in the NumPy envs.
        a_x, a_y, served = self.action_model.select(a)
        served = jnp.asarray(0) if served is None else served
        link_sc, snr = self._served(sc, params, state, served)
        x_n, y_n, n = state.x, state.y, state.n
        # The last move q[n] - q[n-1] (0 in slot 1, where ``bounded_move`` leaves the move free).
        previous = (state.dx, state.dy) if self.bounded else None
        r, gamma, d_UG, d_UR, x, y, projected, last, violated = transition(
            link_sc, snr, x_n, y_n, n, instance.N, a_x, a_y, previous
        )
        # E[n] = P(V[n]) delta_t: slot n flies to q[n+1], slot N to qF (``energy``'s convention).
        x_F, y_F = self.base.q_F
        x_to = jnp.where(last, x_F, x)
        y_to = jnp.where(last, y_F, y)
        delta_t = self.base.delta_t
        energy = slot_energy(self.base.rotary_wing.array_power, x_to - x_n, y_to - y_n, delta_t)
        E = state.E + energy
        if self.objective.per_slot and not self.multi:
            S, reward = state.S, r
        else:
            per_joule = (state.E, E, instance.T) if self.objective.per_joule else None
            S, reward = received(self.objective, state.S, r, served, instance.N, per_joule)
        moved = ~last
        next_state = state._replace(
            x=x,
            y=y,
            n=n + 1,
            dx=jnp.where(moved, x - x_n, 0.0),
            dy=jnp.where(moved, y - y_n, 0.0),
            E=E,
            total_rate=state.total_rate + r,
            S=S,
            reward=reward,
        )
        seen = self._seen(sc, params, state.channel, state.phase, jnp.minimum(n + 1, instance.N), state.users)
        if self.slotwise or self.moving:
            next_state = next_state._replace(constant=self._constant(seen))
        obs = self._observe(sc, next_state, seen)
        info = {
            "rate": r,
            "snr": gamma,
            "d_UG": d_UG,
            "d_UR": d_UR,
            "slot": n,
            "projected": projected,
            "clipped": clipped,
            "energy": energy,
            "non_finite_action": non_finite,
        }
        if self.multi:
            info["served"] = served
        if self.bounded:
            info["accel_violated"] = violated
        if self.moving:
            w = state.users.path[jnp.minimum(n, instance.N) - 1]
            info["user_position"] = w[0] if not self.multi else w
        return obs, next_state, reward, last, info

    def _served(self, sc: SimpleNamespace, params: EnvParams, state: EnvState, served: Any) -> tuple[Any, Any]:
        """The scenario and SNR function of the served user's link (``multiuser.UserFlight.served``:
        with the optimal phases eq. (13) as ``multiuser.user_snr`` computes it, else the phase
        model bound to that user's scenario, channel and state; where users move, eq. (13) at
        the served user's slot-n position with its slot-n gains, ``mobility.MovingUsers.link``)."""
        links = state.users
        if links is not None:
            j = jnp.minimum(state.n, sc.N) - 1
            w = links.path[j, served]
            sc_k = at_users(sc, w[0], w[1])
            return sc_k, functools.partial(_snr_aligned_at, sc_k, links.A[j, served], links.B[j, served])
        if not self.multi:
            return sc, self._snr(sc, state.link)
        sc_k = self._user(sc, params, served)
        if not self.phase_model.state_per_user:
            # One state for every user (random phases): the model bound to the served user's link.
            return sc_k, self.phase_model.bind(sc_k, _row(state.channel, served), state.phase)
        link = jax.tree_util.tree_map(lambda a: a[served], state.link)
        if isinstance(self.phase_model, OptimalPhases):
            # ``bind``'s arguments are (scenario, A, B).
            x_k, y_k = sc_k.w_G
            return sc_k, functools.partial(_aligned_at, sc_k, x_k, y_k, *link[1:])
        return sc_k, self._snr(sc_k, link)

    def checked_step(
        self, key: Any, state: EnvState, action: Any, params: EnvParams
    ) -> tuple[Any, EnvState, Any, Any, dict[str, Any]]:
        """``step`` once ``action`` passes the NumPy env's rules with its values (real, numeric, of
        the action space's shape, finite): the entry for concrete actions, outside ``jit``.

        Raises:
            ValueError: naming the action and the rule it breaks.
        """
        check_action(action, self.action_space.shape)
        return self.step(key, state, action, params)

    def step_autoreset(
        self, key: Any, state: EnvState, action: Any, params: EnvParams
    ) -> tuple[Any, EnvState, Any, Any, dict[str, Any]]:
        """``step``, then a new flight (``reset`` with ``key``) where this one ended, gymnax's
        way: the observation is the new flight's, the reward and ``terminated`` the last step's;
        ``info["final_obs"]`` holds the terminal observation."""
        k_step, k_reset = jax.random.split(key)
        obs, next_state, reward, terminated, info = self.step(k_step, state, action, params)
        reset_obs, reset_state = self.reset(k_reset, params)
        state_out = jax.tree_util.tree_map(lambda a, b: jnp.where(terminated, a, b), reset_state, next_state)
        info = {**info, "final_obs": obs}
        return jnp.where(terminated, reset_obs, obs), state_out, reward, terminated, info

    def summary(self, state: EnvState, params: EnvParams) -> dict[str, Any]:
        """What the NumPy env's last info adds, from a state: ``average_rate`` (bps/Hz, eq. 8,
        per-slot objectives), ``energy_total`` (J) and ``user_rates`` / ``objective``."""
        instance = params.instance if state.instance is None else state.instance
        out: dict[str, Any] = {"energy_total": state.E}
        # The keys of the NumPy env's last info (``RisUavEnv._summary``): R-bar of every one-user
        # flight whatever its objective, the users' rates where they are received.
        if self.objective.per_slot or not self.multi:
            out["average_rate"] = state.total_rate / instance.N
        if self.multi or not self.objective.per_slot:
            out["user_rates"] = state.S
            out["objective"] = self.objective.score(state.S, state.E, instance.T)
        return out


class RisUavFuncEnv(FuncEnv):
    """Gymnasium's ``FuncEnv`` over a ``FunctionalRisUav``, for its adapters:
    ``gymnasium.envs.functional_jax_env.FunctionalJaxEnv(RisUavFuncEnv("RisUav-v0"))`` is a
    ``gym.Env`` and ``FunctionalJaxVectorEnv(RisUavFuncEnv(...), num_envs=K)`` a vector env
    (which resets a flight the step after it ends, ``EnvState.at``). Their methods take the
    default params of ``make`` when given none."""

    def __init__(self, env_id: str = "RisUav-v0", **kwargs: Any) -> None:
        self.env, self._params = make(env_id, **kwargs)
        self.observation_space = self.env.observation_space
        self.action_space = self.env.action_space
        super().__init__()

    def get_default_params(self, **kwargs: Any) -> EnvParams:
        return self._params

    def initial(self, rng: Any, params: EnvParams | None = None) -> EnvState:
        return self.env.reset(rng, params or self._params)[1]

    def transition(self, state: EnvState, action: Any, rng: Any, params: EnvParams | None = None) -> EnvState:
        return self.env.step(rng, state, action, params or self._params)[1]

    def observation(self, state: EnvState, rng: Any, params: EnvParams | None = None) -> Any:
        return self.env.observation(state, params or self._params)

    def reward(
        self, state: EnvState, action: Any, next_state: EnvState, rng: Any, params: EnvParams | None = None
    ) -> Any:
        return next_state.reward

    def terminal(self, state: EnvState, rng: Any, params: EnvParams | None = None) -> Any:
        instance = (params or self._params).instance if state.instance is None else state.instance
        return state.n > instance.N


def _concrete(tree: Any) -> bool:
    """Whether no leaf of ``tree`` is traced (under ``jit`` / ``vmap``): its values can be checked."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def _row(channel: ChannelBatch, k: int) -> ChannelBatch:
    """User k's channel of a flight's (U, ...) channels."""
    return ChannelBatch(channel.h_tilde[k], channel.h_rg[k])


def _pair(bounds: tuple[float, float], dtype: Any) -> tuple[Any, Any]:
    return jnp.asarray(bounds[0], dtype=dtype), jnp.asarray(bounds[1], dtype=dtype)


def make(env_id: str = "RisUav-v0", **kwargs: Any) -> tuple[FunctionalRisUav, EnvParams]:
    """The functional env of a registered id and its default ``EnvParams``; ``kwargs`` are the
    NumPy env's (``gym.make(env_id, **kwargs)``), e.g. ``phase_bits=1`` or ``csi_error=0.1``.

    Raises:
        ValueError: for an id that is not a ris_uav_env id, a setting the NumPy env refuses, or
            one the functional env does not offer (a ``PhaseModel`` of one's own, ``render_mode``);
            ``step`` raises it for ``a_max`` in float32.
    """
    check_env_id(check_id_type(env_id), "env_id")
    spec = gym.spec(env_id)
    if not str(spec.entry_point).startswith("ris_uav_env."):
        raise ValueError(f"{env_id!r} is not a ris_uav_env id")
    env = FunctionalRisUav(**{**spec.kwargs, **kwargs})
    return env, env.default_params()
