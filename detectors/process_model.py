"""The bank's process and measurement models: the paper's eqs. (46)-(56) on our plant.

Each filter of the bank estimates the augmented state (paper eq. 45)::

    0 u  1 v  2 w  3 p  4 q  5 r  6 phi  7 theta  8 delta

where ``u, v, w`` is the body velocity **relative to the air** (the paper's, in its still
air) and ``delta`` the filter's own actuator (effective aileron for UKF1, effective
elevator for UKF2). The other actuator is an input: the other filter's latest estimate
(paper Fig. 1). Both surfaces move over a sample by the healthy servos' increment (from
the commands; zero gives the paper's eq. 56, a surface held constant), and by what the
process noise allows beyond it. The state derivative comes from the environment's
rigid-body kernel (:func:`uasfault_env.dynamics.body_rates_in`, on the package's one copy
of the aerodynamics) with the state's velocity as the air velocity, the measured thrust and
the air density at the measured altitude, discretised at the filter's ``dt`` by Euler's
method (the paper's eq. 27) or a higher-order explicit method (``BankParams.integrator``).

Why the air velocity: forces and moments depend on the air velocity, which a gust moves
without moving the aircraft. A filter on the ground velocity (the paper's) flies its model
in still air and mistakes every gust for a surface deflection. Over one sample the
simulator holds the gust, so the air velocity changes exactly as the ground velocity does
(for a steady wind, Coriolis terms included); the gust's change from one sample to the
next enters as a random walk of the air velocity (see :class:`detectors.bank.UKFBank`).

The measurement model (eq. 47) takes the states measured directly, ``p q r phi theta``,
and the air data the paper lists as filter inputs, airspeed, angle of attack and
sideslip, of the state's velocity. The ground-velocity sensors ``u v w`` are not used: they
differ from the air velocity by the unknown wind.

Compilation: the integrator is a compile-time choice (:func:`order_key`), so a kernel
compiles only the one it flies. The helpers are inlined by LLVM (``forceinline``), not by
numba (``inline="always"``): numba would type a copy of a body at every call site, and an
integrator calls the rigid-body rates once per stage; LLVM inlines the compiled body, so
the vector loop of :func:`propagate_points` still sees straight-line code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uasfault_env.aerodynamics import air_data, air_shape, air_terms
from uasfault_env.dynamics import body_rates_in
from uasfault_env.params import KernelParams

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "delta")
MEASUREMENT_NAMES = ("p", "q", "r", "phi", "theta", "airspeed", "alpha", "beta")
DIM_X = len(STATE_NAMES)
DIM_Z = len(MEASUREMENT_NAMES)
#: Index of the actuator state.
DELTA = 8
#: The measurement's first :data:`STATE_CHANNELS` channels are the states from
#: :data:`FIRST_MEASURED` on, themselves; the last :data:`AIR_CHANNELS` are the air data of
#: ``u, v, w``.
FIRST_MEASURED = 3
STATE_CHANNELS = 5
AIR_CHANNELS = DIM_Z - STATE_CHANNELS
#: Column of the first measurement channel in a sensor sample (the env's
#: ``MEASUREMENT_NAMES`` then altitude: ``u v w p q r phi theta airspeed alpha beta``...):
#: the filter's channels are the sample's columns ``SAMPLE_FIRST .. SAMPLE_FIRST + DIM_Z``.
SAMPLE_FIRST = 3
#: :func:`uasfault_env.aerodynamics.air_terms`'s tuple.
AirTerms = tuple[float, float, float, float, float, float, float, float, float]


#: Sigma points of one filter (Merwe's ``2n + 1``).
NS = 2 * DIM_X + 1
#: Cosines and sines of roll and pitch: ``cos phi, sin phi, cos theta, sin theta``.
Trig = tuple[float, float, float, float]
#: States after one step: ``u v w p q r phi theta``.
Rigid = tuple[float, float, float, float, float, float, float, float]
#: Largest angle step (rad) taken by the series of :func:`turned` and
#: :func:`air_terms_near` (their truncation error is below 1e-16 relative there).
SMALL_ANGLE = 0.05
# Taylor coefficients of cosine and sine (1/k!), arctangent and arcsine.
_C2, _C4, _C6, _C8 = 1.0 / 2.0, 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40320.0
_S3, _S5, _S7 = 1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0
_T3, _T5, _T7, _T9, _T11 = 1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0, 1.0 / 11.0
_A3, _A5, _A7, _A9, _A11 = 1.0 / 6.0, 3.0 / 40.0, 5.0 / 112.0, 35.0 / 1152.0, 63.0 / 2816.0


@njit(cache=True, forceinline=True)
def trig(phi: float, theta: float) -> Trig:
    """:data:`Trig` of roll ``phi`` and pitch ``theta`` (rad)."""
    return math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)


@njit(cache=True, forceinline=True)
def _turn(c: float, s: float, step: float, near: bool) -> tuple[float, float, bool]:
    """Cosine and sine of ``x + step`` from those of ``x`` (angle addition), and whether
    ``|step| <= SMALL_ANGLE``. Small steps take the series; larger ones the library,
    unless ``near`` (then the series regardless: no branch, for vector loops)."""
    small = abs(step) <= SMALL_ANGLE
    if small or near:
        q = step * step
        cs = 1.0 - q * (_C2 - q * (_C4 - q * (_C6 - q * _C8)))
        ss = step * (1.0 - q * (_S3 - q * (_S5 - q * _S7)))
    else:
        cs, ss = math.cos(step), math.sin(step)
    return c * cs - s * ss, s * cs + c * ss, small


@njit(cache=True, forceinline=True)
def turned(t: Trig, d_phi: float, d_theta: float, near: bool) -> tuple[Trig, bool]:
    """:data:`Trig` of roll and pitch ``d_phi``, ``d_theta`` (rad) beyond those of ``t``:
    states near each other (a sigma point and its mean, an integrator's stage and its
    start) share their sines and cosines this way, at a few multiplications each, to the
    library's accuracy within a rounding or two. The flag is False only when ``near``
    forced the series on a step beyond :data:`SMALL_ANGLE` (see :func:`_turn`)."""
    cf, sf, small_phi = _turn(t[0], t[1], d_phi, near)
    ct, st, small_theta = _turn(t[2], t[3], d_theta, near)
    return (cf, sf, ct, st), (small_phi and small_theta) or not near


@njit(cache=True, forceinline=True)
def air_terms_near(ur: float, vr: float, wr: float, u0: float, w0: float, alpha0: float,
                   beta0: float, cb0: float, sb0: float, rho: float, kp: KernelParams,
                   ) -> tuple[AirTerms, bool]:
    """:func:`uasfault_env.aerodynamics.air_terms` of ``ur, vr, wr`` (m/s) from a nearby
    air velocity's ``u0, w0`` (m/s), angles ``alpha0, beta0`` and ``cos, sin beta0``:
    alpha and beta as those plus the arctangent and arcsine series of their increments,
    so no library call and no branch. The flag says whether the increments were within
    :data:`SMALL_ANGLE` and ``u0 > 0`` (else the result is not to be used)."""
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    ca, sa, cb, sb, qbar_s, c2v, b2v = air_shape(ur, vr, wr, va, rho, kp)
    # tan(alpha - alpha0) and sin(beta - beta0) by the angle-difference formulas.
    den = u0 * ur + w0 * wr
    z = (u0 * (wr - w0) - w0 * (ur - u0)) / den
    s = sb * cb0 - cb * sb0
    ok = (u0 > 0.0) & (den > 0.0) & (abs(z) <= SMALL_ANGLE) & (abs(s) <= SMALL_ANGLE)
    q = z * z
    alpha = alpha0 + z * (1.0 - q * (_T3 - q * (_T5 - q * (_T7 - q * (_T9 - q * _T11)))))
    q = s * s
    beta = beta0 + s * (1.0 + q * (_A3 + q * (_A5 + q * (_A7 + q * (_A9 + q * _A11)))))
    return (alpha, beta, ca, sa, cb, sb, qbar_s, c2v, b2v), ok


@njit(cache=True, forceinline=True)
def _rate(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, t: Trig,
          air: AirTerms, aileron: float, elevator: float, thrust: float,
          kp: KernelParams) -> Rigid:
    """Time derivative of the 8 rigid-body states ``u v w p q r phi theta`` (``u v w`` the
    air velocity), ``t`` being the trig of ``phi, theta`` and ``air`` the air terms of
    ``u, v, w``."""
    d = body_rates_in(x0, x1, x2, x3, x4, x5, t[0], t[1], t[2], t[3], x0, x2, air, aileron,
                      elevator, thrust, kp)
    return d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]


@njit(cache=True, forceinline=True)
def _stage_air(y0: float, y1: float, y2: float, x0: float, x2: float, air: AirTerms,
               rho: float, kp: KernelParams, near: bool) -> tuple[AirTerms, bool]:
    """Air terms of an integrator stage's ``y0, y1, y2`` (m/s): from the start's ``x0, x2,
    air`` by :func:`air_terms_near` if ``near``, else by the library."""
    if near:
        return air_terms_near(y0, y1, y2, x0, x2, air[0], air[1], air[4], air[5], rho, kp)
    return air_terms(y0, y1, y2, rho, kp), True


def order_key(order: int) -> tuple[int, ...]:
    """The integrator of ``order`` (1 Euler, 2 Heun, 4 RK4) as the kernels take it: a tuple
    of ``order`` zeros, whose length the compiler knows, so that a kernel compiles only
    the integrator it is given (numba prunes the others' branches before typing them)."""
    if order not in (1, 2, 4):
        raise ValueError(f"order must be 1, 2 or 4, got {order!r}")
    return (0,) * order


@njit(cache=True)
def propagate(xa: np.ndarray, own_is_aileron: bool, increment: float, other: float,
              thrust: float, rho: float, dt: float, order: tuple[int, ...],
              kp: KernelParams, out: np.ndarray) -> None:
    """One step of one augmented state ``xa`` (9,) into ``out`` (9,).

    The own surface moves by ``increment`` (rad) at the start of the step, as the
    simulator's servos do (they move, then the plant flies the step with the new
    deflections), and is held over it.

    Args:
        own_is_aileron: whether ``xa[8]`` is the effective aileron (else the elevator).
        increment: the own surface's move over the step (rad), the healthy servo's.
        other: the other effective surface over the step (rad): the other filter's
            estimate plus its increment.
        thrust: measured thrust (N). rho: air density (kg/m^3). dt: step (s).
        order: the integrator as :func:`order_key` of its order: 1 Euler (the paper's
            eq. 27), 2 Heun (explicit trapezoid), 4 classical RK4.
    """
    own = xa[8] + increment
    ail, ele = (own, other) if own_is_aileron else (other, own)
    (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7]) = step_exact(
        xa[0], xa[1], xa[2], xa[3], xa[4], xa[5], xa[6], xa[7], ail, ele, thrust, rho, dt,
        order, kp)
    out[8] = own


