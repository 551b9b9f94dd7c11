"""Column tables of the packed arrays that pass between the detector's modules.

Writers and readers take their offsets from these tables, so each column is named once:

* a sensor sample (13,): the env's :data:`uasfault_env.sensors.SENSOR_CHANNELS` (read by
  :mod:`detectors.bank`, :mod:`detectors.bank_kernel`, :mod:`detectors.decision`);
* the bank's surface inputs (N, 4) (:data:`SURFACE_INPUTS`), written by
  :func:`detectors.decision.healthy_step`, read by :mod:`detectors.bank_kernel` and
  :meth:`detectors.bank.UKFBank.step`.
"""

from __future__ import annotations

from uasfault_env.sensors import SENSOR_CHANNELS

#: Columns of a sensor sample read beyond the filters' measurement channels: the air data
#: (m/s, rad, rad), the measured thrust (N) and the barometric altitude (m).
AIRSPEED, ALPHA, BETA, THRUST, ALTITUDE = (
    SENSOR_CHANNELS.index(name) for name in ("airspeed", "alpha", "beta", "thrust", "altitude"))

#: Columns of the bank's surface inputs (N, 4): per effective surface (aileron, elevator),
#: its expected motion over the step (rad: the healthy servo's), then whether it is
#: suspect (1.0: it may not follow its commands).
SURFACE_INPUTS = ("aileron_increment", "elevator_increment", "aileron_suspect",
                  "elevator_suspect")
#: Column of surface j's increment is ``INPUT_INCREMENT + j``, of its flag
#: ``INPUT_SUSPECT + j`` (j = 0 aileron, 1 elevator).
INPUT_INCREMENT = SURFACE_INPUTS.index("aileron_increment")
INPUT_SUSPECT = SURFACE_INPUTS.index("aileron_suspect")
