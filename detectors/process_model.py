"""The bank's process and measurement models: the paper's eqs. (46)-(56) on our plant.

Each filter of the bank estimates the augmented state (paper eq. 45)::

    0 u  1 v  2 w  3 p  4 q  5 r  6 phi  7 theta  8 delta

where ``delta`` is the filter's own actuator (effective aileron for UKF1, effective elevator
for UKF2), modelled as constant over a sample (eq. 56; its changes enter through the
process noise). The other actuator is an input: the other filter's latest estimate
(paper Fig. 1). The state derivative comes from the environment's rigid-body kernel
(:func:`uasfault_env.dynamics.rigid_body_air`, the package's one copy of the
aerodynamics) in still air, with the measured thrust and the air density at the measured
altitude, and is Euler-discretised at the filter's ``dt`` (eq. 27).

The measurement model (eq. 47, ``C_e = [I_8, 0]``) is extended with the air data the paper
lists as filter inputs: airspeed, angle of attack and sideslip, computed from the state's
``u, v, w`` (still air).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uasfault_env.aerodynamics import air_data
from uasfault_env.dynamics import PHI, PLANT_STATES, THETA, P, Q, R, U, V, W, rigid_body_air
from uasfault_env.params import KernelParams

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "delta")
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "airspeed", "alpha", "beta")
DIM_X = len(STATE_NAMES)
DIM_Z = len(MEASUREMENT_NAMES)
#: Index of the actuator state.
DELTA = 8


@njit(cache=True)
def propagate(xa: np.ndarray, own_is_aileron: bool, other: float, thrust: float, rho: float,
              dt: float, kp: KernelParams, full: np.ndarray, deriv: np.ndarray,
              out: np.ndarray) -> None:
    """One Euler step of one augmented state ``xa`` (9,) into ``out`` (9,).

    Args:
        own_is_aileron: whether ``xa[8]`` is the effective aileron (else the elevator).
        other: the other effective surface (rad), the other filter's estimate.
        thrust: measured thrust (N). rho: air density (kg/m^3). dt: step (s).
        full, deriv: scratch arrays of the plant's size (13,).
    """
    full[U], full[V], full[W] = xa[0], xa[1], xa[2]
    full[P], full[Q], full[R] = xa[3], xa[4], xa[5]
    full[PHI], full[THETA] = xa[6], xa[7]
    if own_is_aileron:
        aileron, elevator = xa[8], other
    else:
        aileron, elevator = other, xa[8]
    rigid_body_air(full, xa[0], xa[1], xa[2], rho, aileron, elevator, thrust, kp, deriv)
    out[0] = xa[0] + dt * deriv[U]
    out[1] = xa[1] + dt * deriv[V]
    out[2] = xa[2] + dt * deriv[W]
    out[3] = xa[3] + dt * deriv[P]
    out[4] = xa[4] + dt * deriv[Q]
    out[5] = xa[5] + dt * deriv[R]
    out[6] = xa[6] + dt * deriv[PHI]
    out[7] = xa[7] + dt * deriv[THETA]
    out[8] = xa[8]


@njit(cache=True)
def measure(xa: np.ndarray, out: np.ndarray) -> None:
    """Predicted measurement (11,) of one augmented state (9,)."""
    for j in range(8):
        out[j] = xa[j]
    out[8], out[9], out[10] = air_data(xa[0], xa[1], xa[2])


@njit(cache=True)
def propagate_batch(sigmas: np.ndarray, dt: float, own_is_aileron: np.ndarray,
                    other: np.ndarray, thrust: np.ndarray, rho: np.ndarray, kp: KernelParams,
                    out: np.ndarray) -> None:
    """:func:`propagate` for all sigma points (B, S, 9) of all filters; inputs are (B,)."""
    full = np.zeros(PLANT_STATES)
    deriv = np.zeros(PLANT_STATES)
    for b in range(sigmas.shape[0]):
        for s in range(sigmas.shape[1]):
            propagate(sigmas[b, s], own_is_aileron[b], other[b], thrust[b], rho[b], dt, kp,
                      full, deriv, out[b, s])


@njit(cache=True)
def measure_batch(sigmas: np.ndarray, out: np.ndarray) -> None:
    """:func:`measure` for all sigma points (B, S, 9) into (B, S, 11)."""
    for b in range(sigmas.shape[0]):
        for s in range(sigmas.shape[1]):
            measure(sigmas[b, s], out[b, s])