@njit(cache=True)
def step_exact(x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, x6: float,
               x7: float, ail: float, ele: float, thrust: float, rho: float, dt: float,
               order: tuple[int, ...], kp: KernelParams) -> Rigid:
    """``u v w p q r phi theta`` one step ``dt`` (s) later by the integrator of ``order``
    (:func:`order_key`), with effective aileron ``ail`` and elevator ``ele`` (rad) held:
    the start's trig and air terms from the library, later stages' by :func:`turned` and
    the library (see :func:`euler_step`)."""
    x, t, air = (x0, x1, x2, x3, x4, x5, x6, x7), trig(x6, x7), air_terms(x0, x1, x2, rho, kp)
    if len(order) == 1:
        return euler_step(x, t, air, ail, ele, thrust, dt, kp)
    if len(order) == 2:
        return heun_step(x, t, air, ail, ele, thrust, rho, dt, kp, False)[0]
    return rk4_step(x, t, air, ail, ele, thrust, rho, dt, kp, False)[0]


# The integrators on scalars (no scratch arrays, so a stage stays in registers). ``t`` and
# ``air`` describe the start: :func:`trig` of ``x6, x7`` and
# :func:`uasfault_env.aerodynamics.air_terms` of ``x0, x1, x2`` at ``rho``. Later stages
# turn ``t`` (:func:`turned`) and take their air terms from the library, or, if ``near``,
# from the start's by :func:`air_terms_near`; the flag returned says whether the series
# held (always True unless ``near``). One function per method, so that a caller compiles
# only the method of its ``order`` (:func:`order_key`).

