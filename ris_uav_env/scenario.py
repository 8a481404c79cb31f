"""The system parameters of Section IV of the paper, validated and with derived values."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ris_uav_env.energy import TABLE_I, RotaryWing, check_a_max
from ris_uav_env.registry import unknown_keys

Vec2 = tuple[float, float]

_POSITIVE = ("z_U", "z_R", "v_max", "delta_t", "T", "P", "alpha", "kappa", "d_over_lambda", "epsilon")
_FINITE = ("sigma2_dBm", "beta_dB", "rho_dB")
_POINTS = ("q_0", "q_F", "w_G", "w_R")

SNR_MAX = 1e300
"""The largest SNR (linear) a scenario and channel may reach anywhere: the float64 arithmetic
of eqs. (5)-(13) stays finite below it with room for rounding (the float limit is 1.8e308);
beyond it rewards would be inf and observations NaN."""


def _power(base: float, exponent: float) -> float:
    """``base ** exponent`` for the magnitude checks, inf where Python's float power overflows."""
    try:
        return base**exponent
    except OverflowError:
        return math.inf


def _as_point(name: str, value: Sequence[float]) -> Vec2:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} = {value!r}: expected two coordinates in metres") from exc
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} = {value!r}: expected two finite coordinates [x, y] in metres")
    return (float(arr[0]), float(arr[1]))


