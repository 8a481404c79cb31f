"""Propulsion energy of a rotary-wing UAV (Zeng, Xu, Zhang, IEEE TWC 2019, eq. (12), Table I).

Eq. (12): at a steady horizontal speed V (m/s) the UAV draws

    P(V) = P0 (1 + 3 V^2 / U_tip^2)                                      blade profile
         + Pi (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2)          induced
         + (1/2) d0 rho s A V^3                                           parasite

watts, with P0 = (delta / 8) rho s A Omega^3 R^3, Pi = (1 + k) W^(3/2) / sqrt(2 rho A) and
v0 = sqrt(W / (2 rho A)), the mean rotor induced velocity in hover. With Table I's values,
P0 = 79.86 W, Pi = 88.63 W, v0 = 4.03 m/s; hovering draws P(0) = 168.48 W, the least power
is 125.99 W at 10.21 m/s, so with a fixed flight time loitering costs less than hovering.

Time slots: slot n (n = 1..N) flies from q[n] to q[n+1] with q[N+1] = q_F (the last move
lands on q_F, which constraint (1) keeps within one move), so its velocity is
``v[n] = (q[n+1] - q[n]) / delta_t``, its speed ``V[n] = |v[n]|`` and its energy
``E[n] = P(V[n]) delta_t``.

The model is for steady flight and ignores the energy of acceleration. An optimiser of a
time-slotted flight exploits that (it reverses every slot, zig-zagging at the least-power
speed), so energy objectives bound the acceleration, ``|v[n+1] - v[n]| <= a_max delta_t``
for n = 1..N-1 (the first move is free).

numpy only (the core layer).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import cached_property, partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env._xp import namespace, sqrt

ACCELERATION_TOLERANCE = 1e-9
"""Slack allowed on the acceleration bound for floating-point rounding, m/s (per slot)."""


@dataclass(frozen=True)
class RotaryWing:
    """The rotary-wing UAV's parameters of eq. (12); the defaults are Table I of Zeng et al. 2019.

    Attributes:
        W: aircraft weight, N.
        rho: air density, kg/m^3.
        R: rotor radius, m.
        A: rotor disc area, m^2.
        Omega: blade angular velocity, rad/s.
        U_tip: tip speed of the rotor blade, m/s.
        s: rotor solidity (blade area over disc area), dimensionless.
        d0: fuselage drag ratio, dimensionless.
        k: incremental correction factor to the induced power, dimensionless.
        delta: profile drag coefficient, dimensionless.

    Derived (read-only, computed once): ``P0`` and ``Pi`` (W), ``v0`` (m/s), and P(V) with
    these constants bound, ``scalar_power`` (a Python float V) and ``array_power`` (arrays).

    Raises:
        ValueError: naming the field, when a value is not a positive finite real number.
    """

    W: float = 20.0
    rho: float = 1.225
    R: float = 0.4
    A: float = 0.503
    Omega: float = 300.0
    U_tip: float = 120.0
    s: float = 0.05
    d0: float = 0.6
    k: float = 0.1
    delta: float = 0.012

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"RotaryWing.{f.name} = {value!r}: expected a real number")
            value = float(value)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RotaryWing.{f.name} = {value!r}: must be positive and finite")
            object.__setattr__(self, f.name, value)

    @cached_property
    def P0(self) -> float:
        """Blade profile power in hover, P0 = (delta / 8) rho s A Omega^3 R^3, W."""
        return self.delta / 8 * self.rho * self.s * self.A * self.Omega**3 * self.R**3

    @cached_property
    def Pi(self) -> float:
        """Induced power in hover, Pi = (1 + k) W^(3/2) / sqrt(2 rho A), W."""
        return (1 + self.k) * self.W**1.5 / math.sqrt(2 * self.rho * self.A)

    @cached_property
    def v0(self) -> float:
        """Mean rotor induced velocity in hover, v0 = sqrt(W / (2 rho A)), m/s."""
        return math.sqrt(self.W / (2 * self.rho * self.A))

    @cached_property
    def parasite(self) -> float:
        """Coefficient of the parasite power (1/2) d0 rho s A V^3, W s^3 / m^3."""
        return 0.5 * self.d0 * self.rho * self.s * self.A

    @cached_property
    def scalar_power(self) -> Callable[[float], float]:
        """P(V) of eq. (12) for a Python float V (m/s), W (``eq12`` with ``math.sqrt``)."""
        return eq12(*self._coefficients, math.sqrt)

    @cached_property
    def array_power(self) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
        """P(V) of eq. (12) for NumPy (or JAX) arrays V (m/s, each >= 0, unchecked), W (``eq12``)."""
        return eq12(*self._coefficients, sqrt)

    @property
    def _coefficients(self) -> tuple[float, float, float, float, float]:
        """``eq12``'s constants: P0, 3 P0 / U_tip^2, Pi, 1 / (2 v0^2), the parasite coefficient."""
        return self.P0, 3 * self.P0 / self.U_tip**2, self.Pi, 0.5 / self.v0**2, self.parasite


