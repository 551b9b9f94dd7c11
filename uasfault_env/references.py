"""Reference manoeuvres: seeded steps of the task's altitude, roll and airspeed references.

In steady cruise the surfaces hardly move, so a bias, a loss of effectiveness and a lock
look alike to a fault detector; manoeuvres make them move. With ``gym.make("UASFault-v0",
manoeuvres=True)`` (or a :class:`Manoeuvres`) each episode draws a schedule of reference
changes from its references generator (the first child of the episode's seed):

* a quiet period of ``quiet`` seconds at the episode's base references (the cruise);
* then, every ``interval_min`` to ``interval_max`` seconds (uniform), one reference
  chosen uniformly among the enabled ones steps to a new value, uniform in its range:
  altitude ``base +/- altitude_step``, roll ``base +/- bank``, airspeed in
  ``airspeed_range`` (absolute);
* changes happen within the episode's ``duration`` (the horizon of sampled faults); the
  references hold after it.

A change at time ``T`` takes effect at the first environment step whose end time is at
least ``T`` (the observation's errors, the reward and ``info["references"]`` of that
step use it). The amplitudes are our choices: within the PID autopilot's reach and the
airframe's validity box, and the airspeed range is one the nominal plant trims in (within
the elevator's travel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from uasfault_env.param_checks import is_real, store_floats

#: The references a manoeuvre moves, in the order of ``info["references"]``.
REFERENCE_NAMES = ("airspeed", "altitude", "roll")


@dataclass(frozen=True)
class Manoeuvres:
    """Timing and amplitudes of the reference steps (SI units, rad).

    Attributes:
        quiet: time at the base references before the first change, s (>= 0).
        interval_min, interval_max: bounds of the time between changes, s
            (0 < min <= max).
        altitude_step: largest altitude offset from the episode's base reference, m
            (>= 0; 0: the altitude reference never moves).
        bank: largest roll offset from the base reference, rad (in [0, pi/3); 0: never).
        airspeed_range: the airspeed reference's range, m/s (lo <= hi), or None (never).
    """

    quiet: float = 5.0
    interval_min: float = 4.0
    interval_max: float = 10.0
    altitude_step: float = 30.0
    bank: float = math.radians(30.0)
    airspeed_range: tuple[float, float] | None = (24.0, 31.0)

    def __post_init__(self) -> None:
        names = ("quiet", "interval_min", "interval_max", "altitude_step", "bank")
        store_floats(self, names)
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"Manoeuvres.{name} must be a finite number >= 0, "
                                 f"got {value!r}")
        if not self.interval_min > 0.0:
            raise ValueError(f"Manoeuvres.interval_min must be > 0 s, got {self.interval_min}")
        if self.interval_max < self.interval_min:
            raise ValueError(f"Manoeuvres.interval_max must be >= interval_min "
                             f"({self.interval_min} s), got {self.interval_max}")
        if self.bank >= math.pi / 3.0:
            raise ValueError(f"Manoeuvres.bank must be below pi/3 rad (60 deg), got "
                             f"{self.bank}")
        if self.airspeed_range is not None:
            r = self.airspeed_range
            wrong = ValueError(f"Manoeuvres.airspeed_range must be None or a tuple (lo, hi) of "
                               f"speeds > 0 m/s with lo <= hi, got {r!r}")
            if not (isinstance(r, tuple) and len(r) == 2 and all(map(is_real, r))):
                raise wrong
            store_floats(self, ["airspeed_range"])
            lo, hi = self.airspeed_range
            if not (math.isfinite(hi) and 0.0 < lo <= hi):
                raise wrong
        if not self.channels:
            raise ValueError("Manoeuvres: altitude_step, bank and airspeed_range are all "
                             "off; enable at least one")

    @property
    def channels(self) -> tuple[int, ...]:
        """The moving references, as indices into :data:`REFERENCE_NAMES`."""
        moving = (self.airspeed_range is not None, self.altitude_step > 0.0, self.bank > 0.0)
        return tuple(k for k, on in enumerate(moving) if on)

    def capacity(self, duration: float) -> int:
        """The most changes an episode of ``duration`` seconds can hold."""
        if duration < self.quiet:
            return 0
        return math.floor((duration - self.quiet) / self.interval_min) + 1

    def schedule(self, rng: np.random.Generator, base: np.ndarray,
                 duration: float) -> ReferenceSchedule:
        """One episode's reference changes, drawn from ``rng``.

        Args:
            rng: the episode's references generator.
            base: the episode's base references (airspeed m/s, altitude m, roll rad).
            duration: the horizon, s: changes happen at times in ``[quiet, duration)``.
        """
        channels = self.channels
        current = np.array(base, dtype=np.float64)
        times: list[float] = []
        values: list[np.ndarray] = []
        t = self.quiet
        while t < duration:
            channel = channels[int(rng.integers(len(channels)))]
            if channel == 0:
                lo, hi = self.airspeed_range  # type: ignore[misc]
                current[0] = rng.uniform(lo, hi)
            elif channel == 1:
                current[1] = base[1] + rng.uniform(-self.altitude_step, self.altitude_step)
            else:
                current[2] = base[2] + rng.uniform(-self.bank, self.bank)
            times.append(t)
            values.append(current.copy())
            t += rng.uniform(self.interval_min, self.interval_max)
        return ReferenceSchedule(np.array(times, dtype=np.float64),
                                 np.array(values, dtype=np.float64).reshape(-1, 3))


class ReferenceSchedule(NamedTuple):
    """An episode's reference changes: from ``times[k]`` (s) on, the references are
    ``values[k]`` ((K, 3): airspeed m/s, altitude m, roll rad)."""

    times: np.ndarray
    values: np.ndarray


def as_manoeuvres(value: object) -> Manoeuvres | None:
    """The env's ``manoeuvres`` argument: None or False (off), True (the defaults) or a
    :class:`Manoeuvres`; anything else raises ``ValueError``."""
    if value is None or value is False:
        return None
    if value is True:
        return Manoeuvres()
    if isinstance(value, Manoeuvres):
        return value
    raise ValueError(f"manoeuvres must be a bool, None or a Manoeuvres, got {value!r}")


@njit(cache=True)
def follow_schedules(t: np.ndarray, times: np.ndarray, values: np.ndarray,
                     cursor: np.ndarray, refs: np.ndarray) -> None:
    """Move each aircraft's references (N, 3) to its schedule's latest change at or before
    its time ``t`` (N,) (s), in place. ``times`` (N, K) is padded with inf, ``values``
    (N, K, 3); ``cursor`` (N,) counts the changes each aircraft has taken."""
    for i in range(t.shape[0]):
        k = cursor[i]
        while k < times.shape[1] and times[i, k] <= t[i]:
            for j in range(3):
                refs[i, j] = values[i, k, j]
            k += 1
        cursor[i] = k
