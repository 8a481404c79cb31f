"""ris-uav-env: the RIS-assisted UAV downlink of Li et al. (IEEE WCL 2020) as Gymnasium environments.

Importing the package registers ``RisUav-v0``.
"""

from gymnasium.envs.registration import register, registry

from ris_uav_env.channel import (
    PHASE_MODES,
    Channel,
    average_rate,
    draw_channel,
    draw_flight,
    draw_random_phases,
    gains,
    optimal_phases,
    slot_rates,
)
from ris_uav_env.env import RisUavEnv
from ris_uav_env.random_env import RisUavRandomEnv
from ris_uav_env.scenario import Scenario

__all__ = [
    "PHASE_MODES",
    "Channel",
    "RisUavEnv",
    "RisUavRandomEnv",
    "Scenario",
    "average_rate",
    "draw_channel",
    "draw_flight",
    "draw_random_phases",
    "gains",
    "optimal_phases",
    "slot_rates",
]
__version__ = "0.1.0"

if "RisUav-v0" not in registry:
    register(
        id="RisUav-v0",
        entry_point="ris_uav_env.env:RisUavEnv",
        vector_entry_point="ris_uav_env.vector:RisUavVectorEnv",
    )
if "RisUavRandom-v0" not in registry:
    register(
        id="RisUavRandom-v0",
        entry_point="ris_uav_env.random_env:RisUavRandomEnv",
        vector_entry_point="ris_uav_env.random_vector:RisUavRandomVectorEnv",
    )