@njit(cache=True, forceinline=True)
def euler_step(x: Rigid, t: Trig, air: AirTerms, ail: float, ele: float, thrust: float,
               dt: float, kp: KernelParams) -> Rigid:
    """Euler's method (the paper's eq. 27): ``x`` (``u .. theta``) one step ``dt`` (s)
    later."""
    a = _rate(x[0], x[1], x[2], x[3], x[4], x[5], t, air, ail, ele, thrust, kp)
    return (x[0] + dt * a[0], x[1] + dt * a[1], x[2] + dt * a[2], x[3] + dt * a[3],
            x[4] + dt * a[4], x[5] + dt * a[5], x[6] + dt * a[6], x[7] + dt * a[7])


@njit(cache=True, forceinline=True)
def _stage(x: Rigid, t: Trig, air: AirTerms, k: Rigid, c: float, ail: float, ele: float,
           thrust: float, rho: float, kp: KernelParams, near: bool) -> tuple[Rigid, bool]:
    """Rates at a later stage ``x + c k`` of an integrator started at ``x`` (whose trig and
    air terms are ``t``, ``air``), and whether its series held."""
    y0, y1, y2 = x[0] + c * k[0], x[1] + c * k[1], x[2] + c * k[2]
    ty, ok_t = turned(t, c * k[6], c * k[7], near)
    airy, ok_a = _stage_air(y0, y1, y2, x[0], x[2], air, rho, kp, near)
    return _rate(y0, y1, y2, x[3] + c * k[3], x[4] + c * k[4], x[5] + c * k[5], ty, airy, ail,
                 ele, thrust, kp), ok_t & ok_a


