"""Sensor faults: declarative descriptions, a random sampler and the compiled table.

A :class:`SensorFault` names a channel of the suite flown (:mod:`uasfault_env.sensors`),
a kind, a time window and the kind's parameter, in the channel's SI unit. It acts on the
samples that measure instants ``start <= t < end`` (for a delayed channel, the samples
that arrive ``delay`` later); :mod:`uasfault_env.sensing` applies it.

=============  ==========================================================================
kind (code)    effect on the channel's samples
=============  ==========================================================================
``bias`` (1)   ``bias`` added (a step)
``drift`` (2)  ``rate * (t - start)`` added (a ramp of ``rate`` per second)
``stuck`` (3)  the last value delivered before the fault, again and again (samples still
               arrive: a blocked pitot)
``dropout``    no samples: the channel's stamp stops advancing, its latest value is the
(4)            last one delivered, NaN in ``info["measurement_substeps"]`` (a GNSS outage)
``noise`` (5)  the white noise multiplied by ``factor``
=============  ==========================================================================

They are accepted wherever actuator faults are (``faults=[...]``, ``reset(options=...)``,
scenario files) and drawn at random by ``FaultSampler(sensor_faults=SensorFaultSampler(
...))``. ``info["sensor_faults"]`` gives each channel's active kind or ``"none"``.

Example:
    >>> f = SensorFault("airspeed", "stuck", start=20.0, end=40.0)
    >>> f.active(20.0), f.active(40.0)
    (True, False)
    >>> SensorFault.from_dict(f.to_dict()) == f
    True
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uasfault_env.param_checks import ArgumentTypeError, describe, is_real
from uasfault_env.sensors import ALL_CHANNELS, SensorSuite, check_channels

#: Sensor fault kinds; the code of ``SENSOR_FAULT_KINDS[i]`` is ``i + 1`` (0: none).
SENSOR_FAULT_KINDS = ("bias", "drift", "stuck", "dropout", "noise")
#: ``info["sensor_faults"]`` names by code.
SENSOR_FAULT_NAMES = ("none", *SENSOR_FAULT_KINDS)
SENSOR_KIND_CODES = {name: code for code, name in enumerate(SENSOR_FAULT_NAMES)}
#: The parameter each kind takes (None: none).
KIND_PARAMETER = {"bias": "bias", "drift": "rate", "stuck": None, "dropout": None,
                  "noise": "factor"}
#: Rows of the compiled table per aircraft.
SENSOR_FAULT_CAPACITY = 8

# Columns of the compiled table (one row per fault); SF_PARAMETER holds the kind's own
# parameter (KIND_PARAMETER: bias, rate or factor).
SF_CHANNEL, SF_KIND, SF_START, SF_END, SF_PARAMETER = range(5)
SF_WIDTH = 5
_DEFAULTS = {"bias": 0.0, "rate": 0.0, "factor": 1.0}


def _real(name: str, value: object) -> float:
    if not is_real(value):
        raise ArgumentTypeError(f"SensorFault {name!r} must be a real number, got "
                                f"{describe(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"SensorFault {name!r} must be finite, got {value!r}")
    return x


@dataclass(frozen=True, init=False)
class SensorFault:
    """One sensor fault (module docstring); SI units of its channel.

    Args:
        channel: one of :data:`~uasfault_env.sensors.ALL_CHANNELS` (and of the suite flown).
        kind: one of :data:`SENSOR_FAULT_KINDS`.
        start: onset, s (finite, >= 0).
        end: end of the window, s (> start), or None (or inf) for a permanent fault.
        bias: the step of ``bias`` (channel unit). rate: the ramp of ``drift`` (unit/s).
        factor: the noise multiplier of ``noise`` (>= 0).

    Raises:
        ValueError: an unknown channel or kind, a bad window, a parameter of another kind
            (``rate`` on a ``bias``), or a value out of range, naming the field.
    """

    channel: str
    kind: str
    start: float
    end: float | None
    bias: float
    rate: float
    factor: float

    def __init__(self, channel: str, kind: str, start: float, end: float | None = None, *,
                 bias: float = 0.0, rate: float = 0.0, factor: float = 1.0) -> None:
        if not isinstance(channel, str) or channel not in ALL_CHANNELS:
            raise ValueError(f"SensorFault 'channel' must be one of {list(ALL_CHANNELS)}, "
                             f"got {channel!r}")
        if not isinstance(kind, str) or kind not in SENSOR_FAULT_KINDS:
            raise ValueError(f"SensorFault 'kind' must be one of {SENSOR_FAULT_KINDS}, "
                             f"got {kind!r}")
        t0 = _real("start", start)
        if t0 < 0.0:
            raise ValueError(f"SensorFault 'start' must be finite and >= 0 s, got {start!r}")
        t1: float | None = None
        if end is not None:
            if not is_real(end):
                raise ArgumentTypeError(f"SensorFault 'end' must be a number of seconds or "
                                        f"None, got {describe(end)}")
            t1 = float(end)
            if math.isnan(t1) or t1 <= t0:
                raise ValueError(f"SensorFault 'end' must be > start ({t0} s) or None for a "
                                 f"permanent fault, got {end!r}")
            if math.isinf(t1):
                t1 = None
        given = {"bias": _real("bias", bias), "rate": _real("rate", rate),
                 "factor": _real("factor", factor)}
        own = KIND_PARAMETER[kind]
        for name, value in given.items():
            if name != own and value != _DEFAULTS[name]:
                allowed = f"only {own!r}" if own else "no parameter"
                raise ValueError(f"SensorFault parameter {name!r} does not belong to kind "
                                 f"{kind!r}, which takes {allowed}")
        if given["factor"] < 0.0:
            raise ValueError(f"SensorFault 'factor' must be >= 0, got {factor!r}")
        fields: dict[str, Any] = {"channel": channel, "kind": kind, "start": t0, "end": t1,
                                  **given}
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @property
    def code(self) -> int:
        """The kind's code (:data:`SENSOR_KIND_CODES`)."""
        return SENSOR_KIND_CODES[self.kind]

    def active(self, t: float) -> bool:
        """Whether the fault acts on what is measured at ``t`` (s): ``start <= t < end``."""
        return self.start <= t < (math.inf if self.end is None else self.end)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly keyword dict (the kind's parameter only);
        ``SensorFault.from_dict(f.to_dict()) == f``."""
        out: dict[str, Any] = {"channel": self.channel, "kind": self.kind,
                               "start": self.start, "end": self.end}
        own = KIND_PARAMETER[self.kind]
        if own is not None:
            out[own] = getattr(self, own)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SensorFault:
        """A fault from a keyword dict such as :meth:`to_dict` returns.

        Raises:
            ValueError: not a mapping, a missing required key or an invalid fault.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"SensorFault.from_dict expects a mapping, got "
                             f"{type(data).__name__}")
        for key in ("channel", "kind", "start"):
            if key not in data:
                raise ValueError(f"SensorFault dict is missing the required field {key!r}")
        unknown = sorted(set(data) - {"channel", "kind", "start", "end", *_DEFAULTS})
        if unknown:
            raise ValueError(f"SensorFault dict: unknown field(s) {unknown}")
        return cls(**{str(k): v for k, v in data.items()})


