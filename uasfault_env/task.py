"""The cruise-holding task: references, reward terms and termination, batched.

The task knows nothing of the plant's internals; it reads true states and air data from
the simulator's arrays. Every function works on N aircraft at once (compiled), so the
single and the vector environment share it. The references are each aircraft's current
ones (N, 3): :class:`TaskParams`' cruise, randomised per episode by its spreads, and
stepped during the episode by the manoeuvres when they are on
(:mod:`uasfault_env.references`).

Reward, per environment step (every term is in ``info["reward_terms"]``)::

    alive    = + alive_bonus
    airspeed = - w_airspeed * min((Va - Va_ref)^2 / s_airspeed^2, 1)
    altitude = - w_altitude * min((h - h_ref)^2 / s_altitude^2, 1)
    roll     = - w_roll     * min((phi - phi_ref)^2 / s_roll^2, 1)
    effort   = - w_effort   * mean((a - a_prev)^2)      (normalised actions in [-1, 1])

so the reward lies in ``[alive - w_airspeed - w_altitude - w_roll - 4 w_effort, alive]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit

from uasfault_env.dynamics import DOWN, PHI, THETA
from uasfault_env.param_checks import store_floats
from uasfault_env.references import REFERENCE_NAMES
from uasfault_env.sensors import MEASUREMENT_NAMES


class RewardTerm(IntEnum):
    """Column of each reward term in the (N, 5) terms (``info["reward_terms"]`` order)."""

    ALIVE = 0
    AIRSPEED = 1
    ALTITUDE = 2
    ROLL = 3
    EFFORT = 4


class Termination(IntEnum):
    """Termination reason codes (0 = flying on), checked in this order after the state's
    finiteness; ``info["termination"]`` is the name in :data:`TERMINATION_REASONS`."""

    FLYING = 0
    GROUND = 1  #: below the ground (down > 0)
    AIRSPEED = 2  #: airspeed outside the airframe's validity box
    ALPHA = 3
    BETA = 4
    ROLL = 5  #: |roll| beyond TaskParams.max_roll
    PITCH = 6  #: |pitch| beyond TaskParams.max_pitch
    NON_FINITE = 7  #: a NaN or inf in the plant state


REWARD_TERMS = tuple(term.name.lower() for term in RewardTerm)
#: ``info["termination"]`` by code: "" while flying, else the reason's name.
TERMINATION_REASONS = tuple("" if reason is Termination.FLYING else reason.name.lower()
                            for reason in Termination)


class RewardWeights(NamedTuple):
    """The reward's constants as :func:`evaluate` reads them (see :class:`TaskParams`)."""

    alive_bonus: float
    w_airspeed: float
    w_altitude: float
    w_roll: float
    w_effort: float
    s_airspeed: float  #: m/s
    s_altitude: float  #: m
    s_roll: float  #: rad


class Envelope(NamedTuple):
    """Termination bounds: the airframe's validity box and the roll/pitch envelope."""

    airspeed_min: float  #: m/s
    airspeed_max: float  #: m/s
    alpha_min: float  #: rad
    alpha_max: float  #: rad
    beta_min: float  #: rad
    beta_max: float  #: rad
    max_roll: float  #: rad
    max_pitch: float  #: rad


# evaluate takes the two records as float64 arrays in their fields' order and reads them by
# these names: numba types a NamedTuple argument in Python on every call, an array in its C
# fast path (README, performance notes).
class Weight(IntEnum):
    """Positions of :class:`RewardWeights`' fields in :func:`evaluate`'s ``weights``."""

    ALIVE_BONUS = 0
    W_AIRSPEED = 1
    W_ALTITUDE = 2
    W_ROLL = 3
    W_EFFORT = 4
    S_AIRSPEED = 5
    S_ALTITUDE = 6
    S_ROLL = 7


class Bound(IntEnum):
    """Positions of :class:`Envelope`'s fields in :func:`evaluate`'s ``envelope``."""

    AIRSPEED_MIN = 0
    AIRSPEED_MAX = 1
    ALPHA_MIN = 2
    ALPHA_MAX = 3
    BETA_MIN = 4
    BETA_MAX = 5
    MAX_ROLL = 6
    MAX_PITCH = 7


