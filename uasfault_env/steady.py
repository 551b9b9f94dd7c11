"""Steady flight of the plant: its state, its equations and their solver.

A steady flight in still air is fixed by nine unknowns, indexed by :data:`AIRSPEED` ..
:data:`SHAFT_SPEED`: airspeed (m/s), angle of attack, sideslip, bank (rad), turn rate
(heading rate, rad/s), the effective aileron and elevator (rad), throttle (0-1) and shaft
speed (rad/s); a flight path angle (rad), an altitude (m) and a heading (rad) place it.
:func:`steady_state` builds the plant state of that flight (Stevens & Lewis, *Aircraft
Control and Simulation*, steady-state flight: the rate-of-climb constraint fixes the pitch
angle, a turn at heading rate ``Omega`` has body rates ``p = -Omega sin(theta)``, ``q =
Omega sin(phi) cos(theta)``, ``r = Omega cos(phi) cos(theta)``), :func:`steady_derivatives`
its 13 derivatives (:func:`~uasfault_env.dynamics.plant_derivatives`). The flight is steady
when the dynamic derivatives ``u' v' w' p' q' r' omega'`` vanish.

One solver, :func:`newton` (damped Newton on a box: central-difference Jacobian,
minimum-norm least-squares steps, backtracking), answers two questions from a few starting
points each:

* :func:`wings_level`, the trim (:func:`uasfault_env.trim.trim`): four unknowns (alpha,
  elevator, throttle, shaft speed) zero ``u' w' q' omega'`` of a wings-level flight, a
  square system with one root. The propulsion tables are piecewise linear; least-squares
  steps halved along their direction get past their kinks (a Levenberg-Marquardt, whose
  damped steps turn towards the gradient, stalled at 6 of 123 trims of a grid there).
* :func:`level_flight`, the recoverability search (:func:`agents.suites.steady_flight`):
  up to nine unknowns in a box (the surfaces held or free in their ranges, the state
  within margins) zero all seven derivatives of a level (zero climb) flight, wings level
  or turning; with free surfaces the system has more unknowns than equations, and the
  minimum-norm steps stop at a point of the solution set.

Their linear algebra is :mod:`uasfault_env.portable_linalg`, whose results are the same
bits on every CPU (BLAS's kernels differ by CPU), so that a trim, and every flight from
it, is too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from uasfault_env.dynamics import (
    DOWN,
    OMEGA,
    PHI,
    PLANT_STATES,
    PSI,
    THETA,
    P,
    Q,
    R,
    U,
    V,
    W,
    plant_derivatives,
)
from uasfault_env.params import KernelParams, kernel_record
from uasfault_env.portable_linalg import compile_lstsq_in_child, lstsq, norm

__all__ = [
    "AILERON",
    "AIRSPEED",
    "ALPHA",
    "BANK",
    "BETA",
    "ELEVATOR",
    "SHAFT_SPEED",
    "THROTTLE",
    "TURN_RATE",
    "UNKNOWNS",
    "SteadyFlight",
    "level_flight",
    "newton",
    "steady_derivatives",
    "steady_state",
    "wings_level",
]

#: Indices of the unknowns of a steady flight (module docstring).
AIRSPEED, ALPHA, BETA, BANK, TURN_RATE, AILERON, ELEVATOR, THROTTLE, SHAFT_SPEED = range(9)
UNKNOWNS = 9


@njit(cache=True)
def steady_state(v: np.ndarray, altitude: float, flight_path_angle: float, heading: float,
                 x: np.ndarray) -> None:
    """Write the 13 plant states of the steady flight ``v`` (module docstring) into ``x``.

    ``flight_path_angle`` (rad, climb positive) fixes the pitch angle through
    ``sin(gamma) = a sin(theta) - b cos(theta)``, ``a = cos(alpha) cos(beta)``, ``b =
    sin(phi) sin(beta) + cos(phi) sin(alpha) cos(beta)``; wings level without sideslip
    that is ``theta = alpha + gamma``, computed so (exactly). ``altitude`` (m), ``heading``
    (rad).
    """
    airspeed, alpha, beta, bank, turn_rate = v[AIRSPEED], v[ALPHA], v[BETA], v[BANK], v[TURN_RATE]
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    cf, sf = math.cos(bank), math.sin(bank)
    if bank == 0.0 and beta == 0.0:
        theta = alpha + flight_path_angle
    else:
        a, b = ca * cb, sf * sb + cf * sa * cb
        theta = math.atan2(b, a)
        if flight_path_angle != 0.0:
            theta += math.asin(math.sin(flight_path_angle) / math.sqrt(a * a + b * b))
    ct, st = math.cos(theta), math.sin(theta)
    x[:] = 0.0
    x[DOWN] = -altitude
    x[U] = airspeed * ca * cb
    x[V] = airspeed * sb
    x[W] = airspeed * sa * cb
    x[PHI] = bank
    x[THETA] = theta
    x[PSI] = heading
    x[P] = 0.0 - turn_rate * st  # +0 (not -0) without a turn
    x[Q] = turn_rate * sf * ct
    x[R] = turn_rate * cf * ct
    x[OMEGA] = v[SHAFT_SPEED]


@njit(cache=True)
def steady_derivatives(v: np.ndarray, altitude: float, flight_path_angle: float,
                       heading: float, kp: KernelParams, x: np.ndarray,
                       out: np.ndarray) -> float:
    """The plant state (into ``x``) and its 13 derivatives (into ``out``) of the steady
    flight ``v`` in still air (:func:`steady_state`); returns the thrust (N)."""
    zero = np.zeros(3)
    steady_state(v, altitude, flight_path_angle, heading, x)
    return plant_derivatives(x, v[AILERON], v[ELEVATOR], v[THROTTLE], zero, zero, kp, out)


# --------------------------------------------------------------------------------------------
# The solver, and the trim: wings level
# --------------------------------------------------------------------------------------------


def newton(residual: Callable[[np.ndarray], np.ndarray], z: np.ndarray,
           lower: np.ndarray, upper: np.ndarray,
           tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton from ``z`` within the box ``[lower, upper]`` (+/-inf: unbounded).

    Central-difference Jacobian (step 1e-7 in ``z``), minimum-norm least-squares steps
    (they cope with a flat column, a table edge, and with more unknowns than equations)
    capped at 0.5 in ``z``, halved (up to 30 times) until ``|f|`` decreases, each trial
    clipped to the box. Stops at ``max |f| < tol``, after 100 iterations or without
    descent. Returns the last point and its residual.
    """
    f = residual(z)
    for _ in range(100):
        if np.max(np.abs(f)) < tol:
            break
        jac = np.empty((f.size, z.size))
        for j in range(z.size):
            dz = np.zeros(z.size)
            dz[j] = 1e-7
            jac[:, j] = (residual(z + dz) - residual(z - dz)) / 2e-7
        step = lstsq(jac, -f)
        step *= min(1.0, 0.5 / max(float(np.max(np.abs(step))), 1e-12))
        for _ in range(30):
            trial = np.clip(z + step, lower, upper)
            f_trial = residual(trial)
            if norm(f_trial) < norm(f):
                break
            step *= 0.5
        else:
            break  # no descent from here
        z, f = trial, f_trial
    return z, f


