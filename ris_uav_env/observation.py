"""The observation of ``RisUav-v0``: scaled, Markov features shared by the single and vector envs."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ris_uav_env._xp import ops
from ris_uav_env.channel import Channel, rg_distance
from ris_uav_env.scenario import Scenario

OBS_NAMES: tuple[str, ...] = ("x", "y", "time_left", "slack", "gain_A", "gain_B")


def length_scale(scenario: Scenario) -> float:
    """Length L that positions are divided by: half of |qF - q0| (500 m in the paper), m."""
    return max(0.5 * scenario.span, scenario.D)


def centre(scenario: Scenario) -> tuple[float, float]:
    """Midpoint of q0 and qF, the origin of the observed position, m."""
    return 0.5 * (scenario.q_0[0] + scenario.q_F[0]), 0.5 * (scenario.q_0[1] + scenario.q_F[1])


def channel_features(scenario: Scenario, h_tilde: Any, h_rg: Any) -> tuple[Any, Any]:
    """A and B of eq. (13), normalised and mapped one-to-one onto [0, 1) by ``c / (1 + c)``.

    ``c_A = |h_tilde| = A / sqrt(rho)`` and ``c_B = mean_i |h_RG,i| / sqrt(rho d_RG^-alpha)``
    ``= B / (sqrt(rho) M sqrt(rho d_RG^-alpha))`` are both about 1 for a typical draw; the
    map keeps the Box finite for any installed channel. Broadcasts over a leading batch axis.
    """
    los_amplitude = np.sqrt(scenario.rho * rg_distance(scenario) ** -scenario.alpha)
    c_A = np.abs(h_tilde)
    c_B = np.mean(np.abs(h_rg), axis=-1) / los_amplitude
    return c_A / (1.0 + c_A), c_B / (1.0 + c_B)


class ObservationModel:
    """The observation entries of one scenario, with its constants computed once.

    ``features(x, y, k, h_abs, g_mean)`` takes the position (x, y) in m and ``k``, the slots
    left with the current one included (N, N-1, ..., 1 over the flight; 0 in the terminal
    observation); the time left is ``k / N`` (``k / N_scale`` when given, so that flights of
    different length share one scale). The slack ``k D - |q - qF|`` is how far the UAV may still stray from the
    path that reaches qF just in time: eq. (1b) needs ``|q[n] - qF| <= (N - n + 1) D``, so
    the slack is >= 0 during a flight and >= -D in the terminal observation.
    Floats in, floats out; arrays in, arrays out.
    """

    def __init__(self, scenario: Scenario, N_scale: int | None = None) -> None:
        self.L = length_scale(scenario)
        self.c_x, self.c_y = centre(scenario)
        self.x_F, self.y_F = scenario.q_F
        self.D = scenario.D
        self.N = scenario.N if N_scale is None else N_scale

    def features(self, x: Any, y: Any, k: Any, h_abs: Any, g_mean: Any) -> tuple[Any, ...]:
        xp = ops(x)
        L = self.L
        to_F = xp.sqrt((x - self.x_F) ** 2 + (y - self.y_F) ** 2)
        return ((x - self.c_x) / L, (y - self.c_y) / L, k / self.N, (k * self.D - to_F) / L, h_abs, g_mean)


def observation_space(scenario: Scenario) -> spaces.Box:
    """The Box of ``features``: every reachable position lies in the ellipse with foci q0 and qF
    and major axis N D, so ``|q - centre| <= N D / 2``; one slot of margin is added."""
    L = length_scale(scenario)
    reach = (0.5 * scenario.N * scenario.D + scenario.D) / L
    low = np.array([-reach, -reach, 0.0, -2 * scenario.D / L, 0.0, 0.0], dtype=np.float32)
    high = np.array([reach, reach, 1.0, scenario.N * scenario.D / L, 1.0, 1.0], dtype=np.float32)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def channel_observation(scenario: Scenario, channel: Channel) -> tuple[float, float]:
    """``channel_features`` of one channel, as Python floats."""
    h_abs, g_mean = channel_features(scenario, channel.h_tilde, channel.h_rg)
    return float(h_abs), float(g_mean)
