"""Observation models: what an agent sees, behind one interface for every env and variant.

An ``ObservationModel`` names its entries, derives its ``Box`` from per-entry bounds, and
splits its entries into those fixed for a flight (``CONSTANT``, computed once per reset by
``bind``) and those that change every slot (``DYNAMIC``). The single env asks for all
entries in order; the vector env writes the constant columns once per flight and the
dynamic ones every step. Floats in, floats out; arrays in, arrays out.

* ``PaperObservation``: the 6 entries of ``RisUav-v0``.
* ``InstanceObservation``: the 18 entries of ``RisUavRandom-v0`` (geometry and landmark rates).
"""

from __future__ import annotations

import operator
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces

from ris_uav_env._xp import is_jax, namespace, ops, over, power
from ris_uav_env.channel import distances, gains_of, hover_rate, rate, rg_distance
from ris_uav_env.registry import BACKENDS, get_factory, register_factory
from ris_uav_env.scenario import Scenario

_TINY_AMPLITUDE = 1e-300


class FlightConstants(NamedTuple):
    """What an observation may read of one flight's channel (floats, or arrays over K flights).

    Attributes:
        A, B: the amplitudes of eq. (13), A = sqrt(rho) |h_tilde|, B = sqrt(rho) sum_i |h_RG,i|.
        h_abs, g_mean: ``channel_features``, both in [0, 1).
    """

    A: Any
    B: Any
    h_abs: Any
    g_mean: Any


def length_scale(scenario: Scenario) -> float:
    """Length L that positions are divided by: half of |qF - q0| (500 m in the paper), m."""
    return max(0.5 * scenario.span, scenario.D)


def centre(scenario: Scenario) -> tuple[float, float]:
    """Midpoint of q0 and qF, the origin of the observed position, m."""
    return 0.5 * (scenario.q_0[0] + scenario.q_F[0]), 0.5 * (scenario.q_0[1] + scenario.q_F[1])


def channel_features(scenario: Any, h_tilde: Any, h_rg: Any) -> tuple[Any, Any]:
    """A and B of eq. (13), normalised and mapped one-to-one onto [0, 1) by ``c / (1 + c)``.

    ``c_A = |h_tilde| = A / sqrt(rho)`` and ``c_B = mean_i |h_RG,i| / sqrt(rho d_RG^-alpha)``
    ``= B / (sqrt(rho) M sqrt(rho d_RG^-alpha))`` are both about 1 for a typical draw; the
    map keeps the Box finite for any installed channel. Broadcasts over a leading batch axis.
    """
    xp = namespace(h_tilde, h_rg)
    los_amplitude = xp.sqrt(scenario.rho * rg_distance(scenario) ** -scenario.alpha)
    c_A = xp.abs(h_tilde)
    c_B = xp.mean(xp.abs(h_rg), axis=-1) / los_amplitude
    return c_A / (1.0 + c_A), c_B / (1.0 + c_B)


def flight_constants(scenario: Any, h_tilde: Any, h_rg: Any) -> FlightConstants:
    """``FlightConstants`` of one channel (Python floats) or of a batch sharing ``scenario``."""
    A, B = gains_of(scenario, h_tilde, h_rg)
    h_abs, g_mean = channel_features(scenario, h_tilde, h_rg)
    if np.ndim(A) == 0 and not is_jax(A):
        return FlightConstants(float(A), float(B), float(h_abs), float(g_mean))
    return FlightConstants(A, B, h_abs, g_mean)