#: The trim's unknowns alpha (rad), elevator (rad), throttle, shaft speed (rad/s) in units of
#: these, its equations and its box (throttle in [0, 1]).
_TRIM_SCALE = np.array([1.0, 1.0, 1.0, 100.0])
_TRIM_EQUATIONS = (U, W, Q, OMEGA)
_TRIM_LOWER = np.array([-np.inf, -np.inf, 0.0, -np.inf])
_TRIM_UPPER = np.array([np.inf, np.inf, 1.0, np.inf])
#: Starting points (throttle, shaft speed / 100 rad/s); alpha 0.05 rad, elevator 0.
_TRIM_STARTS = ((0.6, 5.5), (0.9, 6.5), (0.3, 4.5), (0.8, 7.0), (0.5, 3.5))


def wings_level(airspeed: float, altitude: float, flight_path_angle: float, heading: float,
                kp: KernelParams) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """The best wings-level steady flight at ``airspeed`` (m/s), ``altitude`` (m),
    ``flight_path_angle`` (rad) and ``heading`` (rad), zero aileron and sideslip.

    Solves alpha, elevator, throttle (in [0, 1]) and shaft speed for ``u' w' q' omega' =
    0`` with :func:`newton`; the propulsion tables are piecewise linear, so the iteration
    can stall on a kink, and a few starting points make the search robust. Returns the
    unknowns ``v``, the plant state, the thrust (N) and the 13 derivatives of the point
    with the smallest residual; whether it is an equilibrium (and feasible) is the
    caller's question (:func:`uasfault_env.trim.trim`).
    """
    x = np.zeros(PLANT_STATES)
    out = np.zeros(PLANT_STATES)
    # The airframe as the simulator's record type, so that the plant's kernels compile once.
    record = kernel_record(kp)[0]

    def unknowns(z: np.ndarray) -> np.ndarray:
        alpha, elevator, throttle, omega = z * _TRIM_SCALE
        return np.array([airspeed, alpha, 0.0, 0.0, 0.0, 0.0, elevator, throttle, omega])

    def residual(z: np.ndarray) -> np.ndarray:
        steady_derivatives(unknowns(z), altitude, flight_path_angle, heading, record, x, out)
        return out[list(_TRIM_EQUATIONS)]

    # From an empty cache, lstsq compiles in a child while the plant compiles here.
    child = compile_lstsq_in_child()
    best = np.array([0.05, 0.0, 0.6, 5.5])
    best_f = residual(best)
    if child is not None:
        child.wait()
    for throttle0, omega0 in _TRIM_STARTS:
        z, f = newton(residual, np.array([0.05, 0.0, throttle0, omega0]), _TRIM_LOWER,
                      _TRIM_UPPER)
        if np.max(np.abs(f)) < np.max(np.abs(best_f)):
            best, best_f = z, f
        if np.max(np.abs(best_f)) < 1e-10:
            break
    v = unknowns(best)
    thrust = steady_derivatives(v, altitude, flight_path_angle, heading, record, x, out)
    return v, x.copy(), float(thrust), out.copy()


