"""One comparison path: every method, learned or not, scored on identical channel draws (the
method library, below the settings table; ``ris-uav compare``, the report of any setting's
baselines, is ``agents.compare``).

A *method* maps ``(scenario, channel)`` to a trajectory; ``compare`` scores each one with
``ris_uav_env.average_rate`` (eq. 8) under the method's phase mode, so R-bar is computed in
one place for the SCA, the heuristic, T/NPB and any policy flying ``RisUavEnv``.

>>> from ris_uav_env import Scenario, draw_flight
>>> from baselines.compare import compare, paper_methods
>>> sc = Scenario(T=60)
>>> channel, theta = draw_flight(sc, seed=0, phase_mode="random")
>>> results = compare(sc, channel, paper_methods(), theta=theta)
>>> results["JT&PB"].average_rate > results["HT/PB"].average_rate
True
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import registry
from numpy.typing import NDArray

from baselines import heuristic
from baselines.bounds import upper_bound
from baselines.feasibility import check_feasible
from ris_uav_env.channel import Channel
from ris_uav_env.phases import average_rate, draw_flight, phase_model
from ris_uav_env.rollout import fly
from ris_uav_env.scenario import Scenario, field_names

UPPER_BOUND = "upper bound"
"""Key of the upper bound in ``compare_with_bound``'s result."""


@runtime_checkable
class Method(Protocol):
    """A trajectory design scored by ``compare``.

    ``phase_mode`` is how the RIS phases are set along the trajectory: "optimal" (eq. 12),
    "random" (i.i.d. uniform, once per flight: the NPB benchmarks) or "zero".
    """

    name: str
    phase_mode: str

    def trajectory(self, scenario: Scenario, channel: Channel) -> NDArray[np.float64]:
        """The trajectory (N, 2) in m that the method flies for this channel."""
        ...


@dataclass(frozen=True)
class MethodResult:
    """R-bar of one method on one channel draw.

    Attributes:
        name: the method's name.
        phase_mode: the phase mode R-bar was computed with.
        average_rate: R-bar of eq. (8), bps/Hz, from ``ris_uav_env.average_rate``.
        trajectory: the flown trajectory, (N, 2) in m.
        wall_time_s: time the method took to produce the trajectory, s.
    """

    name: str
    phase_mode: str
    average_rate: float
    trajectory: NDArray[np.float64]
    wall_time_s: float


@dataclass
class ScaMethod:
    """JT&PB: the SCA trajectory of Algorithm 1 with the phases of eq. (12)."""

    name: str = "JT&PB"
    phase_mode: str = "optimal"
    options: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the solver's ``solve``."""
    last_result: Any = field(default=None, repr=False)
    """The ``ScaResult`` of the latest call (iterations, status, timing)."""
    solver: str = "sca"
    """The module of ``baselines`` whose ``solve(scenario, channel, **options)`` designs the trajectory."""

    def trajectory(self, scenario: Scenario, channel: Channel) -> NDArray[np.float64]:
        solve = importlib.import_module(f"baselines.{self.solver}").solve
        self.last_result = solve(scenario, channel, **self.options)
        return self.last_result.trajectory


@dataclass
class NpbMethod(ScaMethod):
    """T/NPB: the trajectory optimised without passive beamforming (``baselines.npb``),
    flown with random phases."""

    name: str = "T/NPB"
    phase_mode: str = "random"
    solver: str = "npb"


@dataclass
class HeuristicMethod:
    """HT/PB (``phase_mode="optimal"``) or HT/NPB (``"random"``): the heuristic trajectory."""

    name: str = "HT/PB"
    phase_mode: str = "optimal"

    def trajectory(self, scenario: Scenario, channel: Channel) -> NDArray[np.float64]:
        return heuristic.trajectory(scenario)