@dataclass(frozen=True)
class Scenario:
    """One instance of the RIS-assisted UAV downlink (Sections II and IV of the paper).

    The defaults are the paper's Section IV values with ``T = 740`` s (Fig. 2), so
    ``Scenario()`` is the paper and ``Scenario(T=100)`` changes one field. All positions
    are horizontal coordinates ``[x, y]`` in metres.

    Attributes:
        q_0: UAV start position q0, m.
        q_F: UAV final position qF, m (reached within ``D`` at slot N, eq. 1b).
        w_G: ground user position, m.
        w_R: horizontal position of the RIS reference element, m. The ULA lies along x.
        z_U: UAV altitude, m.
        z_R: RIS altitude, m. Must be below ``z_U`` (the U-R link is LoS, Sec. II).
        v_max: maximum UAV speed, m/s.
        delta_t: slot length, s.
        T: flight time, s. ``T / delta_t`` must be a whole number of slots.
        M: number of RIS elements.
        d_over_lambda: element spacing d over the wavelength lambda (paper: 1/2).
        P: UAV transmit power, W.
        sigma2_dBm: noise power sigma^2, dBm.
        alpha: R-G path-loss exponent.
        kappa: U-G path-loss exponent.
        beta_dB: Rician factor beta of the R-G link, dB.
        rho_dB: path loss rho at the reference distance of 1 m, dB.
        epsilon: SCA stopping tolerance of Algorithm 1.
        a_max: acceleration bound, m/s^2: |v[n+1] - v[n]| <= a_max delta_t with
            v[n] = (q[n+1] - q[n]) / delta_t (``energy``; the first move is free). None (the
            paper, default): no bound.
        rotary_wing: the UAV's propulsion parameters (``energy.RotaryWing``, Table I of
            Zeng et al. 2019 by default), for the propulsion energy of eq. (12) of that paper.

    Derived (read-only properties): ``D`` (m), ``N``, ``sigma2`` (W), ``gamma0``,
    ``beta`` and ``rho`` (linear).

    Raises:
        ValueError: naming the parameter, when a value is invalid or the flight is
            infeasible (``N * D < |qF - q0|``).
    """

    q_0: Vec2 = (-500.0, 20.0)
    q_F: Vec2 = (500.0, 20.0)
    w_G: Vec2 = (0.0, 70.0)
    w_R: Vec2 = (0.0, 0.0)
    z_U: float = 80.0
    z_R: float = 40.0
    v_max: float = 25.0
    delta_t: float = 1.0
    T: float = 740.0
    M: int = 90
    d_over_lambda: float = 0.5
    P: float = 0.01
    sigma2_dBm: float = -80.0
    alpha: float = 2.8
    kappa: float = 3.5
    beta_dB: float = 3.0
    rho_dB: float = -20.0
    epsilon: float = 1e-4
    a_max: float | None = None
    rotary_wing: RotaryWing = TABLE_I

    D: float = field(init=False, repr=False, compare=False)
    """Largest horizontal move in one slot, m: D = v_max * delta_t (eq. 1)."""
    N: int = field(init=False, repr=False, compare=False)
    """Number of slots, N = T / delta_t."""
    sigma2: float = field(init=False, repr=False, compare=False)
    """Noise power sigma^2, W."""
    gamma0: float = field(init=False, repr=False, compare=False)
    """Reference SNR gamma0 = P / sigma^2 (problem 14), linear."""
    beta: float = field(init=False, repr=False, compare=False)
    """Rician factor of the R-G link, linear."""
    rho: float = field(init=False, repr=False, compare=False)
    """Path loss at 1 m, linear."""
    span: float = field(init=False, repr=False, compare=False)
    """Straight-line distance |qF - q0|, m."""

    def __post_init__(self) -> None:
        for name in _POINTS:
            object.__setattr__(self, name, _as_point(name, getattr(self, name)))
        for name in _POSITIVE + _FINITE:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"{name} = {value!r}: expected a real number")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{name} = {value}: must be finite")
            if name in _POSITIVE and value <= 0:
                raise ValueError(f"{name} = {value}: must be positive")
            object.__setattr__(self, name, value)
        if isinstance(self.M, bool) or not isinstance(self.M, (int, np.integer)) or self.M < 1:
            raise ValueError(f"M = {self.M!r}: the RIS needs a whole number M >= 1 of elements")
        object.__setattr__(self, "M", int(self.M))
        object.__setattr__(self, "a_max", check_a_max(self.a_max))
        if not isinstance(self.rotary_wing, RotaryWing):
            raise ValueError(f"rotary_wing = {self.rotary_wing!r}: expected a ris_uav_env.energy.RotaryWing")
        if self.z_R >= self.z_U:
            raise ValueError(
                f"z_R = {self.z_R:g} m: the RIS must sit below the UAV altitude z_U = {self.z_U:g} m "
                "(the U-R link is LoS, Sec. II)"
            )
        slots = self.T / self.delta_t
        if not math.isfinite(slots):
            raise ValueError(
                f"T = {self.T:g} s, delta_t = {self.delta_t:g} s: T / delta_t = {slots} is not a number of slots"
            )
        try:
            derived = {
                "D": self.v_max * self.delta_t,
                "N": round(slots),
                "sigma2": 10.0 ** ((self.sigma2_dBm - 30.0) / 10.0),
                "beta": 10.0 ** (self.beta_dB / 10.0),
                "rho": 10.0 ** (self.rho_dB / 10.0),
                "span": math.dist(self.q_0, self.q_F),
            }
        except OverflowError:
            # Python's float power raises where NumPy's would give inf: name the dB field.
            big = max(_FINITE, key=lambda name: getattr(self, name))  # the dB fields
            raise ValueError(f"{big} = {getattr(self, big):g}: 10^({big} / 10) overflows a float") from None
        # sigma^2 underflows to 0 W below about -3000 dBm; _check_magnitudes then names it.
        derived["gamma0"] = self.P / derived["sigma2"] if derived["sigma2"] > 0 else math.inf
        for name, value in derived.items():
            object.__setattr__(self, name, value)
        if abs(slots - round(slots)) > 1e-9 * max(1.0, slots):
            raise ValueError(
                f"T = {self.T!r} s: T / delta_t = {slots!r} is not a whole number of slots "
                f"(delta_t = {self.delta_t!r} s)"
            )
        self._check_magnitudes()
        span = self.span
        if self.N < 1 or self.N * self.D < span * (1 - 1e-12):
            needed = math.ceil(span / self.D - 1e-9) * self.delta_t
            raise ValueError(
                f"T = {self.T:g} s: flying {span:g} m at v_max = {self.v_max:g} m/s needs at least {needed:g} s"
            )

    def _check_magnitudes(self) -> None:
        """Raise ``ValueError`` naming the fields whose values overflow or underflow the SNR
        (eqs. 2-5, 13) or the observation: every path loss over the distances a flight can
        reach must be a positive finite number, and so must gamma0 and the largest SNR."""
        if not (math.isfinite(self.gamma0) and self.gamma0 > 0):
            raise ValueError(
                f"P = {self.P:g} W, sigma2_dBm = {self.sigma2_dBm:g}: gamma0 = P / sigma^2 = {self.gamma0:g} "
                "is not a positive finite number"
            )
        for name, value in (("beta_dB", self.beta), ("rho_dB", self.rho)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"{name} = {getattr(self, name):g}: {value:g} in linear units is not positive and finite"
                )
        # Any reachable position lies within N D / 2 + D of the midpoint of q0 and qF.
        c = (0.5 * (self.q_0[0] + self.q_F[0]), 0.5 * (self.q_0[1] + self.q_F[1]))
        reach = 0.5 * self.N * self.D + self.D
        far_G = math.hypot(self.z_U, math.dist(c, self.w_G) + reach)
        far_R = math.hypot(self.z_U - self.z_R, math.dist(c, self.w_R) + reach)
        d_RG = math.hypot(math.dist(self.w_R, self.w_G), self.z_R)
        losses = {
            "kappa (U-G path loss rho d_UG^-kappa)": [self.rho * _power(d, -self.kappa) for d in (self.z_U, far_G)],
            "alpha (R-G path loss rho d_RG^-alpha)": [self.rho * _power(d_RG, -self.alpha)],
            "rho_dB (U-R path loss rho d_UR^-2)": [self.rho * _power(d, -2) for d in (self.z_U - self.z_R, far_R)],
        }
        for name, values in losses.items():
            if not all(math.isfinite(v) and v > 0 for v in values):
                raise ValueError(
                    f"{name} = {', '.join(f'{v:.3g}' for v in values)} over the reachable distances: "
                    "not a positive finite number (rates and observations would be 0/0 or inf)"
                )
        # The largest SNR with unit-modulus fading (A and B of eq. 13 with |h| = 1).
        B = self.M * math.sqrt(self.rho) * math.sqrt(losses["alpha (R-G path loss rho d_RG^-alpha)"][0])
        peak = self.peak_snr(math.sqrt(self.rho), B)
        if not peak <= SNR_MAX:
            raise ValueError(
                f"P = {self.P:g} W, sigma2_dBm = {self.sigma2_dBm:g}, rho_dB = {self.rho_dB:g}: the SNR (eq. 13)"
                f" near the RIS reaches {peak:.3g} > {SNR_MAX:.0e}, which overflows the rates"
            )

    def peak_snr(self, A: Any, B: Any, z_R: float | None = None) -> Any:
        """An upper bound of the SNR of eq. (5) with any phases anywhere, linear:
        gamma0 (A z_U^(-kappa/2) + B / (z_U - z_R))^2, the triangle inequality at the closest
        distances d_UG >= z_U and d_UR >= z_U - z_R, for the gains A, B of eq. (13). ``z_R`` is
        the highest RIS of the instances, m (default this one's). inf where it overflows
        (NumPy scalars in: call it under ``np.errstate(over="ignore")``)."""
        amplitude = A * _power(self.z_U, -0.5 * self.kappa) + B / (self.z_U - (self.z_R if z_R is None else z_R))
        return self.gamma0 * amplitude * amplitude

    def replace(self, **changes: object) -> Scenario:
        """A copy with some fields changed, validated again."""
        check_field_names(changes)
        return dataclasses.replace(self, **changes)