def compile_sensor_faults(faults: Sequence[SensorFault], channels: Sequence[str],
                          capacity: int = SENSOR_FAULT_CAPACITY,
                          field: str = "faults") -> np.ndarray:
    """The (capacity, :data:`SF_WIDTH`) table :mod:`uasfault_env.sensing` reads: one row per
    fault (kind 0: empty), its channel as an index into ``channels`` (the suite's).

    Raises:
        ValueError: a channel the suite does not carry, two faults on one channel at the
            same time, or more than ``capacity`` faults, naming ``field``.
    """
    if len(faults) > capacity:
        raise ValueError(f"{field}: at most {capacity} sensor faults, got {len(faults)}")
    table = np.zeros((capacity, SF_WIDTH))
    for k, f in enumerate(faults):
        if f.channel not in channels:
            raise ValueError(f"{field}: a SensorFault on channel {f.channel!r}, which the "
                             f"suite flown does not carry; its channels: {list(channels)}")
        end = math.inf if f.end is None else f.end
        for other in faults[:k]:
            other_end = math.inf if other.end is None else other.end
            if other.channel == f.channel and f.start < other_end and other.start < end:
                raise ValueError(f"{field}: two sensor faults on channel {f.channel!r} at "
                                 f"the same time ({other!r} and {f!r})")
        own = KIND_PARAMETER[f.kind]
        table[k] = (channels.index(f.channel), f.code, f.start, end,
                    getattr(f, own) if own else 0.0)
    return table


