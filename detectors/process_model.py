"""The bank's process and measurement models: the paper's eqs. (46)-(56) on our plant.

Each filter of the bank estimates the augmented state (paper eq. 45)::

    0 u  1 v  2 w  3 p  4 q  5 r  6 phi  7 theta  8 delta

where ``delta`` is the filter's own actuator (effective aileron for UKF1, effective elevator
for UKF2), modelled as constant over a sample (eq. 56; its changes enter through the
process noise). The other actuator is an input: the other filter's latest estimate
(paper Fig. 1). The state derivative comes from the environment's rigid-body kernel
(:func:`uasfault_env.dynamics.body_rates_in`, on the package's one copy of the
aerodynamics) in still air, with the measured thrust and the air density at the measured
altitude, discretised at the filter's ``dt`` by Euler's method (the paper's eq. 27) or,
optionally, by a higher-order explicit method (see ``BankParams.integrator``).

The measurement model (eq. 47, ``C_e = [I_8, 0]``) is extended with the air data the paper
lists as filter inputs: airspeed, angle of attack and sideslip, computed from the state's
``u, v, w`` (still air).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uasfault_env.aerodynamics import air_data, air_terms
from uasfault_env.dynamics import body_rates_in
from uasfault_env.params import KernelParams

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "delta")
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "airspeed", "alpha", "beta")
DIM_X = len(STATE_NAMES)
DIM_Z = len(MEASUREMENT_NAMES)
#: Index of the actuator state.
DELTA = 8
#: The measurement's first channels are the first states themselves (``C_e = [I_8, 0]``);
#: the last :data:`AIR_CHANNELS` are the air data of ``u, v, w``.
STATE_CHANNELS = 8
AIR_CHANNELS = DIM_Z - STATE_CHANNELS
#: :func:`uasfault_env.aerodynamics.air_terms`'s tuple.
AirTerms = tuple[float, float, float, float, float, float, float, float, float]


#: Cosines and sines of roll and pitch: ``cos phi, sin phi, cos theta, sin theta``.
Trig = tuple[float, float, float, float]
#: Largest angle step (rad) turned by the Taylor polynomials of :func:`turned` (their
#: truncation error is below 1e-16 relative there); larger steps call the library.
SMALL_ANGLE = 0.05
# Taylor coefficients 1/k! of cosine and sine.
_C2, _C4, _C6, _C8 = 1.0 / 2.0, 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40320.0
_S3, _S5, _S7 = 1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0


@njit(cache=True, inline="always")
def trig(phi: float, theta: float) -> Trig:
    """:data:`Trig` of roll ``phi`` and pitch ``theta`` (rad)."""
    return math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)


@njit(cache=True, inline="always")
def _turn(c: float, s: float, step: float) -> tuple[float, float]:
    """Cosine and sine of ``x + step`` from those of ``x`` (angle addition)."""
    if abs(step) <= SMALL_ANGLE:
        q = step * step
        cs = 1.0 - q * (_C2 - q * (_C4 - q * (_C6 - q * _C8)))
        ss = step * (1.0 - q * (_S3 - q * (_S5 - q * _S7)))
    else:
        cs, ss = math.cos(step), math.sin(step)
    return c * cs - s * ss, s * cs + c * ss


@njit(cache=True, inline="always")
def turned(t: Trig, d_phi: float, d_theta: float) -> Trig:
    """:data:`Trig` of roll and pitch ``d_phi``, ``d_theta`` (rad) beyond those of ``t``:
    states near each other (a sigma point and its mean, an integrator's stage and its
    start) share their sines and cosines this way, at a few multiplications each, to the
    library's accuracy within a rounding or two."""
    cf, sf = _turn(t[0], t[1], d_phi)
    ct, st = _turn(t[2], t[3], d_theta)
    return cf, sf, ct, st


@njit(cache=True, inline="always")
def _rate(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, t: Trig,
          air: AirTerms, aileron: float, elevator: float, thrust: float,
          kp: KernelParams) -> tuple[float, float, float, float, float, float, float, float]:
    """Time derivative of the 8 rigid-body states ``u v w p q r phi theta`` in still air,
    ``t`` being the trig of ``phi, theta`` and ``air`` the air terms of ``u, v, w``."""
    d = body_rates_in(x0, x1, x2, x3, x4, x5, t[0], t[1], t[2], t[3], x0, x2, air, aileron,
                      elevator, thrust, kp)
    return d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]


