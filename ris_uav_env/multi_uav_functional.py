"""The functional JAX backend of several UAVs: ``ris_uav_env.functional.make("RisUavMultiUav-v0",
**kwargs)`` returns ``(FunctionalMultiUav, MultiUavParams)``, pure functions under ``jax.jit`` and
``jax.vmap`` in the manner of ``ris_uav_env.functional`` (gymnax's API)::

    env, params = make("RisUavMultiUav-v0", K=3)
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, info = env.step(key, state, action, params)

There is no second copy of the physics: ``step`` is ``multi_uav.fly_slot`` (the links under the
slot's phases, the reward, each UAV's move and the separation projection, written once over the
array namespace) and the observation is ``multi_uav.MultiUavObservation.observe``, traced to JAX;
the NumPy single-agent env flies the same functions at batch 1 and the vector env over its flights.
``tests/test_conformance_multi_uav.py`` holds the three equal.

The fleet (K, the endpoints, the users, d_min, the link budget, ``interference``) is static, fixed
and validated at ``make`` by the NumPy env's rules (``multi_uav.build``); ``MultiUavParams`` carries
the dtype (float32, or float64 with ``jax_enable_x64``). Where the NumPy env raises on a value (a
non-finite action), the jitted step moves as the zero action with ``info["non_finite_action"]``
set (``checked_step`` refuses it, outside ``jit``); a step after ``terminated`` keeps the UAVs where
they are. Needs the ``jax`` extra; the core package never imports it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces

from ris_uav_env.channel import gains_of, rg_channel
from ris_uav_env.functional_parts import cn, complex_of
from ris_uav_env.multi_uav import MultiUavObservation, action_size, build, decode, fly_slot, pair_distances
from ris_uav_env.validation import check_action


class MultiUavParams(NamedTuple):
    """What the flights are flown in: the UAVs' start positions q0_k (K, 2) m in the backend's
    dtype (the fleet's, as ``make`` validated them; the rest of the fleet is static)."""

    q0s: Any


class MultiUavState(NamedTuple):
    """One flight (or, under vmap, a batch of flights).

    Attributes:
        q: the UAVs' positions q[n], (K, 2) m.
        n: the slot index of q[n] (1..N; N + 1 after the last slot).
        S: what each user has received, (U,) bps/Hz.
        h_tilde, h_rg: the links' draws, (K, U) (eq. 2) and (U, M) (eq. 4).
        A, B: eq. (13)'s gains, (K, U) and (U,).
        reward: the last step's reward (0 at reset).
    """

    q: Any
    n: Any
    S: Any
    h_tilde: Any
    h_rg: Any
    A: Any
    B: Any
    reward: Any


class FunctionalMultiUav:
    """The functional env of ``RisUavMultiUav-v0`` (``ris_uav_env.functional.make``): the fleet,
    objective, observation model and spaces are static; the flight is in ``MultiUavState``."""

    def __init__(self, variant: str = "multi-uav", **kwargs: Any) -> None:
        if variant != "multi-uav":
            raise ValueError(f"variant = {variant!r}: FunctionalMultiUav flies the variant 'multi-uav' only")
        if "render_mode" in kwargs:
            raise ValueError("render_mode: the functional env does not render")
        self.fleet, self.objective = build(**kwargs)
        self.observer = MultiUavObservation(self.fleet)
        self._size = action_size(self.fleet.U)
        self.observation_space = self.observer.global_space
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.fleet.K * self._size,), dtype=np.float32)

    def default_params(self, dtype: Any = None) -> MultiUavParams:
        """The params in ``dtype`` (default JAX's float: float32, or float64 with ``jax_enable_x64``)."""
        dtype = jnp.zeros(()).dtype if dtype is None else dtype
        return MultiUavParams(jnp.asarray(self.fleet.q0s, dtype=dtype))

    def reset(self, key: Any, params: MultiUavParams, options: dict[str, Any] | None = None) -> tuple[Any, Any]:
        """A new flight at q0: the links drawn from ``key`` (h_tilde ~ CN(0, 1), h_RG of eq. (4):
        the NumPy env's laws, not its numbers), or ``options={"channel": {"h_tilde": (K, U),
        "h_rg": (U, M)}}`` (complex; ``multi_uav.draw_links``' arrays), checked for shape.

        Raises:
            ValueError: unknown options, or a channel of another shape.
        """
        fleet = self.fleet
        dtype = params.q0s.dtype
        options = {} if options is None else dict(options)
        unknown = sorted(set(options) - {"channel"})
        if unknown:
            raise ValueError(f"unknown reset option(s): {', '.join(unknown)}; known: channel")
        given = options.get("channel")
        if given is None:
            k_tilde, k_nlos = jax.random.split(key)
            h_nlos = cn(k_nlos, (fleet.U, fleet.scenario.M), dtype)
            h_rg = jnp.stack([rg_channel(sc, h_nlos[u]) for u, sc in enumerate(fleet.user_scenarios)])
            h_tilde = cn(k_tilde, (fleet.K, fleet.U), dtype)
        else:
            shapes = {"h_tilde": (fleet.K, fleet.U), "h_rg": (fleet.U, fleet.scenario.M)}
            if not isinstance(given, dict) or set(given) != set(shapes):
                raise ValueError('options["channel"] must be a dict with exactly the keys "h_tilde" and "h_rg"')
            for name, shape in shapes.items():
                if np.shape(given[name]) != shape:
                    raise ValueError(
                        f'options["channel"]["{name}"] must have shape {shape}, got {np.shape(given[name])}'
                    )
            h_tilde, h_rg = (jnp.asarray(given[name], dtype=complex_of(dtype)) for name in shapes)
        A, B = gains_of(fleet.scenario, h_tilde, h_rg[None])
        zero = jnp.zeros((), dtype=dtype)
        state = MultiUavState(
            q=params.q0s,
            n=jnp.asarray(1, dtype=jnp.int32),
            S=jnp.zeros(fleet.U, dtype=dtype),
            h_tilde=h_tilde,
            h_rg=h_rg,
            A=A.astype(dtype),
            B=B[0].astype(dtype),
            reward=zero,
        )
        return self.observation(state, params), state

    def observation(self, state: MultiUavState, params: MultiUavParams) -> Any:
        """The global observation of ``state`` (``MultiUavObservation.observe``), float32."""
        return self.observer.observe(state.q, state.n, state.S, state.A, state.B)

    def step(self, key: Any, state: MultiUavState, action: Any, params: MultiUavParams) -> tuple[Any, ...]:
        """Serve slot n at q[n] and move (``multi_uav.fly_slot``), as the NumPy env's ``step``:
        the observation at q[n+1], the new state, the reward, ``terminated`` (slot N served) and the
        info (``slot``, ``served`` (K,), ``ris_link`` (2,), ``rate`` (K,) bps/Hz, ``positions`` q[n]
        (K, 2) m, ``projected`` (K,), ``separation`` (an index into
        ``multi_uav.SEPARATION_STATUSES``), ``min_separation`` m, ``clipped``, ``non_finite_action``)."""
        fleet = self.fleet
        dtype = state.q.dtype
        check_action(action, self.action_space.shape, values=False)  # shape and dtype: static under jit
        a = jnp.asarray(action, dtype=dtype)
        non_finite = ~jnp.all(jnp.isfinite(a))
        a = jnp.where(non_finite, 0.0, a)
        clipped = jnp.any(jnp.abs(a) > 1.0)
        moves, served, link_uav = decode(jnp.clip(a, -1.0, 1.0).reshape(fleet.K, self._size), fleet.U)
        slot = fly_slot(
            fleet, self.objective, state.h_tilde, state.h_rg, state.q, state.n, state.S, moves, served, link_uav
        )
        next_state = state._replace(q=slot.q, n=state.n + 1, S=slot.S, reward=slot.reward)
        info = {
            "slot": state.n,
            "served": served,
            "ris_link": jnp.stack([link_uav, slot.link_user]),
            "rate": jnp.take_along_axis(slot.rates, served[:, None], axis=-1)[:, 0],
            "positions": state.q,
            "projected": slot.projected,
            "separation": slot.separation,
            "min_separation": jnp.min(pair_distances(state.q), initial=jnp.inf),
            "clipped": clipped,
            "non_finite_action": non_finite,
        }
        return self.observation(next_state, params), next_state, slot.reward, state.n >= fleet.scenario.N, info

    def checked_step(self, key: Any, state: MultiUavState, action: Any, params: MultiUavParams) -> tuple[Any, ...]:
        """``step`` once ``action`` passes the NumPy env's rules with its values (outside ``jit``).

        Raises:
            ValueError: naming the action and the rule it breaks.
        """
        check_action(action, self.action_space.shape)
        return self.step(key, state, action, params)

    def step_autoreset(self, key: Any, state: MultiUavState, action: Any, params: MultiUavParams) -> tuple[Any, ...]:
        """``step``, then a new flight (``reset`` with ``key``'s draws) where this one ended, gymnax's
        way: the observation is the new flight's, the reward and ``terminated`` the last step's;
        ``info["final_obs"]`` holds the terminal observation."""
        k_step, k_reset = jax.random.split(key)
        obs, next_state, reward, terminated, info = self.step(k_step, state, action, params)
        reset_obs, reset_state = self.reset(k_reset, params)
        state_out = jax.tree_util.tree_map(lambda a, b: jnp.where(terminated, a, b), reset_state, next_state)
        return jnp.where(terminated, reset_obs, obs), state_out, reward, terminated, {**info, "final_obs": obs}

    def summary(self, state: MultiUavState, params: MultiUavParams) -> dict[str, Any]:
        """What the NumPy env's last info adds that a state holds: ``user_rates`` (U,) bps/Hz and
        ``objective`` (the trajectory is the states' q, slot by slot)."""
        return {"user_rates": state.S, "objective": self.objective.value(state.S)}

    def terminated(self, state: MultiUavState, params: MultiUavParams) -> Any:
        """Whether the flight has served its last slot."""
        return state.n > self.fleet.scenario.N


def make(**kwargs: Any) -> tuple[FunctionalMultiUav, MultiUavParams]:
    """The functional env of ``RisUavMultiUav-v0`` and its default params (``kwargs`` the NumPy env's)."""
    env = FunctionalMultiUav(**kwargs)
    return env, env.default_params()
