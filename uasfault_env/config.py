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
    >>> cfg.control_dt, cfg.wind.turbulence, cfg.sensor_params.u
    (0.02, 'moderate', 0.3)
    >>> EnvConfig.build(cfg, noise=False).sensor_params.u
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
from uasfault_env.sensors import SensorParams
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
FaultSpec = str | Sequence[Fault]
WindSpec = WindParams | str | None


def check_faults(spec: object, field: str) -> None:
    """Raise ``ValueError`` (naming ``field``) unless ``spec`` is a valid fault spec.

    Valid: ``"random"``, ``"none"``, a preset name, or a sequence of :class:`Fault` that
    fits the fault table.
    """
    if isinstance(spec, str):
        if spec not in ("random", "none", *PRESETS):
            raise ValueError(f"{field}: unknown preset {spec!r}; known presets: "
                             f"{sorted(PRESETS)}, or 'random', 'none', a sequence of Fault")
        return
    if not (isinstance(spec, Sequence) and all(isinstance(f, Fault) for f in spec)):
        raise ValueError(f"{field} must be 'random', 'none', a preset name or a sequence "
                         f"of Fault, got {spec!r}")
    try:
        compile_faults(spec, FAULT_CAPACITY)
    except ValueError as err:
        raise ValueError(f"{field}: {err}") from None


def per_env_specs(spec: object) -> TypeGuard[list[FaultSpec] | tuple[FaultSpec, ...]]:
    """Whether ``spec`` is a list of per-environment fault specs (a non-empty list or
    tuple holding no :class:`Fault`), not one spec."""
    return (isinstance(spec, (list, tuple)) and len(spec) > 0
            and not any(isinstance(s, Fault) for s in spec))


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
    ``sensors`` stays as given (None: by ``noise``); :attr:`sensor_params` is the
    resolved one. ``faults`` and ``wind`` may be lists of N specs, one per environment:
    only the vector environment accepts them, and checks N.

    Raises:
        ValueError: a value out of range or unknown, naming the field (a wrong type raises
            :class:`~uasfault_env.validation.ArgumentTypeError`, also a ``TypeError``).
    """

    action_mode: str = "effective"  #: "effective" or "surfaces"
    faults: FaultSpec | Sequence[FaultSpec] = "random"
    noise: bool = True  #: the paper's sensor noise (when ``sensors`` is None)
    sensors: SensorParams | None = None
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
    #: The sensors flown: ``sensors``, else the paper's noise or none by ``noise``.
    sensor_params: SensorParams = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        put("dt", check_real(self.dt, "dt", low=0.0, high=0.1, unit="s"))
        put("substeps", check_int(self.substeps, "substeps"))
        put("duration", check_real(self.duration, "duration", low=0.0, unit="s"))
        check_choice(self.action_mode, "action_mode", ACTION_MODES)
        put("noise", check_bool(self.noise, "noise"))
        check_optional(self.sensors, SensorParams, "sensors", "the paper's noise, or none "
                       "with noise=False")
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
        put("sensor_params", self.sensors if self.sensors is not None
            else SensorParams() if self.noise else SensorParams.noiseless())
        if isinstance(self.wind, (list, tuple)):
            put("wind", tuple(resolve_wind(w, f"wind[{k}]") for k, w in enumerate(self.wind)))
        else:
            put("wind", resolve_wind(self.wind, "wind"))
        if per_env_specs(self.faults):
            for k, spec in enumerate(self.faults):
                check_faults(spec, f"faults[{k}]")
            put("faults", tuple(self.faults))
        else:
            check_faults(self.faults, "faults")
        uncertainty = as_uncertainty(self.plant_uncertainty)
        if uncertainty.enabled:
            uncertainty.check_airframe(self.airframe)
        put("plant_uncertainty", uncertainty)
        put("manoeuvres", as_manoeuvres(self.manoeuvres))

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