class ObservationModel(ABC):
    """The observation of one variant. Subclasses set ``names``, ``CONSTANT``, ``DYNAMIC``
    and ``bounds`` and implement ``bind``, ``constant_features`` and ``dynamic_features``."""

    names: tuple[str, ...]
    """One name per entry, in order."""
    CONSTANT: tuple[int, ...]
    """Entries fixed for a flight: ``constant_features``, in this order."""
    DYNAMIC: tuple[int, ...]
    """Entries that change with q[n] and k: ``dynamic_features``, in this order."""

    def __init__(self, bounds: list[tuple[float, float]]) -> None:
        if sorted(self.CONSTANT + self.DYNAMIC) != list(range(len(self.names))) or len(bounds) != len(self.names):
            raise ValueError(f"{type(self).__name__}: CONSTANT, DYNAMIC and bounds must cover the entries once")
        low, high = np.array(bounds, dtype=np.float32).T
        self.space = spaces.Box(low=low, high=high, dtype=np.float32)
        order = self.DYNAMIC + self.CONSTANT
        # Picks entries 0..n-1 out of (*dynamic, *constant); None when that is already the order.
        self._in_order = None if list(order) == sorted(order) else operator.itemgetter(*np.argsort(order).tolist())

    @abstractmethod
    def bind(self, scenario: Any, flight: FlightConstants) -> None:
        """Use this flight's (or batch's) scenario and channel constants from now on."""

    @abstractmethod
    def constant_features(self) -> tuple[Any, ...]:
        """Entries ``CONSTANT`` of the bound flight."""

    @abstractmethod
    def dynamic_features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        """Entries ``DYNAMIC`` at q[n] = (x, y) in m, with ``k`` slots left (the current one
        included: N at reset, 1 in slot N, 0 in the terminal observation)."""

    def features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        """All entries, in order."""
        entries = (*self.dynamic_features(x, y, k), *self.constant_features())
        return entries if self._in_order is None else self._in_order(entries)


class _Kinematics:
    """Position, time left and slack to qF (entries 0-3 of both built-in models).

    The time left is ``k / N_scale``; the slack ``k D - |q - qF|`` is how far the UAV may
    still stray from the path that reaches qF just in time: eq. (1b) needs
    ``|q[n] - qF| <= (N - n + 1) D``, so the slack is >= 0 during a flight and >= -D in the
    terminal observation.
    """

    def __init__(self, scenario: Scenario, N_scale: int) -> None:
        self.L = length_scale(scenario)
        self.c_x, self.c_y = centre(scenario)
        self.x_F, self.y_F = scenario.q_F
        self.D = scenario.D
        self.N = N_scale

    def features(self, x: Any, y: Any, k: Any) -> tuple[Any, Any, Any, Any]:
        L = self.L
        to_F = ops(x).sqrt((x - self.x_F) ** 2 + (y - self.y_F) ** 2)
        return (x - self.c_x) / L, (y - self.c_y) / L, k / self.N, (k * self.D - to_F) / L

    def bounds(self, N: int) -> list[tuple[float, float]]:
        """Every reachable position lies in the ellipse with foci q0 and qF and major axis
        N D, so ``|q - centre| <= N D / 2``; one slot of margin is added."""
        reach = (0.5 * N * self.D + self.D) / self.L
        return [(-reach, reach), (-reach, reach), (0.0, 1.0), (-2 * self.D / self.L, N * self.D / self.L)]


