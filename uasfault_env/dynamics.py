"""Nonlinear 6-DOF rigid-body dynamics of the Aerosonde, compiled and batched.

State order (12 rigid-body states, SI units, angles in rad)::

    0 north  1 east  2 down    position in the NED frame (m)
    3 u      4 v     5 w       body velocity relative to the ground (m/s)
    6 phi    7 theta 8 psi     3-2-1 Euler angles (rad)
    9 p     10 q    11 r       body rates (rad/s)

The plant adds ``12 omega``, the propeller shaft speed (rad/s). Equations: the paper's
eqs. (1)-(8) (flat Earth, body axes) plus yaw and position kinematics; forces and moments
from :func:`uasfault_env.aerodynamics.aero_forces_in`. The alpha-dot terms make the equations
implicit in the vertical acceleration; lift and pitch moment are affine in alpha-dot, so
the kernel solves that linear equation exactly instead of lagging alpha-dot by a step.
Wind acceleration is neglected in alpha-dot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uasfault_env.aerodynamics import aero_forces_in, air_data, air_terms
from uasfault_env.atmosphere import isa
from uasfault_env.params import AerosondeParams, KernelParams
from uasfault_env.propulsion import engine_power, propeller, shaft_acceleration

STATE_NAMES = ("north", "east", "down", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
NORTH, EAST, DOWN, U, V, W, PHI, THETA, PSI, P, Q, R = range(12)
OMEGA = 12
PLANT_STATES = 13


@njit(cache=True)
def wind_in_body(phi: float, theta: float, psi: float,
                 wind_ned: np.ndarray) -> tuple[float, float, float]:
    """Rotate an NED vector into body axes (3-2-1 Euler angles, rad)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    wn, we, wd = wind_ned[0], wind_ned[1], wind_ned[2]
    bx = ct * cp * wn + ct * sp * we - st * wd
    by = (sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we + sf * ct * wd
    bz = (cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we + cf * ct * wd
    return bx, by, bz


@njit(cache=True)
def body_rates(u: float, v: float, w: float, p: float, q: float, r: float, phi: float,
               theta: float, ur: float, vr: float, wr: float, rho: float, aileron: float,
               elevator: float, thrust: float, kp: KernelParams,
               ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Derivatives of ``u, v, w`` (m/s^2), ``p, q, r`` (rad/s^2), ``phi, theta`` (rad/s),
    then alpha-dot (rad/s), from scalars: the rigid body's core, shared by the plant and
    the detector's process model (scalar in, tuple out, so it compiles to registers).

    Args:
        u, v, w: ground-relative body velocity (m/s). p, q, r: body rates (rad/s).
        phi, theta: roll and pitch (rad). ur, vr, wr: air-relative body velocity (m/s).
        rho: air density (kg/m^3). aileron, elevator: effective deflections (rad).
        thrust: along body x at the hub (N). kp: airframe constants.
    """
    return body_rates_in(u, v, w, p, q, r, math.cos(phi), math.sin(phi), math.cos(theta),
                         math.sin(theta), ur, wr, air_terms(ur, vr, wr, rho, kp), aileron,
                         elevator, thrust, kp)


@njit(cache=True, inline="always")
def body_rates_in(u: float, v: float, w: float, p: float, q: float, r: float, cf: float,
                  sf: float, ct: float, st: float, ur: float, wr: float,
                  air: tuple[float, float, float, float, float, float, float, float, float],
                  aileron: float, elevator: float, thrust: float, kp: KernelParams,
                  ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """:func:`body_rates` given the cosines and sines of roll and pitch and the air
    (:func:`uasfault_env.aerodynamics.air_terms` of ``ur, vr, wr``): callers that share
    them across states compute them once."""
    fx, fy, fz, mx, my, mz, dfx, dfz, dl, dm, dn = aero_forces_in(
        air, p, q, r, 0.0, aileron, elevator, kp)
    fx += thrust
    my += kp.hub_z * thrust
    mz -= kp.hub_y * thrust

    inv_m = 1.0 / kp.mass
    # Accelerations at alpha_dot = 0; u' and w' are affine in alpha_dot with slopes dfx/m,
    # dfz/m, so alpha_dot = (ur w' - wr u') / (ur^2 + wr^2) is solved in closed form.
    du0 = r * v - q * w - kp.g * st + fx * inv_m
    dw0 = q * u - p * v + kp.g * cf * ct + fz * inv_m
    vxz2 = ur * ur + wr * wr
    alpha_dot = 0.0
    if vxz2 > 1e-6:
        denom = vxz2 - (ur * dfz - wr * dfx) * inv_m
        alpha_dot = (ur * dw0 - wr * du0) / denom
    mx += dl * alpha_dot
    my += dm * alpha_dot
    mz += dn * alpha_dot

    du = du0 + dfx * alpha_dot * inv_m
    dv = p * w - r * u + kp.g * sf * ct + fy * inv_m  # side force has no alpha-dot term
    dw = dw0 + dfz * alpha_dot * inv_m
    dp = kp.k1 * p * q - kp.k2 * q * r + kp.k3 * mx + kp.k4 * mz
    dq = kp.k5 * p * r - kp.k6 * (p * p - r * r) + kp.k7 * my
    dr = kp.k8 * p * q - kp.k1 * q * r + kp.k4 * mx + kp.k9 * mz
    dphi = p + (q * sf + r * cf) * st / ct
    dtheta = q * cf - r * sf
    return du, dv, dw, dp, dq, dr, dphi, dtheta, alpha_dot


@njit(cache=True)
def rigid_body_air(x: np.ndarray, ur: float, vr: float, wr: float, rho: float,
                   aileron: float, elevator: float, thrust: float, kp: KernelParams,
                   out: np.ndarray) -> float:
    """Write the 12 rigid-body derivatives of state ``x`` into ``out[:12]``, given the
    air-relative body velocity (:func:`body_rates` plus heading and position); returns
    alpha-dot (rad/s)."""
    u, v, w = x[U], x[V], x[W]
    phi, theta, psi = x[PHI], x[THETA], x[PSI]
    p, q, r = x[P], x[Q], x[R]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    (out[U], out[V], out[W], out[P], out[Q], out[R], out[PHI], out[THETA],
     alpha_dot) = body_rates_in(u, v, w, p, q, r, cf, sf, ct, st, ur, wr,
                                air_terms(ur, vr, wr, rho, kp), aileron, elevator, thrust, kp)
    out[PSI] = (q * sf + r * cf) / ct
    # Position: NED velocity = R_bn^T (u, v, w).
    cp, sp = math.cos(psi), math.sin(psi)
    out[NORTH] = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    out[EAST] = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    out[DOWN] = -st * u + sf * ct * v + cf * ct * w
    return alpha_dot


@njit(cache=True)
def _air_velocity(x: np.ndarray, wind_ned: np.ndarray,
                  gust: np.ndarray) -> tuple[float, float, float]:
    """Air-relative body velocity (m/s): ground velocity minus steady wind and gust."""
    if wind_ned[0] == 0.0 and wind_ned[1] == 0.0 and wind_ned[2] == 0.0:
        wbx = wby = wbz = 0.0
    else:
        wbx, wby, wbz = wind_in_body(x[PHI], x[THETA], x[PSI], wind_ned)
    return x[U] - wbx - gust[0], x[V] - wby - gust[1], x[W] - wbz - gust[2]


@njit(cache=True)
def rigid_body(x: np.ndarray, aileron: float, elevator: float, thrust: float,
               wind_ned: np.ndarray, gust: np.ndarray, kp: KernelParams,
               out: np.ndarray) -> tuple[float, float, float, float]:
    """Write the 12 rigid-body state derivatives into ``out[:12]``.

    Args:
        x: state, at least the 12 rigid-body entries (order in the module docstring).
        aileron, elevator: effective surface deflections (rad).
        thrust: propeller thrust along body x (N), acting at the hub.
        wind_ned: steady wind (m/s, NED); gust: turbulence velocity (m/s, body axes).
        kp: airframe constants.
        out: array of at least 12 entries receiving the derivatives.

    Returns:
        ``(airspeed m/s, alpha rad, beta rad, alpha_dot rad/s)`` at this state.
    """
    ur, vr, wr = _air_velocity(x, wind_ned, gust)
    _, _, rho = isa(-x[DOWN])
    alpha_dot = rigid_body_air(x, ur, vr, wr, rho, aileron, elevator, thrust, kp, out)
    va, alpha, beta = air_data(ur, vr, wr)
    return va, alpha, beta, alpha_dot


@njit(cache=True)
def plant_derivatives(x: np.ndarray, aileron: float, elevator: float, throttle: float,
                      wind_ned: np.ndarray, gust: np.ndarray, kp: KernelParams,
                      out: np.ndarray) -> float:
    """Write the 13 plant derivatives (rigid body + shaft speed) into ``out``.

    Returns the thrust (N) at this state.
    """
    temperature, pressure, rho = isa(-x[DOWN])
    ur, vr, wr = _air_velocity(x, wind_ned, gust)
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    omega = x[OMEGA]
    thrust, prop_w = propeller(va, omega, rho, kp)
    engine_w = engine_power(omega, throttle, pressure, temperature, kp)
    rigid_body_air(x, ur, vr, wr, rho, aileron, elevator, thrust, kp, out)
    out[OMEGA] = shaft_acceleration(omega, engine_w, prop_w, kp)
    return thrust


@njit(cache=True)
def rk4_step(x: np.ndarray, aileron: float, elevator: float, throttle: float,
             wind_ned: np.ndarray, gust: np.ndarray, dt: float, kp: KernelParams,
             work: np.ndarray) -> None:
    """Advance one aircraft's 13-state plant by ``dt`` (s) with classical RK4, in place.

    Controls and wind are held over the step (zero-order hold). ``work`` is a scratch
    array of shape (5, 13).
    """
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    plant_derivatives(x, aileron, elevator, throttle, wind_ned, gust, kp, k1)
    for i in range(PLANT_STATES):
        xs[i] = x[i] + 0.5 * dt * k1[i]
    plant_derivatives(xs, aileron, elevator, throttle, wind_ned, gust, kp, k2)
    for i in range(PLANT_STATES):
        xs[i] = x[i] + 0.5 * dt * k2[i]
    plant_derivatives(xs, aileron, elevator, throttle, wind_ned, gust, kp, k3)
    for i in range(PLANT_STATES):
        xs[i] = x[i] + dt * k3[i]
    plant_derivatives(xs, aileron, elevator, throttle, wind_ned, gust, kp, k4)
    for i in range(PLANT_STATES):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def air_outputs(x: np.ndarray, wind_ned: np.ndarray, gust: np.ndarray,
                kp: KernelParams) -> tuple[float, float, float, float]:
    """Airspeed (m/s), alpha, beta (rad) and thrust (N) at a plant state."""
    ur, vr, wr = _air_velocity(x, wind_ned, gust)
    va, alpha, beta = air_data(ur, vr, wr)
    _, _, rho = isa(-x[DOWN])
    thrust, _ = propeller(va, x[OMEGA], rho, kp)
    return va, alpha, beta, thrust


_ZERO3 = np.zeros(3)


def derivatives(state: np.ndarray, aileron: float, elevator: float, thrust: float,
                params: AerosondeParams | None = None) -> np.ndarray:
    """Time derivative of the 12-state rigid body, for one aircraft in still air.

    The same compiled kernel the environment integrates. Use it to check the plant against
    an independent flight dynamics model.

    Args:
        state: the 12 rigid-body states (order in the module docstring; SI, rad).
        aileron, elevator: effective surface deflections (rad).
        thrust: thrust along body x (N), at the propeller hub.
        params: airframe; the default Aerosonde when None.

    Returns:
        Array of shape (12,): d(state)/dt.
    """
    x = np.asarray(state, dtype=np.float64)
    if x.shape != (12,):
        raise ValueError(f"state must have shape (12,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("state must be finite")
    kp = (params or _DEFAULT).kernel()
    out = np.zeros(12)
    rigid_body(x, float(aileron), float(elevator), float(thrust), _ZERO3, _ZERO3, kp, out)
    return out


_DEFAULT = AerosondeParams()