@njit(cache=True)
def propagate(xa: np.ndarray, own_is_aileron: bool, other: float, thrust: float, rho: float,
              dt: float, order: int, kp: KernelParams, out: np.ndarray) -> None:
    """One step of one augmented state ``xa`` (9,) into ``out`` (9,); ``delta`` is held.

    Args:
        own_is_aileron: whether ``xa[8]`` is the effective aileron (else the elevator).
        other: the other effective surface (rad), the other filter's estimate.
        thrust: measured thrust (N). rho: air density (kg/m^3). dt: step (s).
        order: 1 Euler (the paper's eq. 27), 2 Heun (explicit trapezoid), 4 classical RK4.
    """
    ail, ele = (xa[8], other) if own_is_aileron else (other, xa[8])
    (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7]) = step_rigid_body(
        xa[0], xa[1], xa[2], xa[3], xa[4], xa[5], xa[6], xa[7], trig(xa[6], xa[7]),
        air_terms(xa[0], xa[1], xa[2], rho, kp), ail, ele, thrust, rho, dt, order, kp)
    out[8] = xa[8]


@njit(cache=True, inline="always")
def step_rigid_body(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
                    x6: float, x7: float, t: Trig, air: AirTerms, ail: float, ele: float,
                    thrust: float, rho: float, dt: float, order: int, kp: KernelParams,
                    ) -> tuple[float, float, float, float, float, float, float, float]:
    """:func:`propagate`'s core on scalars: ``u v w p q r phi theta`` one step ``dt`` (s)
    later, with effective aileron ``ail`` and elevator ``ele`` (rad) held. ``t`` and
    ``air`` describe the start: :func:`trig` of ``x6, x7`` and
    :func:`uasfault_env.aerodynamics.air_terms` of ``x0, x1, x2`` at ``rho`` (states near
    each other share them, see :func:`turned`); later stages turn ``t``.

    Scalar arithmetic throughout (no scratch arrays), so a stage stays in registers.
    """
    a0, a1, a2, a3, a4, a5, a6, a7 = _rate(x0, x1, x2, x3, x4, x5, t, air, ail, ele, thrust,
                                           kp)
    if order == 1:
        return (x0 + dt * a0, x1 + dt * a1, x2 + dt * a2, x3 + dt * a3, x4 + dt * a4,
                x5 + dt * a5, x6 + dt * a6, x7 + dt * a7)
    if order == 2:
        y0, y1, y2 = x0 + dt * a0, x1 + dt * a1, x2 + dt * a2
        b0, b1, b2, b3, b4, b5, b6, b7 = _rate(
            y0, y1, y2, x3 + dt * a3, x4 + dt * a4, x5 + dt * a5,
            turned(t, dt * a6, dt * a7), air_terms(y0, y1, y2, rho, kp), ail, ele, thrust, kp)
        h = 0.5 * dt
        return (x0 + h * (a0 + b0), x1 + h * (a1 + b1), x2 + h * (a2 + b2),
                x3 + h * (a3 + b3), x4 + h * (a4 + b4), x5 + h * (a5 + b5),
                x6 + h * (a6 + b6), x7 + h * (a7 + b7))
    h = 0.5 * dt
    y0, y1, y2 = x0 + h * a0, x1 + h * a1, x2 + h * a2
    b0, b1, b2, b3, b4, b5, b6, b7 = _rate(
        y0, y1, y2, x3 + h * a3, x4 + h * a4, x5 + h * a5, turned(t, h * a6, h * a7),
        air_terms(y0, y1, y2, rho, kp), ail, ele, thrust, kp)
    y0, y1, y2 = x0 + h * b0, x1 + h * b1, x2 + h * b2
    c0, c1, c2, c3, c4, c5, c6, c7 = _rate(
        y0, y1, y2, x3 + h * b3, x4 + h * b4, x5 + h * b5, turned(t, h * b6, h * b7),
        air_terms(y0, y1, y2, rho, kp), ail, ele, thrust, kp)
    y0, y1, y2 = x0 + dt * c0, x1 + dt * c1, x2 + dt * c2
    d0, d1, d2, d3, d4, d5, d6, d7 = _rate(
        y0, y1, y2, x3 + dt * c3, x4 + dt * c4, x5 + dt * c5, turned(t, dt * c6, dt * c7),
        air_terms(y0, y1, y2, rho, kp), ail, ele, thrust, kp)
    s = dt / 6.0
    return (x0 + s * (a0 + 2.0 * b0 + 2.0 * c0 + d0), x1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            x2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + d2), x3 + s * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            x4 + s * (a4 + 2.0 * b4 + 2.0 * c4 + d4), x5 + s * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
            x6 + s * (a6 + 2.0 * b6 + 2.0 * c6 + d6), x7 + s * (a7 + 2.0 * b7 + 2.0 * c7 + d7))


@njit(cache=True)
def measure(xa: np.ndarray, out: np.ndarray) -> None:
    """Predicted measurement (11,) of one augmented state (9,)."""
    for j in range(STATE_CHANNELS):
        out[j] = xa[j]
    out[8], out[9], out[10] = air_data(xa[0], xa[1], xa[2])
