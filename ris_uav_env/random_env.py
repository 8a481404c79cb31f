"""``RisUavRandom-v0``: a new geometry, flight time and channel at every reset."""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ris_uav_env import observation as obs_lib
from ris_uav_env._xp import ops
from ris_uav_env.channel import Channel, PhaseMode, distances, rate, snr_aligned
from ris_uav_env.env import RESET_OPTIONS, RisUavEnv
from ris_uav_env.scenario import Scenario

PINNABLE = ("T", "w_G", "w_R", "z_R")
_TINY_AMPLITUDE = 1e-300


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
        T: flight time, s, whole seconds (slots of ``delta_t``) in [low, high].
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


def hover_rate(scenario: Any, A: Any, B: Any, point: tuple[Any, Any]) -> Any:
    """Rate when hovering above ``point`` (m) with the optimal phases (eq. 13), bps/Hz.

    Floats in, float out; a ``ScenarioBatch`` and arrays in, an array out."""
    return rate(snr_aligned(scenario, A, B, *distances(scenario, *point)))


class InstanceObservationModel:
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

    def __init__(self, base: Scenario, ranges: InstanceRanges) -> None:
        self.base = base
        self.ranges = ranges
        longest = base.replace(T=ranges.T[1])
        self.N_max = longest.N
        self.L = obs_lib.length_scale(base)
        self.c_x, self.c_y = obs_lib.centre(base)
        reach = 0.5 * longest.N * longest.D + longest.D
        L = self.L

        def rel(lo: float, hi: float, c: float) -> tuple[float, float]:
            return (lo - c - reach) / L, (hi - c + reach) / L

        rows = [
            (-reach / L, reach / L),
            (-reach / L, reach / L),
            (0.0, 1.0),
            (-2 * base.D / L, longest.N * base.D / L),
            rel(*ranges.x_G, self.c_x),
            rel(*ranges.y_G, self.c_y),
            rel(*ranges.x_R, self.c_x),
            rel(0.0, 0.0, self.c_y),
            (ranges.z_R[0] / base.z_U, ranges.z_R[1] / base.z_U),
            *[(0.0, 1.0)] * 9,
        ]
        low, high = np.array(rows, dtype=np.float32).T
        self.space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.bind(base)

    def bind(self, scenario: Scenario, A: float = 0.0, B: float = 0.0) -> None:
        """Use ``scenario``'s geometry and the gains A, B of eq. (13) from now on."""
        self._scenario = scenario
        self._inner = obs_lib.ObservationModel(scenario, N_scale=self.N_max)
        self._w_G = scenario.w_G
        self._w_R = scenario.w_R
        self._z = scenario.z_R / scenario.z_U
        self._A = A
        self._B = B
        r_G, r_R = (hover_rate(scenario, A, B, point) for point in (scenario.w_G, scenario.w_R))
        s_G, s_R = (self._share(*point) for point in (scenario.w_G, scenario.w_R))
        xp = ops(r_G)
        self._landmarks = (r_G / (1.0 + r_G), r_R / (1.0 + r_R), r_R / xp.maximum(r_G + r_R, _TINY_AMPLITUDE), s_G, s_R)

    def _share(self, x: Any, y: Any) -> Any:
        return self._share_and_rate(x, y)[0]

    def _share_and_rate(self, x: Any, y: Any) -> tuple[Any, Any]:
        """RIS share of the received amplitude at (x, y), from the two terms of eq. (13),
        and the rate there."""
        sc = self._scenario
        d_UG, d_UR = distances(sc, x, y)
        direct = self._A * d_UG ** (-0.5 * sc.kappa)
        reflected = self._B / d_UR
        total = direct + reflected
        return reflected / ops(x).maximum(total, _TINY_AMPLITUDE), rate(sc.gamma0 * total * total)

    CONSTANT: tuple[int, ...] = (8, 9, 10, 13, 14, 15, 16, 17)
    """Entries fixed for a flight: ``constant_features``."""
    DYNAMIC: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 11, 12)
    """Entries that change with q[n] and k: ``dynamic_features``."""

    def constant_features(self, h_abs: Any, g_mean: Any) -> tuple[Any, ...]:
        """Entries ``CONSTANT`` of the bound instance, with its channel features."""
        return (self._z, h_abs, g_mean, *self._landmarks)

    def dynamic_features(self, x: Any, y: Any, k: Any) -> tuple[Any, ...]:
        """Entries ``DYNAMIC`` at position (x, y) (m) with k slots left."""
        L = self.L
        q_x, q_y, time_left, slack, _, _ = self._inner.features(x, y, k, None, None)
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

    _IN_ORDER = operator.itemgetter(*np.argsort(DYNAMIC + CONSTANT).tolist())
    """Picks entries 0..17 out of ``(*dynamic_features, *constant_features)``."""

    def features(self, x: Any, y: Any, k: Any, h_abs: Any, g_mean: Any) -> tuple[Any, ...]:
        """All 18 entries, in order."""
        return self._IN_ORDER((*self.dynamic_features(x, y, k), *self.constant_features(h_abs, g_mean)))


