"""``RisUavEnergyPenalty-v0``: the training env of the energy-efficiency policies.

``RisUav-v0`` with ``objective="energy_efficiency"``, less ``penalty`` (bit/Hz/J) on every
slot where the acceleration bound had to yield (``info["accel_violated"]``). Under the old
reach (qF kept reachable at v_max), a UAV that left its loiter too late could not also turn
within a_max, the bound yielded, and a policy trained on the EE reward alone learned to leave
a slot or two late: the penalty, 1e-3 a slot (7% of a typical EE of 0.015 bit/Hz/J), made that
a loss. The acceleration-aware reach (``motion.reach_disks``) keeps qF reachable under the
bound, so from any valid scenario's start the bound never yields and the penalty never acts;
the wrapper is kept for the runs that used it. The policies are scored on ``RisUav-v0`` itself
(``ris-uav evaluate``'s "energy" family), where a flight that breaks the bound is refused.

Train with ``ris-uav train --env baselines.energy_penalty:RisUavEnergyPenalty-v0
--env-kwargs objective=energy_efficiency ...``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

ENV_ID = "RisUavEnergyPenalty-v0"
VIOLATION_PENALTY = 1e-3
"""Reward taken off a slot whose move broke the acceleration bound, bit/Hz/J."""


class AccelerationPenalty(gym.Wrapper):  # type: ignore[type-arg]
    """``env``'s reward less ``penalty`` where ``info["accel_violated"]``."""

    def __init__(self, env: gym.Env, penalty: float = VIOLATION_PENALTY) -> None:  # type: ignore[type-arg]
        super().__init__(env)
        if not (isinstance(penalty, int | float) and penalty >= 0):
            raise ValueError(f"penalty = {penalty!r}: expected a number >= 0, bit/Hz/J")
        self.penalty = float(penalty)

    @property
    def return_scale(self) -> Any:
        """The env's: 1, the return is the flight's EE less the penalties."""
        return self.env.unwrapped.return_scale  # type: ignore[attr-defined]

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if info.get("accel_violated"):
            reward = float(reward) - self.penalty
        return obs, float(reward), terminated, truncated, info


def make(penalty: float = VIOLATION_PENALTY, **kwargs: Any) -> gym.Env:  # type: ignore[type-arg]
    """``RisUav-v0`` with ``kwargs`` (``objective="energy_efficiency"`` unless given), penalised."""
    kwargs.setdefault("objective", "energy_efficiency")
    return AccelerationPenalty(gym.make("RisUav-v0", **kwargs), penalty)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=make)
