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
``flight.fly_slot``, the NumPy vector env's step too (``flight.transition``: ``channel.distances``,
the phase model's SNR, ``channel.rate``, ``motion.move`` or, under ``a_max``,
``motion.bounded_move``; ``energy.flown_energy``; ``objectives.credited``), through the setting's
parts (``functional_parts``); moving users fly ``mobility``'s motion models slot by slot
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

import functools
from types import SimpleNamespace
from typing import Any, NamedTuple

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.experimental.functional import FuncEnv

from ris_uav_env import functional_parts as fp
from ris_uav_env._xp import is_jax
from ris_uav_env.channel import ChannelBatch, draw_channel
from ris_uav_env.flight import fly_slot
from ris_uav_env.functional_parts import Ranges
from ris_uav_env.mobility import check_motion, split_motion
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


def view(base: Scenario, instance: Instance, **changes: Any) -> SimpleNamespace:
    """A ``Scenario`` for the leaf functions: ``base``'s static fields (``STATIC_FIELDS``) and
    ``instance``'s arrays, with ``changes`` (e.g. the served user's w_G)."""
    fields = {name: getattr(base, name) for name in STATIC_FIELDS}
    return SimpleNamespace(**fields, **{**instance._asdict(), **changes})


class FunctionalRisUav:
    """The functional env of one setting (``make``). Static: the five parts of the setting
    (``variants.Variant.build``), the parts of the flight (``functional_parts``), the spaces and
    the array shapes; everything else is in ``EnvParams`` and ``EnvState``."""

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
        check_motion(self.motion, self.sampler, model)
        self.base = self.sampler.base
        self.U = self.sampler.U or 1
        self.N_max = self.sampler.N_max
        self.instances = fp.instances(self.sampler)
        self.population = fp.population(self.sampler, model, self.observer, self.objective)
        self.acceleration = fp.acceleration(self.base.a_max)
        self.users = self.sampler.users
        """The fixed (U, 2) user positions in m; None for one user, or for layouts drawn per flight."""
        self.movement = fp.motion(self.motion, self.population, self.base, self.N_max)
        self._next_constant = fp.constants_update(self.population, self.movement)
        self.action_space = self.action_model.space(self.U)
        self.observation_space = self.movement.space(self.acceleration.space(self.observer.space))
        self._order = np.argsort(self.observer.DYNAMIC + self.observer.CONSTANT)
        # What ``validation.check_reset_options`` checks the options' shapes against.
        self._option_shapes = {
            "M": self.base.M,
            "U": self.U,
            "N": self.N_max,
            "multi": self.sampler.U is not None,
            "drawn": bool(self.sampler.varying),
            "layouts": self.sampler.U is not None and self.sampler.users is None,
        }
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
        return EnvParams(
            Instance.of(self.base, dtype), self.instances.ranges(dtype), self.population.params_users(dtype)
        )

    # ------------------------------------------------------------------ reset
    def reset(self, key: Any, params: EnvParams, options: dict[str, Any] | None = None) -> tuple[Any, EnvState]:
        """A new flight at q0: the instance (``RisUavRandom-v0``), the channel and the phase
        model's state drawn from ``key``, or taken from ``options``: ``"scenario"`` (any of
        ``T`` s, ``w_G``, ``w_R`` (x, y) m, ``z_R`` m), ``"channel"`` ({"h_tilde": (), "h_rg": (M,)}
        complex; (U,) and (U, M) with several users) and ``"csi_errors"`` (the estimation error
        of ``phases.draw_estimation_error``, (M + 1,), or (N, M + 1) with ``csi_refresh="slot"``;
        per user (U, ...)). Also ``"theta"`` (random phases, (M,) rad), ``"scenario": {"users":
        (U, 2)}`` (a drawn layout), and with moving users ``"user_path"`` and ``"fading"``
        (``functional_parts.MovingUsers.links``). Options are arrays (batched under vmap),
        checked as ``Raises`` says; the SNR bound of ``flight.channel_from_option`` is not:
        install only channels it accepts.

        Raises:
            ValueError: naming the option of another shape or dtype (``validation.check_reset_options``),
                or, where the options are concrete arrays (not traced under ``jit`` / ``vmap``), a
                non-finite one.
        """
        options = check_reset_options(options, **self._option_shapes, values=_concrete(options))
        dtype = params.instance.gamma0.dtype
        population = self.population
        k_instance, k_channel, k_phase = jax.random.split(key, 3)
        instance = self.instances.draw(k_instance, params, options.get("scenario"))
        layout = population.draw_layout(jax.random.fold_in(key, 5), params, options.get("scenario"), dtype)
        params = population.with_layout(params, layout)
        sc = view(self.base, self.instances.pick(params, instance))
        channel = population.draw_channel(k_channel, sc, params, options.get("channel"), dtype)
        model = self.phase_model
        draw = fp.Draw(k_phase, dtype, self.base.M, self.N_max, population, sc, params)
        phase = model.functional_state(draw, channel, options.get(model.state_option))
        link = self._link(sc, params, channel, phase)
        users = self.movement.links(jax.random.fold_in(key, 3), sc, params, channel, options, dtype)
        x, y = (jnp.asarray(v, dtype=dtype) for v in self.base.q_0)
        zero = jnp.zeros((), dtype=dtype)
        seen = self.movement.seen(sc, params, channel, phase, 1, users)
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
            constant=population.constant(seen),
            phase=phase,
            reward=zero,
            users=users,
            layout=layout,
        )
        return self._observe(sc, state, seen), state

    def _link(self, sc: SimpleNamespace, params: EnvParams, channel: ChannelBatch, phase: Any) -> tuple[Any, ...]:
        """What the SNR reads of the flight, computed once: the arguments of ``PhaseModel.bind``'s
        partial that are JAX arrays (A and B of eq. (13) with the optimal phases, A' and B' under
        imperfect CSI, the sweep's per-element terms of a b-bit RIS), None for the others; with
        several users, each with a leading user axis."""
        bound = self.phase_model.bind(self.population.link_scenario(sc, params), channel, phase)
        arguments, tree = jax.tree_util.tree_flatten(bound.args)
        assert bound.func is self._snr_function and tree == self._snr_tree
        return tuple(a if is_jax(a) else None for a in arguments)

    def snr_of(self, sc: SimpleNamespace, link: tuple[Any, ...]) -> Any:
        """The link's ``phases.SnrFunction``: ``bind``'s partial rebuilt on ``sc`` from ``link``
        and the probe's other arguments."""
        arguments = [
            sc if isinstance(probe, Scenario) else probe if value is None else value
            for value, probe in zip(link, self._snr_arguments, strict=True)
        ]
        return functools.partial(self._snr_function, *jax.tree_util.tree_unflatten(self._snr_tree, arguments))

    def observation(self, state: EnvState, params: EnvParams) -> Any:
        """The observation of ``state`` (at q[n], N - n + 1 slots left: 0 after the last)."""
        params = self.population.flight_params(params, state)
        instance = self.instances.of(params, state)
        sc = view(self.base, instance)
        n = jnp.minimum(state.n, instance.N)
        return self._observe(sc, state, self.movement.seen(sc, params, state.channel, state.phase, n, state.users))

    def _observe(self, sc: SimpleNamespace, state: EnvState, seen: fp.Seen) -> Any:
        """The observation at q[n] with N - n + 1 slots left: the NumPy env's
        ``ObservationModel`` bound to this flight (its constant entries from ``state.constant``),
        then the acceleration part's and the motion part's entries, as float32."""
        observer = self.population.bound_observer(seen, state.S, state.constant)
        dynamic = observer.dynamic_features(state.x, state.y, sc.N - state.n + 1)
        entries = jnp.stack([jnp.asarray(v, dtype=state.x.dtype) for v in (*dynamic, *state.constant)])[self._order]
        extra = [*self.acceleration.features(state, self.base.D), *self.movement.features(state, sc)]
        entries = jnp.concatenate([entries, *(e.astype(entries.dtype) for e in extra)])
        return entries.astype(jnp.float32)

    # ------------------------------------------------------------------- step
    def step(
        self, key: Any, state: EnvState, action: Any, params: EnvParams
    ) -> tuple[Any, EnvState, Any, Any, dict[str, Any]]:
        """Serve slot n at q[n] and move by ``action`` (``flight.fly_slot``), as the NumPy env's
        ``step``: returns the observation at q[n+1], the new state, the reward (the objective's),
        ``terminated`` (slot N served) and the info (``rate``, ``snr``, ``d_UG``, ``d_UR``, ``slot``,
        ``projected``, ``clipped``, ``energy`` and, with several users, ``served``)."""
        dtype = state.x.dtype
        self.acceleration.check(dtype)
        population = self.population
        params = population.flight_params(params, state)
        instance = self.instances.of(params, state)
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
        served = population.served_index(served)
        link_sc, snr = self.movement.served(self, sc, params, state, served)
        x_n, y_n, n = state.x, state.y, state.n
        base = self.base
        # Slot n served and flown (``flight.fly_slot``, the NumPy vector env's step too): E[n] and
        # the objective's reward.
        flown = fly_slot(
            *(link_sc, snr, x_n, y_n, n, instance.N, a_x, a_y, self.acceleration.previous(state)),
            *(base.rotary_wing.array_power, self.objective, state.S, served, state.E, instance.T),
        )
        x, y, last, reward = flown.x, flown.y, flown.last, flown.reward
        moved = ~last
        next_state = state._replace(
            x=x,
            y=y,
            n=n + 1,
            dx=jnp.where(moved, x - x_n, 0.0),
            dy=jnp.where(moved, y - y_n, 0.0),
            E=flown.E,
            total_rate=state.total_rate + flown.rate,
            S=flown.S,
            reward=reward,
        )
        n_next = jnp.minimum(n + 1, instance.N)
        seen = self.movement.seen(sc, params, state.channel, state.phase, n_next, state.users)
        next_state = next_state._replace(constant=self._next_constant(state.constant, seen))
        obs = self._observe(sc, next_state, seen)
        info = {
            "rate": flown.rate,
            "snr": flown.snr,
            "d_UG": flown.d_UG,
            "d_UR": flown.d_UR,
            "slot": n,
            "projected": flown.projected,
            "clipped": clipped,
            "energy": flown.energy,
            "non_finite_action": non_finite,
        }
        population.annotate(info, served)
        self.acceleration.annotate(info, flown.accel_violated)
        self.movement.annotate(info, state, n, instance.N)
        return obs, next_state, reward, last, info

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
        """What the NumPy env's last info adds, from a state (the keys of ``RisUavEnv._summary``):
        ``energy_total`` (J), ``average_rate`` (bps/Hz, eq. 8) and ``user_rates`` / ``objective``
        where the population reports them."""
        out: dict[str, Any] = {"energy_total": state.E}
        self.population.summary(out, state, self.instances.of(params, state))
        return out

    def terminated(self, state: EnvState, params: EnvParams) -> Any:
        """Whether the flight has served its last slot."""
        return state.n > self.instances.of(params, state).N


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
        return self.env.terminated(state, params or self._params)


