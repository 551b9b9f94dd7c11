"""Sensors: the paper's measurement y = x + noise, plus air data, thrust and altitude.

The paper (Section IV) adds white noise of standard deviation 0.3, 0.3 and 1.2 m/s to
u, v, w and 0.1 deg (deg/s) to every attitude angle and body rate. It does not give the
air-data, thrust or altitude noise: those defaults are our choice and say so.

Each channel ``j`` measures ``y_j = scale_j * x_j + bias_j + std_j * n_j`` with ``n_j``
standard normal. The paper's sensors are ideal apart from the noise (scale 1, bias 0);
with plant uncertainty (:mod:`uasfault_env.uncertainty`) every episode draws its own scale
factors and biases.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

from uasfault_env.param_checks import store_floats

#: Order of the measurement vector (``info["measurement"]``).
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta",
                     "airspeed", "alpha", "beta", "thrust")
#: Every sensed channel: the measurements, then barometric altitude (m). The order of
#: ``info["measurement_substeps"]``, :meth:`SensorParams.std` and the realised plant's
#: sensor scale factors and biases (:mod:`uasfault_env.uncertainty`).
SENSOR_CHANNELS = (*MEASUREMENT_NAMES, "altitude")
#: Number of standard normals each sensor sample consumes (measurements + altitude).
NOISE_WIDTH = len(SENSOR_CHANNELS)

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class SensorParams:
    """White measurement-noise standard deviations (SI units, rad)."""

    # Paper, Section IV.
    u: float = 0.3  #: m/s
    v: float = 0.3  #: m/s
    w: float = 1.2  #: m/s
    p: float = 0.1 * _DEG  #: rad/s
    q: float = 0.1 * _DEG  #: rad/s
    r: float = 0.1 * _DEG  #: rad/s
    phi: float = 0.1 * _DEG  #: rad
    theta: float = 0.1 * _DEG  #: rad
    # Our choice (not in the paper): pitot, vanes, thrust estimate, barometric altitude.
    airspeed: float = 0.3  #: m/s
    alpha: float = 0.1 * _DEG  #: rad
    beta: float = 0.1 * _DEG  #: rad
    thrust: float = 0.2  #: N
    altitude: float = 0.5  #: m

    def __post_init__(self) -> None:
        store_floats(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorParams.{f.name} must be a finite std >= 0, got {value!r}")

    def std(self) -> np.ndarray:
        """Standard deviations in the order of :data:`MEASUREMENT_NAMES`, then altitude."""
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def noiseless(cls) -> SensorParams:
        """Sensors with every noise switched off."""
        return cls(**{f.name: 0.0 for f in fields(cls)})
