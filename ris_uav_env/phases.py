"""RIS phase models: how the phases of each slot are chosen, and the SNR they give.

A phase model is one object in ``PHASE_MODELS``, looked up by name everywhere a phase mode
is accepted: the single and vector envs, ``average_rate``, ``draw_flight`` and the
baselines' ``compare``. An unknown name raises ``ValueError`` in all of them. Adding a
model means subclassing ``PhaseModel`` and calling ``register_phase_model``; nothing else
changes.

Built in:

* ``"optimal"``: eq. (12), every reflected path aligned with the direct one; the SNR is the
  closed form of eq. (13), which needs only the gains A and B.
* ``"random"``: i.i.d. uniform phases on [0, 2 pi), drawn once per flight after the channel
  (the no-passive-beamforming benchmarks HT/NPB and T/NPB); SNR of eq. (5) in full.
* ``"zero"``: every phase 0; SNR of eq. (5).
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env.channel import (
    Channel,
    check_trajectory,
    distances,
    draw_channel,
    gains_of,
    optimal_phases,
    rate,
    snr_aligned,
    snr_full,
)
from ris_uav_env.registry import lookup
from ris_uav_env.scenario import Scenario

SnrFunction = Callable[[Any, Any, Any, Any], Any]
"""``snr(x, y, d_UG, d_UR)``: the linear SNR of the slots at positions (x, y) in m, whose
distances d_UG and d_UR (m) the caller has already computed."""


class PhaseModel(ABC):
    """How the RIS phases of a slot are set. One instance serves every env and baseline.

    ``state`` is what the model draws once per flight (e.g. the random phase vector), or
    None. In a batch of K flights it is stacked along a leading axis.
    """

    name: str
    """The ``phase_mode`` string that selects this model."""

    def draw(self, scenario: Scenario, rng: np.random.Generator) -> Any:
        """The per-flight state, drawn from ``rng`` right after the channel; None by default."""
        return None

    def state_from_option(self, scenario: Scenario, value: Any) -> Any:
        """The state given by ``reset(options={"theta": value})``; models without one refuse."""
        raise ValueError(f'options["theta"] applies only with phase_mode="random", not {self.name!r}')

    def observed(self, channel: Any, state: Any) -> Any:
        """The channel the agent's observation may read (a ``Channel`` or ``ChannelBatch``):
        the true one by default; a model of imperfect CSI returns its estimate, so that
        nothing in the observation leaks the true channel."""
        return channel

    def require_state(self, scenario: Scenario, state: Any) -> Any:
        """``state`` checked for ``average_rate``; None is fine for stateless models."""
        return state

    @abstractmethod
    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        """Phases theta_i of the slots at (x, y), rad, shape ``x.shape + (M,)``."""

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        """The SNR function of one flight (or a batch: ``channel`` a ``ChannelBatch``).

        Default: eq. (5) with ``phases``. Override when a closed form is faster. A partial of
        a module function, not a closure, so that envs pickle."""
        return functools.partial(_snr_of_phases, self, scenario, channel, state)


def _snr_of_phases(
    model: PhaseModel, scenario: Any, channel: Any, state: Any, x: Any, y: Any, d_UG: Any, d_UR: Any
) -> Any:
    return snr_full(scenario, channel, x, y, model.phases(scenario, channel, x, y, state))


def _snr_aligned_at(scenario: Any, A: Any, B: Any, x: Any, y: Any, d_UG: Any, d_UR: Any) -> Any:
    return snr_aligned(scenario, A, B, d_UG, d_UR)


class OptimalPhases(PhaseModel):
    """Eq. (12): theta_i = arg(h_tilde) + arg(h_RG,i) + 2 pi d/lambda (i-1) phi_UR[n]."""

    name = "optimal"

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return optimal_phases(scenario, channel, x, y)

    def bind(self, scenario: Any, channel: Any, state: Any) -> SnrFunction:
        # Eq. (13) equals eq. (5) with these phases and costs O(1) per slot instead of O(M).
        A, B = gains_of(scenario, channel.h_tilde, channel.h_rg)
        if np.ndim(A) == 0:
            # Python floats keep the single env on ``math`` speed (see ``_xp``).
            A, B = float(A), float(B)
        return functools.partial(_snr_aligned_at, scenario, A, B)


class RandomPhases(PhaseModel):
    """i.i.d. uniform phases on [0, 2 pi), drawn once per flight (the NPB benchmarks), rad."""

    name = "random"

    def draw(self, scenario: Scenario, rng: np.random.Generator) -> NDArray[np.float64]:
        return draw_random_phases(scenario.M, rng)

    def state_from_option(self, scenario: Scenario, value: Any) -> NDArray[np.float64]:
        try:
            theta = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'options["theta"] must be a real vector of shape ({scenario.M},)') from exc
        if theta.shape != (scenario.M,) or not np.all(np.isfinite(theta)):
            raise ValueError(
                f'options["theta"] must be a finite vector of shape ({scenario.M},), got shape {theta.shape}'
            )
        return theta

    def require_state(self, scenario: Scenario, state: Any) -> NDArray[np.float64]:
        if state is None:
            raise ValueError('phase_mode="random" needs the phase vector theta (M,), e.g. from draw_flight')
        theta = np.asarray(state, dtype=float)
        if theta.shape != (scenario.M,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be a finite vector of shape ({scenario.M},), got shape {theta.shape}")
        return theta

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return np.broadcast_to(state, (*np.shape(x), scenario.M)) if np.ndim(state) == 1 else state


class ZeroPhases(PhaseModel):
    """Every phase 0 rad: the RIS as an unconfigured reflector."""

    name = "zero"

    def phases(self, scenario: Any, channel: Any, x: ArrayLike, y: ArrayLike, state: Any) -> NDArray[np.float64]:
        return np.zeros((*np.shape(x), scenario.M))


PHASE_MODELS: dict[str, PhaseModel] = {}
"""The registry: phase mode name -> model."""


def register_phase_model(model: PhaseModel) -> PhaseModel:
    """Add ``model`` under ``model.name``; a name already taken by another model raises."""
    if not isinstance(model, PhaseModel):
        raise ValueError(f"{model!r} is not a PhaseModel")
    existing = PHASE_MODELS.get(model.name)
    if existing is not None and type(existing) is not type(model):
        raise ValueError(f"phase mode {model.name!r} is already registered as {type(existing).__name__}")
    PHASE_MODELS[model.name] = model
    return model


def phase_model(phase_mode: str | PhaseModel) -> PhaseModel:
    """The registered model of ``phase_mode`` (a model is returned as it is).

    Raises:
        ValueError: naming ``phase_mode`` and the known modes, when it is not registered.
    """
    return lookup(PHASE_MODELS, phase_mode, "phase_mode", PhaseModel)


for _model in (OptimalPhases(), RandomPhases(), ZeroPhases()):
    register_phase_model(_model)

PHASE_MODES: tuple[str, ...] = tuple(PHASE_MODELS)
"""The built-in phase modes; ``PHASE_MODELS`` also holds any registered later."""


def draw_random_phases(M: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """i.i.d. uniform phases on [0, 2 pi), drawn once per flight (the NPB benchmarks), rad."""
    return rng.uniform(0.0, 2 * np.pi, size=M)


def draw_flight(scenario: Scenario, seed: int | None, phase_mode: str | PhaseModel = "optimal") -> tuple[Channel, Any]:
    """The channel, and the phase model's per-flight state (the random phases in "random"
    mode, None otherwise), that ``reset(seed=seed)`` of ``RisUavEnv(phase_mode=phase_mode)``
    draws: the same numbers, from the same stream."""
    model = phase_model(phase_mode)
    rng = np.random.default_rng(seed)
    channel = draw_channel(scenario, rng)
    return channel, model.draw(scenario, rng)


def slot_snr(
    scenario: Scenario,
    channel: Channel,
    x: ArrayLike,
    y: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> Any:
    """SNR of each slot at positions (x, y) under ``phase_mode``, linear (eq. 13 for the
    optimal phases, eq. 5 otherwise); ``theta`` is the model's per-flight state."""
    model = phase_model(phase_mode)
    state = model.require_state(scenario, theta)
    d_UG, d_UR = distances(scenario, x, y)
    return model.bind(scenario, channel, state)(x, y, d_UG, d_UR)


def slot_rates(
    scenario: Scenario,
    channel: Channel,
    trajectory: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> NDArray[np.float64]:
    """Rate R_UG[n] of each slot n = 1..N of ``trajectory`` (N, 2) in m, bps/Hz (eq. 7)."""
    model = phase_model(phase_mode)
    channel.check(scenario)
    q = check_trajectory(scenario, trajectory)
    return rate(slot_snr(scenario, channel, q[:, 0], q[:, 1], model, theta))


def average_rate(
    scenario: Scenario,
    channel: Channel,
    trajectory: ArrayLike,
    phase_mode: str | PhaseModel = "optimal",
    theta: Any = None,
) -> float:
    """Average achievable rate R-bar of eq. (8) of ``trajectory`` (N, 2) in m, bps/Hz.

    Every comparison in the project goes through this function. ``theta`` is the phase
    model's per-flight state: the phase vector (M,) in rad for ``phase_mode="random"``.
    """
    return float(np.mean(slot_rates(scenario, channel, trajectory, phase_mode, theta)))