@dataclass
class EnergyMethod:
    """An energy-efficiency design of ``baselines.energy``: Dinkelbach-SCA (``solver="dinkelbach"``)
    or one of its heuristics (``baselines.energy.HEURISTICS``: "straight", "hover", "loiter"),
    under the scenario's acceleration bound ``a_max``. ``compare`` scores its R-bar; its energy
    efficiency is ``last_result.energy_efficiency`` (``baselines.energy.efficiency``)."""

    name: str = "Dinkelbach-SCA"
    phase_mode: str = "optimal"
    solver: str = "dinkelbach"
    options: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of ``baselines.energy.dinkelbach_sca`` (or of the heuristic)."""
    last_result: Any = field(default=None, repr=False)
    """The ``EnergyResult`` of the latest call."""

    def trajectory(self, scenario: Scenario, channel: Channel) -> NDArray[np.float64]:
        from baselines import energy

        design = energy.dinkelbach_sca if self.solver == "dinkelbach" else energy.HEURISTICS[self.solver]
        self.last_result = design(scenario, channel, a_max=scenario.a_max, **self.options)
        return self.last_result.trajectory


@dataclass
class FlightMethod:
    """A design of a multi-user flight (``baselines.multiuser.Flight``): ``solver`` names the
    function of ``module`` (default ``baselines.multiuser``: ``bcd_sca``, ``hover_heuristic``) that
    returns its ``MultiUserResult`` (trajectory, schedule, min rate of the served users); for
    several UAVs, ``baselines.multi_uav_bcd`` (``bcd_sca``, ``heuristic`` of a ``Draw``)."""

    name: str
    solver: str
    phase_mode: str = "optimal"
    module: str = "baselines.multiuser"

    def design(self, flight: Any) -> Any:
        return getattr(importlib.import_module(self.module), self.solver)(flight)


class PolicyMethod:
    """A policy flying the environment it was trained on: any object with SB3's
    ``predict(obs, deterministic=True)`` returning ``(action, state)``.

    ``env_id`` is any registered id (default ``RisUav-v0``), made with ``env_kwargs`` and
    ``phase_mode``. The env is reset with ``options={"channel": channel}``; where its variant
    draws instances (``RisUavRandom-v0``, a generalist) the instance is pinned too, through
    ``options={"scenario": {...}}`` with the sampler's pinnable fields, and the other fields
    of ``scenario`` must be those of the env's base scenario. The trajectory is
    ``info["trajectory"]`` of the last step. A phase model with a per-flight state (random
    phases) would need that state, which a method does not receive: the env draws its own.
    Under imperfect CSI ``compare`` hands methods the estimate, which this method would
    install as the true channel, so a policy of a CSI env is not scored correctly here.
    """

    def __init__(
        self,
        policy: Any,
        name: str = "policy",
        deterministic: bool = True,
        env_id: str = "RisUav-v0",
        env_kwargs: dict[str, Any] | None = None,
        phase_mode: str = "optimal",
    ) -> None:
        if not callable(getattr(policy, "predict", None)):
            raise ValueError(f"policy {policy!r} has no predict(obs, deterministic=...) method")
        if env_id not in registry:
            raise ValueError(f"env_id = {env_id!r} is not registered (import its package first)")
        phase_model(phase_mode)
        self.policy = policy
        self.name = name
        self.phase_mode = phase_mode
        self.deterministic = deterministic
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})

    def _env_and_options(self, scenario: Scenario, channel: Channel) -> tuple[Any, dict[str, Any]]:
        env = gym.make(self.env_id, phase_mode=self.phase_mode, **self.env_kwargs).unwrapped
        if not env.sampler.pinnable and env.sampler.base != scenario:
            # A variant of one fixed instance (``RisUav-v0``) flies the given scenario itself.
            own = {k: v for k, v in self.env_kwargs.items() if k not in field_names()}
            env = gym.make(self.env_id, phase_mode=self.phase_mode, scenario=scenario, **own).unwrapped
        sampler = env.sampler
        options: dict[str, Any] = {"channel": channel}
        pinned = {name: getattr(scenario, name) for name in sampler.pinnable}
        if pinned:
            options["scenario"] = pinned
        if sampler.base.replace(**pinned) != scenario:
            raise ValueError(
                f"{self.name}: the scenario differs from the {self.env_id} instances"
                f" beyond the pinnable fields {sampler.pinnable}"
            )
        return env, options

    def trajectory(self, scenario: Scenario, channel: Channel) -> NDArray[np.float64]:
        env, options = self._env_and_options(scenario, channel)
        flight = fly(self.policy, env, options=options, deterministic=self.deterministic)
        return np.asarray(flight.info["trajectory"], dtype=float)


def paper_methods(**sca_options: Any) -> list[Method]:
    """The four curves of the paper's Fig. 3: JT&PB, T/NPB, HT/PB and HT/NPB."""
    return [
        ScaMethod(options=dict(sca_options)),
        NpbMethod(options=dict(sca_options)),
        HeuristicMethod("HT/PB", "optimal"),
        HeuristicMethod("HT/NPB", "random"),
    ]