def _concrete(tree: Any) -> bool:
    """Whether no leaf of ``tree`` is traced (under ``jit`` / ``vmap``): its values can be checked."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def make(env_id: str = "RisUav-v0", **kwargs: Any) -> tuple[Any, Any]:
    """The functional env of a registered id and its default ``EnvParams``; ``kwargs`` are the
    NumPy env's (``gym.make(env_id, **kwargs)``), e.g. ``phase_bits=1`` or ``csi_error=0.1``.
    ``RisUavMultiUav-v0`` gets its own shell over the same core
    (``multi_uav_functional.FunctionalMultiUav`` and ``MultiUavParams``).

    Raises:
        ValueError: for an id that is not a ris_uav_env id, a setting the NumPy env refuses, or
            one the functional env does not offer (a ``PhaseModel`` of one's own, ``render_mode``);
            ``step`` raises it for ``a_max`` in float32.
    """
    check_env_id(check_id_type(env_id), "env_id")
    spec = gym.spec(env_id)
    if not str(spec.entry_point).startswith("ris_uav_env."):
        raise ValueError(f"{env_id!r} is not a ris_uav_env id")
    # A shell of its own (several UAVs: ``multi_uav_functional``) is named by its NumPy env's class.
    own = getattr(load_env_creator(spec.entry_point), "functional_entry_point", None)
    env = (FunctionalRisUav if own is None else load_env_creator(own))(**{**spec.kwargs, **kwargs})
    return env, env.default_params()
