"""One slot of a flight, written once for one UAV (Python floats) and for K UAVs (arrays).

``transition`` serves slot n at q[n] (the rate of eqs. 5-7 under the flight's phase model)
and then moves the UAV to q[n+1] under constraint (1). The single env calls it with floats,
the vector env with (K,) arrays; the slot index ``n`` and the slot count ``N`` are ints
when the flights advance in lockstep, or (K,) arrays when each flight has its own length.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ris_uav_env._xp import may_hold, ops
from ris_uav_env.channel import Channel, check_channel_snr, distances, draw_channel, rate
from ris_uav_env.energy import flown_energy
from ris_uav_env.instances import InstanceSampler
from ris_uav_env.motion import bounded_move, move
from ris_uav_env.objectives import credited
from ris_uav_env.phases import PhaseModel, SnrFunction
from ris_uav_env.registry import unknown_keys
from ris_uav_env.scenario import Scenario


def transition(
    scenario: Any, snr: SnrFunction, x: Any, y: Any, n: Any, N: Any, a_x: Any, a_y: Any, previous: Any = None
) -> tuple[Any, Any, Any, Any, Any, Any, Any, Any, Any]:
    """Serve slot n at q[n] = (x, y), then move by the action (a_x, a_y) (units of D).

    ``reach = (N - n) D`` is how far from qF the UAV may be after the move so that the
    remaining moves still meet |q[N] - qF| <= D (eq. 1b); ``motion.move`` projects onto it.
    Where ``scenario.a_max`` is set, ``motion.bounded_move`` bounds the acceleration too;
    ``previous`` is then the last move q[n] - q[n-1] in m (floats, or (K,) arrays), None in slot 1.
    """
    d_UG, d_UR = distances(scenario, x, y)
    gamma = snr(x, y, d_UG, d_UR, n)
    r = rate(gamma)
    last = n == N
    x_next, y_next, projected, violated = advance(scenario, x, y, n, N, a_x, a_y, previous, last)
    return r, gamma, d_UG, d_UR, x_next, y_next, projected, last, violated


class Flown(NamedTuple):
    """What ``fly_slot`` returns: slot n served at q[n], the move to q[n+1], and what they changed.
    Its first nine fields are ``transition``'s tuple, in this order (a plain tuple there: a
    NamedTuple's constructor is a Python call, a tenth of the single env's step).

    Attributes:
        rate: R_UG[n], bps/Hz (eq. 7).
        snr: gamma_UG[n], linear (eq. 5).
        d_UG, d_UR: distances at q[n], m.
        x, y: q[n+1], m (q[n] where n = N: the flight is over).
        projected: where the move was projected to keep qF reachable (or, with ``a_max``,
            to meet the acceleration bound).
        last: where n = N.
        accel_violated: where the acceleration bound (``Scenario.a_max``) had to yield to
            keep qF reachable (``motion.bounded_move``); False without a bound.
        energy: E[n], J (``energy.flown_energy``).
        E: the propulsion energy after the slot, J.
        S: what each user has received after it, bps/Hz (None where nothing reads it).
        reward: the objective's reward of the slot.
    """

    rate: Any
    snr: Any
    d_UG: Any
    d_UR: Any
    x: Any
    y: Any
    projected: Any
    last: Any
    accel_violated: Any
    energy: Any
    E: Any
    S: Any
    reward: Any


def fly_slot(
    link: Any,
    snr: SnrFunction,
    x: Any,
    y: Any,
    n: Any,
    N: Any,
    a_x: Any,
    a_y: Any,
    previous: Any,
    power: Any,
    objective: Any,
    S: Any,
    served: Any,
    E: Any,
    T: Any,
    active: Any = None,
) -> Flown:
    """Slot n of K flights, the step of the vector env and of the functional backend (NumPy or
    JAX arrays): ``transition`` (serve at q[n], then move), E[n] of the move (``energy.flown_energy``,
    with ``power`` the rotary wing's array power), and the objective's reward with what the users
    have received (``objectives.credited``, pure: ``S`` is not changed; ``E`` J before the slot,
    ``T`` s). Where ``active`` is False (a flight the vector env resets in this step) the flight
    stays, earns nothing and spends nothing; None: every flight steps."""
    r, gamma, d_UG, d_UR, x_next, y_next, projected, last, violated = transition(
        link, snr, x, y, n, N, a_x, a_y, previous
    )
    energy = flown_energy(power, x, y, x_next, y_next, last, link.q_F, link.delta_t)
    if active is not None:
        xp = ops(x)
        r, energy = xp.where(active, r, 0.0), xp.where(active, energy, 0.0)
        x_next, y_next = xp.where(active, x_next, x), xp.where(active, y_next, y)
        projected, violated = projected & active, violated & active
    E_next = E + energy
    S_next, reward = credited(objective, S, r, served, N, (E, E_next, T))
    if active is not None:
        reward = ops(x).where(active, reward, 0.0)
    return Flown(r, gamma, d_UG, d_UR, x_next, y_next, projected, last, violated, energy, E_next, S_next, reward)


def advance(
    scenario: Any, x: Any, y: Any, n: Any, N: Any, a_x: Any, a_y: Any, previous: Any = None, last: Any = None
) -> tuple[Any, Any, Any, Any]:
    """The move of slot n: q[n+1] from q[n] = (x, y) and the action (a_x, a_y) (units of D),
    under constraint (1) and, where ``scenario.a_max`` is set, the acceleration bound.

    The one move of every flight: ``transition`` serves the slot and then calls it, and
    ``RisUavVectorEnv.fly`` (moves without rates) calls it alone. Returns ``(x_next, y_next,
    projected, accel_violated)``; where ``last`` (n = N, computed when None) the flight is over
    and keeps its position.
    """
    if last is None:
        last = n == N
    if type(last) is bool:
        # One flight, or K flights in lockstep.
        if last:
            none = _none_projected(x)
            return x, y, none, none
        if scenario.a_max is not None:
            return _bounded(scenario, x, y, a_x, a_y, n, N, previous)
        x_F, y_F = scenario.q_F
        D = scenario.D
        x_next, y_next, projected = move(x, y, a_x, a_y, D, x_F, y_F, (N - n) * D)
        return x_next, y_next, projected, False if type(x) is float else _none_projected(x)
    x_F, y_F = scenario.q_F
    D = scenario.D
    xp = ops(x)
    # Flights of different lengths (or JAX's traced slot index): those that end keep their position.
    violated = _none_projected(x)
    if scenario.a_max is not None:
        x_next, y_next, projected, violated = _bounded(scenario, x, y, a_x, a_y, n, N, previous)
    else:
        x_next, y_next, projected = move(x, y, a_x, a_y, D, x_F, y_F, xp.maximum(N - n, 1) * D)
    if may_hold(xp, last):
        x_next = xp.where(last, x, x_next)
        y_next = xp.where(last, y, y_next)
        projected = projected & ~last
        violated = violated & ~last
    return x_next, y_next, projected, violated


def _bounded(scenario: Any, x: Any, y: Any, a_x: Any, a_y: Any, n: Any, N: Any, previous: Any) -> tuple[Any, ...]:
    """``motion.bounded_move`` for one UAV (floats) or each of K (arrays; a flight that has
    ended moves as if it had one slot left, and the caller keeps it in place)."""
    x_F, y_F = scenario.q_F
    a_bound = scenario.a_max * scenario.delta_t**2
    if type(x) is float:
        return bounded_move(x, y, a_x, a_y, scenario.D, x_F, y_F, N - n, previous, False, a_bound)
    xp = ops(x)
    return bounded_move(x, y, a_x, a_y, scenario.D, x_F, y_F, xp.maximum(N - n, 1), previous, n == 1, a_bound)


def _none_projected(x: Any) -> Any:
    return np.zeros(np.shape(x), dtype=np.bool_) if isinstance(x, np.ndarray) else False


def clip_action(action: Any, batch_shape: tuple[int, ...] = (), size: int = 2) -> tuple[NDArray[np.float64], Any]:
    """``action`` as float64 of shape ``batch_shape + (size,)``, clipped to the Box [-1, 1].

    Gymnasium's convention for Box actions: an out-of-bound finite action has the effect of
    the action at the bound. Returns the clipped action and where clipping acted (a bool,
    or a (K,) mask; None for a batch that needed none, to spare the mask). NaN/inf, a wrong
    shape, a complex or non-numeric value raise ``ValueError``.
    """
    if type(action) is np.ndarray and action.dtype in _REAL and action.shape == (*batch_shape, size) and action.size:
        # The vector env's path: one reduction checks the Box (a NaN fails ``<=``); column-major
        # for ``ActionModel.decode_batch``.
        if abs(action).max() <= 1.0:
            return np.asfortranarray(action, dtype=np.float64), (None if batch_shape else False)
    if np.iscomplexobj(action) or (isinstance(action, (list, tuple)) and any(isinstance(v, complex) for v in action)):
        raise ValueError(f"action must be real, got {action!r}")
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action must be numeric with shape {(*batch_shape, size)}, got {action!r}") from exc
    if a.shape != (*batch_shape, size):
        raise ValueError(f"action must have shape {(*batch_shape, size)}, got {a.shape}")
    # One pass in the common case: NaN fails ``<=`` as well as values outside [-1, 1].
    if np.all(np.abs(a) <= 1.0):
        return a, (None if batch_shape else False)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    clipped = np.abs(a) > 1.0
    return np.clip(a, -1.0, 1.0), (clipped.any(axis=-1) if batch_shape else bool(clipped.any()))


_REAL = (np.dtype(np.float32), np.dtype(np.float64))


RESET_OPTIONS = ("channel", "theta", "scenario")
"""Keys ``reset(options=...)`` knows; ``scenario`` only where the variant draws instances."""
USERS_RESET_OPTIONS = ("channels",)
"""Keys ``reset(options=...)`` knows where a flight serves several users: one channel each."""


class ResetPlan(NamedTuple):
    """One flight's validated reset options: what to fix instead of drawing (None: draw it)."""

    pinned: dict[str, Any] | None
    channel: Channel | None
    state: Any


def channel_from_option(scenario: Scenario, value: Any, z_R: float | None = None) -> Channel:
    """A ``Channel`` from ``reset(options={"channel": ...})``: a Channel or a mapping, whose
    SNR stays finite in every instance (``channel.check_channel_snr``; ``z_R`` the highest RIS
    of the instances, m)."""
    if isinstance(value, Channel):
        channel = value
    elif isinstance(value, dict) and set(value) == {"h_tilde", "h_rg"}:
        channel = Channel(h_tilde=value["h_tilde"], h_rg=value["h_rg"])
    else:
        raise ValueError('options["channel"] must be a Channel or a dict with exactly the keys "h_tilde" and "h_rg"')
    channel.check(scenario)
    check_channel_snr(scenario, channel, 'options["channel"]', z_R)
    return channel


def reset_options(sampler: InstanceSampler) -> tuple[str, ...]:
    """The reset options of an env drawing its instances from ``sampler``."""
    if sampler.U is not None:
        return (*USERS_RESET_OPTIONS, "scenario") if sampler.pinnable else USERS_RESET_OPTIONS
    return RESET_OPTIONS if sampler.pinnable else RESET_OPTIONS[:2]


def check_options(options: Any, known: tuple[str, ...]) -> dict[str, Any]:
    """The reset options as a dict whose keys are all ``known``."""
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = unknown_keys(options, known, "reset options")
    if unknown:
        raise ValueError(f"unknown reset option(s): {', '.join(unknown)}; known: {', '.join(known)}")
    return options


def plan_reset(options: Mapping[str, Any], sampler: InstanceSampler, model: PhaseModel) -> ResetPlan:
    """Validate one flight's reset options completely before anything changes."""
    base = sampler.base
    pinned = sampler.check_pinned(options["scenario"]) if options.get("scenario") is not None else None
    value = options.get("channel")
    channel = None if value is None else channel_from_option(base, value, sampler.z_R_max)
    state = model.state_from_option(base, options["theta"]) if options.get("theta") is not None else None
    return ResetPlan(pinned, channel, state)


def start_flight(
    plan: ResetPlan, sampler: InstanceSampler, model: PhaseModel, rng: np.random.Generator
) -> tuple[Scenario, Channel, Any]:
    """The scenario, channel and phase state of a new flight: what ``plan`` fixes, the rest
    drawn from ``rng`` in this order (instance, channel, phase state)."""
    scenario = sampler.sample(rng, plan.pinned)
    channel = plan.channel if plan.channel is not None else draw_channel(scenario, rng)
    state = plan.state if plan.state is not None else model.draw(scenario, rng, channel)
    return scenario, channel, state