def compare(
    scenario: Scenario,
    channel: Channel,
    methods: Iterable[Method],
    theta: NDArray[np.float64] | None = None,
) -> dict[str, MethodResult]:
    """R-bar of every method on the same channel, keyed by method name.

    ``theta`` is the phase model's per-flight state, required when a method's model has one
    (``PhaseModel.needs_state``): the random phase vector (M,) in rad for
    ``phase_mode="random"``, the estimation error (M + 1,) under imperfect CSI; take it from
    ``ris_uav_env.draw_flight(scenario, seed, phase_mode)`` to match ``env.reset(seed=seed)``.

    Each method designs its trajectory from what its phase model lets it know,
    ``model.observed(channel, theta)`` (the true channel, or the estimate under imperfect
    CSI), and is scored on the true channel.
    """
    channel.check(scenario)
    results: dict[str, MethodResult] = {}
    for method in methods:
        if method.name in results:
            raise ValueError(f"two methods are named {method.name!r}")
        try:
            model = phase_model(method.phase_mode)
        except ValueError as exc:
            raise ValueError(f"method {method.name!r}: {exc}") from exc
        if model.needs_state and theta is None:
            raise ValueError(
                f"method {method.name!r}: phase mode {model.name!r} needs its per-flight state: pass theta"
                " (e.g. from draw_flight)"
            )
        phases = theta if model.needs_state else None
        known = model.observed(channel, phases) if model.needs_state else channel
        start = time.perf_counter()
        q = np.asarray(method.trajectory(scenario, known), dtype=float)
        elapsed = time.perf_counter() - start
        # A trajectory outside constraint (1) would score rates no flight can reach.
        check_feasible(scenario, q, f"method {method.name!r}'s trajectory")
        rate = average_rate(scenario, channel, q, model, phases)
        results[method.name] = MethodResult(method.name, model.name, rate, q, elapsed)
    return results


def compare_with_bound(
    scenario: Scenario,
    channel: Channel,
    methods: Iterable[Method],
    theta: NDArray[np.float64] | None = None,
) -> tuple[dict[str, MethodResult], float]:
    """``compare`` plus ``baselines.bounds.upper_bound``: no feasible trajectory beats the
    bound with any phases, so ``rate / bound`` certifies how close a method is to optimal."""
    return compare(scenario, channel, methods, theta), upper_bound(scenario, channel)


def compare_seed(scenario: Scenario, seed: int, methods: Iterable[Method]) -> tuple[dict[str, MethodResult], float]:
    """``compare_with_bound`` on the draw of ``env.reset(seed=seed)``; random-phase methods
    use the phases ``RisUavEnv(phase_mode="random").reset(seed=seed)`` draws."""
    channel, theta = draw_flight(scenario, seed, "random")
    return compare_with_bound(scenario, channel, methods, theta)