@dataclass(frozen=True)
class TaskParams:
    """References, reward weights and the safe envelope (SI units, rad)."""

    # References: the paper's cruise (Section IV: airspeed held at 27.5 m/s).
    airspeed: float = 27.5  #: m/s
    altitude: float = 200.0  #: m (our choice: inside the Dryden low-altitude model's range)
    roll: float = 0.0  #: rad, wings level
    #: Per-episode randomisation of the references, half-widths (0 = fixed references).
    airspeed_spread: float = 0.0  #: m/s
    altitude_spread: float = 0.0  #: m
    roll_spread: float = 0.0  #: rad
    # Reward.
    alive_bonus: float = 1.0
    w_airspeed: float = 0.3
    w_altitude: float = 0.3
    w_roll: float = 0.3
    w_effort: float = 0.1
    s_airspeed: float = 3.0  #: m/s
    s_altitude: float = 20.0  #: m
    s_roll: float = 0.35  #: rad
    # Safe envelope beyond the airframe's validity box (our choice).
    max_roll: float = math.radians(90.0)  #: rad
    max_pitch: float = math.radians(60.0)  #: rad

    def __post_init__(self) -> None:
        store_floats(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"TaskParams.{f.name} must be a finite number, got {value!r}")
        for name in ("airspeed", "altitude", "s_airspeed", "s_altitude", "s_roll",
                     "max_roll", "max_pitch"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"TaskParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("airspeed_spread", "altitude_spread", "roll_spread", "w_airspeed",
                     "w_altitude", "w_roll", "w_effort"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"TaskParams.{name} must be >= 0, got {getattr(self, name)}")

    def sample_references(self, rng: np.random.Generator) -> np.ndarray:
        """References (airspeed m/s, altitude m, roll rad) for one episode."""
        spread = np.array([self.airspeed_spread, self.altitude_spread, self.roll_spread])
        base = np.array([self.airspeed, self.altitude, self.roll])
        if not spread.any():
            return base
        return base + spread * rng.uniform(-1.0, 1.0, size=3)

    def weights(self) -> RewardWeights:
        """The reward's constants, for :func:`evaluate`."""
        return RewardWeights(*(float(getattr(self, f)) for f in RewardWeights._fields))

    def envelope(self, airspeed_range: tuple[float, float], alpha_range: tuple[float, float],
                 beta_range: tuple[float, float]) -> Envelope:
        """Termination bounds: the airframe's validity box (m/s, rad, rad), then this
        task's roll and pitch limits."""
        bounds = (*airspeed_range, *alpha_range, *beta_range, self.max_roll, self.max_pitch)
        return Envelope(*(float(b) for b in bounds))


@njit(cache=True)
def evaluate(x: np.ndarray, air: np.ndarray, refs: np.ndarray, action: np.ndarray,
             prev_action: np.ndarray, weights: np.ndarray, envelope: np.ndarray,
             terms: np.ndarray, reward: np.ndarray, reason: np.ndarray) -> None:
    """Reward terms (N, 5), rewards (N,) and termination reason codes (N,) (0 = flying on).

    Args:
        x: (N, 13) plant states. air: (N, 4) airspeed, alpha, beta, thrust.
        refs: (N, 3) references. action, prev_action: (N, A) normalised actions.
        weights: :meth:`TaskParams.weights` as a float64 array (read by :data:`Weight`).
        envelope: :meth:`TaskParams.envelope` as a float64 array (read by :data:`Bound`).
        terms: (N, 5) output, ordered as :data:`REWARD_TERMS`. reward: (N,) output, the
            terms summed in that order.
        reason: (N,) int64 output, a :class:`Termination` code.
    """
    n, a = action.shape
    for i in range(n):
        e_va = (air[i, 0] - refs[i, R_AIRSPEED]) / weights[Weight.S_AIRSPEED]
        e_h = (-x[i, DOWN] - refs[i, R_ALTITUDE]) / weights[Weight.S_ALTITUDE]
        e_phi = (x[i, PHI] - refs[i, R_ROLL]) / weights[Weight.S_ROLL]
        effort = 0.0
        for j in range(a):
            effort += (action[i, j] - prev_action[i, j]) ** 2
        finite = True
        for j in range(x.shape[1]):
            if not math.isfinite(x[i, j]):
                finite = False
        if not finite:  # worst tracking penalty instead of NaN
            e_va = e_h = e_phi = 1.0
        terms[i, RewardTerm.ALIVE] = weights[Weight.ALIVE_BONUS]
        terms[i, RewardTerm.AIRSPEED] = -weights[Weight.W_AIRSPEED] * min(e_va * e_va, 1.0)
        terms[i, RewardTerm.ALTITUDE] = -weights[Weight.W_ALTITUDE] * min(e_h * e_h, 1.0)
        terms[i, RewardTerm.ROLL] = -weights[Weight.W_ROLL] * min(e_phi * e_phi, 1.0)
        terms[i, RewardTerm.EFFORT] = -weights[Weight.W_EFFORT] * effort / a
        total = 0.0
        for j in range(terms.shape[1]):
            total += terms[i, j]
        reward[i] = total
        code = Termination.FLYING
        if not finite:
            code = Termination.NON_FINITE
        elif x[i, DOWN] > 0.0:
            code = Termination.GROUND
        elif not envelope[Bound.AIRSPEED_MIN] <= air[i, 0] <= envelope[Bound.AIRSPEED_MAX]:
            code = Termination.AIRSPEED
        elif not envelope[Bound.ALPHA_MIN] <= air[i, 1] <= envelope[Bound.ALPHA_MAX]:
            code = Termination.ALPHA
        elif not envelope[Bound.BETA_MIN] <= air[i, 2] <= envelope[Bound.BETA_MAX]:
            code = Termination.BETA
        elif abs(x[i, PHI]) > envelope[Bound.MAX_ROLL]:
            code = Termination.ROLL
        elif abs(x[i, THETA]) > envelope[Bound.MAX_PITCH]:
            code = Termination.PITCH
        reason[i] = code


