"""Trim: steady, wings-level, constant-airspeed flight of the plant."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uasfault_env.dynamics import (
    DOWN,
    OMEGA,
    PLANT_STATES,
    PSI,
    THETA,
    U,
    W,
    plant_derivatives,
)
from uasfault_env.params import AerosondeParams

_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition.

    Attributes:
        state: the 13 plant states (12 rigid-body states, then shaft speed in rad/s).
        aileron, elevator: effective surface deflections (rad).
        throttle: throttle fraction in [0, 1].
        thrust: propeller thrust (N).
        alpha: angle of attack (rad).
        residual: largest absolute derivative of the dynamic states (u..r and shaft speed).
    """

    state: np.ndarray
    aileron: float
    elevator: float
    throttle: float
    thrust: float
    alpha: float
    residual: float


def _plant_state(alpha: float, omega: float, airspeed: float, altitude: float,
                 gamma: float, heading: float) -> np.ndarray:
    x = np.zeros(PLANT_STATES)
    x[DOWN] = -altitude
    x[U] = airspeed * math.cos(alpha)
    x[W] = airspeed * math.sin(alpha)
    x[THETA] = alpha + gamma
    x[PSI] = heading
    x[OMEGA] = omega
    return x


def trim(airspeed: float = 27.5, altitude: float = 200.0, flight_path_angle: float = 0.0,
         params: AerosondeParams | None = None, heading: float = 0.0) -> TrimPoint:
    """Trim the plant for steady wings-level flight in still air.

    Solves for angle of attack, elevator, throttle and shaft speed (Newton's method with a
    central-difference Jacobian, a backtracking line search, throttle kept in [0, 1]) so
    that u', w', q' and omega' vanish; the symmetric
    airframe then has v' = p' = r' = 0 with zero aileron and sideslip.

    Args:
        airspeed: true airspeed (m/s).
        altitude: altitude above the ground/sea level (m).
        flight_path_angle: climb angle (rad), positive up.
        params: airframe; the default Aerosonde when None.
        heading: initial heading psi (rad).

    Returns:
        The trim point; raises ``RuntimeError`` if no trim with throttle in [0, 1] exists.
    """
    for name, value in (("airspeed", airspeed), ("altitude", altitude),
                        ("flight_path_angle", flight_path_angle), ("heading", heading)):
        if not math.isfinite(value):
            raise ValueError(f"trim: {name} must be finite, got {value}")
    if airspeed <= 0.0:
        raise ValueError(f"trim: airspeed must be > 0 m/s, got {airspeed}")
    if abs(flight_path_angle) >= 0.5:
        raise ValueError("trim: flight_path_angle must be within (-0.5, 0.5) rad")
    airframe = params or AerosondeParams()
    kp = airframe.kernel()
    out = np.zeros(PLANT_STATES)
    idx = (U, W, 10, OMEGA)  # u', w', q', omega'
    scale = np.array([1.0, 1.0, 1.0, 100.0])  # unknown scales: rad, rad, -, rad/s

    def residual(z: np.ndarray) -> np.ndarray:
        alpha, elevator, throttle, omega = z * scale
        x = _plant_state(alpha, omega, airspeed, altitude, flight_path_angle, heading)
        plant_derivatives(x, 0.0, elevator, throttle, _ZERO3, _ZERO3, kp, out)
        return np.array([out[i] for i in idx])

    best = np.array([0.05, 0.0, 0.6, 5.5])
    best_f = residual(best)
    # The propulsion tables are piecewise linear, so a damped Newton iteration can stall
    # on a kink; a few starting points (throttle, shaft speed) make the search robust.
    for throttle0, omega0 in ((0.6, 5.5), (0.9, 6.5), (0.3, 4.5), (0.8, 7.0), (0.5, 3.5)):
        z, f = _newton(residual, np.array([0.05, 0.0, throttle0, omega0]))
        if np.max(np.abs(f)) < np.max(np.abs(best_f)):
            best, best_f = z, f
        if np.max(np.abs(best_f)) < 1e-10:
            break
    z = best
    alpha, elevator, throttle, omega = z * scale
    x = _plant_state(alpha, omega, airspeed, altitude, flight_path_angle, heading)
    thrust = plant_derivatives(x, 0.0, elevator, throttle, _ZERO3, _ZERO3, kp, out)
    worst = float(np.max(np.abs(out[3:])))
    if worst > 1e-6 or not 0.0 <= throttle <= 1.0:
        raise RuntimeError(
            f"trim: no trim at airspeed {airspeed} m/s, altitude {altitude} m "
            f"(residual {worst:.2e}, throttle {throttle:.3f})")
    return TrimPoint(state=x, aileron=0.0, elevator=float(elevator), throttle=float(throttle),
                     thrust=float(thrust), alpha=float(alpha), residual=worst)


def _newton(residual: Callable[[np.ndarray], np.ndarray],
            z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton from ``z`` (central-difference Jacobian, backtracking on |f|)."""
    f = residual(z)
    for _ in range(100):
        if np.max(np.abs(f)) < 1e-12:
            break
        jac = np.empty((4, 4))
        for j in range(4):
            dz = np.zeros(4)
            dz[j] = 1e-7
            jac[:, j] = (residual(z + dz) - residual(z - dz)) / 2e-7
        # Least squares copes with a flat column (a table edge).
        step = np.linalg.lstsq(jac, -f, rcond=None)[0]
        step *= min(1.0, 0.5 / max(float(np.max(np.abs(step))), 1e-12))
        for _ in range(30):
            trial = z + step
            trial[2] = min(max(trial[2], 0.0), 1.0)  # throttle stays physical
            f_trial = residual(trial)
            if np.linalg.norm(f_trial) < np.linalg.norm(f):
                break
            step *= 0.5
        else:
            break  # no descent from here
        z, f = trial, f_trial
    return z, f
