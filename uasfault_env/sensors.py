"""Sensor suites: what the aircraft measures, at what rate, how late, how noisy, how biased.

A :class:`SensorSuite` holds one :class:`SensorGroup` (or None: not carried) per channel
group of :data:`GROUPS`; the channels of the groups carried, in the order of
:data:`GROUPS`, are the suite's ``channels`` (``env.unwrapped.sensor_channels``). The
environment takes a preset name (:data:`PRESETS`), a suite, or a :class:`SensorParams`
(the paper's suite with other noise levels): ``gym.make("UASFault-v1", sensors=...)``.

Channels (SI units, rad; body axes x forward, y right, z down; NED for the GNSS):

=================  ==============================================  =========================
group              channels                                        measures
=================  ==============================================  =========================
``body_velocity``  ``u v w``                                       ground velocity, body
                                                                   axes (m/s)
``gyro``           ``p q r``                                       body rates (rad/s)
``accel``          ``accel_x accel_y accel_z``                     specific force, body axes
                                                                   (m/s^2): the aerodynamic
                                                                   and thrust force over the
                                                                   mass (gravity excluded)
``attitude``       ``phi theta``                                   roll and pitch (rad)
``heading``        ``psi``                                         heading (rad, in
                                                                   [-pi, pi))
``gnss_velocity``  ``gnss_v_north gnss_v_east gnss_v_down``        ground velocity, NED (m/s)
``gnss_position``  ``gnss_north gnss_east gnss_down``              position, NED (m)
``airspeed``       ``airspeed``                                    pitot airspeed (m/s)
``vanes``          ``alpha beta``                                  angle of attack and
                                                                   sideslip (rad)
``thrust``         ``thrust``                                      propeller thrust (N)
``altitude``       ``altitude``                                    barometric altitude (m)
``rpm``            ``rpm``                                         propeller shaft speed
                                                                   (rev/min)
=================  ==============================================  =========================

Every suite carries ``gyro``, ``attitude``, ``airspeed`` and ``altitude``: the
observation's errors to the references and every autopilot read them.

What a channel delivers (:class:`SensorGroup`, simulated by :mod:`uasfault_env.sensing`):
a sample every ``1 / rate`` seconds (None: every simulation step), each reaching the
autopilot ``delay`` seconds after the instant it measures (quantised to the simulation
step), of the truth through a first-order ``lag``, as ``scale * truth + bias + turn_on +
walk + markov + noise``: ``scale`` and ``bias`` the realised plant's calibration
(:mod:`uasfault_env.uncertainty`; 1 and 0 on the nominal plant), ``turn_on`` a constant
drawn at every reset (a power-up), ``walk`` a random walk, ``markov`` a first-order
Gauss-Markov error of time constant ``markov_tau``, ``noise`` white per sample (its
standard deviation ``noise + noise_fraction * |truth|``; the gyros' and accelerometers'
times the suite's ``vibration``).

Presets (each number's source beside it; "our choice" where none exists):

``"paper"``: the seed paper's measured states (Yang et al. 2013, Section IV: ``u v w`` at
0.3, 0.3, 1.2 m/s, rates and angles at 0.1 deg) and the "other available information
(airspeed, AoA, sideslip, thrust)" it names as its filters' inputs, with a barometric
altitude for the task; every channel every simulation step, no delay, no bias. The
paper gives no figure for the air data, thrust or altitude: 0.3 m/s, 0.1 deg, 0.2 N and
0.5 m are our choice (:class:`SensorParams`). No small aircraft carries vanes of 0.1 deg
or a thrust gauge.

``"small-uas"``: a Pixhawk-class autopilot's data, no vanes, no thrust gauge:

=============  ======  ======  =================  =============================  ===========
channel        rate    delay   noise (1 sigma)    bias / drift                   source
=============  ======  ======  =================  =============================  ===========
gyros          100 Hz  0       0.2 deg/s          turn-on 0.5 deg/s; random      [1] [2]
                                                  walk 3.9e-5 rad/s^2/sqrt(Hz)
accelerometers 100 Hz  0       0.15 m/s^2         turn-on 0.2 m/s^2; random      [1] [2]
                                                  walk 6e-3 m/s^3/sqrt(Hz)
roll, pitch    100 Hz  0       --                 Gauss-Markov 0.3 deg, tau 60 s [3]
heading        100 Hz  0       --                 Gauss-Markov 1 deg, tau 60 s   [3]
GNSS velocity  5 Hz    0.12 s  0.2 / 0.2 / 0.4                                   [4] [5]
                               m/s (N / E / D)
GNSS position  5 Hz    0.12 s  --                 Gauss-Markov 1.5 / 1.5 / 3 m,  [4] [5]
                                                  tau 60 s
pitot          50 Hz   0       0.5 m/s, lag       turn-on 0.3 m/s                [6]
                               0.05 s
baro altitude  20 Hz   0       0.3 m              Gauss-Markov 1 m, tau 300 s    [7]
motor RPM      50 Hz   0       1 % of reading                                    [8]
=============  ======  ======  =================  =============================  ===========

[1] TDK ICM-42688-P data sheet: gyro noise density 0.0028 deg/s/sqrt(Hz) (0.02 deg/s per
sample over 50 Hz), accelerometer 70 ug/sqrt(Hz); the gyro's 0.2 deg/s adds the
vibration that remains after the autopilot's filter (our choice). [2] PX4 Gazebo-classic
IMU plugin (``gazebo_imu_plugin.h``): gyro turn-on bias 0.5 deg/s and random walk 3.88e-5
rad/s^2/sqrt(Hz), accelerometer turn-on 0.196 m/s^2 and walk 6e-3 m/s^3/sqrt(Hz). [3] Our
choice for an EKF-class attitude estimate (the autopilot's, not a sensor). [4] PX4
Gazebo-classic GPS plugin (``gazebo_gps_plugin.h``): 5 Hz, 120 ms, velocity noise 0.2 m/s
horizontal, 0.4 m/s vertical. [5] ArduPilot ``AP_GPS_UBLOX.cpp`` ``get_lag()``: 0.12 s for
u-blox M8 to M10 "from flight logs"; ``GPS_RATE_MS`` 200 (5 Hz). [6] MS4525DO-class
differential pressure sensor; noise, lag and offset our choice. [7] PX4's barometer fusion
rate (``params_barometer.yaml``, 20 Hz); noise and drift our choice. [8] ESC telemetry
(ArduPilot RPM and PX4 DShot docs: RPM is measured, thrust is not).

``vibration`` scales the gyro and accelerometer noise (1 by default; PX4's EKF2 tuning,
0.015 rad/s and 0.35 m/s^2, is the equivalent of about 4x on the gyros and 2x on the
accelerometers).

``"small-uas-vanes"``: ``"small-uas"`` plus alpha and beta vanes at 50 Hz, 1 deg noise,
first-order lag 0.05 s (for aircraft that carry a boom; 1-2 deg is a realistic accuracy,
MDPI Drones 2024, 8(12), 758).

Example:
    >>> suite = SensorSuite.preset("small-uas")
    >>> suite.channels[:6]
    ('p', 'q', 'r', 'accel_x', 'accel_y', 'accel_z')
    >>> suite.gnss_velocity.rate, suite.gnss_velocity.delay
    (5.0, 0.12)
    >>> SensorSuite.preset("paper").channels == SENSOR_CHANNELS
    True
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np

from uasfault_env.param_checks import ArgumentTypeError, describe, store_floats

#: Order of the paper's measurement vector (its measured states and air data, thrust).
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta",
                     "airspeed", "alpha", "beta", "thrust")
#: The channels of the ``"paper"`` suite: the measurements, then barometric altitude (m).
#: The order of ``info["measurement_substeps"]`` on that suite and of :meth:`SensorParams.
#: std`.
SENSOR_CHANNELS = (*MEASUREMENT_NAMES, "altitude")

#: Channel groups in suite order: group name -> its channels.
GROUPS: dict[str, tuple[str, ...]] = {
    "body_velocity": ("u", "v", "w"),
    "gyro": ("p", "q", "r"),
    "accel": ("accel_x", "accel_y", "accel_z"),
    "attitude": ("phi", "theta"),
    "heading": ("psi",),
    "gnss_velocity": ("gnss_v_north", "gnss_v_east", "gnss_v_down"),
    "gnss_position": ("gnss_north", "gnss_east", "gnss_down"),
    "airspeed": ("airspeed",),
    "vanes": ("alpha", "beta"),
    "thrust": ("thrust",),
    "altitude": ("altitude",),
    "rpm": ("rpm",),
}
#: Every channel any suite can carry, in suite order.
ALL_CHANNELS = tuple(c for channels in GROUPS.values() for c in channels)
#: The group of each channel.
GROUP_OF = {c: g for g, channels in GROUPS.items() for c in channels}
#: Groups every suite carries (the task's errors and the autopilots read them).
REQUIRED_GROUPS = ("gyro", "attitude", "airspeed", "altitude")
#: Groups whose white noise the suite's ``vibration`` scales.
VIBRATING_GROUPS = ("gyro", "accel")
#: Unit of each channel, for messages and docs.
UNITS = {**dict.fromkeys(("u", "v", "w", "airspeed", "gnss_v_north", "gnss_v_east",
                          "gnss_v_down"), "m/s"),
         **dict.fromkeys(("p", "q", "r"), "rad/s"),
         **dict.fromkeys(("accel_x", "accel_y", "accel_z"), "m/s^2"),
         **dict.fromkeys(("phi", "theta", "psi", "alpha", "beta"), "rad"),
         **dict.fromkeys(("gnss_north", "gnss_east", "gnss_down", "altitude"), "m"),
         "thrust": "N", "rpm": "rev/min"}

_DEG = math.pi / 180.0
#: Fields of :class:`SensorGroup` that take one value per channel (a number for all).
PER_CHANNEL = ("noise", "turn_on", "random_walk", "markov")


@dataclass(frozen=True)
class SensorParams:
    """White measurement-noise standard deviations of the ``"paper"`` suite (SI, rad)."""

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
        """Standard deviations in the order of :data:`SENSOR_CHANNELS`."""
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def noiseless(cls) -> SensorParams:
        """Sensors with every noise switched off."""
        return cls(**{f.name: 0.0 for f in fields(cls)})


PerChannel = float | tuple[float, ...]


@dataclass(frozen=True)
class SensorGroup:
    """How one channel group measures (SI units of its channels; see the module docstring).

    ``noise``, ``turn_on``, ``random_walk`` and ``markov`` take one number for every
    channel of the group or a tuple of one per channel (checked by :class:`SensorSuite`).

    Attributes:
        rate: samples per second (Hz), at most the simulation rate ``1 / dt``; None: every
            simulation step.
        delay: s from the instant a sample measures to its arrival (>= 0; quantised to
            the simulation step).
        noise: white noise, 1 sigma per sample.
        noise_fraction: white noise proportional to the reading (1 sigma, a fraction).
        turn_on: 1 sigma of the bias drawn at every reset.
        random_walk: bias random walk, unit/s/sqrt(Hz) (the bias's spread grows as
            ``random_walk * sqrt(t)``).
        markov: stationary 1 sigma of a first-order Gauss-Markov error.
        markov_tau: its time constant (s, > 0).
        lag: first-order lag time constant of the sensed value (s, >= 0; 0: none).
    """

    rate: float | None = None
    delay: float = 0.0
    noise: PerChannel = 0.0
    noise_fraction: float = 0.0
    turn_on: PerChannel = 0.0
    random_walk: PerChannel = 0.0
    markov: PerChannel = 0.0
    markov_tau: float = 60.0
    lag: float = 0.0

    def __post_init__(self) -> None:
        if self.rate is not None:
            store_floats(self, ("rate",))
            if not (math.isfinite(self.rate) and self.rate > 0.0):
                raise ValueError(f"SensorGroup.rate must be None (every simulation step) or "
                                 f"a frequency > 0 Hz, got {self.rate!r}")
        store_floats(self, ("delay", "noise_fraction", "markov_tau", "lag", *PER_CHANNEL))
        for name in ("delay", "noise_fraction", "lag", *PER_CHANNEL):
            values = getattr(self, name)
            for value in values if isinstance(values, tuple) else (values,):
                if not (math.isfinite(value) and value >= 0.0):
                    what = "a time >= 0 s" if name in ("delay", "lag") else "finite and >= 0"
                    raise ValueError(f"SensorGroup.{name} must be {what}, got {values!r}")
        if not (math.isfinite(self.markov_tau) and self.markov_tau > 0.0):
            raise ValueError(f"SensorGroup.markov_tau must be a time > 0 s, "
                             f"got {self.markov_tau!r}")

    def values(self, name: str, count: int) -> tuple[float, ...]:
        """Field ``name`` (one of :data:`PER_CHANNEL`) for ``count`` channels."""
        value = getattr(self, name)
        return value if isinstance(value, tuple) else (value,) * count

    def noiseless(self) -> SensorGroup:
        """The same rate, delay and lag without noise, biases or errors."""
        return dataclasses.replace(self, noise=0.0, noise_fraction=0.0, turn_on=0.0,
                                   random_walk=0.0, markov=0.0)


def _group(name: str, value: object) -> SensorGroup | None:
    if value is not None and not isinstance(value, SensorGroup):
        raise ArgumentTypeError(f"SensorSuite.{name} must be a SensorGroup or None (not "
                                f"carried), got {describe(value)}")
    return value


@dataclass(frozen=True)
class SensorSuite:
    """The sensors an aircraft carries: one :class:`SensorGroup` per channel group, None
    for a group it does not carry (module docstring).

    Raises:
        ValueError: a per-channel tuple of the wrong length, a missing required group
            (:data:`REQUIRED_GROUPS`) or a ``vibration`` that is not finite and >= 0, naming
            the field.
    """

    body_velocity: SensorGroup | None = None
    gyro: SensorGroup | None = None
    accel: SensorGroup | None = None
    attitude: SensorGroup | None = None
    heading: SensorGroup | None = None
    gnss_velocity: SensorGroup | None = None
    gnss_position: SensorGroup | None = None
    airspeed: SensorGroup | None = None
    vanes: SensorGroup | None = None
    thrust: SensorGroup | None = None
    altitude: SensorGroup | None = None
    rpm: SensorGroup | None = None
    vibration: float = 1.0  #: factor on the gyro and accelerometer white noise

    def __post_init__(self) -> None:
        for name in GROUPS:
            group = _group(name, getattr(self, name))
            if group is None:
                continue
            n = len(GROUPS[name])
            for key in PER_CHANNEL:
                value = getattr(group, key)
                if isinstance(value, tuple) and len(value) != n:
                    raise ValueError(f"SensorSuite.{name}.{key} has {len(value)} entries; the "
                                     f"group has {n} channels {GROUPS[name]} (or give one "
                                     f"number for all)")
        missing = [g for g in REQUIRED_GROUPS if getattr(self, g) is None]
        if missing:
            raise ValueError(f"SensorSuite: groups {missing} missing; every suite carries "
                             f"{list(REQUIRED_GROUPS)} (the observation's errors to the "
                             f"references and every autopilot read them)")
        store_floats(self, ("vibration",))
        if not (math.isfinite(self.vibration) and self.vibration >= 0.0):
            raise ValueError(f"SensorSuite.vibration must be finite and >= 0, "
                             f"got {self.vibration!r}")

    # --- what it carries -------------------------------------------------------------
    def groups(self) -> tuple[tuple[str, SensorGroup], ...]:
        """(name, group) of every group carried, in suite order."""
        out = []
        for name in GROUPS:
            group = getattr(self, name)
            if group is not None:
                out.append((name, group))
        return tuple(out)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels carried, in suite order (``env.unwrapped.sensor_channels``)."""
        return tuple(c for name, _ in self.groups() for c in GROUPS[name])

    def channel_values(self, name: str) -> np.ndarray:
        """Field ``name`` of :class:`SensorGroup` per channel (float64, suite order):
        one of :data:`PER_CHANNEL`, or ``delay``, ``lag``, ``noise_fraction``,
        ``markov_tau``; ``noise`` includes the ``vibration`` factor."""
        out: list[float] = []
        for group_name, group in self.groups():
            n = len(GROUPS[group_name])
            if name in PER_CHANNEL:
                values = group.values(name, n)
                if name == "noise" and group_name in VIBRATING_GROUPS:
                    values = tuple(v * self.vibration for v in values)
            else:
                values = (float(getattr(group, name)),) * n
            out.extend(values)
        return np.array(out, dtype=np.float64)

    def rates(self) -> tuple[float | None, ...]:
        """Each channel's rate (Hz; None: every simulation step), suite order."""
        return tuple(g.rate for name, g in self.groups() for _ in GROUPS[name])

    def sigma(self) -> np.ndarray:
        """Each channel's scale of error (suite order): its white noise, else its
        Gauss-Markov spread, else 0 (the unit of the plant's sensor biases,
        :mod:`uasfault_env.uncertainty`)."""
        noise, markov = self.channel_values("noise"), self.channel_values("markov")
        out: np.ndarray = np.where(noise > 0.0, noise, markov)
        return out

    @property
    def paper_form(self) -> bool:
        """Whether this is the paper's kind of suite: its channels (:data:`SENSOR_CHANNELS`),
        each every simulation step, at once, unfiltered, with white noise alone."""
        return self.channels == SENSOR_CHANNELS and all(
            g.rate is None and g.delay == 0.0 and g.lag == 0.0 and g.noise_fraction == 0.0
            and not any(any(g.values(k, 1)) for k in ("turn_on", "random_walk", "markov"))
            for _, g in self.groups())

    # --- variants ----------------------------------------------------------------------
    def noiseless(self) -> SensorSuite:
        """The same sensors without noise, biases or errors (``noise=False``)."""
        changes: dict[str, Any] = {name: group.noiseless() for name, group in self.groups()}
        return dataclasses.replace(self, **changes)

    def check_rates(self, dt: float, field: str = "sensors") -> None:
        """``ValueError`` (naming ``field.group.rate``) unless every rate is at most the
        simulation rate ``1 / dt``."""
        for name, group in self.groups():
            if group.rate is not None and group.rate * dt > 1.0 + 1e-9:
                raise ValueError(f"{field}.{name}.rate = {group.rate:g} Hz exceeds the "
                                 f"simulation rate 1/dt = {1.0 / dt:g} Hz; lower it, or "
                                 f"use dt <= {1.0 / group.rate:g} s")

    # --- constructors ------------------------------------------------------------------
    @classmethod
    def paper(cls, params: SensorParams | None = None) -> SensorSuite:
        """The ``"paper"`` suite with the noise levels of ``params`` (default the
        paper's): every channel of :data:`SENSOR_CHANNELS` every simulation step."""
        p = params or SensorParams()
        return cls(body_velocity=SensorGroup(noise=(p.u, p.v, p.w)),
                   gyro=SensorGroup(noise=(p.p, p.q, p.r)),
                   attitude=SensorGroup(noise=(p.phi, p.theta)),
                   airspeed=SensorGroup(noise=p.airspeed),
                   vanes=SensorGroup(noise=(p.alpha, p.beta)),
                   thrust=SensorGroup(noise=p.thrust),
                   altitude=SensorGroup(noise=p.altitude))

    @classmethod
    def small_uas(cls, vanes: bool = False, vibration: float = 1.0) -> SensorSuite:
        """The ``"small-uas"`` suite (``vanes``: ``"small-uas-vanes"``), module docstring."""
        return cls(
            gyro=SensorGroup(rate=100.0, noise=0.2 * _DEG, turn_on=0.5 * _DEG,
                             random_walk=3.9e-5),
            accel=SensorGroup(rate=100.0, noise=0.15, turn_on=0.2, random_walk=6e-3),
            attitude=SensorGroup(rate=100.0, markov=0.3 * _DEG, markov_tau=60.0),
            heading=SensorGroup(rate=100.0, markov=1.0 * _DEG, markov_tau=60.0),
            gnss_velocity=SensorGroup(rate=5.0, delay=0.12, noise=(0.2, 0.2, 0.4)),
            gnss_position=SensorGroup(rate=5.0, delay=0.12, markov=(1.5, 1.5, 3.0),
                                      markov_tau=60.0),
            airspeed=SensorGroup(rate=50.0, noise=0.5, lag=0.05, turn_on=0.3),
            vanes=(SensorGroup(rate=50.0, noise=1.0 * _DEG, lag=0.05) if vanes else None),
            altitude=SensorGroup(rate=20.0, noise=0.3, markov=1.0, markov_tau=300.0),
            rpm=SensorGroup(rate=50.0, noise_fraction=0.01),
            vibration=vibration)

    @classmethod
    def preset(cls, name: str) -> SensorSuite:
        """The suite of a preset name (:data:`PRESETS`)."""
        if not isinstance(name, str) or name not in PRESETS:
            raise ValueError(f"sensors: unknown preset {name!r}; known presets: "
                             f"{list(PRESETS)}, or a SensorSuite or SensorParams")
        return PRESETS[name]


