"""Frozen benchmark suites of fault scenarios, each with a computed recoverability label.

A :class:`Scenario` is one flight of ``UASFault-v0``: the faults it schedules, the seed,
the length and the condition (turbulence and plant uncertainty). Three frozen suites serve
the protocol of learned control (issue 14):

=================  ========================================================================
suite              use
=================  ========================================================================
``train``          not a list: the random fault sampler :func:`train_sampler` (every target
                   and kind of the suites, sizes and onsets covering theirs) in the
                   conditions :data:`TRAIN_TURBULENCE` x :data:`TRAIN_PLANT_UNCERTAINTY`
``validation``     :func:`validation_suite`: selection of recipes, checkpoints and
                   hyper-parameters; the families of the test suite with other seeds
                   (:data:`VALIDATION_SEED`), sizes (:data:`VALIDATION_SIZES`) and onsets
                   (:data:`VALIDATION_ONSETS`); no scenario in common with ``test``
``test``           :func:`test_suite`: what README reports
=================  ========================================================================

Both lists fly in the two :data:`CONDITIONS`, reported apart: still air with the nominal
plant, and moderate turbulence with 10 % plant uncertainty. ``standard``
(:func:`standard_suite`, the benchmark before issue 14) is the test suite's draws with
its turbulent half on the nominal plant; it stays accepted so that earlier commands and
result files work. :func:`nominal_suite` flies without faults; :func:`load_suite` takes a
name of :data:`SUITES` or a JSON file.

Test and validation suites (every scenario 100 s, faults permanent; :data:`STANDARD_SIZE`
scenarios, enumerated; sizes, signs, onsets, seeds and conditions drawn from
``np.random.default_rng(seed)``)
    * 60 single faults: each of the 5 kinds on each of the 6 targets (effective
      ``aileron``/``elevator`` and the four physical sides) at two sizes; of the two sizes
      of a (target, kind), one flies in each condition.
    * 25 simultaneous effective faults: every (aileron kind, elevator kind) pair.
    * 20 simultaneous physical-side faults: one aileron side and one elevator side.

    Onsets are drawn from :data:`ONSETS` (test; validation :data:`VALIDATION_ONSETS`); in a
    simultaneous pair the elevator fault starts 0 or 5 s after the aileron fault. Test
    sizes (:data:`SIZES`): lock at 2 or 8 deg, or at the onset position
    (``position=None``); floating with standard deviation 2 or 6 deg at 0.5 Hz; hard-over
    up or down; loss of effectiveness leaving 60 % or 20 %; bias 2 or 6 deg.

Recoverability label
    A scenario is **recoverable** when, for every set of faults active together (checked at
    each fault onset), a *steady level flight* of the plant exists with every failed surface
    held where the fault leaves it and the healthy controls within their travel. Steady
    level flight means: constant body velocities and rates, zero climb rate, wings level or
    a steady turn, solved by the flight mechanics' :func:`uasfault_env.steady.level_flight`
    (all 7 dynamic derivatives ``u' v' w' p' q' r' omega'`` of
    :func:`uasfault_env.dynamics.plant_derivatives` zero) for airspeed, angle of attack,
    sideslip, bank, turn rate, the free effective surfaces, throttle and shaft speed, inside
    the safety margins of :class:`RecoveryMargins` (airspeed 17-48 m/s, alpha -0.08..0.28
    rad, |beta| <= 0.4 rad, |bank| <= 45 deg: the termination box shrunk by a margin).

    Where each failed surface is held (per physical side, travel limit ``L``):

    =======================  ==========================================================
    kind                     steady position of the side
    =======================  ==========================================================
    lock_in_place            its lock angle; ``position=None``: the cruise trim position
                             (the surface is stuck where it was, at trim in steady flight)
    floating                 in turn 0 (the mean of its zero-mean random target) and
                             +/- 1 standard deviation (``amplitude``): it wanders there
                             for long stretches and cannot be commanded back
    hard_over                the travel limit ``+L`` or ``-L``
    loss_of_effectiveness    free in ``[-k L, k L]`` (the servo drives to ``k * cmd``)
    bias                     free in ``[-L + b, L + b]`` clipped to ``[-L, L]``
    healthy                  free in ``[-L, L]``
    =======================  ==========================================================

    The plant responds only to the effective surfaces, so a healthy side compensates a
    failed side of the same pair: the effective aileron ``(left - right)/2`` ranges over
    ``[(lo_left - hi_right)/2, (hi_left - lo_right)/2]`` and the effective elevator over
    ``[(lo_left + lo_right)/2, (hi_left + hi_right)/2]``.

    The label is a model-based criterion, not a guarantee. It ignores the transient (a
    hard-over runs at 100 deg/s), excursions of a floating surface beyond one standard
    deviation, the turbulence, and where a lock at the onset position really froze the
    surface; it does not ask that the aircraft hold the reference cruise, and it does not
    count a descending glide that might last 100 s. A recoverable scenario may therefore
    crash (even under a controller that finds the trim) and an unrecoverable one may
    survive by luck or a late onset. Without a rudder, a stuck effective aileron away from
    zero can be balanced only by sideslip and yaw rate in a steady turn: 0.5 deg already
    needs about 35 deg of bank, and beyond about 1 deg no such turn exists within the
    margins, so those scenarios are unrecoverable.

Example:
    >>> suite = test_suite()
    >>> len(suite), suite == test_suite(), sorted({s.condition for s in suite})
    (105, True, ['moderate/10%', 'none/0%'])
    >>> Scenario.from_dict(suite[0].to_dict()) == suite[0]
    True
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from uasfault_env.actuators import ActuatorParams
from uasfault_env.config import check_onsets, check_plant_uncertainty
from uasfault_env.dynamics import OMEGA, U
from uasfault_env.faults import (
    FAULT_KINDS,
    PHYSICAL_SURFACES,
    Fault,
    FaultSampler,
    compile_faults,
)
from uasfault_env.params import AerosondeParams
from uasfault_env.sensor_faults import SensorFault, compile_sensor_faults
from uasfault_env.sensors import PRESETS as SENSOR_PRESETS
from uasfault_env.simulator import FAULT_CAPACITY
from uasfault_env.steady import SteadyFlight, level_flight
from uasfault_env.task import TaskParams
from uasfault_env.trim import TrimPoint, trim
from uasfault_env.wind import TURBULENCE_LEVELS

__all__ = [
    "CONDITIONS",
    "ONSETS",
    "REQUIRED_FIELDS",
    "SCENARIO_FIELDS",
    "SIZES",
    "STANDARD_SEED",
    "STANDARD_SIZE",
    "SUITES",
    "TARGETS",
    "TRAIN_PLANT_UNCERTAINTY",
    "TRAIN_TURBULENCE",
    "TURBULENCE",
    "VALIDATION_ONSETS",
    "VALIDATION_SEED",
    "VALIDATION_SIZES",
    "RecoveryMargins",
    "Scenario",
    "SteadyFlight",
    "condition_name",
    "load_suite",
    "make_scenario",
    "nominal_suite",
    "recoverability",
    "standard_suite",
    "steady_flight",
    "surface_ranges",
    "test_suite",
    "train_sampler",
    "validation_suite",
    "with_sensors",
]

TURBULENCE: tuple[str, ...] = TURBULENCE_LEVELS
"""Turbulence levels a scenario may fly in (``UASFault-v0``'s ``wind``): every level of
:data:`uasfault_env.wind.TURBULENCE_LEVELS`."""
TARGETS: tuple[str, ...] = ("aileron", "elevator", *PHYSICAL_SURFACES)
"""Fault targets of the suites (effective surfaces, then physical sides), and of the
training sampler (:func:`train_sampler`)."""
STANDARD_SEED = 20_130_528
"""Seed of the generator that draws the test (and standard) suite (fixed: frozen)."""
VALIDATION_SEED = 20_261_217
"""Seed of the generator that draws the validation suite (fixed: frozen)."""
STANDARD_SIZE = 105
"""Number of scenarios in :func:`test_suite`, :func:`validation_suite` and
:func:`standard_suite`."""
CONDITIONS: tuple[tuple[str, float], tuple[str, float]] = (("none", 0.0), ("moderate", 0.1))
"""The two conditions of the test and validation suites, (turbulence, plant uncertainty):
still air with the nominal plant, and moderate turbulence with a plant 10 % off
(``UASFault-v0``'s ``wind`` and ``plant_uncertainty``)."""
DURATION = 100.0
"""Length of a standard or nominal scenario, s (the seed paper's runs)."""
ONSETS: tuple[float, ...] = (10.0, 30.0, 50.0)
"""Fault onset times of the standard suite, s."""
_DEG = math.pi / 180.0
SIZES: dict[str, tuple[dict[str, float | int | None], ...]] = {
    "lock_in_place": ({"position": 2.0 * _DEG}, {"position": 8.0 * _DEG}),
    "floating": ({"amplitude": 2.0 * _DEG, "bandwidth": 0.5},
                 {"amplitude": 6.0 * _DEG, "bandwidth": 0.5}),
    "hard_over": ({"direction": 1}, {"direction": -1}),
    "loss_of_effectiveness": ({"effectiveness": 0.6}, {"effectiveness": 0.2}),
    "bias": ({"bias": 2.0 * _DEG}, {"bias": 6.0 * _DEG}),
}
"""The two sizes of each kind in the test suite (angles in rad; a drawn sign is applied
to lock positions and biases; a lock is at the onset position with probability 1/4)."""
VALIDATION_ONSETS: tuple[float, ...] = (20.0, 40.0, 60.0)
"""Fault onset times of the validation suite, s."""
VALIDATION_SIZES: dict[str, tuple[dict[str, float | int | None], ...]] = {
    "lock_in_place": ({"position": 4.0 * _DEG}, {"position": 6.0 * _DEG}),
    "floating": ({"amplitude": 3.0 * _DEG, "bandwidth": 0.3},
                 {"amplitude": 5.0 * _DEG, "bandwidth": 0.8}),
    "hard_over": ({"direction": 1}, {"direction": -1}),
    "loss_of_effectiveness": ({"effectiveness": 0.4}, {"effectiveness": 0.1}),
    "bias": ({"bias": 3.0 * _DEG}, {"bias": 5.0 * _DEG}),
}
"""The two sizes of each kind in the validation suite (as :data:`SIZES`; a hard-over has
only its two directions, so its validation scenarios differ from the test's by onset)."""
TRAIN_TURBULENCE: tuple[str, ...] = ("none", "moderate")
"""Turbulence of the training environments, cycled over them (env i flies entry
``i % 2``)."""
TRAIN_PLANT_UNCERTAINTY = 0.1
"""Plant uncertainty of every training environment (relative spread)."""
_SIGNED = {"lock_in_place": "position", "bias": "bias"}
_SIDES = {"aileron": ("aileron_left", "aileron_right"),
          "elevator": ("elevator_left", "elevator_right")}


# --------------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One benchmark flight of ``UASFault-v0``.

    Attributes:
        name: unique, human-readable identifier.
        faults: the faults the flight schedules (``faults=list(scenario.faults)``).
        seed: the seed of ``env.reset`` and ``controller.reset``.
        duration: flight length, s (the env's ``duration``: the episode ends then).
        turbulence: one of :data:`TURBULENCE` (``"none"``, ``"light"``, ``"moderate"``,
            ``"severe"``; the env's ``wind``).
        recoverable: the recoverability label (module docstring); :func:`make_scenario`
            computes it.
        recoverability: a one-line justification of the label.
        plant_uncertainty: relative spread of the plant each flight draws from its seed
            (the env's ``plant_uncertainty``; 0: the nominal Aerosonde). Valid exactly
            when the env accepts it (:func:`uasfault_env.config.check_plant_uncertainty`:
            in [0, 1) and within the inertia bound, about 0.818): a scenario is one
            flight of the env, so it keeps the env's limit rather than one of its own.
        sensors: the sensor suite flown, a preset name of :data:`uasfault_env.sensors.
            PRESETS` (the env's ``sensors``; default ``"paper"``).
        sensor_faults: sensor faults the flight schedules besides ``faults`` (they do not
            enter the recoverability label, which is the plant's).
    """

    name: str
    faults: tuple[Fault, ...]
    seed: int
    duration: float
    turbulence: str
    recoverable: bool
    recoverability: str = ""
    plant_uncertainty: float = 0.0
    sensors: str = "paper"
    sensor_faults: tuple[SensorFault, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Scenario 'name' must be a non-empty str, got {self.name!r}")
        if not (isinstance(self.faults, tuple) and all(isinstance(f, Fault) for f in self.faults)):
            raise ValueError(f"Scenario {self.name!r}: 'faults' must be a tuple of Fault, "
                             f"got {self.faults!r}")
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool)
                and self.seed >= 0):
            raise ValueError(f"Scenario {self.name!r}: 'seed' must be an int >= 0, "
                             f"got {self.seed!r}")
        d = self.duration
        if not (isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d)
                and d > 0.0):
            raise ValueError(f"Scenario {self.name!r}: 'duration' must be > 0 s, got {d!r}")
        object.__setattr__(self, "duration", float(d))
        for field_name in ("faults", "sensor_faults"):
            onsets = getattr(self, field_name)
            if isinstance(onsets, tuple) and all(isinstance(f, (Fault, SensorFault))
                                                 for f in onsets):
                check_onsets(onsets, f"Scenario {self.name!r}: {field_name}", self.duration)
        try:
            compile_faults(self.faults, FAULT_CAPACITY)
        except ValueError as err:
            raise ValueError(f"Scenario {self.name!r}: too many faults for the env: {err}"
                             ) from None
        if self.turbulence not in TURBULENCE:
            raise ValueError(f"Scenario {self.name!r}: 'turbulence' must be one of "
                             f"{TURBULENCE}, got {self.turbulence!r}")
        if not isinstance(self.recoverable, bool):
            raise ValueError(f"Scenario {self.name!r}: 'recoverable' must be a bool, "
                             f"got {self.recoverable!r}")
        u = self.plant_uncertainty
        if not (isinstance(u, (int, float)) and not isinstance(u, bool)):
            raise ValueError(f"Scenario {self.name!r}: 'plant_uncertainty' must be a relative "
                             f"spread (a number), got {u!r}")
        try:
            check_plant_uncertainty(float(u))  # the env's rule
        except ValueError as err:
            raise ValueError(f"Scenario {self.name!r}: 'plant_uncertainty' = {u!r} is not "
                             f"one the env flies: {err}") from None
        object.__setattr__(self, "plant_uncertainty", float(u))
        if self.sensors not in SENSOR_PRESETS:
            raise ValueError(f"Scenario {self.name!r}: 'sensors' must be one of "
                             f"{list(SENSOR_PRESETS)}, got {self.sensors!r}")
        if not (isinstance(self.sensor_faults, tuple)
                and all(isinstance(f, SensorFault) for f in self.sensor_faults)):
            raise ValueError(f"Scenario {self.name!r}: 'sensor_faults' must be a tuple of "
                             f"SensorFault, got {self.sensor_faults!r}")
        try:
            compile_sensor_faults(self.sensor_faults, SENSOR_PRESETS[self.sensors].channels)
        except ValueError as err:
            raise ValueError(f"Scenario {self.name!r}: {err}") from None

    @property
    def condition(self) -> str:
        """The flight's condition, ``"<turbulence>/<plant uncertainty>"``, e.g.
        ``"none/0%"`` or ``"moderate/10%"``."""
        return condition_name(self.turbulence, self.plant_uncertainty)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The fault kinds, sorted and without repeats (empty when nominal)."""
        return tuple(sorted({f.kind for f in self.faults}))

    @property
    def first_onset(self) -> float | None:
        """The earliest fault onset, s (None when nominal)."""
        return min((f.start for f in self.faults), default=None)

    @property
    def env_faults(self) -> list[Fault | SensorFault]:
        """Every fault of the flight, as the env's ``faults`` takes them."""
        return [*self.faults, *self.sensor_faults]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict; ``Scenario.from_dict(s.to_dict()) == s`` (``sensors`` and
        ``sensor_faults`` written only when they are not the defaults)."""
        out: dict[str, Any] = {
            "name": self.name,
            "faults": [f.to_dict() for f in self.faults],
            "seed": self.seed,
            "duration": self.duration,
            "turbulence": self.turbulence,
            "recoverable": self.recoverable,
            "recoverability": self.recoverability,
            "plant_uncertainty": self.plant_uncertainty,
        }
        if self.sensors != "paper":
            out["sensors"] = self.sensors
        if self.sensor_faults:
            out["sensor_faults"] = [f.to_dict() for f in self.sensor_faults]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], index: int = 0) -> Scenario:
        """Build a scenario from a dict such as :meth:`to_dict` returns.

        Required: ``faults`` (list of :class:`Fault` keyword dicts; a dict with a
        ``channel`` is a :class:`~uasfault_env.sensor_faults.SensorFault`), ``seed``,
        ``duration`` (s) and ``turbulence``. Optional: ``name`` (default
        ``"scenario-<index>"``), ``plant_uncertainty`` (default 0), ``sensors`` (a preset
        name, default ``"paper"``), ``sensor_faults`` (SensorFault keyword dicts) and
        ``recoverable`` with ``recoverability``; the label is computed when absent.

        Raises:
            ValueError: on an unknown key (reported before any missing one, so that a
                misspelt field is named as such, with the allowed fields
                :data:`SCENARIO_FIELDS`), a missing key, or an invalid value (a fault
                starting at or after ``duration`` among them).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"scenario {index}: expected a JSON object, got "
                             f"{type(data).__name__}")
        # Unknown fields first: a misspelt field ("turbulance") is reported as itself,
        # not as the required one it was meant to be.
        unknown = sorted(str(k) for k in set(data) - set(SCENARIO_FIELDS))
        if unknown:
            hints = {k: difflib.get_close_matches(k, SCENARIO_FIELDS, n=1) for k in unknown}
            meant = "; ".join(f"{k!r}: did you mean {m[0]!r}?" for k, m in hints.items() if m)
            raise ValueError(f"scenario {index}: unknown field(s) {unknown}"
                             f"{' (' + meant + ')' if meant else ''}; allowed: "
                             f"{sorted(SCENARIO_FIELDS)}")
        missing = [k for k in REQUIRED_FIELDS if k not in data]
        if missing:
            raise ValueError(f"scenario {index}: missing required field(s) {missing}")
        for key in ("faults", "sensor_faults"):
            if not isinstance(data.get(key, []), list):
                raise ValueError(f"scenario {index}: {key!r} must be a list of fault dicts")
        entries = [*data["faults"], *data.get("sensor_faults", [])]
        try:
            faults = tuple(Fault.from_dict(f) for f in entries
                           if not (isinstance(f, Mapping) and "channel" in f))
            sensor_faults = tuple(SensorFault.from_dict(f) for f in entries
                                  if isinstance(f, Mapping) and "channel" in f)
        except (TypeError, ValueError) as err:
            raise ValueError(f"scenario {index}: {err}") from None
        name = data.get("name") or f"scenario-{index}"
        spread = data.get("plant_uncertainty", 0.0)
        sensors = data.get("sensors", "paper")
        if "recoverable" in data:
            return cls(name, faults, data["seed"], data["duration"], data["turbulence"],
                       data["recoverable"], str(data.get("recoverability", "")), spread,
                       sensors, sensor_faults)
        return make_scenario(faults, data["seed"], data["duration"], data["turbulence"],
                             name=name, plant_uncertainty=spread, sensors=sensors,
                             sensor_faults=sensor_faults)


REQUIRED_FIELDS = ("faults", "seed", "duration", "turbulence")
"""The fields every scenario of a suite file names."""
SCENARIO_FIELDS = (*REQUIRED_FIELDS, "name", "recoverable", "recoverability",
                   "plant_uncertainty", "sensors", "sensor_faults")
"""Every field a scenario of a suite file may hold (:meth:`Scenario.from_dict`)."""


def condition_name(turbulence: str, plant_uncertainty: float) -> str:
    """``"<turbulence>/<plant uncertainty in %>"``, e.g. ``"moderate/10%"``."""
    return f"{turbulence}/{plant_uncertainty:.0%}"


def make_scenario(faults: Iterable[Fault], seed: int, duration: float = DURATION,
                  turbulence: str = "none", name: str | None = None,
                  plant_uncertainty: float = 0.0, sensors: str = "paper",
                  sensor_faults: Iterable[SensorFault] = ()) -> Scenario:
    """A :class:`Scenario` with its recoverability label computed (:func:`recoverability`).

    ``name`` defaults to a description of the faults and the condition (the turbulence,
    followed by ``+<spread>%`` when the plant is uncertain).
    """
    faults = tuple(faults)
    ok, note = recoverability(faults)
    if name is None:
        what = "+".join(_describe(f) for f in faults) or "nominal"
        where = (turbulence if not plant_uncertainty
                 else f"{turbulence}+{plant_uncertainty:.0%}")
        name = f"{what}|{where}|seed{seed}"
    return Scenario(name, faults, seed, duration, turbulence, ok, note, plant_uncertainty,
                    sensors, tuple(sensor_faults))


def _describe(fault: Fault) -> str:
    p = {k: math.nan if v is None else float(v) for k, v in fault.params}
    if fault.kind == "lock_in_place":
        pos = p["position"]
        size = "onset" if math.isnan(pos) else f"{math.degrees(pos):+.0f}deg"
    elif fault.kind == "floating":
        size = f"{math.degrees(p['amplitude']):.0f}deg"
    elif fault.kind == "hard_over":
        size = "up" if p["direction"] > 0 else "down"
    elif fault.kind == "loss_of_effectiveness":
        size = f"{p['effectiveness']:.0%}"
    else:
        size = f"{math.degrees(p['bias']):+.0f}deg"
    return f"{fault.surface}:{fault.kind}:{size}@{fault.start:g}s"


# --------------------------------------------------------------------------------------------
# Suites
# --------------------------------------------------------------------------------------------


def _fault(rng: np.random.Generator, r: _Recipe, surface: str, kind: str, level: int,
           start: float) -> Fault:
    params = dict(r.sizes[kind][level])
    if kind in _SIGNED:
        key = _SIGNED[kind]
        sign = 1.0 if rng.random() < 0.5 else -1.0
        params[key] = sign * float(params[key])  # type: ignore[arg-type]
        if kind == "lock_in_place" and rng.random() < 0.25:
            params[key] = None
    return Fault(surface, kind, start, **params)


def _onset(rng: np.random.Generator, r: _Recipe) -> float:
    return float(r.onsets[int(rng.integers(len(r.onsets)))])


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(2**31 - 1))


@dataclass(frozen=True)
class _Recipe:
    """How a frozen fault suite is drawn: its generator's seed, the two sizes of each kind,
    the onsets (s) and the two conditions ((turbulence, plant uncertainty) pairs)."""

    seed: int
    sizes: Mapping[str, tuple[dict[str, float | int | None], ...]]
    onsets: tuple[float, ...]
    conditions: tuple[tuple[str, float], tuple[str, float]]


_RECIPES = {
    "standard": _Recipe(STANDARD_SEED, SIZES, ONSETS, (("none", 0.0), ("moderate", 0.0))),
    "test": _Recipe(STANDARD_SEED, SIZES, ONSETS, CONDITIONS),
    "validation": _Recipe(VALIDATION_SEED, VALIDATION_SIZES, VALIDATION_ONSETS, CONDITIONS),
}


@lru_cache(maxsize=len(_RECIPES))
def _drawn(recipe: str) -> tuple[Scenario, ...]:
    """The scenarios of a recipe of :data:`_RECIPES` (module docstring), labels computed."""
    r = _RECIPES[recipe]
    rng = np.random.default_rng(r.seed)
    out: list[Scenario] = []
    for surface in TARGETS:
        for kind in FAULT_KINDS:
            calm_level = int(rng.integers(2))
            for level in (0, 1):
                turbulence, spread = r.conditions[0 if level == calm_level else 1]
                fault = _fault(rng, r, surface, kind, level, _onset(rng, r))
                out.append(make_scenario((fault,), _seed(rng), DURATION, turbulence,
                                         plant_uncertainty=spread))
    for kind_a in FAULT_KINDS:
        for kind_e in FAULT_KINDS:
            out.append(_pair(rng, r, "aileron", kind_a, "elevator", kind_e))
    for _ in range(20):
        side_a = _SIDES["aileron"][int(rng.integers(2))]
        side_e = _SIDES["elevator"][int(rng.integers(2))]
        kind_a = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        kind_e = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        out.append(_pair(rng, r, side_a, kind_a, side_e, kind_e))
    assert len(out) == STANDARD_SIZE
    return tuple(out)


def _pair(rng: np.random.Generator, r: _Recipe, surface_a: str, kind_a: str,
          surface_e: str, kind_e: str) -> Scenario:
    start = _onset(rng, r)
    lag = 5.0 * float(rng.integers(2))
    first = _fault(rng, r, surface_a, kind_a, int(rng.integers(2)), start)
    second = _fault(rng, r, surface_e, kind_e, int(rng.integers(2)), start + lag)
    turbulence, spread = r.conditions[int(rng.integers(2))]
    return make_scenario((first, second), _seed(rng), DURATION, turbulence,
                         plant_uncertainty=spread)


def test_suite() -> list[Scenario]:
    """The frozen test suite (module docstring): :data:`STANDARD_SIZE` scenarios, the
    standard draws in the two :data:`CONDITIONS`. README reports this suite.

    Deterministic: enumerated, with every random choice drawn from
    ``np.random.default_rng(STANDARD_SEED)``; the labels are computed once per process.
    """
    return list(_drawn("test"))


# Not a pytest test, although its name starts with "test".
test_suite.__test__ = False  # type: ignore[attr-defined]


def validation_suite() -> list[Scenario]:
    """The frozen validation suite (module docstring): the families of the test suite drawn
    from ``np.random.default_rng(VALIDATION_SEED)`` with :data:`VALIDATION_SIZES` and
    :data:`VALIDATION_ONSETS`; shares no scenario with :func:`test_suite`. Selection of
    recipes, checkpoints and hyper-parameters uses this suite only."""
    return list(_drawn("validation"))


def standard_suite() -> list[Scenario]:
    """The suite before issue 14 (module docstring): the draws of :func:`test_suite`, its
    turbulent half without plant uncertainty. Kept so that earlier commands and results
    (``--suite standard``, ``--merge``) still work; new results use :func:`test_suite`."""
    return list(_drawn("standard"))


def nominal_suite(seeds: Sequence[int] = (0, 1, 2, 3, 4)) -> list[Scenario]:
    """Fault-free flights: each seed in each of the :data:`CONDITIONS` (100 s)."""
    return [make_scenario((), int(seed), DURATION, turbulence,
                          name=f"nominal|{condition_name(turbulence, spread)}|seed{seed}",
                          plant_uncertainty=spread)
            for turbulence, spread in CONDITIONS for seed in seeds]


SUITES: dict[str, Callable[[], list[Scenario]]] = {
    "test": test_suite, "validation": validation_suite, "standard": standard_suite,
    "nominal": nominal_suite}
"""The named suites :func:`load_suite` knows."""


def load_suite(path_or_name: str | Path, sensors: str | None = None) -> list[Scenario]:
    """A named suite (:data:`SUITES`: ``"test"``, ``"validation"``, ``"standard"``,
    ``"nominal"``) or a JSON file listing scenarios, flown on the sensor suite ``sensors``
    when given (a preset name; else each scenario's).

    The file holds a list of scenario objects, or ``{"scenarios": [...]}`` with optionally
    ``"sensors"`` (the suite of every scenario that names none; absent: ``"paper"``),
    each as :meth:`Scenario.from_dict` reads it, for example::

        {"sensors": "small-uas",
         "scenarios": [{"faults": [{"surface": "elevator", "kind": "bias", "start": 5.0,
                                    "bias": 0.05},
                                   {"channel": "airspeed", "kind": "stuck", "start": 8.0}],
                        "seed": 3, "duration": 20, "turbulence": "moderate",
                        "plant_uncertainty": 0.1}]}

    Raises:
        ValueError: on an unknown name, an empty file or one listing no scenario,
            unreadable JSON or an invalid scenario.
    """
    if sensors is not None and sensors not in SENSOR_PRESETS:
        raise ValueError(f"sensors must be one of {list(SENSOR_PRESETS)}, got {sensors!r}")
    if str(path_or_name) in SUITES:
        suite = SUITES[str(path_or_name)]()
        return suite if sensors is None else with_sensors(suite, sensors)
    path = Path(path_or_name)
    if not path.is_file():
        raise ValueError(f"suite must be one of {sorted(SUITES)} or a JSON file; "
                         f"{str(path)!r} is none of them")
    text = path.read_text()
    if not text.strip():
        raise ValueError(f"suite file {str(path)!r} is empty: it must hold a list of "
                         f"scenarios, or {{\"scenarios\": [...]}}")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"suite file {str(path)!r} is not valid JSON: {err}") from None
    default = "paper"
    if isinstance(data, dict) and "scenarios" in data:
        unknown = sorted(set(data) - {"scenarios", "sensors"})
        if unknown:
            raise ValueError(f"suite file {str(path)!r}: unknown field(s) {unknown}; "
                             f"allowed: ['scenarios', 'sensors']")
        default = data.get("sensors", "paper")
        data = data["scenarios"]
    if not isinstance(data, list):
        raise ValueError(f"suite file {str(path)!r} must hold a list of scenarios")
    if not data:
        raise ValueError(f"suite file {str(path)!r} holds no scenarios: a suite needs at "
                         f"least one")
    suite = [Scenario.from_dict({"sensors": default, **item} if isinstance(item, dict)
                                else item, i) for i, item in enumerate(data)]
    names = [s.name for s in suite]
    if len(set(names)) != len(names):
        raise ValueError(f"suite file {str(path)!r}: scenario names must be unique")
    return suite if sensors is None else with_sensors(suite, sensors)


def with_sensors(scenarios: Iterable[Scenario], sensors: str) -> list[Scenario]:
    """The scenarios flown on the sensor suite ``sensors`` (a preset name)."""
    return [dataclasses.replace(s, sensors=sensors) for s in scenarios]


def train_sampler(episode_seconds: float = DURATION) -> FaultSampler:
    """The training suite's fault sampler for episodes of ``episode_seconds`` (s).

    Every target (the six of the test suite) and kind, up to two simultaneous faults, a
    fifth of the episodes nominal; its ranges hold every size of :data:`SIZES` and
    :data:`VALIDATION_SIZES` (locks up to 8 deg) and onsets in ``[1, T - 5]`` s, so that a
    fault leaves at least 5 s to fly. The training conditions are
    :data:`TRAIN_TURBULENCE` and :data:`TRAIN_PLANT_UNCERTAINTY`.

    Raises:
        ValueError: if ``episode_seconds`` is 6 s or shorter.
    """
    if not episode_seconds > 6.0:
        raise ValueError(f"train_sampler: episode_seconds must be > 6 s (onsets in "
                         f"[1, T - 5] s), got {episode_seconds!r}")
    return FaultSampler(onset_range=(1.0, episode_seconds - 5.0), surfaces=TARGETS,
                        kinds=FAULT_KINDS, lock_position_max=8.0 * _DEG)


# --------------------------------------------------------------------------------------------
# Recoverability: steady flight with the failed surfaces held
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecoveryMargins:
    """Where a steady flight must lie to count (SI, rad): the termination box, shrunk.

    The env terminates outside airspeed 15-50 m/s, alpha -0.1..0.3 rad, |beta| 0.5 rad and
    |roll| 90 deg (:class:`~uasfault_env.params.AerosondeParams`,
    :class:`~uasfault_env.task.TaskParams`); the margins are our choice.
    """

    airspeed: tuple[float, float] = (17.0, 48.0)  #: m/s
    alpha: tuple[float, float] = (-0.08, 0.28)  #: rad
    beta: float = 0.4  #: |sideslip| bound, rad
    bank: float = 45.0 * _DEG  #: |roll| bound, rad
    turn_rate: float = 1.0  #: |heading rate| bound, rad/s (a search bound only)
    tolerance: float = 1e-6  #: largest accepted |derivative| (m/s^2, rad/s^2, 100 rad/s^2)
    #: A floating surface must be trimmable at its mean and this many standard deviations
    #: either side (0: at the mean only).
    floating_sigmas: float = 1.0


@lru_cache(maxsize=1)
def _cruise_trim() -> TrimPoint:
    task = TaskParams()
    return trim(task.airspeed, task.altitude)


def _side_range(fault: Fault | None, sign: float, limit: float, trim_position: float,
                floating: float) -> tuple[float, float]:
    """Steady positions (lo, hi) of one physical side, rad (table in the module docstring).

    ``floating``: the value of a floating fault's unit-variance process.
    """
    if fault is None:
        return -limit, limit
    p = fault.parameters

    def clip(a: float) -> float:
        return min(max(a, -limit), limit)

    if fault.kind == "lock_in_place":
        pos = p["position"]
        at = trim_position if pos is None else clip(sign * float(pos))
        return at, at
    if fault.kind == "floating":
        at = clip(sign * float(p["amplitude"]) * floating)  # type: ignore[arg-type]
        return at, at
    if fault.kind == "hard_over":
        at = limit if sign * float(p["direction"]) > 0 else -limit  # type: ignore[arg-type]
        return at, at
    if fault.kind == "loss_of_effectiveness":
        k = float(p["effectiveness"])  # type: ignore[arg-type]
        return -k * limit, k * limit
    b = sign * float(p["bias"])  # type: ignore[arg-type]
    return clip(-limit + b), clip(limit + b)


def surface_ranges(active: Sequence[Fault], actuators: ActuatorParams | None = None,
                   floating: Mapping[Fault, float] | None = None,
                   ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Steady ranges (lo, hi) of the effective aileron and elevator under ``active`` faults.

    Where several faults hit one side, the latest onset wins (the later one on a tie), as
    in the actuator kernel. A lock at the onset position holds the cruise trim position.
    A floating fault holds its sides at ``amplitude * floating[fault]`` (default 0, the
    mean; both sides of an effective-surface fault share one process, as in the kernel).
    """
    act = actuators or ActuatorParams()
    tp = _cruise_trim()
    trim_side = (tp.aileron, -tp.aileron, tp.elevator, tp.elevator)
    limits = (act.aileron_limit, act.aileron_limit, act.elevator_limit, act.elevator_limit)
    ranges: list[tuple[float, float]] = []
    for side in range(4):
        hits = [(f.start, i, f, sign) for i, f in enumerate(active)
                for index, sign in f.physical() if index == side]
        if hits:
            _, _, fault, sign = max(hits, key=lambda h: (h[0], h[1]))
            x = (floating or {}).get(fault, 0.0)
            ranges.append(_side_range(fault, sign, limits[side], trim_side[side], x))
        else:
            ranges.append(_side_range(None, 1.0, limits[side], trim_side[side], 0.0))
    (l0, h0), (l1, h1), (l2, h2), (l3, h3) = ranges
    return ((l0 - h1) / 2.0, (h0 - l1) / 2.0), ((l2 + l3) / 2.0, (h2 + h3) / 2.0)


@lru_cache(maxsize=4096)
def steady_flight(aileron: tuple[float, float], elevator: tuple[float, float],
                  margins: RecoveryMargins | None = None,
                  airframe: AerosondeParams | None = None) -> SteadyFlight:
    """Search a steady level flight with the effective surfaces in the given ranges.

    :func:`uasfault_env.steady.level_flight` (the trim's damped Newton on a box, on the 7
    dynamic derivatives of the plant) from a few starting points (the cruise trim first),
    over airspeed, alpha, beta, bank, turn rate, the effective aileron and elevator (those
    whose range is not a single point), throttle and shaft speed, all within ``margins``.
    Cached.

    Args:
        aileron, elevator: (lo, hi) ranges of the effective surfaces, rad; lo == hi fixes it.
        margins: bounds of the search (default :class:`RecoveryMargins`).
        airframe: the plant (default Aerosonde).

    Raises:
        ValueError: if a range is empty (lo > hi).
    """
    m = margins or RecoveryMargins()
    tp = _cruise_trim()
    # The cruise trim starts the search, its body-axis u (a hair below its airspeed) as the
    # airspeed.
    start = np.array([tp.state[U], tp.alpha, 0.0, 0.0, 0.0, tp.aileron, tp.elevator,
                      tp.throttle, tp.state[OMEGA]])
    return level_flight(aileron, elevator, airspeed=m.airspeed, alpha=m.alpha, beta=m.beta,
                        bank=m.bank, turn_rate=m.turn_rate, tolerance=m.tolerance,
                        start=start, kp=(airframe or AerosondeParams()).kernel(),
                        altitude=TaskParams().altitude)


def _configurations(faults: Sequence[Fault]) -> list[tuple[Fault, ...]]:
    """The sets of faults active together, one per distinct onset (in onset order)."""
    onsets = sorted({f.start for f in faults})
    return [tuple(f for f in faults if f.active(t)) for t in onsets]


@lru_cache(maxsize=4096)
def recoverability(faults: tuple[Fault, ...],
                   margins: RecoveryMargins | None = None) -> tuple[bool, str]:
    """The recoverability label of a fault list and a one-line justification.

    Recoverable iff for every set of simultaneously active faults (at each onset) a
    steady level flight exists (:func:`steady_flight`) with the surfaces in their
    :func:`surface_ranges`, every floating fault held in turn at its mean and at
    ``+/- margins.floating_sigmas`` standard deviations. Cached per fault tuple.
    """
    m = margins or RecoveryMargins()
    faults = tuple(faults)
    faults_sets: list[tuple[Fault, ...]] = _configurations(faults) if faults else [()]
    notes = []
    for active in faults_sets:
        floats = [f for f in active if f.kind == "floating"]
        levels = (0.0, -m.floating_sigmas, m.floating_sigmas) if m.floating_sigmas else (0.0,)
        for k, xs in enumerate(itertools.product(levels, repeat=len(floats))):
            ail, ele = surface_ranges(active, floating=dict(zip(floats, xs, strict=True)))
            sf = steady_flight(_rounded(ail), _rounded(ele), m)
            where = f"aileron {_deg_range(ail)}, elevator {_deg_range(ele)}"
            if any(xs):
                where += " (floating at +/-1 sd)" if m.floating_sigmas == 1.0 else (
                    f" (floating at +/-{m.floating_sigmas:g} sd)")
            if not sf.found:
                return False, (f"no steady level flight with {where} (best residual "
                               f"{sf.residual:.1e})")
            if k == 0:
                notes.append(f"steady flight with {where}: {sf.airspeed:.1f} m/s, bank "
                             f"{math.degrees(sf.bank):.0f} deg, turn "
                             f"{math.degrees(sf.turn_rate):.1f} deg/s, throttle "
                             f"{sf.throttle:.2f}")
    return True, "; ".join(notes)


def _rounded(r: tuple[float, float]) -> tuple[float, float]:
    return round(r[0], 12), round(r[1], 12)


def _deg_range(r: tuple[float, float]) -> str:
    lo, hi = math.degrees(r[0]), math.degrees(r[1])
    if abs(hi - lo) < 1e-9:
        return f"held at {lo:+.1f} deg"
    return f"free in [{lo:+.1f}, {hi:+.1f}] deg"