class PaperObservation(ObservationModel):
    """The 6 entries of ``RisUav-v0``: position, time left, slack to qF (``DYNAMIC``) and the
    two channel gains (``CONSTANT``); the env's docstring (``RisUavEnv``) tables them with
    their bounds. With the optimal phases the rate depends on the channel only through A
    and B of eq. (13), which entries 4-5 fix; so the observation is Markov.
    """

    backends = BACKENDS

    names = ("x", "y", "time_left", "slack", "gain_A", "gain_B")
    DYNAMIC = (0, 1, 2, 3)
    CONSTANT = (4, 5)

    def __init__(self, scenario: Scenario, N_scale: int | None = None) -> None:
        kin = self._kinematics = _Kinematics(scenario, scenario.N if N_scale is None else N_scale)
        super().__init__([*kin.bounds(scenario.N), (0.0, 1.0), (0.0, 1.0)])
        self._L, self._c_x, self._c_y, self._x_F, self._y_F, self._D, self._N = (
            kin.L,
            kin.c_x,
            kin.c_y,
            kin.x_F,
            kin.y_F,
            kin.D,
            kin.N,
        )
        self._constant: tuple[Any, ...] = (0.0, 0.0)

    def bind(self, scenario: Any, flight: FlightConstants) -> None:
        self._constant = (flight.h_abs, flight.g_mean)

    def constant_features(self) -> tuple[Any, ...]:
        return self._constant

    def dynamic_features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        return self._kinematics.features(x, y, k)

    def features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        # The single env's hot path: ``_Kinematics.features`` inlined on attributes of this
        # object (a call and ten attribute loads of another object are a tenth of the step).
        L = self._L
        to_F = ops(x).sqrt((x - self._x_F) ** 2 + (y - self._y_F) ** 2)
        h_abs, g_mean = self._constant
        return ((x - self._c_x) / L, (y - self._c_y) / L, k / self._N, (k * self._D - to_F) / L, h_abs, g_mean)