TABLE_I = RotaryWing()
"""Table I of Zeng et al. 2019."""


def induced_factor(V: ArrayLike, params: RotaryWing = TABLE_I) -> NDArray[np.float64]:
    """``y(V) = (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2)``, so the induced power is
    ``Pi y``; dimensionless, 1 in hover. ``y`` is the positive root of ``y^4 + y^2 V^2 / v0^2 = 1``
    (the slack of the convex reformulation in Zeng et al. 2019, Section III)."""
    # Eq. (12)'s function with only the induced term, of unit coefficient: exactly y.
    return eq12(0.0, 0.0, 1.0, 0.5 / params.v0**2, 0.0, np.sqrt)(_speeds(V))


def propulsion_power(V: ArrayLike, params: RotaryWing = TABLE_I) -> NDArray[np.float64]:
    """P(V) of eq. (12), W, at horizontal speeds ``V`` (m/s, any shape, each >= 0)."""
    return params.array_power(_speeds(V))


def eq12(
    P0: float, blade: float, Pi: float, half_over_v0_2: float, parasite: float, sqrt: Callable[[Any], Any]
) -> Callable[[Any], Any]:
    """P(V) of eq. (12) as a function of the speed V (m/s), W, with its constants bound:
    ``P0 + blade V^2 + Pi y(V) + parasite V^3`` with ``blade = 3 P0 / U_tip^2`` and
    ``y(V) = (sqrt(1 + x^2) - x)^(1/2)``, ``x = V^2 / (2 v0^2)`` (``half_over_v0_2 = 1 / (2 v0^2)``).
    For NumPy arrays (``sqrt = np.sqrt``) or Python floats (``math.sqrt``: the single env's step
    calls it every slot; ``RotaryWing.scalar_power`` and ``array_power`` cache both). A
    ``functools.partial``, so an env holding it pickles."""
    # Two bound arguments: a partial's call with at most 5 in all needs no allocation.
    return partial(_eq12, (P0, blade, Pi, half_over_v0_2, parasite), sqrt)


def _eq12(coefficients: tuple[float, float, float, float, float], sqrt: Callable[[Any], Any], V: Any) -> Any:
    P0, blade, Pi, half_over_v0_2, parasite = coefficients
    V2 = V * V
    x = V2 * half_over_v0_2
    # sqrt(1 + x^2) - x written as 1 / (sqrt(1 + x^2) + x): no cancellation at high speed.
    return P0 + V2 * (blade + parasite * V) + Pi * sqrt(1.0 / (sqrt(1.0 + x * x) + x))


def slot_energy(power: Callable[[Any], Any], d_x: Any, d_y: Any, delta_t: float) -> Any:
    """``E[n] = P(V[n]) delta_t`` (J) of the move ``(d_x, d_y) = q[n+1] - q[n]`` (m) in a slot
    of ``delta_t`` s, ``V[n] = |q[n+1] - q[n]| / delta_t``: Python floats (the single env, with
    ``RotaryWing.scalar_power``), NumPy or JAX arrays (``array_power``)."""
    # sqrt(dx^2 + dy^2) rather than hypot: NumPy's hypot costs six times as much per element,
    # and the single and vector envs round alike (no overflow at these distances).
    s = d_x * d_x + d_y * d_y
    return power((math.sqrt(s) if type(s) is float else sqrt(s)) / delta_t) * delta_t


def flown_energy(
    power: Callable[[Any], Any], x_n: Any, y_n: Any, x_next: Any, y_next: Any, last: Any, q_F: Any, delta_t: float
) -> Any:
    """E[n] of slot n flown from q[n] = (x_n, y_n) to q[n+1] = (x_next, y_next), m: slot N flies
    to qF (this module's convention, q[N+1] = qF), where ``last`` (a bool, or arrays of flights
    that each have their own N). The one endpoint of every shell's step."""
    x_F, y_F = q_F
    if type(last) is bool:
        x_to, y_to = (x_F, y_F) if last else (x_next, y_next)
    else:
        xp = namespace(last)
        x_to, y_to = xp.where(last, x_F, x_next), xp.where(last, y_F, y_next)
    return slot_energy(power, x_to - x_n, y_to - y_n, delta_t)


