"""Aerodynamic forces and moments of the Aerosonde: the package's one copy of them.

The paper's eqs. (12)-(18), completed from AeroSim: alpha-dot terms in lift and pitch,
induced drag, control drag, a full wind-to-body rotation (alpha and beta), and the transfer
of the aerodynamic moments from the aerodynamic centre to the CG. Both the plant
(:mod:`uasfault_env.dynamics`) and the detector's process model call :func:`aero_forces`
(or its two halves, :func:`air_terms` and :func:`aero_forces_in`).
"""

from __future__ import annotations

import math

from numba import njit

from uasfault_env.params import KernelParams

#: Airspeed floor (m/s) below which rate groups and angles are evaluated at this speed.
MIN_AIRSPEED = 1.0


@njit(cache=True)
def air_data(ur: float, vr: float, wr: float) -> tuple[float, float, float]:
    """Airspeed (m/s), angle of attack and sideslip (rad) of an air-relative body velocity."""
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    alpha = math.atan2(wr, ur)
    beta = math.asin(min(max(vr / max(va, MIN_AIRSPEED), -1.0), 1.0))
    return va, alpha, beta


@njit(cache=True, inline="always")
def air_terms(ur: float, vr: float, wr: float, rho: float, kp: KernelParams,
              ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """The quantities of :func:`aero_forces` that depend on the air alone: angle of attack
    and sideslip (rad), then :func:`air_shape`'s cosines and sines, dynamic pressure and
    rate scales. Computed once, they serve every state that shares the air velocity.

    Args:
        ur, vr, wr: air-relative body velocity (m/s). rho: air density (kg/m^3).
        kp: airframe constants.
    """
    va, alpha, beta = air_data(ur, vr, wr)
    ca, sa, cb, sb, qbar_s, c2v, b2v = air_shape(ur, vr, wr, va, rho, kp)
    return alpha, beta, ca, sa, cb, sb, qbar_s, c2v, b2v


@njit(cache=True, inline="always")
def air_shape(ur: float, vr: float, wr: float, va: float, rho: float, kp: KernelParams,
              ) -> tuple[float, float, float, float, float, float, float]:
    """:func:`air_terms` but the angles themselves, from the airspeed ``va`` (m/s) of the
    air-relative body velocity ``ur, vr, wr`` (m/s): ``cos alpha, sin alpha, cos beta,
    sin beta``, dynamic pressure times wing area (N), and ``c / 2Va``, ``b / 2Va`` (s),
    with ``va`` floored at :data:`MIN_AIRSPEED`. No library calls but square roots."""
    # Conditional expressions rather than max/min/**: the same values, and they compile
    # inline within loops (vector loops: detectors.process_model.propagate_points).
    va = MIN_AIRSPEED if MIN_AIRSPEED > va else va
    # cos/sin of alpha and beta from the velocity components (cheaper than trig calls).
    # Reciprocals once, then products: a division costs several multiplications.
    vxz = math.sqrt(ur * ur + wr * wr)
    if vxz > 1e-9:
        inv_vxz = 1.0 / vxz
        ca, sa = ur * inv_vxz, wr * inv_vxz
    else:
        ca, sa = 1.0, 0.0
    sb = vr / va  # sin(beta), clipped to [-1, 1] as min(max(., -1), 1)
    sb = -1.0 if -1.0 > sb else sb
    sb = 1.0 if 1.0 < sb else sb
    cb = math.sqrt(abs(1.0 - sb * sb))  # abs: never negative, but the compiler cannot tell
    qbar_s = 0.5 * rho * va * va * kp.S
    half_inv_va = 0.5 / va
    return ca, sa, cb, sb, qbar_s, kp.c * half_inv_va, kp.b * half_inv_va


@njit(cache=True)
def aero_forces(
    ur: float, vr: float, wr: float, p: float, q: float, r: float, alpha_dot: float,
    aileron: float, elevator: float, rho: float, kp: KernelParams,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """Aerodynamic forces (N) and moments about the CG (N m), body axes.

    Args:
        ur, vr, wr: air-relative body velocity (m/s).
        p, q, r: body rates (rad/s).
        alpha_dot: rate of change of angle of attack (rad/s).
        aileron, elevator: effective deflections (rad), package sign convention.
        rho: air density (kg/m^3).
        kp: airframe constants from :meth:`AerosondeParams.kernel`.

    Returns:
        ``(fx, fy, fz, mx, my, mz, dfx, dfz, dl, dm, dn)``: forces and moments (roll, pitch,
        yaw: l, m, n) at the given
        alpha-dot, then their partial derivatives with respect to alpha-dot (``fy`` has none)
        (exact: lift and pitch moment are affine in alpha-dot; induced drag is evaluated
        on the lift coefficient without its alpha-dot term, a documented simplification).
    """
    return aero_forces_in(air_terms(ur, vr, wr, rho, kp), p, q, r, alpha_dot, aileron,
                          elevator, kp)


@njit(cache=True, inline="always")
def aero_forces_in(
    air: tuple[float, float, float, float, float, float, float, float, float], p: float,
    q: float, r: float, alpha_dot: float, aileron: float, elevator: float, kp: KernelParams,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """:func:`aero_forces` in the air described by ``air`` (:func:`air_terms`)."""
    alpha, beta, ca, sa, cb, sb, qbar_s, c2v, b2v = air
    cl_static = kp.cl0 + kp.cl_alpha * alpha + kp.cl_q * c2v * q + kp.cl_de * elevator
    cl = cl_static + kp.cl_alpha_dot * c2v * alpha_dot
    excess = cl_static - kp.cl_mind
    cd = (kp.cd_min + kp.k_induced * (excess * excess)
          + kp.cd_de * abs(elevator) + kp.cd_da * abs(aileron))
    cy = kp.cy_beta * beta + kp.cy_p * b2v * p + kp.cy_r * b2v * r + kp.cy_da * aileron
    c_roll = kp.cl_beta * beta + kp.cl_p * b2v * p + kp.cl_r * b2v * r + kp.cl_da * aileron
    c_pitch = (kp.cm0 + kp.cm_alpha * alpha + kp.cm_q * c2v * q
               + kp.cm_alpha_dot * c2v * alpha_dot + kp.cm_de * elevator)
    c_yaw = kp.cn_beta * beta + kp.cn_p * b2v * p + kp.cn_r * b2v * r + kp.cn_da * aileron

    lift = qbar_s * cl
    drag = qbar_s * cd
    side = qbar_s * cy
    # Wind axes (-D, Y, -L) to body axes.
    fx = -ca * cb * drag - ca * sb * side + sa * lift
    fy = -sb * drag + cb * side
    fz = -sa * cb * drag - sa * sb * side - ca * lift
    # Moments about the aerodynamic centre, then transferred to the CG: M + r x F.
    l_ac = qbar_s * kp.b * c_roll
    m_ac = qbar_s * kp.c * c_pitch
    n_ac = qbar_s * kp.b * c_yaw
    mx = l_ac + kp.ac_y * fz - kp.ac_z * fy
    my = m_ac + kp.ac_z * fx - kp.ac_x * fz
    mz = n_ac + kp.ac_x * fy - kp.ac_y * fx
    # Sensitivities to alpha-dot: d(lift) = qbar S c/2Va CL_alphadot along -z_wind.
    dlift = qbar_s * kp.cl_alpha_dot * c2v
    dfx = sa * dlift
    dfz = -ca * dlift
    dl = kp.ac_y * dfz
    dm = qbar_s * kp.c * kp.cm_alpha_dot * c2v + kp.ac_z * dfx - kp.ac_x * dfz
    dn = -kp.ac_y * dfx
    return fx, fy, fz, mx, my, mz, dfx, dfz, dl, dm, dn
