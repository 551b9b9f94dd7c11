"""Declarative actuator-fault descriptions, presets, a random sampler and the compiled table.

This module only *describes* faults; :mod:`uasfault_env.actuators` makes them act on the
servos. A :class:`Fault` names a target surface, a kind, a time window and the kind's
parameters. :func:`compile_faults` flattens a list of faults into a float64 table that the
numba actuator kernel reads.

Surfaces
    The four physical control surfaces, by actuator channel index, are ``aileron_left`` (0),
    ``aileron_right`` (1), ``elevator_left`` (2) and ``elevator_right`` (3); channel 4 is the
    throttle, which is never faulted. Following Yang et al. (2013), Remark 1, the effective
    aileron is ``(left - right) / 2`` (positive rolls right) and the effective elevator is
    ``(left + right) / 2``. A fault on the effective surface ``"aileron"`` acts on both
    aileron sides with sign +1 on the left and -1 on the right, so that the *effective*
    aileron moves by the fault's value; ``"elevator"`` acts on both elevator sides with +1.

Kinds and parameters (angles in rad, times in s)
    ============================  ==============================================================
    kind (code)                   parameters (default)
    ============================  ==============================================================
    ``lock_in_place`` (1)         ``position``: angle the surface is stuck at; ``None`` = stuck
                                  where it was at onset (default ``None``)
    ``floating`` (2)              ``amplitude``: standard deviation of the stationary random
                                  target (default 5 deg); ``bandwidth``: corner frequency, Hz
                                  (default 0.5)
    ``hard_over`` (3)             ``direction``: +1 runs to the upper limit, -1 to the lower
                                  (default +1)
    ``loss_of_effectiveness`` (4) ``effectiveness``: fraction of the commanded deflection that
                                  remains, in [0, 1] (default 0.5)
    ``bias`` (5)                  ``bias``: angle added to the command (default 5 deg)
    ============================  ==============================================================

Example:
    >>> f = Fault("aileron", "bias", start=10.0, end=20.0, bias=0.05)
    >>> f.active(10.0), f.active(20.0)
    (True, False)
    >>> f.physical()
    ((0, 1.0), (1, -1.0))
    >>> Fault.from_dict(f.to_dict()) == f
    True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uasfault_env.sensor_faults import SensorFaultSampler

__all__ = [
    "COL_END",
    "COL_FAULT",
    "COL_KIND",
    "COL_P0",
    "COL_P1",
    "COL_START",
    "COL_SURFACE",
    "EFFECTIVE_SURFACES",
    "FAULT_KINDS",
    "KIND_BIAS",
    "KIND_CODES",
    "KIND_FLOATING",
    "KIND_HARD_OVER",
    "KIND_LOCK_IN_PLACE",
    "KIND_LOSS_OF_EFFECTIVENESS",
    "KIND_NONE",
    "PHYSICAL_SURFACES",
    "PRESETS",
    "SURFACES",
    "TABLE_WIDTH",
    "Fault",
    "FaultSampler",
    "compile_fault_batch",
    "compile_faults",
    "preset",
]

# --------------------------------------------------------------------------------------------
# Surfaces and kinds
# --------------------------------------------------------------------------------------------

PHYSICAL_SURFACES: tuple[str, ...] = (
    "aileron_left",
    "aileron_right",
    "elevator_left",
    "elevator_right",
)
"""Physical control surfaces; the position in this tuple is the actuator channel index."""

EFFECTIVE_SURFACES: dict[str, tuple[tuple[int, float], ...]] = {
    "aileron": ((0, 1.0), (1, -1.0)),
    "elevator": ((2, 1.0), (3, 1.0)),
}
"""Effective surfaces as ``(physical index, sign)`` pairs (Yang et al. 2013, Remark 1)."""

SURFACES: tuple[str, ...] = PHYSICAL_SURFACES + tuple(EFFECTIVE_SURFACES)
"""Every valid fault target: the physical surfaces, then the effective ones."""

FAULT_KINDS: tuple[str, ...] = (
    "lock_in_place",
    "floating",
    "hard_over",
    "loss_of_effectiveness",
    "bias",
)
"""Fault kinds; the integer code of ``FAULT_KINDS[i]`` is ``i + 1`` (0 means no fault)."""

KIND_NONE = 0
KIND_LOCK_IN_PLACE = 1
KIND_FLOATING = 2
KIND_HARD_OVER = 3
KIND_LOSS_OF_EFFECTIVENESS = 4
KIND_BIAS = 5

KIND_CODES: dict[str, int] = {
    "none": KIND_NONE,
    "lock_in_place": KIND_LOCK_IN_PLACE,
    "floating": KIND_FLOATING,
    "hard_over": KIND_HARD_OVER,
    "loss_of_effectiveness": KIND_LOSS_OF_EFFECTIVENESS,
    "bias": KIND_BIAS,
}
"""Integer code of each kind name, as written in the compiled table and ``kind_out``."""

_MAX_ANGLE = math.pi / 2
"""Largest magnitude (rad) accepted for any angle parameter. No real surface travels this far;
the bound exists to catch degrees passed where radians are expected. The actuator clips to
its own travel limits in any case."""

# --------------------------------------------------------------------------------------------
# Parameter validation
# --------------------------------------------------------------------------------------------

ParamValue = float | int | None


def _is_real(value: object) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _real(name: str, value: object, allowed: str) -> float:
    if not _is_real(value):
        raise ValueError(
            f"Fault parameter {name!r} must be a real number ({allowed}), got {value!r}"
        )
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x):
        raise ValueError(f"Fault parameter {name!r} must be finite ({allowed}), got {value!r}")
    return x


def _check_position(value: object) -> ParamValue:
    allowed = "None or an angle in [-pi/2, pi/2] rad"
    if value is None:
        return None
    x = _real("position", value, allowed)
    if abs(x) > _MAX_ANGLE:
        raise ValueError(f"Fault parameter 'position' must be {allowed}, got {value!r}")
    return x


def _check_amplitude(value: object) -> ParamValue:
    allowed = "a standard deviation in (0, pi/2] rad"
    x = _real("amplitude", value, allowed)
    if not 0.0 < x <= _MAX_ANGLE:
        raise ValueError(f"Fault parameter 'amplitude' must be {allowed}, got {value!r}")
    return x


def _check_bandwidth(value: object) -> ParamValue:
    allowed = "a frequency > 0 Hz"
    x = _real("bandwidth", value, allowed)
    if not x > 0.0:
        raise ValueError(f"Fault parameter 'bandwidth' must be {allowed}, got {value!r}")
    return x


def _check_direction(value: object) -> ParamValue:
    allowed = "+1 or -1"
    x = _real("direction", value, allowed)
    if x not in (1.0, -1.0):
        raise ValueError(f"Fault parameter 'direction' must be {allowed}, got {value!r}")
    return int(x)


def _check_effectiveness(value: object) -> ParamValue:
    allowed = "a fraction in [0, 1]"
    x = _real("effectiveness", value, allowed)
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"Fault parameter 'effectiveness' must be {allowed}, got {value!r}")
    return x


def _check_bias(value: object) -> ParamValue:
    allowed = "an angle in [-pi/2, pi/2] rad"
    x = _real("bias", value, allowed)
    if abs(x) > _MAX_ANGLE:
        raise ValueError(f"Fault parameter 'bias' must be {allowed}, got {value!r}")
    return x


_Checker = Callable[[object], ParamValue]

_PARAMETERS: dict[str, tuple[tuple[str, ParamValue, _Checker], ...]] = {
    "lock_in_place": (("position", None, _check_position),),
    "floating": (
        ("amplitude", math.radians(5.0), _check_amplitude),
        ("bandwidth", 0.5, _check_bandwidth),
    ),
    "hard_over": (("direction", 1, _check_direction),),
    "loss_of_effectiveness": (("effectiveness", 0.5, _check_effectiveness),),
    "bias": (("bias", math.radians(5.0), _check_bias),),
}
"""Per kind: ``(name, default, validator)`` of each parameter, in canonical order."""


def _check_time(name: str, value: object) -> float:
    if not _is_real(value):
        raise ValueError(f"Fault {name!r} must be a real number of seconds, got {value!r}")
    return float(value)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Fault
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, init=False, repr=False)
class Fault:
    """One actuator fault: a target surface, a kind, a time window and the kind's parameters.

    Immutable, hashable and comparable by value. Parameters left out take the documented
    defaults (see the module docstring), so ``Fault("elevator", "bias", 1.0)`` equals
    ``Fault("elevator", "bias", 1.0, bias=math.radians(5))``.

    Args:
        surface: Target: one of :data:`PHYSICAL_SURFACES` or a key of
            :data:`EFFECTIVE_SURFACES` (``"aileron"``, ``"elevator"``).
        kind: One of :data:`FAULT_KINDS`.
        start: Onset time, s; finite and >= 0.
        end: End of the window, s, > ``start``; ``None`` (or ``math.inf``) for a permanent
            fault. The fault is active for ``start <= t < end``.
        **parameters: The kind's parameters (angles in rad, bandwidth in Hz).

    Raises:
        ValueError: On an unknown surface or kind, a parameter that does not belong to the
            kind, a parameter value of the wrong type or outside its range, or an invalid
            time window. The message names the field and what is allowed.
    """

    surface: str
    kind: str
    start: float
    end: float | None
    params: tuple[tuple[str, ParamValue], ...] = field(default=())

    def __init__(
        self,
        surface: str,
        kind: str,
        start: float,
        end: float | None = None,
        **parameters: ParamValue,
    ) -> None:
        if not isinstance(surface, str) or surface not in SURFACES:
            raise ValueError(f"Fault 'surface' must be one of {SURFACES}, got {surface!r}")
        if not isinstance(kind, str) or kind not in FAULT_KINDS:
            raise ValueError(f"Fault 'kind' must be one of {FAULT_KINDS}, got {kind!r}")
        t0 = _check_time("start", start)
        if not (math.isfinite(t0) and t0 >= 0.0):
            raise ValueError(f"Fault 'start' must be finite and >= 0 s, got {start!r}")
        t1: float | None
        if end is None:
            t1 = None
        else:
            t1 = _check_time("end", end)
            if math.isnan(t1) or t1 <= t0:
                raise ValueError(
                    f"Fault 'end' must be > start ({t0} s) or None for a permanent fault, "
                    f"got {end!r}"
                )
            if math.isinf(t1):
                t1 = None
        spec = _PARAMETERS[kind]
        names = tuple(name for name, _, _ in spec)
        for name in parameters:
            if name not in names:
                raise ValueError(
                    f"Fault parameter {name!r} does not belong to kind {kind!r}; "
                    f"allowed parameters: {names}"
                )
        params = tuple(
            (name, check(parameters[name]) if name in parameters else default)
            for name, default, check in spec
        )
        object.__setattr__(self, "surface", surface)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "start", t0)
        object.__setattr__(self, "end", t1)
        object.__setattr__(self, "params", params)

    def __repr__(self) -> str:
        args = [repr(self.surface), repr(self.kind), f"start={self.start!r}", f"end={self.end!r}"]
        args += [f"{name}={value!r}" for name, value in self.params]
        return f"Fault({', '.join(args)})"

    @property
    def parameters(self) -> dict[str, ParamValue]:
        """The kind's parameters, defaults filled in (a fresh dict)."""
        return dict(self.params)

    @property
    def code(self) -> int:
        """Integer kind code, as in :data:`KIND_CODES`."""
        return KIND_CODES[self.kind]

    @property
    def permanent(self) -> bool:
        """Whether the fault never ends."""
        return self.end is None

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` (s): ``start <= t < end``."""
        end = math.inf if self.end is None else self.end
        return self.start <= t < end

    def physical(self) -> tuple[tuple[int, float], ...]:
        """The physical surfaces hit, as ``(channel index, sign)`` pairs."""
        if self.surface in EFFECTIVE_SURFACES:
            return EFFECTIVE_SURFACES[self.surface]
        return ((PHYSICAL_SURFACES.index(self.surface), 1.0),)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly keyword dict; ``Fault(**fault.to_dict()) == fault``."""
        out: dict[str, Any] = {
            "surface": self.surface,
            "kind": self.kind,
            "start": self.start,
            "end": self.end,
        }
        out.update(self.params)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Fault:
        """Build a fault from a keyword dict such as one returned by :meth:`to_dict`.

        Args:
            data: Mapping with ``surface``, ``kind``, ``start``, optionally ``end`` and the
                kind's parameters.

        Raises:
            ValueError: If ``data`` is not a mapping, lacks a required key, or describes an
                invalid fault.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"Fault.from_dict expects a mapping, got {type(data).__name__}")
        for key in ("surface", "kind", "start"):
            if key not in data:
                raise ValueError(f"Fault dict is missing the required field {key!r}")
        kwargs = {str(k): v for k, v in data.items()}
        return cls(**kwargs)


# --------------------------------------------------------------------------------------------
# Presets (Yang et al. 2013, Section IV)
# --------------------------------------------------------------------------------------------

# The paper gives only the fault windows; every magnitude below is OUR choice, picked to make
# the fault clearly visible yet survivable at the 27.5 m/s cruise (trim surfaces near 0 deg).
PAPER_FLOATING_AMPLITUDE = math.radians(4.0)
"""Floating-fault standard deviation for ``paper-floating``, rad (our choice)."""
PAPER_FLOATING_BANDWIDTH = 0.5
"""Floating-fault bandwidth for ``paper-floating``, Hz (our choice)."""
PAPER_LOCK_AILERON = (math.radians(2.0), math.radians(-2.0))
"""Effective-aileron lock angles in the first and second windows, rad (our choice)."""
PAPER_LOCK_ELEVATOR = (math.radians(-3.0), math.radians(3.0))
"""Effective-elevator lock angles in the first and second windows, rad (our choice)."""


def _floating(surface: str, start: float, end: float) -> Fault:
    return Fault(
        surface,
        "floating",
        start,
        end,
        amplitude=PAPER_FLOATING_AMPLITUDE,
        bandwidth=PAPER_FLOATING_BANDWIDTH,
    )


PRESETS: dict[str, tuple[Fault, ...]] = {
    # Fig. 3: aileron floating in [20, 30] and [40, 50] s, elevator in [40, 50] and [70, 80] s.
    "paper-floating": (
        _floating("aileron", 20.0, 30.0),
        _floating("aileron", 40.0, 50.0),
        _floating("elevator", 40.0, 50.0),
        _floating("elevator", 70.0, 80.0),
    ),
    # Fig. 5: aileron locked in [15, 25] and [50, 60] s, elevator in [22, 29] and [58, 63] s.
    "paper-lock-in-place": (
        Fault("aileron", "lock_in_place", 15.0, 25.0, position=PAPER_LOCK_AILERON[0]),
        Fault("aileron", "lock_in_place", 50.0, 60.0, position=PAPER_LOCK_AILERON[1]),
        Fault("elevator", "lock_in_place", 22.0, 29.0, position=PAPER_LOCK_ELEVATOR[0]),
        Fault("elevator", "lock_in_place", 58.0, 63.0, position=PAPER_LOCK_ELEVATOR[1]),
    ),
}
"""Named fault scenarios from the seed paper (Yang et al. 2013, Figs. 3 and 5)."""


def preset(name: str) -> tuple[Fault, ...]:
    """Faults of a named scenario in :data:`PRESETS`.

    Raises:
        ValueError: If ``name`` is not a preset; the message lists the known names.
    """
    if name not in PRESETS:
        raise ValueError(f"Unknown fault preset {name!r}; known presets: {sorted(PRESETS)}")
    return PRESETS[name]


# --------------------------------------------------------------------------------------------
# Random sampler
# --------------------------------------------------------------------------------------------


def _check_probability(name: str, value: object) -> None:
    if not _is_real(value) or not 0.0 <= float(value) <= 1.0:  # type: ignore[arg-type]
        raise ValueError(f"FaultSampler {name!r} must be a probability in [0, 1], got {value!r}")


def _check_range(
    name: str, value: object, low: float, high: float, unit: str, open_low: bool = False
) -> None:
    bracket = "(" if open_low else "["
    allowed = f"a pair (lo, hi) with {bracket}{low}, {high}] containing lo <= hi, in {unit}"
    ok = (
        isinstance(value, tuple)
        and len(value) == 2
        and all(_is_real(v) and math.isfinite(float(v)) for v in value)
    )
    if ok:
        lo, hi = float(value[0]), float(value[1])  # type: ignore[index]
        ok = lo <= hi and (lo > low if open_low else lo >= low) and hi <= high
    if not ok:
        raise ValueError(f"FaultSampler {name!r} must be {allowed}, got {value!r}")


@dataclass(frozen=True)
class FaultSampler:
    """Random fault scenarios for training and evaluation (our design, not from the paper).

    An episode is nominal (no fault) with probability ``p_nominal``; otherwise it holds
    between 1 and ``max_faults`` faults (uniform count). Each fault is drawn as: onset
    uniform in ``onset_range`` (cut at the horizon), permanent with probability
    ``p_permanent`` else lasting uniform ``duration_range``; target uniform among
    ``surfaces`` restricted to those whose physical surfaces are free of any other sampled
    fault during the window (the window is redrawn up to ``max_tries`` times if none is
    free, then the fault is dropped); kind uniform among ``kinds``; sizes as below.

    Attributes:
        p_nominal: Probability of a fault-free episode.
        max_faults: Maximum number of faults in a faulty episode (>= 1).
        onset_range: Onset time range, s.
        p_permanent: Probability that a fault is permanent rather than intermittent.
        duration_range: Duration range of intermittent faults, s (> 0).
        surfaces: Candidate targets (physical and effective surface names).
        kinds: Candidate kinds.
        p_lock_at_onset: Probability that a lock holds the position at onset
            (``position=None``) rather than a drawn angle.
        lock_position_max: Drawn lock angles are uniform in +/- this, rad.
        floating_amplitude_range: Floating standard deviation range, rad.
        floating_bandwidth_range: Floating bandwidth range, Hz.
        effectiveness_range: Loss-of-effectiveness remaining fraction range.
        bias_range: Bias magnitude range, rad; the sign is +/- with equal probability.
        max_tries: Window redraws allowed when no target surface is free.
        sensor_faults: Sensor faults to draw too (opt-in): a
            :class:`~uasfault_env.sensor_faults.SensorFaultSampler`, drawn by the
            environment after the actuator faults, from the same generator; None: none.
    """

    p_nominal: float = 0.2
    max_faults: int = 2
    onset_range: tuple[float, float] = (5.0, 60.0)
    p_permanent: float = 0.5
    duration_range: tuple[float, float] = (2.0, 20.0)
    surfaces: tuple[str, ...] = SURFACES
    kinds: tuple[str, ...] = FAULT_KINDS
    p_lock_at_onset: float = 0.5
    lock_position_max: float = math.radians(5.0)
    floating_amplitude_range: tuple[float, float] = (math.radians(1.0), math.radians(6.0))
    floating_bandwidth_range: tuple[float, float] = (0.2, 2.0)
    effectiveness_range: tuple[float, float] = (0.0, 0.8)
    bias_range: tuple[float, float] = (math.radians(1.0), math.radians(6.0))
    max_tries: int = 20
    sensor_faults: SensorFaultSampler | None = None

    def __post_init__(self) -> None:
        if self.sensor_faults is not None and not isinstance(self.sensor_faults,
                                                             SensorFaultSampler):
            raise ValueError(f"FaultSampler 'sensor_faults' must be a SensorFaultSampler or "
                             f"None, got {self.sensor_faults!r}")
        for name in ("p_nominal", "p_permanent", "p_lock_at_onset"):
            _check_probability(name, getattr(self, name))
        for name in ("max_faults", "max_tries"):
            value = getattr(self, name)
            if not isinstance(value, Integral) or isinstance(value, bool) or value < 1:
                raise ValueError(f"FaultSampler {name!r} must be an integer >= 1, got {value!r}")
        _check_range("onset_range", self.onset_range, 0.0, math.inf, "s")
        _check_range("duration_range", self.duration_range, 0.0, math.inf, "s", open_low=True)
        _check_range(
            "floating_amplitude_range",
            self.floating_amplitude_range,
            0.0,
            _MAX_ANGLE,
            "rad",
            open_low=True,
        )
        _check_range(
            "floating_bandwidth_range",
            self.floating_bandwidth_range,
            0.0,
            math.inf,
            "Hz",
            open_low=True,
        )
        _check_range("effectiveness_range", self.effectiveness_range, 0.0, 1.0, "[0, 1]")
        _check_range("bias_range", self.bias_range, 0.0, _MAX_ANGLE, "rad")
        lpm = self.lock_position_max
        if not _is_real(lpm) or not 0.0 <= float(lpm) <= _MAX_ANGLE:
            raise ValueError(
                f"FaultSampler 'lock_position_max' must be in [0, pi/2] rad, got {lpm!r}"
            )
        for name, allowed in (("surfaces", SURFACES), ("kinds", FAULT_KINDS)):
            value = getattr(self, name)
            if not isinstance(value, tuple) or not value or any(v not in allowed for v in value):
                raise ValueError(
                    f"FaultSampler {name!r} must be a non-empty tuple of names from {allowed}, "
                    f"got {value!r}"
                )

    def sample(self, rng: np.random.Generator, horizon: float) -> tuple[Fault, ...]:
        """Draw one episode's faults, sorted by onset.

        Deterministic for a given generator state. Every fault starts before ``horizon``
        and no two faults act on the same physical surface at the same time.

        Args:
            rng: Source of randomness (e.g. the env's ``np_random``).
            horizon: Episode length, s; must exceed ``onset_range[0]``.

        Raises:
            ValueError: If ``horizon`` is not finite or does not exceed the earliest onset.
        """
        if not _is_real(horizon) or not math.isfinite(horizon):
            raise ValueError(f"FaultSampler.sample 'horizon' must be finite s, got {horizon!r}")
        onset_lo = self.onset_range[0]
        onset_hi = min(self.onset_range[1], horizon)
        if horizon <= onset_lo:
            raise ValueError(
                f"FaultSampler.sample 'horizon' ({horizon} s) must exceed the earliest onset "
                f"onset_range[0] = {onset_lo} s"
            )
        if rng.random() < self.p_nominal:
            return ()
        n_faults = int(rng.integers(1, self.max_faults + 1))
        faults: list[Fault] = []
        for _ in range(n_faults):
            for _ in range(self.max_tries):
                start, end = self._window(rng, onset_lo, onset_hi, horizon)
                free = [s for s in self.surfaces if self._is_free(s, start, end, faults)]
                if free:
                    surface = free[int(rng.integers(len(free)))]
                    kind = self.kinds[int(rng.integers(len(self.kinds)))]
                    faults.append(Fault(surface, kind, start, end, **self._parameters(rng, kind)))
                    break
        return tuple(sorted(faults, key=lambda f: f.start))

    def _window(
        self, rng: np.random.Generator, lo: float, hi: float, horizon: float
    ) -> tuple[float, float | None]:
        start = float(rng.uniform(lo, hi)) if hi > lo else lo
        if start >= horizon:  # guard against rounding at the upper end
            start = float(np.nextafter(horizon, -math.inf))
        if rng.random() < self.p_permanent:
            return start, None
        duration = float(rng.uniform(*self.duration_range))
        return start, start + duration

    @staticmethod
    def _is_free(surface: str, start: float, end: float | None, faults: list[Fault]) -> bool:
        mine = {i for i, _ in Fault(surface, "bias", start).physical()}
        end_ = math.inf if end is None else end
        for other in faults:
            other_end = math.inf if other.end is None else other.end
            overlap = start < other_end and other.start < end_
            if overlap and mine & {i for i, _ in other.physical()}:
                return False
        return True

    def _parameters(self, rng: np.random.Generator, kind: str) -> dict[str, ParamValue]:
        if kind == "lock_in_place":
            if rng.random() < self.p_lock_at_onset:
                return {"position": None}
            m = self.lock_position_max
            return {"position": float(rng.uniform(-m, m))}
        if kind == "floating":
            return {
                "amplitude": float(rng.uniform(*self.floating_amplitude_range)),
                "bandwidth": float(rng.uniform(*self.floating_bandwidth_range)),
            }
        if kind == "hard_over":
            return {"direction": 1 if rng.random() < 0.5 else -1}
        if kind == "loss_of_effectiveness":
            return {"effectiveness": float(rng.uniform(*self.effectiveness_range))}
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return {"bias": sign * float(rng.uniform(*self.bias_range))}


# --------------------------------------------------------------------------------------------
# Compiled table for the numba kernels
# --------------------------------------------------------------------------------------------

COL_SURFACE = 0
"""Table column: physical surface index (0..3)."""
COL_KIND = 1
"""Table column: kind code (0 = empty row)."""
COL_START = 2
"""Table column: onset time, s."""
COL_END = 3
"""Table column: end time, s (inf for a permanent fault)."""
COL_P0 = 4
"""Table column: first parameter, sign applied (see :func:`compile_faults`)."""
COL_P1 = 5
"""Table column: second parameter (floating bandwidth, Hz; else 0)."""
COL_FAULT = 6
"""Table column: index of the source fault in the input sequence."""
TABLE_WIDTH = 7
"""Number of table columns."""


def compile_faults(faults: Sequence[Fault], capacity: int = 8) -> NDArray[np.float64]:
    """Flatten faults into the float64 table read by :func:`uasfault_env.actuators.actuator_step`.

    One row per (fault, physical surface) pair, in input order; unused rows are all zero
    (kind 0). Rows from one effective-surface fault share a fault index and therefore one
    floating process. Signs are applied here:

    ========================  ============================  ================
    kind                      ``COL_P0``                    ``COL_P1``
    ========================  ============================  ================
    lock_in_place             sign * position (NaN = None)  0
    floating                  sign * amplitude, rad         bandwidth, Hz
    hard_over                 sign * direction              0
    loss_of_effectiveness     effectiveness                 0
    bias                      sign * bias, rad              0
    ========================  ============================  ================

    Args:
        faults: Faults, in any order.
        capacity: Number of rows of the table.

    Returns:
        Array of shape ``(capacity, TABLE_WIDTH)``.

    Raises:
        ValueError: If an item is not a :class:`Fault` or more than ``capacity`` rows are needed.
    """
    if not isinstance(capacity, Integral) or isinstance(capacity, bool) or capacity < 0:
        raise ValueError(f"compile_faults 'capacity' must be an integer >= 0, got {capacity!r}")
    table = np.zeros((int(capacity), TABLE_WIDTH), dtype=np.float64)
    row = 0
    for index, fault in enumerate(faults):
        if not isinstance(fault, Fault):
            raise ValueError(f"compile_faults expects Fault objects, got {fault!r} at {index}")
        pairs = fault.physical()
        if row + len(pairs) > capacity:
            needed = row + len(pairs) + sum(len(f.physical()) for f in faults[index + 1 :])
            raise ValueError(
                f"compile_faults needs at least {needed} rows but 'capacity' is {capacity}"
            )
        p = fault.parameters
        for surface_index, sign in pairs:
            p0, p1 = 0.0, 0.0
            if fault.kind == "lock_in_place":
                position = p["position"]
                p0 = math.nan if position is None else sign * float(position)
            elif fault.kind == "floating":
                p0 = sign * float(p["amplitude"])
                p1 = float(p["bandwidth"])
            elif fault.kind == "hard_over":
                p0 = sign * float(p["direction"])
            elif fault.kind == "loss_of_effectiveness":
                p0 = float(p["effectiveness"])
            else:
                p0 = sign * float(p["bias"])
            table[row] = (
                surface_index,
                fault.code,
                fault.start,
                math.inf if fault.end is None else fault.end,
                p0,
                p1,
                index,
            )
            row += 1
    return table


def compile_fault_batch(batch: Sequence[Sequence[Fault]], capacity: int = 8) -> NDArray[np.float64]:
    """Compile one fault list per aircraft into a ``(N, capacity, TABLE_WIDTH)`` table.

    Raises:
        ValueError: As :func:`compile_faults`, for any aircraft.
    """
    out = np.zeros((len(batch), int(capacity), TABLE_WIDTH), dtype=np.float64)
    for i, faults in enumerate(batch):
        out[i] = compile_faults(faults, capacity)
    return out
