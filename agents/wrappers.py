"""Training-time wrappers."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ris_uav_env.channel import gains, hover_rate


class InstanceScaledReward(gym.Wrapper):
    """Divide every reward of a flight by the instance's better landmark rate
    ``max(r_G, r_R)`` (hover above the user or the RIS, eq. 13), for training only.

    Across ``RisUavRandom-v0`` instances the rates differ by orders of magnitude, so a
    global reward normalisation drowns the weak instances. A positive constant per flight
    leaves each instance's optimal policy unchanged. Evaluation always uses the raw rate.
    """

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        env = self.env.unwrapped
        A, B = gains(env.scenario, env.channel)
        self._scale = 1.0 / max(hover_rate(env.scenario, A, B, p) for p in (env.scenario.w_G, env.scenario.w_R))
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward) * self._scale, terminated, truncated, info
