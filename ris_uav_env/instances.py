"""Instance samplers: the scenario each flight of a variant is flown in.

A sampler draws a ``Scenario`` from the env's generator at every reset, before the channel.
``FixedInstance`` is the paper (one scenario, nothing drawn); ``UniformInstances`` is
``RisUavRandom-v0`` (flight time, user and RIS drawn uniformly from ``InstanceRanges``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ris_uav_env.registry import BACKENDS, get_factory, register_factory, unknown_keys
from ris_uav_env.scenario import Scenario


class InstanceSampler(ABC):
    """Draws the scenario of each flight around a fixed ``base``.

    Attributes:
        base: the scenario whose fields the instances share, except ``varying``.
        varying: the ``Scenario`` fields (derived ones included) that differ between instances.
        pinnable: the keys ``reset(options={"scenario": {...}})`` may fix.
        users, U: see below.
    """

    base: Scenario
    varying: tuple[str, ...] = ()
    pinnable: tuple[str, ...] = ()
    users: Any = None
    """The (U, 2) positions in m of the users every flight serves by TDMA, where they are
    fixed; None: the one user ``w_G`` of each instance, or users drawn per flight."""
    U: int | None = None
    """How many users a flight serves by TDMA (``multiuser.UserSampler``); None: the one user
    ``w_G`` of each instance."""

    @property
    def N_max(self) -> int:
        """The most slots an instance can have."""
        return self.base.N

    @property
    def z_R_max(self) -> float:
        """The highest RIS of the instances, m: the closest the UAV comes to it is z_U - z_R_max."""
        return self.base.z_R

    @property
    def set_per_flight(self) -> tuple[str, ...]:
        """``Scenario`` fields the sampler sets in every instance, whatever ``base`` holds: a
        keyword argument naming one would be ignored, so the variant refuses it."""
        return self.varying

    def check_pinned(self, pinned: Any) -> dict[str, Any]:
        """``pinned`` (the ``options["scenario"]`` value) as a dict, validated before any draw."""
        if not self.pinnable:
            raise ValueError('options["scenario"] is not available here: the scenario is fixed')
        if not isinstance(pinned, Mapping):
            raise ValueError('options["scenario"] must be a dict with keys among ' + ", ".join(self.pinnable))
        unknown = unknown_keys(pinned, self.pinnable, 'options["scenario"]')
        if unknown:
            raise ValueError(f'options["scenario"]: unknown field(s) {", ".join(unknown)}; pinnable: {self.pinnable}')
        return dict(pinned)

    @abstractmethod
    def sample(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> Scenario:
        """The scenario of the next flight, drawn from ``rng`` with ``pinned`` fields fixed."""


class FixedInstance(InstanceSampler):
    """Every flight in ``base``: the paper's ``RisUav-v0``. Draws nothing."""

    backends = BACKENDS

    def __init__(self, base: Scenario) -> None:
        self.base = base

    def sample(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> Scenario:
        return self.base


def _check_range(name: str, value: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} = {value!r}: expected a (low, high) pair") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"{name} = {value!r}: expected finite low <= high")
    return lo, hi


@dataclass(frozen=True)
class InstanceRanges:
    """The ranges ``RisUavRandom-v0`` draws its instances from (uniformly).

    Attributes:
        T: flight time, s, whole slots of ``delta_t`` in [low, high].
        x_G, y_G: user position, m.
        x_R: RIS reference element x, m (``y_R = 0``: the facade stays on the x axis).
        z_R: RIS altitude, m.
    """

    T: tuple[float, float] = (60.0, 740.0)
    x_G: tuple[float, float] = (-400.0, 400.0)
    y_G: tuple[float, float] = (-100.0, 150.0)
    x_R: tuple[float, float] = (-400.0, 400.0)
    z_R: tuple[float, float] = (20.0, 60.0)

    def __post_init__(self) -> None:
        for name in ("T", "x_G", "y_G", "x_R", "z_R"):
            object.__setattr__(self, name, _check_range(f"{name}_range", getattr(self, name)))

    def check(self, base: Scenario) -> None:
        """Raise ``ValueError`` unless every instance in the ranges is a valid scenario."""
        for T in self.T:
            slots = T / base.delta_t
            if abs(slots - round(slots)) > 1e-9:
                raise ValueError(f"T_range = {self.T}: the ends must be whole numbers of slots")
        base.replace(T=self.T[0], z_R=self.z_R[0])  # shortest flight, lowest RIS
        base.replace(T=self.T[1], z_R=self.z_R[1])  # longest flight, highest RIS

    def contains(self, scenario: Scenario) -> str | None:
        """The first pinned field of ``scenario`` outside the ranges, or None."""
        values = {
            "T": scenario.T,
            "x_G": scenario.w_G[0],
            "y_G": scenario.w_G[1],
            "x_R": scenario.w_R[0],
            "z_R": scenario.z_R,
        }
        for name, value in values.items():
            lo, hi = getattr(self, name)
            if not lo <= value <= hi:
                return f"{name} = {value:g} lies outside its range [{lo:g}, {hi:g}]"
        if scenario.w_R[1] != 0.0:
            return f"w_R = {scenario.w_R}: the RIS facade is on the x axis (y_R = 0)"
        return None

    def middle(self) -> dict[str, Any]:
        """The instance at the centre of every range, as pinnable fields."""
        mid = {name: 0.5 * (lo + hi) for name, (lo, hi) in vars(self).items()}
        return {"T": self.T[0], "w_G": (mid["x_G"], mid["y_G"]), "w_R": (mid["x_R"], 0.0), "z_R": mid["z_R"]}


PINNABLE = ("T", "w_G", "w_R", "z_R")


class UniformInstances(InstanceSampler):
    """``RisUavRandom-v0``'s instances: T (whole slots), w_G, x_R and z_R uniform in ``ranges``.

    The draw order from the generator is T, x_G, y_G, x_R, z_R; pinned fields are drawn too
    (and then replaced), so pinning one field leaves the others' draws unchanged.
    """

    backends = BACKENDS

    varying = ("T", "N", "w_G", "w_R", "z_R")
    pinnable = PINNABLE

    def __init__(self, base: Scenario, ranges: InstanceRanges) -> None:
        ranges.check(base)
        self.base = base
        self.ranges = ranges
        self._longest = base.replace(T=ranges.T[1])

    @property
    def N_max(self) -> int:
        return self._longest.N

    @property
    def z_R_max(self) -> float:
        return self.ranges.z_R[1]

    def check_pinned(self, pinned: Any) -> dict[str, Any]:
        pinned = super().check_pinned(pinned)
        # The middle instance with the pinned fields: valid here means valid with any draw,
        # because ``ranges.check`` has validated the extremes of the other fields.
        try:
            scenario = self.base.replace(**{**self.ranges.middle(), **pinned})
        except ValueError as exc:
            raise ValueError(f'options["scenario"]: {exc}') from exc
        problem = self.ranges.contains(scenario)
        if problem is not None:
            raise ValueError(f'options["scenario"]: {problem}')
        return pinned

    def sample(self, rng: np.random.Generator, pinned: Mapping[str, Any] | None = None) -> Scenario:
        r = self.ranges
        delta_t = self.base.delta_t
        T = float(rng.integers(round(r.T[0] / delta_t), round(r.T[1] / delta_t) + 1)) * delta_t
        x_G, y_G, x_R, z_R = (rng.uniform(*getattr(r, name)) for name in ("x_G", "y_G", "x_R", "z_R"))
        drawn = {"T": T, "w_G": (x_G, y_G), "w_R": (x_R, 0.0), "z_R": z_R}
        return self.base.replace(**{**drawn, **(pinned or {})})


def paper_instance(base: Scenario) -> FixedInstance:
    """The paper's fixed scenario (``RisUav-v0``)."""
    return FixedInstance(base)


def random_instances(
    base: Scenario,
    T_range: tuple[float, float] = (60.0, 740.0),
    x_G_range: tuple[float, float] = (-400.0, 400.0),
    y_G_range: tuple[float, float] = (-100.0, 150.0),
    x_R_range: tuple[float, float] = (-400.0, 400.0),
    z_R_range: tuple[float, float] = (20.0, 60.0),
) -> UniformInstances:
    """The sampler of ``RisUavRandom-v0`` from its keyword arguments (ranges in s and m)."""
    ranges = InstanceRanges(T=T_range, x_G=x_G_range, y_G=y_G_range, x_R=x_R_range, z_R=z_R_range)
    return UniformInstances(base, ranges)


SamplerFactory = Callable[..., InstanceSampler]
"""``factory(base, **kwargs) -> InstanceSampler``: its keyword arguments are the setting's own env
arguments (``T_range``, ``users``, ...)."""

SAMPLERS: dict[str, SamplerFactory] = {}
"""The registry: sampler name -> factory (``users`` and ``random-users`` in ``multiuser``)."""


def register_sampler(name: str, factory: SamplerFactory) -> SamplerFactory:
    """Add ``factory`` under ``name``; a name taken by another factory raises."""
    return register_factory(SAMPLERS, name, factory, "instance sampler")


def get_sampler(sampler: str | SamplerFactory) -> SamplerFactory:
    """The registered factory of that name (a callable is returned as it is)."""
    return get_factory(SAMPLERS, sampler, "instance sampler")


register_sampler("paper", paper_instance)
register_sampler("random", random_instances)