def _check_range(name: str, value: object, low: float, unit: str) -> tuple[float, float]:
    ok = (isinstance(value, tuple) and len(value) == 2 and all(is_real(v) for v in value)
          and all(math.isfinite(float(v)) for v in value))
    if ok:
        lo, hi = float(value[0]), float(value[1])  # type: ignore[index]
        ok = low <= lo <= hi
    if not ok:
        raise ValueError(f"SensorFaultSampler.{name} must be a pair (lo, hi) with "
                         f"{low} <= lo <= hi, {unit}, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class SensorFaultSampler:
    """Random sensor faults, one at most per episode, for ``FaultSampler(sensor_faults=
    ...)`` (our design). Sizes are in units of the channel's scale of error
    (:meth:`~uasfault_env.sensors.SensorSuite.sigma` of the suite flown, its noise-on
    preset's when noise is off), so one sampler fits every channel.

    Attributes:
        p_fault: probability that an episode carries a sensor fault.
        channels: candidate channels (None: every channel of the suite flown that has a
            scale of error).
        kinds: candidate kinds (:data:`SENSOR_FAULT_KINDS`).
        onset_range: onset, s (cut at the episode's horizon).
        p_permanent: probability that the fault lasts to the end.
        duration_range: length of the others, s.
        bias_range: ``bias`` magnitude, scales of error (sign +/- at even odds).
        drift_range: ``drift`` rate magnitude, scales of error per second.
        factor_range: ``noise`` factor.
    """

    p_fault: float = 0.5
    channels: tuple[str, ...] | None = None
    kinds: tuple[str, ...] = SENSOR_FAULT_KINDS
    onset_range: tuple[float, float] = (5.0, 60.0)
    p_permanent: float = 0.5
    duration_range: tuple[float, float] = (2.0, 20.0)
    bias_range: tuple[float, float] = (3.0, 10.0)
    drift_range: tuple[float, float] = (0.05, 0.5)
    factor_range: tuple[float, float] = (3.0, 10.0)

    def __post_init__(self) -> None:
        for name in ("p_fault", "p_permanent"):
            value = getattr(self, name)
            if not (is_real(value) and 0.0 <= float(value) <= 1.0):
                raise ValueError(f"SensorFaultSampler.{name} must be a probability in "
                                 f"[0, 1], got {value!r}")
        if self.channels is not None:
            object.__setattr__(self, "channels", check_channels(
                self.channels, "SensorFaultSampler.channels"))
        if (not isinstance(self.kinds, tuple) or not self.kinds
                or any(k not in SENSOR_FAULT_KINDS for k in self.kinds)):
            raise ValueError(f"SensorFaultSampler.kinds must be a non-empty tuple of "
                             f"{SENSOR_FAULT_KINDS}, got {self.kinds!r}")
        _check_range("onset_range", self.onset_range, 0.0, "s")
        lo, _ = _check_range("duration_range", self.duration_range, 0.0, "s")
        if lo <= 0.0:
            raise ValueError(f"SensorFaultSampler.duration_range must start above 0 s, "
                             f"got {self.duration_range!r}")
        for name in ("bias_range", "drift_range", "factor_range"):
            _check_range(name, getattr(self, name), 0.0, "scales of error" if name !=
                         "factor_range" else "a factor")

    def sample(self, rng: np.random.Generator, horizon: float, suite: SensorSuite,
               sigma: np.ndarray) -> tuple[SensorFault, ...]:
        """One episode's sensor faults (none or one), drawn from ``rng``.

        Args:
            rng: the episode's fault generator (after the actuator faults' draws).
            horizon: the episode's length, s.
            suite: the suite flown; ``sigma``: its channels' scales of error.
        """
        if rng.random() >= self.p_fault:
            return ()
        names = suite.channels
        pool = [c for c in (self.channels or names) if c in names
                and sigma[names.index(c)] > 0.0]
        if not pool:
            return ()
        channel = pool[int(rng.integers(len(pool)))]
        kind = self.kinds[int(rng.integers(len(self.kinds)))]
        lo, hi = self.onset_range[0], min(self.onset_range[1], horizon)
        start = float(rng.uniform(lo, hi)) if hi > lo else lo
        end = None
        if rng.random() >= self.p_permanent:
            end = start + float(rng.uniform(*self.duration_range))
        unit = float(sigma[names.index(channel)])
        sign = 1.0 if rng.random() < 0.5 else -1.0
        size = {"bias": self.bias_range, "drift": self.drift_range,
                "noise": self.factor_range}.get(kind)
        value = float(rng.uniform(*size)) if size is not None else 0.0
        param = KIND_PARAMETER[kind]
        if param is None:
            return (SensorFault(channel, kind, start, end),)
        if param == "factor":
            return (SensorFault(channel, kind, start, end, factor=value),)
        return (SensorFault(channel, kind, start, end, **{param: sign * value * unit}),)
