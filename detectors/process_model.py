"""The bank's process and measurement models: the paper's eqs. (46)-(56) on our plant.

Each filter of the bank estimates the augmented state (paper eq. 45)::

    0 u  1 v  2 w  3 p  4 q  5 r  6 phi  7 theta  8 delta

where ``delta`` is the filter's own actuator (effective aileron for UKF1, effective elevator
for UKF2), modelled as constant over a sample (eq. 56; its changes enter through the
process noise). The other actuator is an input: the other filter's latest estimate
(paper Fig. 1). The state derivative comes from the environment's rigid-body kernel
(:func:`uasfault_env.dynamics.rigid_body_air`, the package's one copy of the
aerodynamics) in still air, with the measured thrust and the air density at the measured
altitude, discretised at the filter's ``dt`` by Euler's method (the paper's eq. 27) or,
optionally, by a higher-order explicit method (see ``BankParams.integrator``).

The measurement model (eq. 47, ``C_e = [I_8, 0]``) is extended with the air data the paper
lists as filter inputs: airspeed, angle of attack and sideslip, computed from the state's
``u, v, w`` (still air).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uasfault_env.aerodynamics import air_data
from uasfault_env.dynamics import PHI, THETA, P, Q, R, U, V, W, rigid_body_air
from uasfault_env.params import KernelParams

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "delta")
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "airspeed", "alpha", "beta")
DIM_X = len(STATE_NAMES)
DIM_Z = len(MEASUREMENT_NAMES)
#: Index of the actuator state.
DELTA = 8


@njit(cache=True)
def _rate(xa: np.ndarray, own_is_aileron: bool, other: float, thrust: float, rho: float,
          kp: KernelParams, full: np.ndarray, deriv: np.ndarray, out: np.ndarray) -> None:
    """Time derivative (8,) of the rigid-body part of an augmented state (9,)."""
    full[U], full[V], full[W] = xa[0], xa[1], xa[2]
    full[P], full[Q], full[R] = xa[3], xa[4], xa[5]
    full[PHI], full[THETA] = xa[6], xa[7]
    if own_is_aileron:
        aileron, elevator = xa[8], other
    else:
        aileron, elevator = other, xa[8]
    rigid_body_air(full, xa[0], xa[1], xa[2], rho, aileron, elevator, thrust, kp, deriv,
                   False)
    out[0], out[1], out[2] = deriv[U], deriv[V], deriv[W]
    out[3], out[4], out[5] = deriv[P], deriv[Q], deriv[R]
    out[6], out[7] = deriv[PHI], deriv[THETA]


@njit(cache=True)
def propagate(xa: np.ndarray, own_is_aileron: bool, other: float, thrust: float, rho: float,
              dt: float, order: int, kp: KernelParams, work: np.ndarray,
              out: np.ndarray) -> None:
    """One step of one augmented state ``xa`` (9,) into ``out`` (9,); ``delta`` is held.

    Args:
        own_is_aileron: whether ``xa[8]`` is the effective aileron (else the elevator).
        other: the other effective surface (rad), the other filter's estimate.
        thrust: measured thrust (N). rho: air density (kg/m^3). dt: step (s).
        order: 1 Euler (the paper's eq. 27), 2 Heun (explicit trapezoid), 4 classical RK4.
        work: scratch array (8, 13).
    """
    full, deriv = work[0], work[1]
    k1, k2, k3, k4, xs = work[2, :8], work[3, :8], work[4, :8], work[5, :8], work[6, :9]
    _rate(xa, own_is_aileron, other, thrust, rho, kp, full, deriv, k1)
    if order == 1:
        for j in range(8):
            out[j] = xa[j] + dt * k1[j]
    elif order == 2:
        for j in range(8):
            xs[j] = xa[j] + dt * k1[j]
        xs[8] = xa[8]
        _rate(xs, own_is_aileron, other, thrust, rho, kp, full, deriv, k2)
        for j in range(8):
            out[j] = xa[j] + 0.5 * dt * (k1[j] + k2[j])
    else:
        xs[8] = xa[8]
        for j in range(8):
            xs[j] = xa[j] + 0.5 * dt * k1[j]
        _rate(xs, own_is_aileron, other, thrust, rho, kp, full, deriv, k2)
        for j in range(8):
            xs[j] = xa[j] + 0.5 * dt * k2[j]
        _rate(xs, own_is_aileron, other, thrust, rho, kp, full, deriv, k3)
        for j in range(8):
            xs[j] = xa[j] + dt * k3[j]
        _rate(xs, own_is_aileron, other, thrust, rho, kp, full, deriv, k4)
        for j in range(8):
            out[j] = xa[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    out[8] = xa[8]


@njit(cache=True)
def measure(xa: np.ndarray, out: np.ndarray) -> None:
    """Predicted measurement (11,) of one augmented state (9,)."""
    for j in range(8):
        out[j] = xa[j]
    out[8], out[9], out[10] = air_data(xa[0], xa[1], xa[2])