#: The named suites (module docstring).
PRESETS: dict[str, SensorSuite] = {
    "paper": SensorSuite.paper(),
    "small-uas": SensorSuite.small_uas(),
    "small-uas-vanes": SensorSuite.small_uas(vanes=True),
}
SensorSpec = str | SensorSuite | SensorParams | None


def suite_name(suite: SensorSuite) -> str:
    """The preset ``suite`` is, with or without its noise (``"custom"`` for another)."""
    for name, preset in PRESETS.items():
        if suite in (preset, preset.noiseless()):
            return name
    return "custom"


def resolve_sensors(spec: object, noise: bool = True, field: str = "sensors") -> SensorSuite:
    """The suite of ``spec``: a preset name, a :class:`SensorSuite` or a
    :class:`SensorParams` (the paper's suite at those noise levels), None for ``"paper"``.

    ``noise=False`` takes every noise and bias out (:meth:`SensorSuite.noiseless`),
    except from an explicit :class:`SensorParams`, whose noise levels are taken as given
    (as before suites existed).

    Raises:
        ValueError: an unknown preset name; ArgumentTypeError (also a ValueError): another
            type; both naming ``field``.
    """
    if isinstance(spec, SensorParams):
        return SensorSuite.paper(spec)
    if spec is None:
        suite = PRESETS["paper"]
    elif isinstance(spec, SensorSuite):
        suite = spec
    elif isinstance(spec, str):
        if spec not in PRESETS:
            raise ValueError(f"{field}: unknown preset {spec!r}; known presets: "
                             f"{list(PRESETS)}, or a SensorSuite or SensorParams")
        suite = PRESETS[spec]
    else:
        raise ArgumentTypeError(f"{field} must be a preset name {list(PRESETS)}, a "
                                f"SensorSuite, a SensorParams or None, got {describe(spec)}")
    return suite if noise else suite.noiseless()


def channel_sigma_fallback(channels: tuple[str, ...]) -> np.ndarray:
    """Each channel's scale of error in the presets with their noise on (the paper's for
    its channels, else the small UAS's with vanes): the unit of the plant's sensor biases
    where the suite flown has none (noise off)."""
    known: dict[str, float] = {}
    for name in ("small-uas-vanes", "paper"):  # the paper's win for its channels
        suite = PRESETS[name]
        known.update(zip(suite.channels, suite.sigma().tolist(), strict=True))
    return np.array([known.get(c, 0.0) for c in channels], dtype=np.float64)


def check_channels(names: object, field: str) -> tuple[str, ...]:
    """``names`` as a tuple of known channel names (:data:`ALL_CHANNELS`), else an error
    naming ``field``."""
    if isinstance(names, str) or not isinstance(names, (tuple, list)):
        raise ArgumentTypeError(f"{field} must be a tuple of channel names, got "
                                f"{describe(names)}")
    unknown = [n for n in names if n not in ALL_CHANNELS]
    if unknown:
        raise ValueError(f"{field}: unknown channel(s) {unknown}; channels are "
                         f"{list(ALL_CHANNELS)}")
    return tuple(names)
