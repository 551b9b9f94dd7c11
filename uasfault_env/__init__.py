"""uasfault: a Gymnasium environment for actuator faults on a 6-DOF Aerosonde UAS.

Importing the package registers ``UASFault-v0`` (Gymnasium 1.x does not auto-load plugins).

Example:
    >>> import gymnasium as gym
    >>> import uasfault_env
    >>> env = gym.make("UASFault-v0", faults="paper-floating")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (18,)
"""

from __future__ import annotations

# isort: off
from uasfault_env import _numba_cache  # noqa: F401  (first: keys numba's cache by source)
# isort: on

import gymnasium as gym

from uasfault_env.config import EnvConfig
from uasfault_env.dynamics import STATE_NAMES, derivatives
from uasfault_env.env import MAX_EPISODE_STEPS, UASFaultEnv
from uasfault_env.faults import Fault, FaultSampler, preset
from uasfault_env.params import AerosondeParams
from uasfault_env.references import Manoeuvres
from uasfault_env.sensors import MEASUREMENT_NAMES, SensorParams
from uasfault_env.task import TaskParams
from uasfault_env.trim import TrimError, TrimPoint, trim, trim_range
from uasfault_env.uncertainty import PlantUncertainty, RealisedPlant
from uasfault_env.vector_env import UASFaultVectorEnv
from uasfault_env.wind import WindParams

__all__ = [
    "MAX_EPISODE_STEPS",
    "MEASUREMENT_NAMES",
    "STATE_NAMES",
    "AerosondeParams",
    "EnvConfig",
    "Fault",
    "FaultSampler",
    "Manoeuvres",
    "PlantUncertainty",
    "RealisedPlant",
    "SensorParams",
    "TaskParams",
    "TrimError",
    "TrimPoint",
    "UASFaultEnv",
    "UASFaultVectorEnv",
    "WindParams",
    "derivatives",
    "preset",
    "trim",
    "trim_range",
]
__version__ = "0.1.0"

if "UASFault-v0" not in gym.registry:
    gym.register(
        id="UASFault-v0",
        entry_point="uasfault_env.env:UASFaultEnv",
        vector_entry_point="uasfault_env.vector_env:UASFaultVectorEnv",
    )  # no max_episode_steps: the env ends an episode at its duration (s), whatever dt
