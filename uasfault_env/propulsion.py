"""Propeller and piston engine of the Aerosonde, from the AeroSim sample tables.

Source: AeroSim blockset sample configuration ``aerosondecfg`` (Unmanned Dynamics, 2002):
fixed-pitch propeller CT(J), CP(J) and the engine's sea-level shaft power P(RPM, MAP).

Modelling choices (AeroSim leaves them to the user; ours, documented here):

* Throttle maps linearly to manifold pressure, from ``map_min_kpa`` (60 kPa, the table's
  lower edge) at zero throttle to the ambient static pressure at full throttle.
* Altitude correction: power is read at that manifold pressure and scaled by
  ``sqrt(T_SL / T)`` (the table's reference temperature 291.15 K over ambient), the usual
  correction for charge-air temperature.
* Outside the tables, values are held at the nearest edge (no extrapolation).
* The shaft speed is a state: ``(J_prop + J_engine) omega' = (P_engine - P_prop) / omega``.
* Propeller torque reaction, gyroscopic moments and fuel burn are neglected (the mass and
  inertia stay at the gross, full-tank values).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uasfault_env.params import KernelParams

_ADVANCE_RATIO = (-1.0, 0.0, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2,
                  2.0)
_CT = (0.0492, 0.0286, 0.0266, 0.0232, 0.0343, 0.034, 0.0372, 0.0314, 0.0254, 0.0117, -0.005,
       -0.0156, -0.0203, -0.0295, -0.04, -0.1115)
_CP = (0.0199, 0.0207, 0.0191, 0.0169, 0.0217, 0.0223, 0.0254, 0.0235, 0.0212, 0.0146, 0.0038,
       -0.005, -0.0097, -0.018, -0.0273, -0.0737)
_RPM = (1500.0, 2100.0, 2800.0, 3500.0, 4500.0, 5100.0, 5500.0, 6000.0, 7000.0)
_MAP_KPA = (60.0, 70.0, 80.0, 90.0, 92.0, 94.0, 96.0, 98.0, 100.0)
#: Sea-level shaft power (W), rows RPM, columns MAP.
_POWER = (
    (18.85, 47.12, 65.97, 67.54, 69.12, 67.54, 67.54, 69.12, 86.39),
    (59.38, 98.96, 127.55, 149.54, 151.74, 160.54, 178.13, 200.12, 224.31),
    (93.83, 149.54, 187.66, 237.50, 249.23, 255.10, 307.88, 366.52, 398.77),
    (109.96, 161.27, 245.57, 307.88, 326.20, 351.86, 421.50, 491.14, 531.45),
    (164.93, 245.04, 339.29, 438.25, 447.68, 494.80, 565.49, 673.87, 772.83),
    (181.58, 245.67, 389.87, 496.69, 528.73, 571.46, 662.25, 822.47, 993.37),
    (184.31, 293.74, 403.17, 535.64, 570.20, 622.04, 748.75, 956.09, 1059.76),
    (163.36, 276.46, 420.97, 565.49, 609.47, 691.15, 860.80, 1130.97, 1193.81),
    (124.62, 249.23, 417.83, 586.43, 645.07, 762.36, 996.93, 1246.17, 1429.42),
)
TABLE_TEMPERATURE = 291.15  #: K, the power table's reference temperature
#: Shaft speed floor (rad/s) used to keep omega' finite when the engine stalls.
MIN_SHAFT_SPEED = 10.0


# Compiled kernels read these module constants directly (numba freezes global arrays into
# the machine code, which is faster than passing them down the call chain).
_J_GRID = np.array(_ADVANCE_RATIO)
_CT_TABLE = np.array(_CT)
_CP_TABLE = np.array(_CP)
_RPM_GRID = np.array(_RPM)
_MAP_GRID = np.array(_MAP_KPA)
_POWER_TABLE = np.array(_POWER)


@njit(cache=True)
def _bracket(grid: np.ndarray, x: float) -> tuple[int, float]:
    """Index i and weight w so that x ~ grid[i] (1 - w) + grid[i+1] w, clamped to the grid."""
    n = grid.shape[0]
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0
    i = 0
    while grid[i + 1] < x:
        i += 1
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


@njit(cache=True)
def propeller(airspeed: float, omega: float, rho: float,
              kp: KernelParams) -> tuple[float, float]:
    """Thrust (N) and absorbed shaft power (W) at airspeed (m/s) and shaft speed (rad/s)."""
    n = max(omega, MIN_SHAFT_SPEED) / (2.0 * math.pi)
    d = kp.prop_diameter
    i, w = _bracket(_J_GRID, airspeed / (n * d))
    ct = _CT_TABLE[i] * (1.0 - w) + _CT_TABLE[i + 1] * w
    cp = _CP_TABLE[i] * (1.0 - w) + _CP_TABLE[i + 1] * w
    rho_n2_d4 = rho * n * n * (d * d) * (d * d)
    return rho_n2_d4 * ct, rho_n2_d4 * n * d * cp


@njit(cache=True)
def engine_power(omega: float, throttle: float, pressure: float, temperature: float,
                 kp: KernelParams) -> float:
    """Engine shaft power (W) at shaft speed (rad/s), throttle in [0, 1] and ambient air."""
    rpm = omega * 60.0 / (2.0 * math.pi)
    map_kpa = kp.map_min_kpa + throttle * (pressure / 1000.0 - kp.map_min_kpa)
    i, wi = _bracket(_RPM_GRID, rpm)
    j, wj = _bracket(_MAP_GRID, map_kpa)
    pw = _POWER_TABLE
    p_low = pw[i, j] * (1.0 - wj) + pw[i, j + 1] * wj
    p_high = pw[i + 1, j] * (1.0 - wj) + pw[i + 1, j + 1] * wj
    power = p_low * (1.0 - wi) + p_high * wi
    return power * math.sqrt(TABLE_TEMPERATURE / temperature)


@njit(cache=True)
def shaft_acceleration(omega: float, engine_w: float, prop_w: float,
                       kp: KernelParams) -> float:
    """Shaft angular acceleration (rad/s^2) from the engine and propeller powers (W)."""
    return (engine_w - prop_w) / (kp.shaft_inertia * max(omega, MIN_SHAFT_SPEED))