@njit(cache=True, forceinline=True)
def heun_step(x: Rigid, t: Trig, air: AirTerms, ail: float, ele: float, thrust: float,
              rho: float, dt: float, kp: KernelParams, near: bool) -> tuple[Rigid, bool]:
    """Heun's method (explicit trapezoid), as :func:`euler_step`."""
    x0, x1, x2, x3, x4, x5, x6, x7 = x
    a = _rate(x0, x1, x2, x3, x4, x5, t, air, ail, ele, thrust, kp)
    b, ok = _stage(x, t, air, a, dt, ail, ele, thrust, rho, kp, near)
    h = 0.5 * dt
    return (x0 + h * (a[0] + b[0]), x1 + h * (a[1] + b[1]), x2 + h * (a[2] + b[2]),
            x3 + h * (a[3] + b[3]), x4 + h * (a[4] + b[4]), x5 + h * (a[5] + b[5]),
            x6 + h * (a[6] + b[6]), x7 + h * (a[7] + b[7])), ok


@njit(cache=True, forceinline=True)
def rk4_step(x: Rigid, t: Trig, air: AirTerms, ail: float, ele: float, thrust: float,
             rho: float, dt: float, kp: KernelParams, near: bool) -> tuple[Rigid, bool]:
    """The classical fourth-order Runge-Kutta method, as :func:`euler_step`."""
    x0, x1, x2, x3, x4, x5, x6, x7 = x
    h = 0.5 * dt
    a = _rate(x0, x1, x2, x3, x4, x5, t, air, ail, ele, thrust, kp)
    b, ok_b = _stage(x, t, air, a, h, ail, ele, thrust, rho, kp, near)
    c, ok_c = _stage(x, t, air, b, h, ail, ele, thrust, rho, kp, near)
    d, ok_d = _stage(x, t, air, c, dt, ail, ele, thrust, rho, kp, near)
    s = dt / 6.0
    y = (x0 + s * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]),
         x1 + s * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1]),
         x2 + s * (a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2]),
         x3 + s * (a[3] + 2.0 * b[3] + 2.0 * c[3] + d[3]),
         x4 + s * (a[4] + 2.0 * b[4] + 2.0 * c[4] + d[4]),
         x5 + s * (a[5] + 2.0 * b[5] + 2.0 * c[5] + d[5]),
         x6 + s * (a[6] + 2.0 * b[6] + 2.0 * c[6] + d[6]),
         x7 + s * (a[7] + 2.0 * b[7] + 2.0 * c[7] + d[7]))
    return y, ok_b & ok_c & ok_d


#: Points a point buffer holds (:func:`propagate_points`): the sigma points of 64 filters.
POINTS = NS * 64
# Fields of a point buffer, each a row of POINTS values (the first ``npt`` in use):
#: the state ``u .. theta`` (8 rows), effective aileron and elevator (rad), thrust (N), air
#: density (kg/m^3);
PT_X, PT_AIL, PT_ELE, PT_THRUST, PT_RHO = 0, 8, 9, 10, 11
#: a nearby state's (the point's filter mean's) ``u, w`` (m/s), alpha, beta (rad),
#: ``cos, sin beta``, then its phi, theta (rad) and :data:`Trig`;
PT_NEAR_AIR, PT_NEAR_TRIG = 12, 18
#: the results: the state one step later (8 rows) and whether the series held (1 or 0).
PT_OUT, PT_HELD = 24, 32
POINT_FIELDS = 33


