"""One compiled call per bank step: inputs, predict, update and adaptive noise of all filters.

The bank's ``"batched"`` engine. It composes the UKF engine's lane-wise kernels
(:mod:`detectors.ukf_lanes`: sigma points with Cholesky repair, unscented transform,
update; the filters of several aircraft side by side in SIMD lanes) with the process and
measurement models of :mod:`detectors.process_model`, so no Python runs between the stages
and the per-step cost is that of the arithmetic. Filters ``2i`` and ``2i + 1`` belong to
aircraft ``i``; chunks of aircraft can run in parallel threads.

Compilation: the group sizes, the integrator and the threaded kernel each compile apart,
and a bank compiles only those it uses: its :func:`group_widths` (a size given as None is
pruned before typing), its :func:`detectors.process_model.order_key`, and
:func:`bank_parallel` only from two chunks on. Each caller links the compiled code of its
callees and optimises it again, so the call chain is kept short, and a single aircraft's
step (:func:`detectors.wrappers._single_step`) and :func:`bank_range` call
:func:`group_step`, and the threaded kernel :func:`bank_parallel` calls
:func:`bank_range`, at its address (:func:`call_compiled`), compiled once, rather than
linked.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import njit, prange
from numba.core import cgutils, types
from numba.extending import intrinsic

from detectors import ukf_lanes as lanes
from detectors.layout import ALTITUDE, INPUT_INCREMENT, INPUT_SUSPECT, THRUST
from detectors.process_model import (
    AIR_CHANNELS,
    DELTA,
    DIM_X,
    DIM_Z,
    FIRST_MEASURED,
    NS,
    POINT_FIELDS,
    POINTS,
    PT_AIL,
    PT_ELE,
    PT_OUT,
    PT_THRUST,
    PT_X,
    SAMPLE_FIRST,
    propagate_points,
    trig,
)
from detectors.ukf import REPAIR_ABS_FLOOR, REPAIR_REL_FLOOR
from uasfault_env.aerodynamics import air_data, air_terms
from uasfault_env.atmosphere import isa
from uasfault_env.params import KernelParams

#: Aircraft per parallel work item.
_CHUNK = 128
#: From this many aircraft on (two work items), the bank runs in parallel threads.
PARALLEL_MIN_AIRCRAFT = _CHUNK + 1
#: Aircraft whose filters share SIMD lanes: large groups, then small ones, then one by one
#: (see :mod:`detectors.ukf_lanes`). The lane loops of a large group compile to vector
#: loops, those of a small group or one aircraft are unrolled; each size compiles apart,
#: so a bank compiles only the sizes its groups have (:func:`group_widths`).
_LARGE, _SMALL = 32, 8
assert NS * 2 * _LARGE <= POINTS, "a large group's sigma points fill a point buffer"
#: Lane-count tuples of the group sizes, or None for a size that no group has.
Widths = tuple[tuple[int, ...] | None, tuple[int, ...] | None, tuple[int, ...] | None]
#: Where :func:`group_step` is compiled for the large, small and lone groups and the
#: numbers that name its argument types (:func:`group_step_addresses`).
GroupSteps = tuple[int, int, int, int, int, int]
#: Rows of the per-filter inputs of the process model (see :func:`_propagate_sigmas`).
_NEAR_ROWS = 15
#: States whose random walk acts at the start of a step, before the sigma points are
#: drawn (the air velocity, which a gust moves, and the surface, which the servo moves,
#: change before the simulator flies the step); the others' noise is added after the
#: unscented transform, as filterpy adds Q.
PRE_STEP = (0, 1, 2, DELTA)
#: Per-filter state of the gust noise's estimate (:func:`gust_variances`).
GUST_WIDTH = 4


@njit(cache=True)
def surface_variance(nis: float, adapt: np.ndarray, suspect: bool) -> float:
    """Surface random-walk variance (rad^2) after a squared normalised innovation ``nis``.

    ``adapt`` is ``q_min^2, q_max^2, nis_low, nis_high, q_suspect^2``: the variance rises
    linearly from its floor at ``nis_low`` to ``q_max^2`` at ``nis_high``; the floor is
    ``q_min^2``, or ``q_suspect^2`` for a ``suspect`` surface (see ``UKFBank.step``).
    """
    w = min(max((nis - adapt[2]) / (adapt[3] - adapt[2]), 0.0), 1.0)
    return (1.0 - w) * (adapt[4] if suspect else adapt[0]) + w * adapt[1]


@njit(cache=True)
def input_noise(own_is_aileron: bool, other_variance: float, u: float, v: float, w: float,
                rho: float, dt: float, kp: KernelParams, q: np.ndarray) -> None:
    """Add to a filter's post-step noise ``q`` (its diagonal, n) the spread that its input,
    the other filter's surface estimate of variance ``other_variance`` (rad^2), puts on the
    rates that surface drives over a step of ``dt`` (s): roll and yaw rate for the
    aileron (UKF2's input), pitch rate for the elevator (UKF1's). Sensitivities from the
    moment coefficients at the dynamic pressure of the air velocity ``u, v, w`` (m/s) at
    density ``rho``; without it a filter would take a suspect surface's estimate for the
    truth."""
    qbar_s = 0.5 * rho * (u * u + v * v + w * w) * kp.S
    if own_is_aileron:  # the input is the elevator
        q[4] += (dt * kp.k7 * qbar_s * kp.c * kp.cm_de) ** 2 * other_variance
    else:  # the input is the aileron
        roll = qbar_s * kp.b * (kp.k3 * kp.cl_da + kp.k4 * kp.cn_da)
        yaw = qbar_s * kp.b * (kp.k4 * kp.cl_da + kp.k9 * kp.cn_da)
        q[3] += (dt * roll) ** 2 * other_variance
        q[5] += (dt * yaw) ** 2 * other_variance


@njit(cache=True)
def measured_air_velocity(airspeed: float, alpha: float,
                          beta: float) -> tuple[float, float, float]:
    """Body-axis air velocity (m/s) of the measured airspeed (m/s), alpha and sideslip."""
    cb = math.cos(beta)
    return (airspeed * math.cos(alpha) * cb, airspeed * math.sin(beta),
            airspeed * math.sin(alpha) * cb)


@njit(cache=True)
def gust_variances(z: np.ndarray, x_prior: np.ndarray, x_start: np.ndarray, lane: int,
                   R: np.ndarray, q: np.ndarray, gust: np.ndarray, gain: float,
                   floor: float) -> None:
    """Update one filter's air-velocity random-walk variances ``q[0:3]`` (m^2/s^2 per step:
    u, v, w) from its sample's air data (see ``UKFBank.step``).

    ``z`` (m, B): the lanes' measurements; ``x_prior`` (n, B): their priors; ``x_start``
    (n,): the filter's state at the start of the step; ``R`` (m, m) the measurement noise;
    ``gust`` (4,): the running powers (m^2/s^2) of v and w, then the previous sample's
    measured air velocity v and w (m/s), updated in place. Per axis (v, w), the
    measured air velocity's change over the step, less the filter's predicted change, is
    the gust's change plus two samples' noise: its mean square (over ``1 / gain``
    samples) less twice the noise's variance estimates the gust's power. The three axes
    take the mean of v's and w's (in the MIL-F-8785C model the gusts' changes over a
    sample have about the same power on every axis at these heights; pooling halves the
    estimate's noise, and the airspeed's noise hides u's own).
    """
    va = z[DIM_Z - 3, lane]
    _, v, w = measured_air_velocity(va, z[DIM_Z - 2, lane], z[DIM_Z - 1, lane])
    noise_v = va * va * R[DIM_Z - 1, DIM_Z - 1]  # sideslip's noise, in m^2/s^2
    noise_w = va * va * R[DIM_Z - 2, DIM_Z - 2]  # alpha's
    dv = (v - gust[2]) - (x_prior[1, lane] - x_start[1])
    dw = (w - gust[3]) - (x_prior[2, lane] - x_start[2])
    gust[0] += gain * (dv * dv - 2.0 * noise_v - gust[0])
    gust[1] += gain * (dw * dw - 2.0 * noise_w - gust[1])
    gust[2], gust[3] = v, w
    pooled = max(0.5 * (gust[0] + gust[1]), floor)
    q[0] = q[1] = q[2] = pooled


@njit(cache=True, forceinline=True)
def _carve(flat: np.ndarray, shape: tuple[int, ...]) -> tuple[Any, Any]:
    """The view of the start of ``flat`` with ``shape``, and the rest of ``flat``."""
    size = 1
    for extent in shape:
        size *= extent
    return flat[:size].reshape(shape), flat[size:]


@njit(cache=True)
def group_buffers(B: int) -> tuple[Any, ...]:
    """Lane buffers of :func:`group_step` for up to ``B`` filters (filter index last):
    states, covariances, factors, sigma points and the update's scratch, as views of one
    allocation (not initialised: every kernel writes what it reads, the factors' upper
    triangles are never read). Straight-line code rather than a typed list of views, which
    would be built anew at every call."""
    # int(): plain integers rather than literals, so that _carve compiles once per rank.
    n, ns, m, t, B = int(DIM_X), int(NS), int(DIM_Z), int(AIR_CHANNELS), int(B)
    rows = int(_NEAR_ROWS)
    flat = np.empty(B * (3 * n + 3 * n * n + 3 * m + 2 * m * m + m * n + ns * (3 * n + 2 * t)
                         + t * n + m + 1 + rows))
    xl, rest = _carve(flat, (n, B))
    x_prior, rest = _carve(rest, (n, B))
    zp, rest = _carve(rest, (m, B))
    z, rest = _carve(rest, (m, B))
    y, rest = _carve(rest, (m, B))
    Pl, rest = _carve(rest, (n, n, B))
    P_prior, rest = _carve(rest, (n, n, B))
    Ql, rest = _carve(rest, (n, B))
    Lx, rest = _carve(rest, (n, n, B))
    S, rest = _carve(rest, (m, m, B))
    sig, rest = _carve(rest, (ns, n, B))
    sig_f, rest = _carve(rest, (ns, n, B))
    sig_air, rest = _carve(rest, (ns, t, B))
    d, rest = _carve(rest, (n, ns, B))
    dz, rest = _carve(rest, (t, ns, B))
    dd, rest = _carve(rest, (t, n, B))
    pxzT, rest = _carve(rest, (m, n, B))
    L, rest = _carve(rest, (m, m, B))
    u, rest = _carve(rest, (m, B))
    s, rest = _carve(rest, (B,))
    near, _ = _carve(rest, (rows, B))
    return (xl, x_prior, zp, z, y, Pl, P_prior, Ql, Lx, S, sig, sig_f, sig_air, d,
            (dz, dd, pxzT, L, u), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.bool_), s,
            near, np.empty(POINT_FIELDS * POINTS))


@njit(cache=True)
def _propagate_sigmas(g_lo: int, width: tuple[int, ...], meas: np.ndarray, inputs: np.ndarray,
                      dt: float, order: tuple[int, ...], kp: KernelParams, xl: np.ndarray,
                      sig: np.ndarray, sig_f: np.ndarray, near: np.ndarray,
                      pts: np.ndarray) -> None:
    """The process model of the group's sigma points ``sig`` into ``sig_f`` (both (S, n,
    B)), all at once by :func:`detectors.process_model.propagate_points`.

    Each filter's mean (sigma point 0) is the nearby state whose trig and air terms (from
    the library) the others' are turned from; its other surface is the other filter's
    latest estimate (paper Fig. 1). Both surfaces move by their increments (``inputs``
    (N, 4), :data:`detectors.layout.SURFACE_INPUTS`) at the start of the step (see
    :func:`detectors.process_model.propagate`). ``near`` (15, B) and ``pts`` are scratch.
    """
    nl = len(width)
    n = POINTS
    for f in range(0, nl, 2):
        i = g_lo + f // 2
        thrust = meas[i, THRUST]
        rho = isa(meas[i, ALTITUDE])[2]
        for lane in (f, f + 1):
            u0, v0, w0 = sig[0, 0, lane], sig[0, 1, lane], sig[0, 2, lane]
            air0 = air_terms(u0, v0, w0, rho, kp)
            phi0, theta0 = sig[0, 6, lane], sig[0, 7, lane]
            cf0, sf0, ct0, st0 = trig(phi0, theta0)
            other = 2 * f + 1 - lane
            (near[0, lane], near[1, lane], near[2, lane], near[3, lane], near[4, lane],
             near[5, lane], near[6, lane], near[7, lane], near[8, lane], near[9, lane],
             near[10, lane], near[11, lane], near[12, lane], near[13, lane],
             near[14, lane]) = (xl[DELTA, other] + inputs[i, INPUT_INCREMENT + other - f],
                                thrust, rho, u0, w0, air0[0], air0[1], air0[4], air0[5],
                                phi0, theta0, cf0, sf0, ct0, st0)
    # Lanes innermost: these copies compile to vector loops.
    for k in range(NS):
        b = k * nl
        for j in range(DELTA):
            for lane in range(nl):
                pts[(PT_X + j) * n + b + lane] = sig[k, j, lane]
        for lane in range(nl):
            own = sig[k, DELTA, lane] + inputs[g_lo + lane // 2, INPUT_INCREMENT + lane % 2]
            other = near[0, lane]
            first = lane % 2 == 0  # UKF1: its own surface is the aileron
            pts[PT_AIL * n + b + lane] = own if first else other
            pts[PT_ELE * n + b + lane] = other if first else own
        for r in range(PT_OUT - PT_THRUST):  # thrust, rho and the nearby state
            for lane in range(nl):
                pts[(PT_THRUST + r) * n + b + lane] = near[1 + r, lane]
    propagate_points(pts, NS * nl, dt, order, kp)
    for k in range(NS):
        b = k * nl
        for j in range(DELTA):
            for lane in range(nl):
                sig_f[k, j, lane] = pts[(PT_OUT + j) * n + b + lane]
        for lane in range(nl):
            sig_f[k, DELTA, lane] = (sig[k, DELTA, lane]
                                     + inputs[g_lo + lane // 2, INPUT_INCREMENT + lane % 2])


@njit(cache=True)
def group_step(g_lo: int, width: tuple[int, ...], meas: np.ndarray, inputs: np.ndarray,
               order: tuple[int, ...], kp_record: np.ndarray, consts: np.ndarray, R: np.ndarray,
               store: np.ndarray, repairs: np.ndarray, buffers: tuple[Any, ...]) -> int:
    """One sample for the ``len(width)`` filters from aircraft ``g_lo`` on, in lanes
    (``buffers``: :func:`group_buffers` of at least as many); returns the repairs made.
    The other arguments are :func:`bank_range`'s."""
    dt, scale, adapt, gust, Wm, Wc = _constants(consts)
    x, P, Q, gusts, hat, std = store_views(store, meas.shape[0])
    kp = kp_record[0]
    R0 = R[0]
    (xl, x_prior, zp, z, y, Pl, P_prior, Ql, Lx, S, sig, sig_f, sig_air, d, scratch, reps,
     failed, s, near, pts) = buffers
    nl = len(width)
    n, ns, m = xl.shape[0], sig.shape[0], zp.shape[0]
    a = 2 * g_lo
    for lane in range(nl):
        reps[lane] = 0
    for j in range(n):  # lanes innermost: the lane buffers are written in order
        for lane in range(nl):
            xl[j, lane] = x[a + lane, j]
            Ql[j, lane] = Q[a + lane, j]
        for k in range(n):
            for lane in range(nl):
                Pl[j, k, lane] = P[a + lane, j, k]
    # The random walks that act at the start of the step (PRE_STEP), before the draw.
    for j in PRE_STEP:
        for lane in range(nl):
            Pl[j, j, lane] += Ql[j, lane]
            Ql[j, lane] = 0.0
    total = lanes.draw(xl, Pl, scale, Lx, sig, width, reps, REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR,
                       failed, s)
    for f in range(0, nl, 2):
        i = g_lo + f // 2
        for j in range(m):
            z[j, f] = meas[i, SAMPLE_FIRST + j]
            z[j, f + 1] = meas[i, SAMPLE_FIRST + j]
    _propagate_sigmas(g_lo, width, meas, inputs, dt, order, kp, xl, sig, sig_f, near, pts)
    for lane in range(nl):
        other = a + (lane ^ 1)
        input_noise(lane % 2 == 0, P[other, DELTA, DELTA] + Q[other, DELTA], xl[0, lane],
                    xl[1, lane], xl[2, lane], near[2, lane], dt, kp, Ql[:, lane])
    lanes.predict(sig_f, Wm, Wc, Ql, x_prior, P_prior, d, width)
    total += lanes.factor_or_repair(P_prior, scale, Lx, width, reps, REPAIR_REL_FLOOR,
                                    REPAIR_ABS_FLOOR, failed, s)
    lanes.write_sigmas(x_prior, Lx, sig, width)
    # The measurement's first channels are states themselves (eq. 47), whose statistics
    # the update takes from P; only the air data are computed per sigma point. Sigma points
    # along the covariance factor's columns 4-9 share the mean's u, v, w (the factor is
    # lower triangular), hence its air data.
    for lane in range(nl):
        u0, v0, w0 = sig[0, 0, lane], sig[0, 1, lane], sig[0, 2, lane]
        va, alpha, beta = air_data(u0, v0, w0)
        for k in range(ns):
            if sig[k, 0, lane] != u0 or sig[k, 1, lane] != v0 or sig[k, 2, lane] != w0:
                va_k, alpha_k, beta_k = air_data(sig[k, 0, lane], sig[k, 1, lane],
                                                 sig[k, 2, lane])
            else:
                va_k, alpha_k, beta_k = va, alpha, beta
            sig_air[k, 0, lane], sig_air[k, 1, lane], sig_air[k, 2, lane] = (va_k, alpha_k,
                                                                               beta_k)
    total += lanes.update_state_head(x_prior, P_prior, Lx, sig_air, z, R0, Wm, Wc, xl, Pl, zp,
                                     S, y, width, FIRST_MEASURED, reps, REPAIR_REL_FLOOR,
                                     REPAIR_ABS_FLOOR, scratch, failed, s)
    for lane in range(nl):
        b = a + lane
        # Innovation-adaptive random walks (see UKFBank.step): the surface's from its key
        # rate (roll rate, channel 0, for UKF1; pitch rate, channel 1, for UKF2), the air
        # velocity's from the air data.
        key = lane % 2
        suspect = inputs[g_lo + lane // 2, INPUT_SUSPECT + lane % 2] != 0.0
        Q[b, DELTA] = surface_variance(y[key, lane] ** 2 / S[key, key, lane], adapt, suspect)
        gust_variances(z, x_prior, x[b], lane, R0, Q[b], gusts[b], gust[0], gust[1])
        repairs[b] += reps[lane]
        hat[g_lo + lane // 2, lane % 2] = xl[DELTA, lane]
        std[g_lo + lane // 2, lane % 2] = math.sqrt(Pl[DELTA, DELTA, lane])
        for j in range(n):
            x[b, j] = xl[j, lane]
            for k in range(n):
                P[b, j, k] = Pl[j, k, lane]
    return total


def _types_key(argtypes: Sequence[Any]) -> int:
    """A number that names the numba argument types ``argtypes`` (the same in every
    process)."""
    text = "|".join(str(t) for t in argtypes).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:7], "little")


def compiled_address(kernel: Any, args: Sequence[Any]) -> tuple[int, int]:
    """Where the kernel ``kernel`` (a dispatcher whose result is an int64, such as
    :func:`group_step` or :func:`bank_range`) compiled for the types of ``args`` (its
    arguments) is, and the number that names those types: the two last arguments of a
    caller that calls it through :func:`call_compiled`. Compiles it (or loads it from the
    cache) if needed."""
    signature = tuple(numba.typeof(a) for a in args)
    kernel.compile(signature)
    compiled: Any = kernel.overloads[signature]
    return (compiled.library.get_pointer_to_function(compiled.fndesc.llvm_func_name),
            _types_key(signature))


def _call_compiled(typingctx: Any, address: Any, key: Any, args: Any) -> Any:
    """``call_compiled(address, key, args)`` in a kernel: ``kernel(*args)`` called at
    ``address`` (:func:`compiled_address` of the kernel) instead of linked, so that the
    caller does not carry its own copy of the kernel, which numba would optimise and
    generate machine code for again. The kernel returns an int64. ``key`` must name the
    types of ``args``: a caller compiled for other types raises a ValueError rather than
    calling."""
    argtypes = tuple(types.unliteral(t) for t in args.types)
    expected = _types_key(argtypes)

    def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
        at, got, packed = llargs
        mismatch = builder.icmp_signed("!=", got, ir.Constant(got.type, expected))
        with cgutils.if_unlikely(builder, mismatch):
            context.call_conv.return_user_exc(
                builder, ValueError, ("call_compiled: the address is a kernel's for other "
                                      "argument types",))
        values = [context.cast(builder, builder.extract_value(packed, i), args.types[i], t)
                  for i, t in enumerate(argtypes)]
        function = context.call_conv.get_function_type(types.int64, argtypes)
        callee = builder.inttoptr(at, function.as_pointer())
        status, result = context.call_conv.call_function(builder, callee, types.int64,
                                                         argtypes, values)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return result

    return types.int64(address, key, args), codegen


call_compiled: Any = intrinsic(_call_compiled)


def group_widths(num: int) -> Widths:
    """The lane-count tuples (``len``: filters per group) of the large groups, the small
    ones and the lone aircraft that :func:`bank_range` steps ``num`` aircraft in, over
    all of them or in chunks of :data:`_CHUNK` (a multiple of :data:`_LARGE`, itself one
    of :data:`_SMALL`, so the chunks have no other sizes); None for a size no group has."""
    return ((0,) * (2 * _LARGE) if num >= _LARGE else None,
            (0,) * (2 * _SMALL) if num % _LARGE >= _SMALL else None,
            (0, 0) if num % _SMALL else None)


def store_size(num: int) -> int:
    """Length of the buffer of :func:`store_views` for ``num`` aircraft."""
    return 2 * num * (2 * DIM_X + DIM_X * DIM_X + GUST_WIDTH) + 4 * num


@njit(cache=True)
def store_views(store: np.ndarray, num: int) -> tuple[Any, Any, Any, Any, Any, Any]:
    """The bank's per-aircraft arrays as views of one buffer (``store_size(num)``,): the
    filters' states x (2N, 9), covariances P (2N, 9, 9), process noise Q (2N, 9: the
    diagonal; the bank's Q is diagonal) and gust state (2N, 4: see :func:`gust_variances`),
    then the read-outs hat and
    std (N, 2). One buffer is one argument of the compiled step (each argument costs its
    share of a call)."""
    nb = 2 * num
    a, b, c = nb * DIM_X, nb * DIM_X * (1 + DIM_X), nb * DIM_X * (2 + DIM_X)
    e = c + GUST_WIDTH * nb
    return (store[:a].reshape((nb, DIM_X)), store[a:b].reshape((nb, DIM_X, DIM_X)),
            store[b:c].reshape((nb, DIM_X)), store[c:e].reshape((nb, GUST_WIDTH)),
            store[e:e + 2 * num].reshape((num, 2)),
            store[e + 2 * num:e + 4 * num].reshape((num, 2)))


def pack_constants(dt: float, scale: float, adapt: np.ndarray, gust: np.ndarray,
                   Wm: np.ndarray, Wc: np.ndarray) -> np.ndarray:
    """The step's constants in one array, as :func:`_constants` reads them."""
    return np.concatenate(([dt, scale], adapt, gust, Wm, Wc))


@njit(cache=True)
def _constants(consts: np.ndarray) -> tuple[float, float, Any, Any, Any, Any]:
    """``dt, scale, adapt, gust, Wm, Wc`` from :func:`pack_constants`'s array."""
    ns = (consts.shape[0] - 9) // 2
    return (consts[0], consts[1], consts[2:7], consts[7:9], consts[9:9 + ns],
            consts[9 + ns:])


@njit(cache=True)
def bank_range(lo: int, hi: int, meas: np.ndarray, inputs: np.ndarray, order: tuple[int, ...],
               large: tuple[int, ...] | None, small: tuple[int, ...] | None,
               pair: tuple[int, ...] | None, kp_record: np.ndarray, consts: np.ndarray,
               R: np.ndarray, store: np.ndarray, repairs: np.ndarray,
               steps: GroupSteps) -> int:
    """Advance the filters of aircraft ``lo..hi-1`` by one sample, in this thread; returns
    the repairs made. The bank's serial kernel (``lo, hi = 0, N``).

    Args:
        meas: (N, 13) sensor samples. inputs: (N, 4) the surfaces' increments over the step
            (rad: effective aileron, elevator), then whether each is suspect (1.0: its
            random walk's floor is the suspect one): :data:`detectors.layout.SURFACE_INPUTS`.
        order: the integrator (:func:`detectors.process_model.order_key`).
        large, small, pair: :func:`group_widths` of the bank. The aircraft go in groups
            of :data:`_LARGE` while they fill one, then of :data:`_SMALL`, then one by
            one, each size only if its width is given (a size that is None does not
            compile).
        kp_record: the airframe as :func:`uasfault_env.params.kernel_record`.
        consts: :func:`pack_constants`. R: (1, 8, 8) measurement noise.
        store: the filters and read-outs (:func:`store_views`), updated in place.
        repairs: (2N,) counts of covariance repairs.
        steps: where :func:`group_step` is compiled for the large, small and lone groups
            and the numbers that name its argument types, ``(large_at, large_key,
            small_at, small_key, pair_at, pair_key)`` (:func:`group_step_addresses`): it
            is called there (:func:`call_compiled`), not linked.

    A group's filters are copied into SIMD lanes (:mod:`detectors.ukf_lanes`) and back.
    The sigma points and the other per-step quantities live only in this call (one set of
    buffers for all groups), so the memory kept per aircraft is its filters' state.
    """
    buffers = group_buffers(2 * min(_LARGE, hi - lo))
    total = 0
    g_lo = lo
    if large is not None:
        while g_lo + _LARGE <= hi:
            total += call_compiled(steps[0], steps[1], (
                g_lo, large, meas, inputs, order, kp_record, consts, R, store, repairs,
                buffers))
            g_lo += _LARGE
    if small is not None:
        while g_lo + _SMALL <= hi:
            total += call_compiled(steps[2], steps[3], (
                g_lo, small, meas, inputs, order, kp_record, consts, R, store, repairs,
                buffers))
            g_lo += _SMALL
    if pair is not None:
        for i in range(g_lo, hi):
            total += call_compiled(steps[4], steps[5], (
                i, pair, meas, inputs, order, kp_record, consts, R, store, repairs, buffers))
    return total


def group_step_addresses(meas: np.ndarray, inputs: np.ndarray, order: tuple[int, ...],
                         large: tuple[int, ...] | None, small: tuple[int, ...] | None,
                         pair: tuple[int, ...] | None, kp_record: np.ndarray,
                         consts: np.ndarray, R: np.ndarray, store: np.ndarray,
                         repairs: np.ndarray) -> GroupSteps:
    """:func:`bank_range`'s ``steps`` for these of its arguments: :func:`compiled_address`
    of :func:`group_step` for each group width that is given, (0, 0) for one that is None.
    Compiles those versions of :func:`group_step` (or loads them from the cache)."""
    buffers = group_buffers(2)
    found: list[int] = []
    for width in (large, small, pair):
        found.extend((0, 0) if width is None else compiled_address(group_step, (
            0, width, meas, inputs, order, kp_record, consts, R, store, repairs, buffers)))
    at_large, key_large, at_small, key_small, at_pair, key_pair = found
    return at_large, key_large, at_small, key_small, at_pair, key_pair


@njit(cache=True, parallel=True)
def bank_parallel(lo: int, hi: int, meas: np.ndarray, inputs: np.ndarray,
                  order: tuple[int, ...], large: tuple[int, ...] | None,
                  small: tuple[int, ...] | None, pair: tuple[int, ...] | None,
                  kp_record: np.ndarray, consts: np.ndarray, R: np.ndarray, store: np.ndarray,
                  repairs: np.ndarray, steps: GroupSteps,
                  range_at: int, range_key: int) -> int:
    """:func:`bank_range` over chunks of :data:`_CHUNK` aircraft in parallel threads (same
    results), called at ``range_at`` (:func:`compiled_address` of :func:`bank_range` for
    these arguments; ``range_key`` names their types: for others, the threads' ValueError
    comes out as the cause of a SystemError)."""
    chunks = (hi - lo + _CHUNK - 1) // _CHUNK
    total = 0
    for c in prange(chunks):
        start = lo + c * _CHUNK
        total += call_compiled(range_at, range_key, (
            start, min(hi, start + _CHUNK), meas, inputs, order, large, small, pair, kp_record,
            consts, R, store, repairs, steps))
    return total
