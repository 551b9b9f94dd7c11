"""The environment's configuration: one frozen, validated object for every entry point.

:class:`EnvConfig` holds what ``gym.make("UASFault-v0", **kwargs)``, ``gym.make_vec``,
:class:`~uasfault_env.env.UASFaultEnv`, :class:`~uasfault_env.vector_env.
UASFaultVectorEnv` and :class:`~uasfault_env.env.FlightBatch` are configured by. Each
of them takes the same keywords, builds an ``EnvConfig`` from them (:meth:`EnvConfig.
build`) and reads its fields; each also takes a ready one, ``config=EnvConfig(...)``,
with keywords, if any, replacing its fields. The checks run once, when the object is
made, and raise errors naming the field (:mod:`uasfault_env.validation`). What needs the
flight mechanics (that the reference airspeed and the manoeuvres trim within the
surfaces' travel) is checked by :class:`~uasfault_env.env.FlightBatch` when it trims.

Example:
    >>> from uasfault_env.config import EnvConfig
    >>> cfg = EnvConfig(faults="none", wind="moderate", substeps=2)
    >>> cfg.control_dt, cfg.wind.turbulence, cfg.sensor_suite.body_velocity.noise
    (0.02, 'moderate', (0.3, 0.3, 1.2))
    >>> EnvConfig.build(cfg, noise=False, sensors="small-uas").sensor_suite.gyro.noise
    0.0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeGuard

from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import PRESETS, Fault, FaultSampler, compile_faults
from uasfault_env.params import AerosondeParams
from uasfault_env.references import Manoeuvres, as_manoeuvres
from uasfault_env.sensor_faults import SensorFault, compile_sensor_faults
from uasfault_env.sensors import SensorParams, SensorSpec, SensorSuite, resolve_sensors
from uasfault_env.simulator import FAULT_CAPACITY
from uasfault_env.task import TaskParams
from uasfault_env.uncertainty import PlantUncertainty, as_uncertainty
from uasfault_env.validation import (
    ArgumentTypeError,
    check_bool,
    check_choice,
    check_int,
    check_optional,
    check_real,
)
from uasfault_env.wind import TURBULENCE_LEVELS, WindParams

ACTION_MODES = ("effective", "surfaces")
FaultSpec = str | Sequence[Fault | SensorFault]
WindSpec = WindParams | str | None


def split_faults(spec: Sequence[Fault | SensorFault]
                 ) -> tuple[tuple[Fault, ...], tuple[SensorFault, ...]]:
    """A sequence of faults as its actuator faults and its sensor faults (in order)."""
    return (tuple(f for f in spec if isinstance(f, Fault)),
            tuple(f for f in spec if isinstance(f, SensorFault)))


def check_faults(spec: object, field: str, channels: Sequence[str] | None = None,
                 duration: float | None = None) -> None:
    """Raise ``ValueError`` (naming ``field``) unless ``spec`` is a valid fault spec.

    Valid: ``"random"``, ``"none"``, a preset name, or a sequence of :class:`Fault` and
    :class:`~uasfault_env.sensor_faults.SensorFault` that fits the fault tables (the
    sensor faults on ``channels``, the suite's, when given) and, when ``duration`` (s, the
    episode's length) is given, of faults that all start before the episode ends: one
    starting at or after it would never act, and would be scored as a missed detection.
    A preset stays valid whatever the duration (its windows are the paper's 100 s
    flights; a shorter episode flies those that start within it).
    """
    if isinstance(spec, str):
        if spec not in ("random", "none", *PRESETS):
            raise ValueError(f"{field}: unknown preset {spec!r}; known presets: "
                             f"{sorted(PRESETS)}, or 'random', 'none', a sequence of Fault "
                             f"and SensorFault")
        return
    if not (isinstance(spec, Sequence)
            and all(isinstance(f, (Fault, SensorFault)) for f in spec)):
        raise ValueError(f"{field} must be 'random', 'none', a preset name or a sequence "
                         f"of Fault and SensorFault, got {spec!r}")
    if duration is not None:
        check_onsets(spec, field, duration)
    actuator, sensor = split_faults(spec)
    try:
        compile_faults(actuator, FAULT_CAPACITY)
    except ValueError as err:
        raise ValueError(f"{field}: {err}") from None
    if channels is not None:
        compile_sensor_faults(sensor, tuple(channels), field=field)


def check_onsets(faults: Sequence[Fault | SensorFault], field: str, duration: float) -> None:
    """``ValueError`` naming ``field`` and ``duration`` (s) when a fault of ``faults``
    starts at or after the episode's end (it would never act)."""
    for k, fault in enumerate(faults):
        if fault.start >= duration:
            what = (f"Fault({fault.surface!r}, {fault.kind!r})" if isinstance(fault, Fault)
                    else f"SensorFault({fault.channel!r}, {fault.kind!r})")
            raise ValueError(f"{field}[{k}]: {what} starts at {fault.start:g} s, at or "
                             f"after the episode's end (duration = {duration:g} s), so it "
                             f"would never act; its start must be < {duration:g} s")


def check_plant_uncertainty(value: object, airframe: AerosondeParams | None = None
                            ) -> PlantUncertainty:
    """The env's ``plant_uncertainty`` (None, one relative spread or a
    :class:`PlantUncertainty`) resolved and checked, or ``ValueError``.

    The one rule for every entry point (the env, :class:`agents.suites.Scenario`,
    ``scripts/train.py``): a single spread in [0, 1), where a relative spread could flip a
    derivative's sign, and no more mass spread than keeps every drawn inertia tensor of
    ``airframe`` (default the nominal Aerosonde, about 0.818) positive definite. Whether a
    drawn plant trims is checked when an episode draws it.
    """
    uncertainty = as_uncertainty(value)
    if uncertainty.enabled:
        uncertainty.check_airframe(AerosondeParams() if airframe is None else airframe)
    return uncertainty


def per_env_specs(spec: object) -> TypeGuard[list[FaultSpec] | tuple[FaultSpec, ...]]:
    """Whether ``spec`` is a list of per-environment fault specs (a non-empty list or
    tuple holding no :class:`Fault` or SensorFault), not one spec."""
    return (isinstance(spec, (list, tuple)) and len(spec) > 0
            and not any(isinstance(s, (Fault, SensorFault)) for s in spec))


def resolve_wind(spec: object, field: str) -> WindParams:
    """``spec`` (None, a :class:`WindParams` or a turbulence level name) as WindParams, or
    ``ValueError`` naming ``field``."""
    if spec is None:
        return WindParams()
    if isinstance(spec, WindParams):
        return spec
    if isinstance(spec, str) and spec in TURBULENCE_LEVELS:
        return WindParams(turbulence=spec)
    raise ValueError(f"{field} must be a WindParams or one of {TURBULENCE_LEVELS}, "
                     f"got {spec!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment is configured by (SI units; the keywords of
    :class:`~uasfault_env.env.UASFaultEnv`, whose docstring says what each does).

    Made from the keywords as given (None for a parameter object means its default; NumPy
    numbers are numbers) and checked on construction; the fields then hold the resolved
    values: ``airframe``, ``actuators``, ``task`` and ``sampler`` their objects,
    ``wind`` a :class:`WindParams` or a tuple of them (one per environment),
    ``plant_uncertainty`` a :class:`PlantUncertainty`, ``manoeuvres`` a
    :class:`Manoeuvres` or None, ``dt`` and ``duration`` floats, ``substeps`` an int.
    ``sensors`` stays as given (None: the environment's default suite, ``"paper"`` here);
    :attr:`sensor_suite` is the resolved :class:`~uasfault_env.sensors.SensorSuite`
    (``noise=False``: without noise or biases). ``faults``, ``wind`` and ``sensors`` may be
    lists of N specs, one per environment: only the vector environment accepts them, and
    checks N (the suites' channels must be equal).

    Raises:
        ValueError: a value out of range or unknown, naming the field (a wrong type raises
            :class:`~uasfault_env.validation.ArgumentTypeError`, also a ``TypeError``).
    """

    action_mode: str = "effective"  #: "effective" or "surfaces"
    faults: FaultSpec | Sequence[FaultSpec] = "random"
    noise: bool = True  #: the sensors' noise and biases (False: none)
    sensors: SensorSpec | Sequence[SensorSpec] = None
    wind: WindParams | tuple[WindParams, ...] = field(default_factory=WindParams)
    airframe: AerosondeParams = field(default_factory=AerosondeParams)
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    task: TaskParams = field(default_factory=TaskParams)
    sampler: FaultSampler = field(default_factory=FaultSampler)
    plant_uncertainty: PlantUncertainty = field(default_factory=PlantUncertainty)
    manoeuvres: Manoeuvres | None = None
    dt: float = 0.01  #: simulation step (s), in (0, 0.1]
    substeps: int = 1  #: simulation steps per control step
    duration: float = 100.0  #: episode length (s)
    #: The sensors flown: ``sensors`` resolved (a tuple of N for a list), with or without
    #: noise by ``noise``.
    sensor_suite: SensorSuite | tuple[SensorSuite, ...] = field(init=False, repr=False,
                                                                 compare=False)

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        put("dt", check_real(self.dt, "dt", low=0.0, high=0.1, unit="s"))
        put("substeps", check_int(self.substeps, "substeps"))
        put("duration", check_real(self.duration, "duration", low=0.0, unit="s"))
        check_choice(self.action_mode, "action_mode", ACTION_MODES)
        put("noise", check_bool(self.noise, "noise"))
        airframe = check_optional(self.airframe, AerosondeParams, "airframe",
                                  "the nominal Aerosonde")
        put("airframe", AerosondeParams() if airframe is None else airframe)
        actuators = check_optional(self.actuators, ActuatorParams, "actuators",
                                   "the nominal servos")
        put("actuators", ActuatorParams() if actuators is None else actuators)
        task = check_optional(self.task, TaskParams, "task", "the paper's cruise")
        put("task", TaskParams() if task is None else task)
        sampler = check_optional(self.sampler, FaultSampler, "sampler",
                                 "the default fault sampler")
        put("sampler", FaultSampler() if sampler is None else sampler)
        if isinstance(self.sensors, list):
            put("sensors", tuple(self.sensors))
        if isinstance(self.sensors, tuple):
            suites = tuple(resolve_sensors(s, self.noise, f"sensors[{k}]")
                           for k, s in enumerate(self.sensors))
            for k, suite in enumerate(suites):
                suite.check_rates(self.dt, f"sensors[{k}]")
            put("sensor_suite", suites)
        else:
            suite = resolve_sensors(self.sensors, self.noise)
            suite.check_rates(self.dt)
            put("sensor_suite", suite)
        if isinstance(self.wind, (list, tuple)):
            put("wind", tuple(resolve_wind(w, f"wind[{k}]") for k, w in enumerate(self.wind)))
        else:
            put("wind", resolve_wind(self.wind, "wind"))
        channels = self.suites[0].channels
        if per_env_specs(self.faults):
            for k, spec in enumerate(self.faults):
                check_faults(spec, f"faults[{k}]", channels, self.duration)
            put("faults", tuple(self.faults))
        else:
            check_faults(self.faults, "faults", channels, self.duration)
        put("plant_uncertainty", check_plant_uncertainty(self.plant_uncertainty,
                                                         self.airframe))
        put("manoeuvres", as_manoeuvres(self.manoeuvres))

    @property
    def suites(self) -> tuple[SensorSuite, ...]:
        """:attr:`sensor_suite` as a tuple (one suite, or one per environment)."""
        suite = self.sensor_suite
        return suite if isinstance(suite, tuple) else (suite,)

    @property
    def sensor_params(self) -> SensorParams | None:
        """The noise levels of a ``"paper"``-form suite (its channels, every step), as a
        :class:`~uasfault_env.sensors.SensorParams`; None for another suite."""
        suite = self.suites[0]
        return SensorParams(*suite.channel_values("noise").tolist()) if suite.paper_form \
            else None

    @property
    def control_dt(self) -> float:
        """The control step, ``dt * substeps`` (s)."""
        return self.dt * self.substeps

    @classmethod
    def build(cls, config: EnvConfig | None = None, /, **kwargs: Any) -> EnvConfig:
        """``config`` (None: the defaults) with the fields named in ``kwargs`` replaced
        (and checked again); ``TypeError`` naming an unknown keyword."""
        if config is not None and not isinstance(config, EnvConfig):
            raise ArgumentTypeError(f"config must be an EnvConfig or None, got "
                                    f"{type(config).__name__} {config!r}")
        known = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise TypeError(f"unknown keyword argument(s) {unknown}; the environment's "
                            f"keywords are {sorted(known)}")
        if config is None:
            return cls(**kwargs)
        return dataclasses.replace(config, **kwargs) if kwargs else config
