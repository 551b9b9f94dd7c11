"""Plant uncertainty: every episode flies its own airframe, servos and sensors.

A fault detector or a controller carries a model of the nominal Aerosonde; no real
aircraft is exactly that. With ``gym.make("UASFault-v0", plant_uncertainty=...)`` each
episode draws its *realised plant* (:class:`RealisedPlant`) from the episode's seed:
every parameter independently and uniformly within its spread, ``U`` below being one
uniform draw in [-1, 1) per parameter. The groups, and what a spread means in each, are
our modelling choices:

=================  ====================================================================
group              realised value
=================  ====================================================================
``aero``           each aerodynamic derivative of :data:`AERO_FIELDS` (lift, drag,
                   side force and moment derivatives, Oswald factor; not the control
                   derivatives): ``value * (1 + aero U)``
``control``        each control derivative of :data:`CONTROL_FIELDS` (control power
                   and control drag): ``value * (1 + control U)``
``mass``           mass and each inertia ``jx, jy, jz, jxz``: ``value * (1 + mass U)``
``cg``             CG position along body x and along body z, each
                   ``cg_x + cg * chord * U`` (a fraction of the mean aerodynamic chord)
``servo``          each channel's servo time constant and rate limit (5 channels,
                   drawn apart): ``tau * (1 + servo U)``, ``rate * (1 + servo U)``
``sensor_scale``   each channel's scale factor (the suite's channels, :mod:`uasfault_env.
                   sensors`): ``1 + sensor_scale U``
``sensor_bias``    each channel's bias: ``sensor_bias * sigma * U``, ``sigma`` the
                   channel's scale of error (its noise standard deviation, else its
                   Gauss-Markov spread: :meth:`~uasfault_env.sensors.SensorSuite.sigma`),
                   or its preset's with the noise on where that one is 0 (noise off)
``sensor_delay``   each channel group's delay: ``delay * (1 + sensor_delay U)``, one draw
                   per group carried (quantised to the simulation step when flown)
=================  ====================================================================

The sensors then measure ``scale * truth + bias + std * noise`` (:mod:`uasfault_env.
sensors`). A single number ``s`` stands for :meth:`PlantUncertainty.from_spread`:
``s`` in every plant group and the delays, ``s / 10`` in the scale factors and ``10 s``
noise standard deviations of bias (10 % gives 1 % scale factors, biases of one standard
deviation and delays 10 % off).

Draws. :meth:`PlantUncertainty.draw` takes :func:`n_draws` uniforms from the generator in
one call, in the order of the table (the fields of :data:`AERO_FIELDS`,
:data:`CONTROL_FIELDS`, :data:`MASS_FIELDS`, CG x then z, the 5 time constants, the 5 rate
limits, a scale factor and a bias per channel, a delay per channel group), whatever the
spreads: a group's realised values do not depend on the other groups' spreads. The
environment gives the plant its own child of the episode's generator, and draws nothing at
all when every spread is 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from uasfault_env.actuators import CHANNELS, ActuatorParams
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import GROUPS, SensorSuite, channel_sigma_fallback

#: The ``aero`` group: aerodynamic derivatives (and the Oswald factor) of
#: :class:`~uasfault_env.params.AerosondeParams`, control derivatives excluded.
AERO_FIELDS = ("cl0", "cl_alpha", "cl_q", "cl_alpha_dot", "cd_min", "oswald", "cy_beta",
               "cy_p", "cy_r", "cm0", "cm_alpha", "cm_q", "cm_alpha_dot", "cl_beta", "cl_p",
               "cl_r", "cn_beta", "cn_p", "cn_r")
#: The ``control`` group: control power and control drag.
CONTROL_FIELDS = ("cl_de", "cd_de", "cd_da", "cy_da", "cm_de", "cl_da", "cn_da")
#: The ``mass`` group: mass and inertia tensor.
MASS_FIELDS = ("mass", "jx", "jy", "jz", "jxz")
#: Uniform draws per realised plant before the sensors'.
AIRFRAME_DRAWS = (len(AERO_FIELDS) + len(CONTROL_FIELDS) + len(MASS_FIELDS) + 2
                  + 2 * len(CHANNELS))
#: Groups whose spread is relative and must stay below 1 (a sign must not flip).
_RELATIVE = ("aero", "control", "mass", "servo", "sensor_scale", "sensor_delay")


def n_draws(sensors: SensorSuite) -> int:
    """Uniform draws per realised plant flying ``sensors``."""
    return AIRFRAME_DRAWS + 2 * len(sensors.channels) + len(sensors.groups())


@dataclass(frozen=True)
class PlantUncertainty:
    """Spread of the realised plant per group (module docstring); 0 = nominal.

    Attributes:
        aero: relative spread of the aerodynamic derivatives, in [0, 1).
        control: relative spread of the control derivatives, in [0, 1).
        mass: relative spread of mass and inertias, in [0, 1), and small enough that
            every draw keeps the inertia tensor positive definite.
        cg: CG shift along body x and z, fraction of the mean aerodynamic chord, >= 0.
        servo: relative spread of servo time constants and rate limits, in [0, 1).
        sensor_scale: relative spread of the sensor scale factors, in [0, 1).
        sensor_bias: sensor bias, in noise standard deviations of its channel, >= 0.
        sensor_delay: relative spread of the sensor delays, in [0, 1).
    """

    aero: float = 0.0
    control: float = 0.0
    mass: float = 0.0
    cg: float = 0.0
    servo: float = 0.0
    sensor_scale: float = 0.0
    sensor_bias: float = 0.0
    sensor_delay: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)):
                raise ValueError(f"PlantUncertainty.{f.name} must be a number, got {value!r}")
            value = float(value)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PlantUncertainty.{f.name} must be finite and >= 0, "
                                 f"got {value!r}")
            if f.name in _RELATIVE and value >= 1.0:
                raise ValueError(f"PlantUncertainty.{f.name} is a relative spread and must "
                                 f"be in [0, 1), got {value!r}")
            object.__setattr__(self, f.name, value)

    @classmethod
    def from_spread(cls, spread: float) -> PlantUncertainty:
        """One relative spread ``s`` (in [0, 1)): ``s`` for the airframe and servo groups
        and the sensor delays, ``s / 10`` for the sensor scale factors, ``10 s`` standard
        deviations of bias."""
        if isinstance(spread, bool) or not isinstance(spread, (int, float, np.integer,
                                                               np.floating)):
            raise ValueError(f"plant_uncertainty must be a number in [0, 1) or a "
                             f"PlantUncertainty, got {spread!r}")
        s = float(spread)
        if not (math.isfinite(s) and 0.0 <= s < 1.0):
            raise ValueError(f"plant_uncertainty: a single spread must be in [0, 1), got {s!r}")
        return cls(aero=s, control=s, mass=s, cg=s, servo=s, sensor_scale=s / 10.0,
                   sensor_bias=10.0 * s, sensor_delay=s)

    @property
    def enabled(self) -> bool:
        """Whether any spread is non-zero (else every episode flies the nominal plant)."""
        return any(getattr(self, f.name) != 0.0 for f in fields(self))

    def check_airframe(self, airframe: AerosondeParams) -> None:
        """Raise ``ValueError`` unless every draw of ``airframe`` keeps its inertia tensor
        positive definite: ``(1 - mass)^2 jx jz > (1 + mass)^2 jxz^2``."""
        low, high = 1.0 - self.mass, 1.0 + self.mass
        if low * low * airframe.jx * airframe.jz <= high * high * airframe.jxz ** 2:
            limit = _pd_limit(airframe)
            raise ValueError(f"PlantUncertainty.mass = {self.mass} can make the inertia "
                             f"tensor of this airframe singular; it must be below "
                             f"{limit:.4f}")

    def draw(self, rng: np.random.Generator, airframe: AerosondeParams,
             actuators: ActuatorParams, sensors: SensorSuite) -> RealisedPlant:
        """One realised plant about the nominal ``airframe``, ``actuators`` and
        ``sensors`` (:func:`n_draws` uniforms from ``rng``)."""
        u = iter(rng.uniform(-1.0, 1.0, size=n_draws(sensors)).tolist())
        changes: dict[str, Any] = {}
        for names, spread in ((AERO_FIELDS, self.aero), (CONTROL_FIELDS, self.control),
                              (MASS_FIELDS, self.mass)):
            for name in names:
                changes[name] = getattr(airframe, name) * (1.0 + spread * next(u))
        cg_x, cg_y, cg_z = airframe.cg
        shift = self.cg * airframe.chord
        changes["cg"] = (cg_x + shift * next(u), cg_y, cg_z + shift * next(u))
        tau, rate, _, _ = actuators.arrays()
        tau_r = tuple(float(v) * (1.0 + self.servo * next(u)) for v in tau)
        rate_r = tuple(float(v) * (1.0 + self.servo * next(u)) for v in rate)
        channels = sensors.channels
        scale = tuple(1.0 + self.sensor_scale * next(u) for _ in channels)
        sigma = sensors.sigma()
        unit = np.where(sigma > 0.0, sigma, channel_sigma_fallback(channels)).tolist()
        bias = tuple(self.sensor_bias * s * next(u) for s in unit)
        delay: list[float] = []
        for name, group in sensors.groups():
            d = group.delay * (1.0 + self.sensor_delay * next(u))
            delay.extend([d] * len(GROUPS[name]))
        return RealisedPlant(dataclasses.replace(airframe, **changes), tau_r, rate_r, scale,
                             bias, tuple(delay))


def _pd_limit(airframe: AerosondeParams) -> float:
    """The largest mass spread ``m`` with ``(1 - m) sqrt(jx jz) = (1 + m) |jxz|``."""
    k = abs(airframe.jxz) / math.sqrt(airframe.jx * airframe.jz)
    return (1.0 - k) / (1.0 + k)


@dataclass(frozen=True)
class RealisedPlant:
    """The plant one episode flies (SI units, rad).

    Attributes:
        airframe: the realised airframe.
        tau: servo time constant per actuator channel (``CHANNELS`` order), s.
        rate: servo rate limit per channel, rad/s (throttle 1/s).
        sensor_scale: scale factor per channel of the suite flown (its order).
        sensor_bias: bias per channel, in that channel's unit.
        sensor_delay: delay per channel, s (before the simulation step quantises it).
    """

    airframe: AerosondeParams
    tau: tuple[float, ...]
    rate: tuple[float, ...]
    sensor_scale: tuple[float, ...]
    sensor_bias: tuple[float, ...]
    sensor_delay: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, n in (("tau", len(CHANNELS)), ("rate", len(CHANNELS)),
                        ("sensor_bias", len(self.sensor_scale)),
                        ("sensor_delay", len(self.sensor_scale))):
            if len(getattr(self, name)) != n:
                raise ValueError(f"RealisedPlant.{name} must have {n} entries, "
                                 f"got {len(getattr(self, name))}")

    @classmethod
    def nominal(cls, airframe: AerosondeParams, actuators: ActuatorParams,
                sensors: SensorSuite) -> RealisedPlant:
        """The plant as configured: nominal servos, ideal sensor scale and bias, the
        sensors' nominal delays."""
        tau, rate, _, _ = actuators.arrays()
        n = len(sensors.channels)
        delay = tuple(sensors.channel_values("delay").tolist())
        return cls(airframe, tuple(tau.tolist()), tuple(rate.tolist()), (1.0,) * n,
                   (0.0,) * n, delay)

    def info(self) -> dict[str, Any]:
        """``info["plant"]``: ``airframe``, ``actuators`` (``tau``, ``rate``: (5,) arrays),
        ``sensor_scale``, ``sensor_bias`` and ``sensor_delay`` ((C,) arrays, the suite's
        channels), fresh copies."""
        return {"airframe": self.airframe,
                "actuators": {"tau": np.array(self.tau), "rate": np.array(self.rate)},
                "sensor_scale": np.array(self.sensor_scale),
                "sensor_bias": np.array(self.sensor_bias),
                "sensor_delay": np.array(self.sensor_delay)}


def as_uncertainty(value: object) -> PlantUncertainty:
    """The env's ``plant_uncertainty`` argument as a :class:`PlantUncertainty`.

    Accepts None (no uncertainty), one spread (:meth:`PlantUncertainty.from_spread`) or a
    :class:`PlantUncertainty`; anything else raises ``ValueError``.
    """
    if value is None:
        return PlantUncertainty()
    if isinstance(value, PlantUncertainty):
        return value
    return PlantUncertainty.from_spread(value)  # type: ignore[arg-type]