def field_names() -> tuple[str, ...]:
    """The settable fields of ``Scenario`` (the derived ones excluded)."""
    return tuple(f.name for f in fields(Scenario) if f.init)


def check_field_names(values: Mapping[str, object]) -> None:
    """Raise ``ValueError`` naming any key that is not a settable ``Scenario`` field."""
    unknown = unknown_keys(values, field_names(), "Scenario fields")
    if unknown:
        raise ValueError(f"unknown Scenario field(s): {', '.join(unknown)}; the fields are {', '.join(field_names())}")


def make_scenario(scenario: Scenario | None, overrides: Mapping[str, object]) -> Scenario:
    """``scenario`` (default: the paper's) with ``overrides`` applied to its fields."""
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a ris_uav_env.Scenario, got {type(scenario).__name__}")
    check_field_names(overrides)
    base = scenario if scenario is not None else Scenario()
    return base.replace(**overrides) if overrides else base


class ScenarioBatch:
    """K instances that differ from ``base`` only in the fields ``varying``.

    A shared field keeps ``base``'s value; a varying one is an array over the K instances
    (a point, a pair of arrays). The physics of ``channel`` and ``motion`` broadcasts, so it
    takes this in place of one ``Scenario``. Derived fields that follow from a varying one
    (``N`` from ``T``) must be listed too.
    """

    def __init__(self, base: Scenario, num_envs: int, varying: Sequence[str]) -> None:
        names = tuple(f.name for f in fields(Scenario))
        unknown = sorted(set(varying) - set(names))
        if unknown:
            raise ValueError(f"ScenarioBatch: unknown field(s) {', '.join(unknown)}")
        self.base = base
        self.num_envs = num_envs
        self.varying = tuple(varying)
        self._shared = tuple(name for name in names if name not in self.varying)
        for name in names:
            setattr(self, name, getattr(base, name))
        for name in self.varying:
            value = getattr(base, name)
            if name in _POINTS:
                setattr(self, name, (np.full(num_envs, value[0]), np.full(num_envs, value[1])))
            else:
                setattr(self, name, np.full(num_envs, value))

    def set(self, i: int, scenario: Scenario) -> None:
        """Make instance i ``scenario``, which must share ``base``'s other fields."""
        for name in self._shared:
            if getattr(scenario, name) != getattr(self.base, name):
                raise ValueError(f"ScenarioBatch: instance {i} changes the shared field {name}")
        for name in self.varying:
            value = getattr(scenario, name)
            if name in _POINTS:
                x, y = getattr(self, name)
                x[i], y[i] = value
            else:
                getattr(self, name)[i] = value
