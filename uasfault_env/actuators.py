"""Servo actuators with injectable faults, batched over N aircraft in a numba kernel.

Channels (index): 0 ``aileron_left``, 1 ``aileron_right``, 2 ``elevator_left``,
3 ``elevator_right`` (rad), 4 ``throttle`` (fraction, 0..1). The effective aileron is
``(left - right) / 2`` and rolls right when positive; the effective elevator is
``(left + right) / 2`` (Yang et al. 2013, Remark 1). :func:`mix` and :func:`effective`
convert between effective and per-side values.

Healthy servo (every channel), per step of length ``dt`` starting at time ``t``:

1. the command is saturated to ``[lo, hi]``: this is the target;
2. the position moves towards the target by ``(1 - exp(-dt / tau)) * (target - pos)``, the
   exact zero-order-hold discretisation of a first-order lag with time constant ``tau``;
3. that step is limited to ``rate * dt`` in magnitude, and the position is clipped to
   ``[lo, hi]``.

Faults come from the table of :func:`uasfault_env.faults.compile_faults` (one per aircraft,
stacked to ``(N, M, 7)``). A row acts when ``start <= t < end``; if several rows hit one
surface at once, the one with the latest start wins (the later row on a tie). While active:

=========================  ===================================================================
kind                       behaviour of the surface
=========================  ===================================================================
lock_in_place, NaN p0      frozen exactly at its position at the start of the first active
                           step (captured again at the onset of each new window)
lock_in_place, angle p0    servo (lag and rate limit) drives to ``clip(p0)`` and stays
floating                   servo drives to ``clip(p0 * x)``, ``x`` a unit-variance random
                           process (below), whatever the command
hard_over                  runs to ``hi`` (p0 > 0) or ``lo`` (p0 < 0) at the full rate limit
loss_of_effectiveness      servo drives to ``p0 * clip(cmd)``
bias                       servo drives to ``clip(clip(cmd) + p0)``
=========================  ===================================================================

When the window ends the servo returns to healthy behaviour from wherever the surface is.

:func:`healthy_servo_step` runs the same healthy servo on a replica of the surfaces, driven
by the same commands and never faulted: where each surface would be if healthy (the
simulator's fault-detection ground truth). The simulator gives every aircraft its own
servo constants (:func:`aircraft_actuator_step` takes them as per-step gains).

Floating process. Each floating *fault* (keyed by its fault index ``k``, so both sides of an
effective-surface fault share it) owns a first-order Gauss-Markov (Ornstein-Uhlenbeck)
process of unit stationary variance and corner frequency ``f = p1`` Hz, discretised exactly:
``x <- a x + sqrt(1 - a^2) w`` with ``a = exp(-2 pi f dt)`` and ``w`` standard normal. At the
first active step of a window ``x`` is started from its stationary law, ``x = w``. The
surface target ``p0 * x`` therefore has standard deviation ``|p0|`` (the fault's amplitude);
the surface itself is that target seen through the servo, so its spread is slightly smaller
(first-order filtering, rate limit and travel limits).

fstate layout, shape ``(N, M, FSTATE_WIDTH)`` with ``FSTATE_WIDTH = 4``; zeros are a valid
initial state (:func:`allocate_fault_state`, :func:`actuator_reset_state`):

======  ===================  ================================================================
column  indexed by           meaning
======  ===================  ================================================================
0       table row ``j``      lock position captured at onset, rad (lock_in_place, NaN p0)
1       table row ``j``      1.0 while row ``j`` is active and has captured, else 0.0
2       fault index ``k``    floating process value ``x`` (dimensionless, unit variance)
3       fault index ``k``    1.0 while floating fault ``k`` is active and started, else 0.0
======  ===================  ================================================================

Noise. ``noise`` has shape ``(N, M)``. Entry ``noise[n, k]`` is consumed in a step exactly
when aircraft ``n`` has a floating fault with fault index ``k`` active at ``t[n]`` (one draw
per fault, however many rows it has); every other entry is ignored. Drawing the whole array,
``rng.standard_normal((N, M))``, every step is the simple reproducible choice.

The servo constants are our modelling choices: AeroSim's Aerosonde sample uses ideal
actuators (none are given in Yang et al. 2013 either).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uasfault_env.faults import (
    COL_END,
    COL_FAULT,
    COL_KIND,
    COL_P0,
    COL_P1,
    COL_START,
    COL_SURFACE,
    KIND_BIAS,
    KIND_FLOATING,
    KIND_HARD_OVER,
    KIND_LOCK_IN_PLACE,
    KIND_LOSS_OF_EFFECTIVENESS,
    KIND_NONE,
)
from uasfault_env.param_checks import store_floats

__all__ = [
    "CHANNELS",
    "FSTATE_WIDTH",
    "FS_FLOAT_STARTED",
    "FS_FLOAT_X",
    "FS_LOCK_LATCHED",
    "FS_LOCK_POSITION",
    "N_CHANNELS",
    "N_SURFACES",
    "ActuatorParams",
    "actuator_reset_state",
    "actuator_step",
    "aircraft_actuator_step",
    "allocate_fault_state",
    "effective",
    "healthy_servo_step",
    "mix",
    "servo_gains",
    "servo_step",
]

CHANNELS: tuple[str, ...] = (
    "aileron_left",
    "aileron_right",
    "elevator_left",
    "elevator_right",
    "throttle",
)
"""Actuator channel names, by index."""
N_CHANNELS = 5
"""Number of actuator channels."""
N_SURFACES = 4
"""Number of faultable channels (the control surfaces, channels 0..3)."""

FS_LOCK_POSITION = 0
"""fstate column (per table row): lock position captured at onset, rad."""
FS_LOCK_LATCHED = 1
"""fstate column (per table row): 1.0 once the onset position is captured in this window."""
FS_FLOAT_X = 2
"""fstate column (per fault index): unit-variance floating process value."""
FS_FLOAT_STARTED = 3
"""fstate column (per fault index): 1.0 once the floating process is started in this window."""
FSTATE_WIDTH = 4
"""Number of fstate columns."""

FloatOrArray = float | NDArray[np.float64]


@dataclass(frozen=True)
class ActuatorParams:
    """Servo dynamics and travel of the five actuator channels.

    Source: our modelling choices (AeroSim's Aerosonde sample has ideal actuators); the
    travel limits follow Yang et al. (2013), Section IV (aileron +/-15 deg, elevator
    +/-25 deg), applied to each side.

    Attributes:
        tau_surface: Control-surface servo time constant, s (>= 0; 0 = no lag).
        tau_throttle: Throttle lag time constant, s (>= 0).
        rate_surface: Control-surface rate limit, rad/s (> 0; ``inf`` = none).
        rate_throttle: Throttle rate limit, 1/s (> 0; ``inf`` = none).
        aileron_limit: Travel of each aileron side, +/- rad.
        elevator_limit: Travel of each elevator side, +/- rad.
        throttle_min: Lowest throttle setting, fraction.
        throttle_max: Highest throttle setting, fraction.
    """

    tau_surface: float = 0.05
    tau_throttle: float = 0.2
    rate_surface: float = math.radians(100.0)
    rate_throttle: float = 2.0
    aileron_limit: float = math.radians(15.0)
    elevator_limit: float = math.radians(25.0)
    throttle_min: float = 0.0
    throttle_max: float = 1.0

    def __post_init__(self) -> None:
        store_floats(self)
        for name in ("tau_surface", "tau_throttle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(
                    f"ActuatorParams {name!r} must be finite and >= 0 s, got {value!r}"
                )
        for name in ("rate_surface", "rate_throttle"):
            value = getattr(self, name)
            if not value > 0.0:
                raise ValueError(
                    f"ActuatorParams {name!r} must be > 0 (inf allowed), got {value!r}"
                )
        for name in ("aileron_limit", "elevator_limit"):
            value = getattr(self, name)
            if not 0.0 < value <= math.pi / 2:
                raise ValueError(f"ActuatorParams {name!r} must be in (0, pi/2] rad, got {value!r}")
        lo, hi = self.throttle_min, self.throttle_max
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"ActuatorParams 'throttle_min' < 'throttle_max' must be finite, got {lo!r}, {hi!r}"
            )

    def arrays(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Per-channel arrays for :func:`actuator_step`.

        Returns:
            ``(tau, rate, lo, hi)``, each float64 of shape ``(5,)``: time constants (s), rate
            limits (rad/s, throttle 1/s), lower and upper limits (rad, throttle fraction).
        """
        a, e = self.aileron_limit, self.elevator_limit
        tau = np.array([self.tau_surface] * 4 + [self.tau_throttle], dtype=np.float64)
        rate = np.array([self.rate_surface] * 4 + [self.rate_throttle], dtype=np.float64)
        lo = np.array([-a, -a, -e, -e, self.throttle_min], dtype=np.float64)
        hi = np.array([a, a, e, e, self.throttle_max], dtype=np.float64)
        return tau, rate, lo, hi


# --------------------------------------------------------------------------------------------
# Kernel
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(cache=True)
def servo_step(p: float, target: float, alpha: float, max_step: float, lo: float,
               hi: float) -> float:
    """One healthy servo step from ``p`` towards ``target``: lag gain, rate step, travel."""
    step = alpha * (target - p)
    if step > max_step:
        step = max_step
    elif step < -max_step:
        step = -max_step
    return _clip(p + step, lo, hi)


@njit(cache=True)
def servo_gains(tau: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """The servos' first-order lag gain per step of ``dt`` (s) for time constants ``tau``
    (s): ``1 - exp(-dt / tau)``, 1 for no lag."""
    out = np.empty_like(tau)
    for c in range(tau.shape[0]):
        out[c] = 1.0 - math.exp(-dt / tau[c]) if tau[c] > 0.0 else 1.0
    return out


@njit(cache=True)
def actuator_step(
    pos: NDArray[np.float64],
    cmd: NDArray[np.float64],
    t: NDArray[np.float64],
    dt: float,
    tau: NDArray[np.float64],
    rate: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    table: NDArray[np.float64],
    fstate: NDArray[np.float64],
    noise: NDArray[np.float64],
    kind_out: NDArray[np.int64],
) -> None:
    """Advance N aircraft's actuators by one step of ``dt``, in place (numba, nopython).

    Callable from Python and from other ``@njit`` code. See the module docstring for the
    servo model, the fault behaviours, the ``fstate`` layout and which ``noise`` entries are
    consumed. No checks are made on shapes or values beyond the fault-index bound.

    Args:
        pos: ``(N, 5)`` positions, rad (throttle fraction); updated in place.
        cmd: ``(N, 5)`` commands, same units.
        t: ``(N,)`` time at the start of the step, s.
        dt: Step length, s (> 0).
        tau: ``(5,)`` time constants, s.
        rate: ``(5,)`` rate limits, rad/s (throttle 1/s).
        lo: ``(5,)`` lower limits.
        hi: ``(5,)`` upper limits.
        table: ``(N, M, 7)`` compiled fault tables.
        fstate: ``(N, M, 4)`` fault runtime state; updated in place.
        noise: ``(N, M)`` standard-normal draws for this step.
        kind_out: ``(N, 4)`` int64; receives the acting fault kind per surface (0 = none).
    """
    alpha = servo_gains(tau, dt)
    max_step = np.empty(N_CHANNELS)
    for c in range(N_CHANNELS):
        max_step[c] = rate[c] * dt
    for n in range(pos.shape[0]):
        aircraft_actuator_step(n, pos, cmd, t[n], dt, alpha, max_step, lo, hi, table, fstate,
                               noise[n], kind_out)


@njit(cache=True)
def aircraft_actuator_step(
    n: int,
    pos: NDArray[np.float64],
    cmd: NDArray[np.float64],
    tn: float,
    dt: float,
    alpha: NDArray[np.float64],
    max_step: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    table: NDArray[np.float64],
    fstate: NDArray[np.float64],
    noise: NDArray[np.float64],
    kind_out: NDArray[np.int64],
) -> None:
    """:func:`actuator_step` of aircraft ``n`` alone, its servo constants given as
    per-step gains (the batched arrays are indexed by ``n``, not sliced: no views).

    Args:
        n: the aircraft's row.
        pos, cmd: ``(N, 5)`` positions (row ``n`` updated in place) and commands.
        tn: time at the start of the step, s. dt: step length, s.
        alpha: ``(5,)`` the aircraft's lag gains per step (:func:`servo_gains`).
        max_step: ``(5,)`` its largest move per step, ``rate * dt``.
        lo, hi: ``(5,)`` travel limits.
        table: ``(N, M, 7)`` fault tables. fstate: ``(N, M, 4)`` fault state (updated).
        noise: ``(M,)`` the aircraft's standard normals of this step.
        kind_out: ``(N, 4)``; row ``n`` receives the acting kinds.
    """
    m = table.shape[1]
    # Pass 1: latch / reset per-row state and advance each floating process once.
    for j in range(m):
        kind = int(table[n, j, COL_KIND])
        if kind == KIND_NONE:
            continue
        k = int(table[n, j, COL_FAULT])
        if k < 0 or k >= m:
            raise ValueError("fault index out of range of the table capacity")
        active = table[n, j, COL_START] <= tn < table[n, j, COL_END]
        if not active:
            fstate[n, j, FS_LOCK_LATCHED] = 0.0
            if kind == KIND_FLOATING:
                fstate[n, k, FS_FLOAT_STARTED] = 0.0
            continue
        if kind == KIND_LOCK_IN_PLACE:
            if fstate[n, j, FS_LOCK_LATCHED] == 0.0:
                s = int(table[n, j, COL_SURFACE])
                fstate[n, j, FS_LOCK_POSITION] = pos[n, s]
                fstate[n, j, FS_LOCK_LATCHED] = 1.0
        elif kind == KIND_FLOATING:
            first = True
            for jj in range(j):
                if (
                    int(table[n, jj, COL_KIND]) == KIND_FLOATING
                    and int(table[n, jj, COL_FAULT]) == k
                ):
                    first = False
                    break
            if first:
                w = noise[k]
                if fstate[n, k, FS_FLOAT_STARTED] == 0.0:
                    fstate[n, k, FS_FLOAT_X] = w
                    fstate[n, k, FS_FLOAT_STARTED] = 1.0
                else:
                    a = math.exp(-2.0 * math.pi * table[n, j, COL_P1] * dt)
                    x = fstate[n, k, FS_FLOAT_X]
                    fstate[n, k, FS_FLOAT_X] = a * x + math.sqrt(1.0 - a * a) * w

    # Pass 2: each control surface, healthy or under its winning fault.
    for s in range(N_SURFACES):
        win = -1
        best = -math.inf
        for j in range(m):
            if int(table[n, j, COL_KIND]) == KIND_NONE or int(table[n, j, COL_SURFACE]) != s:
                continue
            start = table[n, j, COL_START]
            if start <= tn < table[n, j, COL_END] and start >= best:
                best = start
                win = j
        c_lo = lo[s]
        c_hi = hi[s]
        command = _clip(cmd[n, s], c_lo, c_hi)
        p = pos[n, s]
        if win < 0:
            kind_out[n, s] = KIND_NONE
            pos[n, s] = servo_step(p, command, alpha[s], max_step[s], c_lo, c_hi)
            continue
        kind = int(table[n, win, COL_KIND])
        p0 = table[n, win, COL_P0]
        kind_out[n, s] = kind
        if kind == KIND_LOCK_IN_PLACE:
            if math.isnan(p0):
                pos[n, s] = fstate[n, win, FS_LOCK_POSITION]
            else:
                target = _clip(p0, c_lo, c_hi)
                pos[n, s] = servo_step(p, target, alpha[s], max_step[s], c_lo, c_hi)
        elif kind == KIND_FLOATING:
            k = int(table[n, win, COL_FAULT])
            target = _clip(p0 * fstate[n, k, FS_FLOAT_X], c_lo, c_hi)
            pos[n, s] = servo_step(p, target, alpha[s], max_step[s], c_lo, c_hi)
        elif kind == KIND_HARD_OVER:
            target = c_hi if p0 > 0.0 else c_lo
            pos[n, s] = servo_step(p, target, 1.0, max_step[s], c_lo, c_hi)
        elif kind == KIND_LOSS_OF_EFFECTIVENESS:
            target = _clip(p0 * command, c_lo, c_hi)
            pos[n, s] = servo_step(p, target, alpha[s], max_step[s], c_lo, c_hi)
        elif kind == KIND_BIAS:
            target = _clip(command + p0, c_lo, c_hi)
            pos[n, s] = servo_step(p, target, alpha[s], max_step[s], c_lo, c_hi)
        else:
            raise ValueError("unknown fault kind code in the fault table")

    # Throttle: never faulted.
    c = N_CHANNELS - 1
    pos[n, c] = servo_step(pos[n, c], _clip(cmd[n, c], lo[c], hi[c]), alpha[c], max_step[c], lo[c],
                        hi[c])


@njit(cache=True)
def healthy_servo_step(healthy: NDArray[np.float64], cmd: NDArray[np.float64],
                       alpha: NDArray[np.float64], max_step: NDArray[np.float64],
                       lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
    """Advance one aircraft's four surfaces as healthy servos (lag, rate and travel
    limits, no fault) driven by ``cmd``, in place: where each surface would be if healthy.

    ``healthy`` is ``(4,)``; the other arguments as in :func:`aircraft_actuator_step`.
    """
    for s in range(N_SURFACES):
        command = _clip(cmd[s], lo[s], hi[s])
        healthy[s] = servo_step(healthy[s], command, alpha[s], max_step[s], lo[s], hi[s])


@njit(cache=True)
def actuator_reset_state(fstate: NDArray[np.float64]) -> None:
    """Zero a fault-state array in place (all locks unlatched, floating processes unstarted).

    Use at episode reset (for all aircraft, or on a slice ``fstate[i]`` for one).
    """
    fstate[...] = 0.0


def allocate_fault_state(n_aircraft: int, capacity: int = 8) -> NDArray[np.float64]:
    """A zeroed ``(n_aircraft, capacity, FSTATE_WIDTH)`` fault-state array.

    Args:
        n_aircraft: Batch size N.
        capacity: Table rows M (as passed to :func:`uasfault_env.faults.compile_faults`).
    """
    if n_aircraft < 0 or capacity < 0:
        raise ValueError(
            f"allocate_fault_state needs 'n_aircraft' and 'capacity' >= 0, "
            f"got {n_aircraft!r}, {capacity!r}"
        )
    return np.zeros((n_aircraft, capacity, FSTATE_WIDTH), dtype=np.float64)


def effective(pos: ArrayLike) -> tuple[FloatOrArray, FloatOrArray]:
    """Effective aileron and elevator from per-channel positions (Yang et al. 2013, Remark 1).

    Args:
        pos: Positions, shape ``(..., 5)`` (or ``(..., 4)``), rad.

    Returns:
        ``(aileron, elevator)``, rad: ``(left - right) / 2`` and ``(left + right) / 2``;
        floats for a single aircraft, arrays of shape ``(...)`` otherwise.
    """
    p = np.asarray(pos, dtype=np.float64)
    if p.shape[-1] < N_SURFACES:
        raise ValueError(f"effective expects a last axis of >= 4 channels, got shape {p.shape}")
    aileron = 0.5 * (p[..., 0] - p[..., 1])
    elevator = 0.5 * (p[..., 2] + p[..., 3])
    if p.ndim == 1:
        return float(aileron), float(elevator)
    return aileron, elevator


def mix(aileron: ArrayLike, elevator: ArrayLike, throttle: ArrayLike) -> NDArray[np.float64]:
    """Per-channel commands from effective ones: inverse of :func:`effective`.

    Args:
        aileron: Effective aileron, rad (positive rolls right).
        elevator: Effective elevator, rad.
        throttle: Throttle, fraction.

    Returns:
        Array of shape ``broadcast_shape + (5,)``:
        ``[aileron, -aileron, elevator, elevator, throttle]``.
    """
    a, e, th = np.broadcast_arrays(
        np.asarray(aileron, dtype=np.float64),
        np.asarray(elevator, dtype=np.float64),
        np.asarray(throttle, dtype=np.float64),
    )
    return np.stack([a, -a, e, e, th], axis=-1)