@njit(cache=True, forceinline=True)
def _near_start(pts: np.ndarray, p: int, kp: KernelParams,
                ) -> tuple[Rigid, Trig, AirTerms, float, float, float, float, bool]:
    """Point ``p``'s state, its trig and air terms by the series from its nearby state's
    (:func:`turned`, :func:`air_terms_near`), its inputs (aileron, elevator, thrust, air
    density), and whether the series held."""
    n = POINTS
    x = (pts[p], pts[n + p], pts[2 * n + p], pts[3 * n + p], pts[4 * n + p], pts[5 * n + p],
         pts[6 * n + p], pts[7 * n + p])
    g = PT_NEAR_AIR * n + p
    air, ok_air = air_terms_near(x[0], x[1], x[2], pts[g], pts[g + n], pts[g + 2 * n],
                                 pts[g + 3 * n], pts[g + 4 * n], pts[g + 5 * n],
                                 pts[PT_RHO * n + p], kp)
    g = PT_NEAR_TRIG * n + p
    t, ok_trig = turned((pts[g + 2 * n], pts[g + 3 * n], pts[g + 4 * n], pts[g + 5 * n]),
                        x[6] - pts[g], x[7] - pts[g + n], True)
    return (x, t, air, pts[PT_AIL * n + p], pts[PT_ELE * n + p], pts[PT_THRUST * n + p],
            pts[PT_RHO * n + p], ok_air & ok_trig)


@njit(cache=True, forceinline=True)
def _store(pts: np.ndarray, p: int, y: Rigid, held: bool) -> None:
    """Point ``p``'s result ``y`` and whether its series held."""
    n = POINTS
    g = PT_OUT * n + p
    (pts[g], pts[g + n], pts[g + 2 * n], pts[g + 3 * n], pts[g + 4 * n], pts[g + 5 * n],
     pts[g + 6 * n], pts[g + 7 * n]) = y
    pts[PT_HELD * n + p] = 1.0 if held else 0.0


@njit(cache=True, error_model="numpy")
def propagate_points(pts: np.ndarray, npt: int, dt: float, order: tuple[int, ...],
                     kp: KernelParams) -> int:
    """:func:`step_exact` of the first ``npt`` points (at most :data:`POINTS`) of the point
    buffer ``pts`` (``POINT_FIELDS * POINTS``,): row ``f`` of the ``PT_*`` fields is
    ``pts[f * POINTS:(f + 1) * POINTS]``.

    Each point's roll and pitch trig and air terms come from its nearby state's by the
    series (:func:`turned`, :func:`air_terms_near`): branch-free arithmetic whose loop over
    the points compiles to vector instructions (the rows' offsets are constants, so the
    compiler sees that they do not overlap). Points where a series did not hold are redone
    by :func:`step_exact`; returns how many. ``order``: :func:`order_key`.
    """
    if len(order) == 1:
        for p in range(npt):
            x, t, air, ail, ele, thrust, _, held = _near_start(pts, p, kp)
            _store(pts, p, euler_step(x, t, air, ail, ele, thrust, dt, kp), held)
    elif len(order) == 2:
        for p in range(npt):
            x, t, air, ail, ele, thrust, rho, held = _near_start(pts, p, kp)
            y, ok = heun_step(x, t, air, ail, ele, thrust, rho, dt, kp, True)
            _store(pts, p, y, held & ok)
    else:
        for p in range(npt):
            x, t, air, ail, ele, thrust, rho, held = _near_start(pts, p, kp)
            y, ok = rk4_step(x, t, air, ail, ele, thrust, rho, dt, kp, True)
            _store(pts, p, y, held & ok)
    n = POINTS
    redone = 0
    for p in range(npt):
        if pts[PT_HELD * n + p] == 0.0:
            redone += 1
            _store(pts, p, step_exact(
                pts[p], pts[n + p], pts[2 * n + p], pts[3 * n + p], pts[4 * n + p],
                pts[5 * n + p], pts[6 * n + p], pts[7 * n + p], pts[PT_AIL * n + p],
                pts[PT_ELE * n + p], pts[PT_THRUST * n + p], pts[PT_RHO * n + p], dt, order,
                kp), False)
    return redone


@njit(cache=True)
def measure(xa: np.ndarray, out: np.ndarray) -> None:
    """Predicted measurement (8,) of one augmented state (9,)."""
    for j in range(STATE_CHANNELS):
        out[j] = xa[FIRST_MEASURED + j]
    out[STATE_CHANNELS], out[STATE_CHANNELS + 1], out[STATE_CHANNELS + 2] = air_data(
        xa[0], xa[1], xa[2])
