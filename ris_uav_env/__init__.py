"""ris-uav-env: the RIS-assisted UAV downlink of Li et al. (IEEE WCL 2020) as Gymnasium environments.

Importing the package registers ``RisUav-v0`` and ``RisUavRandom-v0`` (``variants.py``), and
``RisUavMultiUav-v0`` (several UAVs, ``multi_uav.py``).
The package needs only gymnasium and numpy; it imports neither ``baselines`` nor ``agents``.
"""

from ris_uav_env._xp import namespace as array_namespace
from ris_uav_env.channel import Channel, ChannelBatch, draw_channel, gains, optimal_phases
from ris_uav_env.env import RisUavEnv, RisUavRandomEnv
from ris_uav_env.instances import FixedInstance, InstanceSampler, UniformInstances
from ris_uav_env.multi_uav import RisUavMultiUavEnv
from ris_uav_env.observation import ObservationModel
from ris_uav_env.phases import (
    PHASE_MODELS,
    PHASE_MODES,
    PhaseModel,
    average_rate,
    draw_flight,
    draw_random_phases,
    phase_model,
    register_phase_model,
    slot_rates,
)
from ris_uav_env.scenario import Scenario
from ris_uav_env.variants import VARIANTS, Variant, register_variant
from ris_uav_env.vector import RisUavRandomVectorEnv, RisUavVectorEnv

__all__ = [
    "PHASE_MODELS",
    "PHASE_MODES",
    "VARIANTS",
    "Channel",
    "ChannelBatch",
    "FixedInstance",
    "InstanceSampler",
    "ObservationModel",
    "PhaseModel",
    "RisUavEnv",
    "RisUavMultiUavEnv",
    "RisUavRandomEnv",
    "RisUavRandomVectorEnv",
    "RisUavVectorEnv",
    "Scenario",
    "UniformInstances",
    "Variant",
    "array_namespace",
    "average_rate",
    "draw_channel",
    "draw_flight",
    "draw_random_phases",
    "gains",
    "optimal_phases",
    "phase_model",
    "register_phase_model",
    "register_variant",
    "slot_rates",
]
__version__ = "0.2.0"