#: The ``"paper"`` suite's observation entries before the previous action: its
#: measurements, then the errors to the references (measured minus reference).
OBSERVATION_NAMES = (*MEASUREMENT_NAMES, "airspeed_error", "altitude_error", "roll_error")
#: The errors to the references, after the channels in every observation.
ERROR_NAMES = ("airspeed_error", "altitude_error", "roll_error")
#: Columns of the references (``refs``), as :data:`~uasfault_env.references.REFERENCE_NAMES`.
R_AIRSPEED, R_ALTITUDE, R_ROLL = (REFERENCE_NAMES.index(n)
                                  for n in ("airspeed", "altitude", "roll"))
#: The channels the errors measure (airspeed, altitude, roll).
ERROR_CHANNELS = ("airspeed", "altitude", "phi")
#: The channel the observation holds only as its error (the barometric altitude).
ERROR_ONLY = "altitude"


def observed_channels(channels: Sequence[str]) -> tuple[str, ...]:
    """The channels of a suite the observation holds: all but the barometric altitude
    (which it holds as ``altitude_error``)."""
    return tuple(c for c in channels if c != ERROR_ONLY)


def observation_names(channels: Sequence[str], actions: Sequence[str]) -> tuple[str, ...]:
    """Every entry of the observation of a suite of ``channels`` with the action
    components ``actions``: the observed channels (:func:`observed_channels`), the errors
    to the references (:data:`ERROR_NAMES`), then the previous action (``prev_<component>``)."""
    return (*observed_channels(channels), *ERROR_NAMES, *(f"prev_{a}" for a in actions))


def observation_columns(channels: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """The channel indices :func:`observe` copies into the observation, and those of the
    errors' channels (:data:`ERROR_CHANNELS`)."""
    names = tuple(channels)
    observed = np.array([names.index(c) for c in observed_channels(names)], dtype=np.int64)
    errors = np.array([names.index(c) for c in ERROR_CHANNELS], dtype=np.int64)
    return observed, errors


@njit(cache=True)
def observe(meas: np.ndarray, observed: np.ndarray, errors: np.ndarray, refs: np.ndarray,
            action: np.ndarray, out: np.ndarray) -> None:
    """Fill the (N, K + 3 + A) float32 observations: the latest samples ``meas`` (N, C) of
    the ``observed`` channels (K), the errors to the references of the channels
    ``errors`` (airspeed, altitude, roll), then the previous action (N, A)."""
    n, a = action.shape
    k = observed.shape[0]
    for i in range(n):
        for j in range(k):
            out[i, j] = meas[i, observed[j]]
        out[i, k] = meas[i, errors[0]] - refs[i, R_AIRSPEED]
        out[i, k + 1] = meas[i, errors[1]] - refs[i, R_ALTITUDE]
        out[i, k + 2] = meas[i, errors[2]] - refs[i, R_ROLL]
        for j in range(a):
            out[i, k + 3 + j] = action[i, j]
