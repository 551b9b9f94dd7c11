"""uasfault: a Gymnasium environment for actuator faults on a 6-DOF Aerosonde UAS.

Importing the package registers ``UASFault-v0`` (the paper's sensors by default) and
``UASFault-v1`` (a small UAS's sensors by default: :mod:`uasfault_env.sensors`); Gymnasium
1.x does not auto-load plugins.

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
from uasfault_env.env import MAX_EPISODE_STEPS, UASFaultEnv, UASFaultV1Env
from uasfault_env.faults import Fault, FaultSampler, preset
from uasfault_env.params import AerosondeParams
from uasfault_env.references import Manoeuvres
from uasfault_env.sensor_faults import SensorFault, SensorFaultSampler
from uasfault_env.sensors import MEASUREMENT_NAMES, SensorGroup, SensorParams, SensorSuite
from uasfault_env.task import TaskParams
from uasfault_env.trim import TrimError, TrimPoint, trim, trim_range
from uasfault_env.uncertainty import PlantUncertainty, RealisedPlant
from uasfault_env.vector_env import UASFaultV1VectorEnv, UASFaultVectorEnv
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
    "SensorFault",
    "SensorFaultSampler",
    "SensorGroup",
    "SensorParams",
    "SensorSuite",
    "TaskParams",
    "TrimError",
    "TrimPoint",
    "UASFaultEnv",
    "UASFaultV1Env",
    "UASFaultV1VectorEnv",
    "UASFaultVectorEnv",
    "WindParams",
    "derivatives",
    "preset",
    "trim",
    "trim_range",
]
__version__ = "0.1.0"

# No max_episode_steps: the env ends an episode at its duration (s), whatever dt.
for _id, _single, _vector in (("UASFault-v0", "UASFaultEnv", "UASFaultVectorEnv"),
                              ("UASFault-v1", "UASFaultV1Env", "UASFaultV1VectorEnv")):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=f"uasfault_env.env:{_single}",
                     vector_entry_point=f"uasfault_env.vector_env:{_vector}")