class RisUavRandomEnv(RisUavEnv):
    """
    ## Description
    ``RisUav-v0`` with a new instance at every reset: the flight time T (whole seconds,
    uniform in [60, 740] s), the user ``w_G`` (x uniform in [-400, 400] m, y in [-100, 150] m),
    the RIS (``x_R`` uniform in [-400, 400] m, ``y_R = 0``, ``z_R`` uniform in [20, 60] m), and
    a new channel draw. Everything else, q0, qF and z_U included, is the paper's scenario.
    Action, reward, projection and episode end are those of ``RisUav-v0``.

    ## Observation Space
    ``Box(18,)`` float32, one Box for every T: see ``InstanceObservationModel``.

    ## Arguments
    ``gym.make("RisUavRandom-v0", T_range=(60, 740), x_G_range=(-400, 400),
    y_G_range=(-100, 150), x_R_range=(-400, 400), z_R_range=(20, 60), phase_mode="optimal",
    scenario=None, **fields)``; ``fields`` change the fixed part of the scenario.

    Reset options: ``{"scenario": {"T": s, "w_G": (x, y), "w_R": (x, 0), "z_R": m}}`` pins
    the instance (any subset of the keys; the rest is drawn) and ``{"channel": ...}`` the
    channel, as in ``RisUav-v0``. A pinned value must be valid and inside the ranges (so the
    observation stays in its Box); otherwise ``ValueError`` names the field.
    The draw order from ``np_random`` is T, x_G, y_G, x_R, z_R, then the channel.

    ## Version History
    * v0: initial release.
    """

    reset_options: ClassVar[tuple[str, ...]] = (*RESET_OPTIONS, "scenario")

    def __init__(
        self,
        T_range: tuple[float, float] = (60.0, 740.0),
        x_G_range: tuple[float, float] = (-400.0, 400.0),
        y_G_range: tuple[float, float] = (-100.0, 150.0),
        x_R_range: tuple[float, float] = (-400.0, 400.0),
        z_R_range: tuple[float, float] = (20.0, 60.0),
        phase_mode: PhaseMode = "optimal",
        render_mode: str | None = None,
        scenario: Scenario | None = None,
        **fields: Any,
    ) -> None:
        super().__init__(phase_mode=phase_mode, render_mode=render_mode, scenario=scenario, **fields)
        self.ranges = InstanceRanges(T=T_range, x_G=x_G_range, y_G=y_G_range, x_R=x_R_range, z_R=z_R_range)
        self.base_scenario = self.scenario
        self.ranges.check(self.base_scenario)
        self._observer = InstanceObservationModel(self.base_scenario, self.ranges)
        self.observation_space = self._observer.space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        _, info = super().reset(seed=seed, options=options)
        self._observer.bind(self.scenario, self._A, self._B)
        return self._obs(self.scenario.N), info

    def _next_instance(self, options: dict[str, Any]) -> None:
        pinned = options.get("scenario", {})
        if not isinstance(pinned, dict):
            raise ValueError('options["scenario"] must be a dict with keys among ' + ", ".join(PINNABLE))
        unknown = sorted(set(pinned) - set(PINNABLE))
        if unknown:
            raise ValueError(f'options["scenario"]: unknown field(s) {", ".join(unknown)}; pinnable: {PINNABLE}')
        self.scenario = self.instance(self.np_random, pinned)

    def instance(self, rng: np.random.Generator, pinned: dict[str, Any] | None = None) -> Scenario:
        """Draw an instance from ``rng`` (in the documented order), with ``pinned`` fields fixed."""
        r = self.ranges
        steps = round(r.T[0] / self.base_scenario.delta_t), round(r.T[1] / self.base_scenario.delta_t)
        T = float(rng.integers(steps[0], steps[1] + 1)) * self.base_scenario.delta_t
        x_G, y_G, x_R, z_R = (rng.uniform(*getattr(r, name)) for name in ("x_G", "y_G", "x_R", "z_R"))
        drawn = {"T": T, "w_G": (x_G, y_G), "w_R": (x_R, 0.0), "z_R": z_R}
        scenario = self.base_scenario.replace(**{**drawn, **(pinned or {})})
        problem = r.contains(scenario)
        if problem is not None:
            raise ValueError(f'options["scenario"]: {problem}')
        return scenario


def draw_instance(seed: int | None, **env_kwargs: Any) -> tuple[Scenario, Channel]:
    """The instance and channel that ``RisUavRandomEnv(**env_kwargs).reset(seed=seed)`` draws."""
    env = RisUavRandomEnv(**env_kwargs)
    env.reset(seed=seed)
    assert env.channel is not None
    return env.scenario, env.channel
