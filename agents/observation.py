"""What the controllers read, found by name in the observation of any sensor suite.

:class:`ObservationReader` knows an environment's observation layout for a sensor suite
and an action mode (:func:`uasfault_env.task.observation_names`), and derives what a suite
does not measure directly:

* **sideslip**: the vane's ``beta`` where the suite carries vanes, else from the lateral
  accelerometer: the side force balances ``m a_y = q S CY_beta beta`` (``q = rho Va^2 /
  2`` from the pitot, ``rho`` the ISA density at the GNSS altitude, or at the task's 200 m
  without GNSS), the control side force left out (``CY_da`` 0.075 per rad of aileron;
  measured without noise: within 0.1 deg with the aileron steady, 0.5 deg while the
  references roll the aircraft);
* **climb rate** (m/s, up): from the air data where the suite carries vanes (``Va (cos a cos
  b sin t - (sin b sin f + sin a cos b cos f) cos t)``, flat-Earth kinematics), else the
  GNSS's ``-gnss_v_down`` (0.12 s late).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uasfault_env.atmosphere import isa
from uasfault_env.env import ACTION_COMPONENTS
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorSpec, SensorSuite, resolve_sensors, suite_name
from uasfault_env.task import TaskParams, observation_names

#: The altitude (m) the sideslip estimate takes its air density at without GNSS.
_DEFAULT_ALTITUDE = TaskParams().altitude


def climb_rate(va: float, alpha: float, beta: float, phi: float, theta: float) -> float:
    """Climb rate (m/s, up) from the air data: airspeed (m/s) and angles (rad)."""
    return va * (math.cos(alpha) * math.cos(beta) * math.sin(theta)
                 - (math.sin(beta) * math.sin(phi)
                    + math.sin(alpha) * math.cos(beta) * math.cos(phi)) * math.cos(theta))


class ObservationReader:
    """An observation's entries by name for one sensor suite and action mode.

    Args:
        sensors: the suite (a preset name, a ``SensorSuite`` or a ``SensorParams``; None:
            ``"paper"``).
        action_mode: ``"effective"`` or ``"surfaces"``.
        airframe: the model the sideslip estimate uses (default the nominal Aerosonde).

    Attributes:
        sensors: the :class:`~uasfault_env.sensors.SensorSuite`.
        names: every entry of the observation (without a detector's).
        index: name -> position. action: position of the first previous-action entry.
        size: the observation's length.
    """

    def __init__(self, sensors: SensorSpec = None, action_mode: str = "effective",
                 airframe: AerosondeParams | None = None) -> None:
        self.sensors: SensorSuite = resolve_sensors(sensors)
        self.action_mode = action_mode
        self.names = observation_names(self.sensors.channels, ACTION_COMPONENTS[action_mode])
        self.index = {name: i for i, name in enumerate(self.names)}
        self.action = self.names.index(f"prev_{ACTION_COMPONENTS[action_mode][0]}")
        self.size = len(self.names)
        af = airframe or AerosondeParams()
        self._side_force = 0.5 * af.wing_area * af.cy_beta / af.mass  # (m/s^2)/(kg/m Va^2 rad)
        self.vanes = "beta" in self.index
        self.accel = "accel_y" in self.index
        self.gnss = "gnss_v_down" in self.index

    @property
    def label(self) -> str:
        """The suite's preset name (``"custom"`` for another)."""
        return suite_name(self.sensors)

    def require(self, who: str, *, sideslip: bool = False, climb: bool = False) -> None:
        """``ValueError`` naming ``who`` unless the suite measures what it reads."""
        if sideslip and not (self.vanes or self.accel):
            raise ValueError(f"{who} reads the sideslip: the sensor suite {self.label!r} "
                             f"carries neither vanes nor accelerometers")
        if climb and not (self.vanes or self.gnss):
            raise ValueError(f"{who} reads the climb rate: the sensor suite {self.label!r} "
                             f"carries neither vanes nor a GNSS velocity")

    def sideslip(self, obs: np.ndarray) -> float:
        """The sideslip (rad): the vane's, else from the lateral accelerometer."""
        if self.vanes:
            return float(obs[self.index["beta"]])
        i = self.index
        altitude = -float(obs[i["gnss_down"]]) if "gnss_down" in i else _DEFAULT_ALTITUDE
        if not math.isfinite(altitude):
            altitude = _DEFAULT_ALTITUDE
        _, _, rho = isa(altitude)
        va = float(obs[i["airspeed"]])
        return float(obs[i["accel_y"]]) / (self._side_force * rho * va * va)

    def climb(self, obs: np.ndarray) -> float:
        """The climb rate (m/s, up): from the air data with vanes, else the GNSS's."""
        i = self.index
        if self.vanes:
            return climb_rate(float(obs[i["airspeed"]]), float(obs[i["alpha"]]),
                              float(obs[i["beta"]]), float(obs[i["phi"]]),
                              float(obs[i["theta"]]))
        return -float(obs[i["gnss_v_down"]])

    def climbs(self, col: dict[str, np.ndarray], rows: np.ndarray) -> list[float]:
        """:meth:`climb` of the rows ``rows`` of a batch's columns ``col`` (name -> (N,)),
        each computed as the single form computes it (bit for bit)."""
        if self.vanes:
            return [climb_rate(*row) for row in zip(
                *(col[k][rows].tolist() for k in ("airspeed", "alpha", "beta", "phi", "theta")),
                strict=True)]
        return [-v for v in col["gnss_v_down"][rows].tolist()]

    def check(self, obs: np.ndarray, extra: int, who: str, batch: int | None = None) -> Any:
        """``obs`` as float64, or ``ValueError`` naming ``who`` and the suite unless it has
        this layout's length (or that plus ``extra`` entries of a detector): one row, or
        ``(batch, D)``."""
        a = np.asarray(obs, dtype=np.float64)
        shape_ok = (a.ndim == 1 and batch is None) or (
            a.ndim == 2 and batch is not None and a.shape[0] == batch)
        if not shape_ok or a.shape[-1] not in (self.size, self.size + extra):
            what, shape = (("an observation", (self.size,)) if batch is None
                           else ("observations", (batch, self.size)))
            wider = (*shape[:-1], self.size + extra)
            raise ValueError(
                f"{who} expects {what} of shape {shape}, or {wider} with a detector's "
                f"entries (the sensor suite {self.label!r}, action mode "
                f"{self.action_mode!r}); got {a.shape}. Build it for the env it flies: "
                f"{who}.from_env(env), or sensors=... and action_mode=... as the env's")
        return a