class InstanceObservation(ObservationModel):
    """Observation of ``RisUav-v0`` extended with the instance's geometry, one Box for all T.

    | Index | Observation                             | Unit |
    |-------|-----------------------------------------|------|
    | 0, 1  | (q[n] - c) / L                          | -    |
    | 2     | k / N_max, time left in slots           | -    |
    | 3     | (k D - \\|q[n] - qF\\|) / L, slack        | -    |
    | 4, 5  | (w_G - q[n]) / L, the user seen from the UAV | - |
    | 6, 7  | (w_R - q[n]) / L, the RIS seen from the UAV  | - |
    | 8     | z_R / z_U                               | -    |
    | 9, 10 | the channel gains of ``RisUav-v0`` (entries 4, 5) | - |
    | 11    | RIS share of the received amplitude at q[n]: (B / d_UR) / (A d_UG^(-kappa/2) + B / d_UR) | - |
    | 12    | r / (1 + r), r the rate of slot n at q[n] (eq. 13), bps/Hz | - |
    | 13    | r_G / (1 + r_G), r_G the rate when hovering above the user w_G | - |
    | 14    | r_R / (1 + r_R), r_R the rate when hovering above the RIS w_R | - |
    | 15    | r_R / (r_G + r_R), which landmark is better, scale-free | - |
    | 16    | entry 11 at w_G, the RIS share of the amplitude above the user | - |
    | 17    | entry 11 at w_R, the RIS share of the amplitude above the RIS | - |

    ``N_max`` is the longest flight of the ranges; with the geometry in the observation,
    entry 10 (normalised by the instance's own R-G path loss) fixes B, so it is Markov.
    Entries 11-17 are functions of the others; they tell the policy directly which link
    dominates where it is and at the two landmarks (the best hover point lies on the
    segment between them), which across random geometries is hard to infer from 0-10.
    The best hover point depends on the gains only through B / A (the rate grows with
    the amplitude), and entries 15-17 resolve that ratio even when both rates are tiny.
    """

    backends = BACKENDS

    names = (
        "x",
        "y",
        "time_left",
        "slack",
        "user_dx",
        "user_dy",
        "ris_dx",
        "ris_dy",
        "ris_height",
        "gain_A",
        "gain_B",
        "ris_share",
        "rate",
        "user_hover_rate",
        "ris_hover_rate",
        "ris_over_user",
        "user_ris_share",
        "ris_ris_share",
    )
    CONSTANT = (8, 9, 10, 13, 14, 15, 16, 17)
    DYNAMIC = (0, 1, 2, 3, 4, 5, 6, 7, 11, 12)

    def __init__(self, base: Scenario, ranges: Any, N_max: int) -> None:
        self.N_max = N_max
        self._kinematics = _Kinematics(base, N_max)
        L = self.L = self._kinematics.L
        c_x, c_y = centre(base)
        reach = 0.5 * N_max * base.D + base.D

        def rel(lo: float, hi: float, c: float) -> tuple[float, float]:
            return (lo - c - reach) / L, (hi - c + reach) / L

        super().__init__(
            [
                *self._kinematics.bounds(N_max),
                rel(*ranges.x_G, c_x),
                rel(*ranges.y_G, c_y),
                rel(*ranges.x_R, c_x),
                rel(0.0, 0.0, c_y),
                (ranges.z_R[0] / base.z_U, ranges.z_R[1] / base.z_U),
                *[(0.0, 1.0)] * 9,
            ]
        )
        self.bind(base, FlightConstants(0.0, 0.0, 0.0, 0.0))

    def bind(self, scenario: Any, flight: FlightConstants) -> None:
        self._scenario = scenario
        self._w_G = scenario.w_G
        self._w_R = scenario.w_R
        self._A = flight.A
        self._B = flight.B
        r_G, r_R = (hover_rate(scenario, flight.A, flight.B, point) for point in (scenario.w_G, scenario.w_R))
        s_G, s_R = (self._share_and_rate(*point)[0] for point in (scenario.w_G, scenario.w_R))
        ratio = r_R / ops(r_G).maximum(r_G + r_R, _TINY_AMPLITUDE)
        self._constant = (
            scenario.z_R / scenario.z_U,
            flight.h_abs,
            flight.g_mean,
            r_G / (1.0 + r_G),
            r_R / (1.0 + r_R),
            ratio,
            s_G,
            s_R,
        )

    def _share_and_rate(self, x: Any, y: Any) -> tuple[Any, Any]:
        """RIS share of the received amplitude at (x, y), from the two terms of eq. (13),
        and the rate there."""
        sc = self._scenario
        d_UG, d_UR = distances(sc, x, y)
        direct = self._A * power(d_UG, -0.5 * sc.kappa)
        reflected = over(self._B, d_UR)
        total = direct + reflected
        return reflected / ops(x).maximum(total, _TINY_AMPLITUDE), rate(sc.gamma0 * total * total)

    def constant_features(self) -> tuple[Any, ...]:
        return self._constant

    def dynamic_features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        L = self.L
        q_x, q_y, time_left, slack = self._kinematics.features(x, y, k)
        share, r = self._share_and_rate(x, y)
        return (
            q_x,
            q_y,
            time_left,
            slack,
            (self._w_G[0] - x) / L,
            (self._w_G[1] - y) / L,
            (self._w_R[0] - x) / L,
            (self._w_R[1] - y) / L,
            share,
            r / (1.0 + r),
        )


ObservationFactory = Callable[[Any], ObservationModel]
"""``factory(sampler) -> ObservationModel``: the observation of the flights ``sampler`` draws."""

OBSERVATIONS: dict[str, ObservationFactory] = {}
"""The registry: observation name -> factory (``users`` and ``random-users`` in ``multiuser``)."""


def register_observation(name: str, factory: ObservationFactory) -> ObservationFactory:
    """Add ``factory`` under ``name``; a name taken by another factory raises."""
    return register_factory(OBSERVATIONS, name, factory, "observation model")


def get_observation(observation: str | ObservationFactory) -> ObservationFactory:
    """The registered factory of that name (a callable is returned as it is)."""
    return get_factory(OBSERVATIONS, observation, "observation model")


def paper_observation(sampler: Any) -> PaperObservation:
    """The paper's 6 entries (``RisUav-v0``)."""
    return PaperObservation(sampler.base)


def instance_observation(sampler: Any) -> InstanceObservation:
    """The instance's 18 entries (``RisUavRandom-v0``): its sampler's ranges bound them."""
    return InstanceObservation(sampler.base, sampler.ranges, sampler.N_max)


register_observation("paper", paper_observation)
register_observation("instance", instance_observation)