# --------------------------------------------------------------------------------------------
# Level flight with surfaces held or free in ranges
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _level_residual(v: np.ndarray, altitude: float, kp: KernelParams, f: np.ndarray) -> None:
    """The 7 dynamic derivatives (u' v' w' p' q' r', omega' / 100) of the level flight ``v``
    (zero climb, heading 0)."""
    x = np.empty(PLANT_STATES)
    out = np.empty(PLANT_STATES)
    steady_derivatives(v, altitude, 0.0, 0.0, kp, x, out)
    f[0], f[1], f[2] = out[U], out[V], out[W]
    f[3], f[4], f[5] = out[P], out[Q], out[R]
    f[6] = 0.01 * out[OMEGA]


@dataclass(frozen=True)
class SteadyFlight:
    """The outcome of a level-flight search (:func:`level_flight`; SI, rad).

    ``found`` says whether a steady level flight exists within the bounds; the other
    fields describe the best point found (the one with the smallest residual).
    """

    found: bool
    airspeed: float
    alpha: float
    beta: float
    bank: float
    turn_rate: float
    aileron: float
    elevator: float
    throttle: float
    residual: float


#: Starting points (airspeed m/s (0: the start's), bank rad, turn rate rad/s, throttle).
_LEVEL_STARTS = ((0.0, 0.0, 0.0, 0.8), (22.0, 0.0, 0.0, 0.5), (35.0, 0.0, 0.0, 1.0),
                 (25.0, 0.4, 0.2, 0.6), (25.0, -0.4, -0.2, 0.6), (22.0, 0.3, -0.3, 0.7),
                 (22.0, -0.3, 0.3, 0.7))