def slot_velocities(q: ArrayLike, q_F: ArrayLike, delta_t: float) -> NDArray[np.float64]:
    """``v[n] = (q[n+1] - q[n]) / delta_t`` for n = 1..N with q[N+1] = q_F; (N, 2) in m/s.

    ``q`` is the trajectory (N, 2) in m, ``q_F`` the final position (2,) in m, ``delta_t``
    the slot length in s.
    """
    q, end = _trajectory(q, q_F)
    return np.diff(np.vstack([q, end[None, :]]), axis=0) / _positive("delta_t", delta_t)


def slot_speeds(q: ArrayLike, q_F: ArrayLike, delta_t: float) -> NDArray[np.float64]:
    """``V[n] = |q[n+1] - q[n]| / delta_t`` for n = 1..N with q[N+1] = q_F; (N,) in m/s."""
    return np.linalg.norm(slot_velocities(q, q_F, delta_t), axis=1)


def flight_energy(q: ArrayLike, q_F: ArrayLike, delta_t: float, params: RotaryWing = TABLE_I) -> NDArray[np.float64]:
    """Propulsion energy of each slot, ``E[n] = P(V[n]) delta_t`` (eq. 12), (N,) in J."""
    return propulsion_power(slot_speeds(q, q_F, delta_t), params) * float(delta_t)


def acceleration_excess(q: ArrayLike, q_F: ArrayLike, delta_t: float, a_max: float | None) -> float:
    """Largest ``|v[n+1] - v[n]| - a_max delta_t`` over n = 1..N-1, m/s; <= 0 when the
    trajectory meets the acceleration bound (``a_max`` in m/s^2). ``-inf`` when there is no
    bound (``a_max=None``) or a single slot."""
    v = slot_velocities(q, q_F, delta_t)
    a_max = check_a_max(a_max)
    if a_max is None:
        return -math.inf
    bound = a_max * float(delta_t)
    return float(np.max(np.linalg.norm(np.diff(v, axis=0), axis=1), initial=-math.inf) - bound)


def meets_acceleration(
    q: ArrayLike, q_F: ArrayLike, delta_t: float, a_max: float | None, tol: float = ACCELERATION_TOLERANCE
) -> bool:
    """True when ``|v[n+1] - v[n]| <= a_max delta_t`` holds within ``tol`` m/s for every n."""
    return acceleration_excess(q, q_F, delta_t, a_max) <= tol


A_MAX_LIMIT = 1e6
"""m/s^2: the largest acceleration bound accepted (10^5 g). Any bound above 2 v_max / delta_t never
binds; one near float64's limit would overflow the squared radii of ``motion.bounded_move``."""


def check_a_max(a_max: float | None) -> float | None:
    """``a_max`` as a float (m/s^2), or None (no bound); raise ``ValueError`` unless positive,
    finite and at most ``A_MAX_LIMIT``."""
    if a_max is None:
        return None
    value = _positive("a_max", a_max)
    if value > A_MAX_LIMIT:
        raise ValueError(
            f"a_max = {a_max!r}: above {A_MAX_LIMIT:g} m/s^2, where its squares overflow; pass a_max=None for no bound"
        )
    return value


def _speeds(V: ArrayLike) -> NDArray[np.float64]:
    try:
        V = np.asarray(V, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"V = {V!r}: expected speeds in m/s") from exc
    if not np.all(np.isfinite(V)) or np.any(V < 0):
        raise ValueError("V: speeds must be finite and >= 0 m/s")
    return V


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} = {value!r}: expected a real number")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r}: must be positive and finite")
    return float(value)


def _trajectory(q: ArrayLike, q_F: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    q = np.asarray(q, dtype=float)
    end = np.asarray(q_F, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or q.shape[0] < 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"q: expected a finite trajectory of shape (N, 2) in m, got shape {q.shape}")
    if end.shape != (2,) or not np.all(np.isfinite(end)):
        raise ValueError(f"q_F = {q_F!r}: expected two finite coordinates [x, y] in metres")
    return q, end
