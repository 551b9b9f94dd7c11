"""The UKF engine's steps for a group of filters side by side, one filter per SIMD lane.

The kernels of :mod:`detectors.ukf` take one filter at a time: its 9 x 9 Cholesky
factor, unscented transform and update are short dependent chains of scalar operations.
Here the filters of a group are laid out *lane-wise*, the filter index last (a state
vector is ``(n, B)``, a covariance ``(n, n, B)``, sigma points ``(S, n, B)``), and each
step's every operation runs as a loop over the lanes: the same arithmetic, in the same
order for every filter. The lanes in use are ``0..nl-1``, ``nl = len(width)`` for a tuple
``width`` passed to every kernel, so the lane count is known when the kernel compiles:
long lane loops (64 lanes) become vector loops, several filters per instruction; short
ones (16 or 2) are unrolled, which spares the cost of a loop whose count is known only at
run time (the compiler cannot vectorise them: it cannot prove that the arrays do not
overlap). Per filter, the results are those of the one-filter kernels up to rounding; they
do not depend on how many filters share a group.

A covariance whose factorisation fails in some lane is repaired for that lane alone by the
one-filter path (:func:`detectors.ukf._factor_or_repair`) and counted.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from detectors.ukf import _factor_or_repair

# FMA contraction only. No reassociation: each lane's sums keep their order, so a filter's
# results do not depend on the number of lanes it shares a group with.
_FASTMATH = {"contract"}


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def cholesky(A: Any, scale: float, L: Any, width: Any, failed: Any, s: Any) -> bool:
    """Lower Cholesky factors of ``scale * A`` (n, n, B) into ``L``, lanes ``0..len(width)-1``.

    Reads A's lower triangle. A lane whose pivot is not strictly positive (or NaN) is
    marked in ``failed`` (B,) and finished with a unit pivot (its factor is garbage);
    returns whether any lane failed. ``s`` is (B,) scratch.
    """
    nl = len(width)
    n = A.shape[0]
    any_failed = False
    for j in range(n):
        for lane in range(nl):
            s[lane] = scale * A[j, j, lane]
        for k in range(j):
            for lane in range(nl):
                s[lane] -= L[j, k, lane] * L[j, k, lane]
        for lane in range(nl):
            good = s[lane] > 0.0  # also False for NaN
            failed[lane] |= not good
            L[j, j, lane] = math.sqrt(s[lane] if good else 1.0)
        for i in range(j + 1, n):
            for lane in range(nl):
                s[lane] = scale * A[i, j, lane]
            for k in range(j):
                for lane in range(nl):
                    s[lane] -= L[i, k, lane] * L[j, k, lane]
            for lane in range(nl):
                L[i, j, lane] = s[lane] / L[j, j, lane]
    for lane in range(nl):
        any_failed |= failed[lane]
    return any_failed


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def factor_or_repair(A: Any, scale: float, L: Any, width: Any, repairs: Any, rel: float,
                     ab: float, failed: Any, s: Any) -> int:
    """:func:`cholesky`, then the lanes that failed repaired (A in place) and refactored by
    the one-filter path; adds 1 to ``repairs`` (B,) per repaired lane, returns the count."""
    nl = len(width)
    for lane in range(nl):
        failed[lane] = False
    if not cholesky(A, scale, L, width, failed, s):
        return 0
    n = A.shape[0]
    a1 = np.empty((n, n))
    l1 = np.zeros((n, n))
    total = 0
    for lane in range(nl):
        if not failed[lane]:
            continue
        for i in range(n):
            for j in range(n):
                a1[i, j] = A[i, j, lane]
        r = _factor_or_repair(a1, scale, l1, rel, ab)
        repairs[lane] += r
        total += r
        for i in range(n):
            for j in range(n):
                A[i, j, lane] = a1[i, j]
                L[i, j, lane] = l1[i, j] if j <= i else 0.0
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def symmetrise(A: Any, width: Any) -> None:
    """Replace ``A`` (n, n, B) by ``(A + A^T) / 2`` in lanes ``0..len(width)-1``."""
    nl = len(width)
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            for lane in range(nl):
                m = 0.5 * (A[i, j, lane] + A[j, i, lane])
                A[i, j, lane] = m
                A[j, i, lane] = m


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def write_sigmas(x: Any, L: Any, out: Any, width: Any) -> None:
    """filterpy's ordering: ``out[0] = x``, ``out[k+1] = x + L[:, k]``,
    ``out[n+k+1] = x - L[:, k]``; x (n, B), L (n, n, B) lower, out (2n+1, n, B)."""
    nl = len(width)
    n = x.shape[0]
    for j in range(n):
        for lane in range(nl):
            out[0, j, lane] = x[j, lane]
    for k in range(n):
        for j in range(k):  # L is lower triangular: L[j, k] = 0 for j < k
            for lane in range(nl):
                out[k + 1, j, lane] = x[j, lane]
                out[n + k + 1, j, lane] = x[j, lane]
        for j in range(k, n):
            for lane in range(nl):
                out[k + 1, j, lane] = x[j, lane] + L[j, k, lane]
                out[n + k + 1, j, lane] = x[j, lane] - L[j, k, lane]


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def draw(x: Any, P: Any, scale: float, L: Any, out: Any, width: Any, repairs: Any, rel: float,
         ab: float, failed: Any, s: Any) -> int:
    """Sigma points ``out`` (2n+1, n, B) of ``(x, P)``: P symmetrised, factored (repaired
    where needed, counted in ``repairs``); returns the repairs made."""
    symmetrise(P, width)
    total = factor_or_repair(P, scale, L, width, repairs, rel, ab, failed, s)
    write_sigmas(x, L, out, width)
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def predict(sig_f: Any, Wm: Any, Wc: Any, Q: Any, x: Any, P: Any, d: Any, width: Any) -> None:
    """Unscented transform of the propagated sigma points ``sig_f`` (S, n, B) plus a
    diagonal process noise ``Q`` (n, B: its diagonal) into the prior ``x`` (n, B), ``P``
    (n, n, B); ``d`` (n, S, B) is scratch."""
    nl = len(width)
    ns, n = sig_f.shape[0], sig_f.shape[1]
    for j in range(n):
        for lane in range(nl):
            x[j, lane] = 0.0
    for i in range(ns):
        w = Wm[i]
        for j in range(n):
            for lane in range(nl):
                x[j, lane] += w * sig_f[i, j, lane]
    for i in range(ns):
        for j in range(n):
            for lane in range(nl):
                d[j, i, lane] = sig_f[i, j, lane] - x[j, lane]
    for a in range(n):
        for b in range(a, n):
            for lane in range(nl):
                P[a, b, lane] = 0.0
            for i in range(ns):
                w = Wc[i]
                for lane in range(nl):
                    P[a, b, lane] += d[a, i, lane] * w * d[b, i, lane]
            if a == b:
                for lane in range(nl):
                    P[a, a, lane] += Q[a, lane]
            else:
                for lane in range(nl):
                    P[b, a, lane] = P[a, b, lane]


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def update_state_head(x_in: Any, P_in: Any, L_in: Any, sig_tail: Any, z: Any, R: Any,
                      Wm: Any, Wc: Any, x: Any, P: Any, zp: Any, S: Any, y: Any, width: Any,
                      first: int, repairs: Any, rel: float, ab: float, scratch: Any,
                      failed: Any, s: Any) -> int:
    """Update of lanes ``0..len(width)-1`` for a measurement whose first ``k = m - t``
    channels are the ``k`` states from ``first`` on themselves (``h(x) = [x[first:first +
    k], g(x)]``), given the ``t`` computed
    channels ``sig_tail`` (S, t, B) of the sigma points drawn from ``(x_in, P_in)`` by
    :func:`write_sigmas` with the factor ``L_in`` (n, n, B) (Merwe's weights: ``Wc`` equal
    for all points but the mean).

    The state channels' mean, covariance and cross-covariance are ``x_in[f:f + k]``,
    ``P_in[f:f + k, f:f + k]`` and ``P_in[:, f:f + k]`` (``f = first``; exact for a linear
    function), so sigma-point
    sums run over the ``t`` other channels only; their cross-covariance with the state is
    ``Wc[1] sum_j (dz[+j] - dz[-j]) L_in[:, j]`` (the points are ``x_in +- L_in[:, j]``).
    With ``S = L L^T``, ``W = L^-1 Pxz^T``, ``u = L^-1 y``: the posterior is
    ``x_in + W^T u``, ``P_in - W^T W``. Writes ``x``, ``P`` (n, B), (n, n, B), ``zp``,
    ``y`` (m, B) and ``S`` (m, m, B); ``R`` (m, m) is shared. ``scratch`` is a tuple
    ``(dz (t, S, B), dd (t, n, B), pxzT (m, n, B), L (m, m, B), u (m, B))``. Returns the
    repairs of S made.
    """
    nl = len(width)
    dz, dd, pxzT, L, u = scratch
    ns, n = sig_tail.shape[0], L_in.shape[0]
    t_ = sig_tail.shape[1]
    m = R.shape[0]
    k_ = m - t_
    for c in range(k_):
        for lane in range(nl):
            zp[c, lane] = x_in[first + c, lane]
    for c in range(t_):
        for lane in range(nl):
            zp[k_ + c, lane] = 0.0
        for i in range(ns):
            w = Wm[i]
            for lane in range(nl):
                zp[k_ + c, lane] += w * sig_tail[i, c, lane]
        for i in range(ns):
            for lane in range(nl):
                dz[c, i, lane] = sig_tail[i, c, lane] - zp[k_ + c, lane]
    # Cross-covariance: the state channels' columns are P's; the others pair the
    # computed channels' differences across each +-L_in[:, j] pair with L_in's lower
    # triangle.
    for c in range(k_):
        for a in range(n):
            for lane in range(nl):
                pxzT[c, a, lane] = P_in[a, first + c, lane]
    w = Wc[1]
    for c in range(t_):
        for j in range(n):
            for lane in range(nl):
                dd[c, j, lane] = w * (dz[c, j + 1, lane] - dz[c, n + j + 1, lane])
        for a in range(n):
            for lane in range(nl):
                pxzT[k_ + c, a, lane] = 0.0
            for j in range(a + 1):
                for lane in range(nl):
                    pxzT[k_ + c, a, lane] += dd[c, j, lane] * L_in[a, j, lane]
    # Innovation covariance: [[P_kk, Pxz_kt], [Pxz_kt^T, sum]] + R, lower triangle.
    for c in range(k_):
        for e in range(c + 1):
            for lane in range(nl):
                S[c, e, lane] = P_in[first + c, first + e, lane]
    for c in range(t_):
        for e in range(k_):
            for lane in range(nl):
                S[k_ + c, e, lane] = pxzT[k_ + c, first + e, lane]
        for e in range(c + 1):
            for lane in range(nl):
                S[k_ + c, k_ + e, lane] = 0.0
            for i in range(ns):
                w = Wc[i]
                for lane in range(nl):
                    S[k_ + c, k_ + e, lane] += dz[e, i, lane] * w * dz[c, i, lane]
    for c in range(m):
        for e in range(c + 1):
            r = 0.5 * (R[c, e] + R[e, c])
            for lane in range(nl):
                v = S[c, e, lane] + r
                S[c, e, lane] = v
                S[e, c, lane] = v
    total = factor_or_repair(S, 1.0, L, width, repairs, rel, ab, failed, s)
    # Forward substitution, all columns at once: W = L^-1 Pxz^T (in pxzT), u = L^-1 y.
    for c in range(m):
        for lane in range(nl):
            y[c, lane] = z[c, lane] - zp[c, lane]
            u[c, lane] = y[c, lane]
        for e in range(c):
            for lane in range(nl):
                u[c, lane] -= L[c, e, lane] * u[e, lane]
            for a in range(n):
                for lane in range(nl):
                    pxzT[c, a, lane] -= L[c, e, lane] * pxzT[e, a, lane]
        for lane in range(nl):
            s[lane] = 1.0 / L[c, c, lane]
            u[c, lane] *= s[lane]
        for a in range(n):
            for lane in range(nl):
                pxzT[c, a, lane] *= s[lane]
    for a in range(n):
        for lane in range(nl):
            x[a, lane] = x_in[a, lane]
        for c in range(m):
            for lane in range(nl):
                x[a, lane] += pxzT[c, a, lane] * u[c, lane]
    for a in range(n):
        for e in range(a, n):
            for lane in range(nl):
                P[a, e, lane] = 0.5 * (P_in[a, e, lane] + P_in[e, a, lane])
            for c in range(m):
                for lane in range(nl):
                    P[a, e, lane] -= pxzT[c, a, lane] * pxzT[c, e, lane]
            for lane in range(nl):
                P[e, a, lane] = P[a, e, lane]
    return total