#: Step scales of the unknowns (m/s, rad, rad, rad, rad/s, rad, rad, -, rad/s).
_LEVEL_SCALE = np.array([10.0, 0.1, 0.1, 0.5, 0.2, 0.1, 0.1, 0.5, 100.0])


def _level_newton(v0: np.ndarray, lower: np.ndarray, upper: np.ndarray, altitude: float,
                  kp: KernelParams, tol: float) -> tuple[np.ndarray, float]:
    """:func:`newton` for a level flight from ``v0`` (unknowns of :data:`UNKNOWNS`) in the
    box ``[lower, upper]``, over the unknowns whose bounds differ (in units of
    :data:`_LEVEL_SCALE`), until ``max |f| < tol`` (:func:`_level_residual`). Returns the
    last point and its largest absolute residual."""
    free = upper - lower > 1e-12
    scale = _LEVEL_SCALE[free]
    point = np.clip(v0, lower, upper)
    f = np.empty(7)

    def unknowns(z: np.ndarray) -> np.ndarray:
        v = point.copy()
        v[free] = z * scale
        return v

    def residual(z: np.ndarray) -> np.ndarray:
        _level_residual(unknowns(z), altitude, kp, f)
        return f.copy()

    z, fz = newton(residual, point[free] / scale, lower[free] / scale, upper[free] / scale,
                   tol)
    return unknowns(z), float(np.max(np.abs(fz)))


def level_flight(aileron: tuple[float, float], elevator: tuple[float, float], *,
                 airspeed: tuple[float, float], alpha: tuple[float, float], beta: float,
                 bank: float, turn_rate: float, tolerance: float, start: np.ndarray,
                 kp: KernelParams, altitude: float) -> SteadyFlight:
    """Search a steady level flight (zero climb) with the effective surfaces in ranges.

    :func:`newton` from a few starting points (``start`` first, then others
    of other airspeeds, banks and turn rates) over the unknowns (module docstring) in the
    box: ``airspeed`` and ``alpha`` (lo, hi), ``|beta|``, ``|bank|`` and ``|turn_rate|``
    bounds, the ``aileron`` and ``elevator`` (lo, hi) ranges (lo == hi holds it), throttle
    in [0, 1], shaft speed 50-2000 rad/s. ``found`` when the largest derivative is below
    ``tolerance`` (m/s^2, rad/s^2, 100 rad/s^2).

    Args:
        start: the unknowns of a steady flight to start from (a trim, say).
        kp: the plant's kernel parameters; altitude: m.

    Raises:
        ValueError: if a range is empty (lo > hi).
    """
    lower = np.array([airspeed[0], alpha[0], -beta, -bank, -turn_rate, aileron[0],
                      elevator[0], 0.0, 50.0])
    upper = np.array([airspeed[1], alpha[1], beta, bank, turn_rate, aileron[1], elevator[1],
                      1.0, 2000.0])
    if np.any(lower > upper + 1e-12):
        raise ValueError(f"level_flight: empty range aileron={aileron}, elevator={elevator}")
    upper = np.maximum(upper, lower)
    best: tuple[float, np.ndarray] | None = None
    for va, bank0, turn0, throttle0 in _LEVEL_STARTS:
        v0 = np.array(start, dtype=float)
        v0[AIRSPEED] = va or v0[AIRSPEED]
        v0[BETA], v0[BANK], v0[TURN_RATE], v0[THROTTLE] = 0.0, bank0, turn0, throttle0
        v, worst = _level_newton(v0, lower, upper, altitude, kp, tolerance)
        if best is None or worst < best[0]:
            best = (worst, v)
        if worst < tolerance:
            break
    assert best is not None
    worst, v = best
    va, a, b, phi, turn, da, de, throttle, _ = v.tolist()
    return SteadyFlight(found=worst < tolerance, airspeed=va, alpha=a, beta=b, bank=phi,
                        turn_rate=turn, aileron=da, elevator=de, throttle=throttle,
                        residual=worst)
