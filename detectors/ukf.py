"""A general batched unscented Kalman filter, equivalent to filterpy's, for any model.

`BatchUKF` is public: ``batch`` independent unscented Kalman filters of a user's process
and measurement models (``fx``, ``hx``, Python callables on all sigma points at once),
advanced in lock-step. The product's bank does not run it: its ``"batched"`` engine is
:mod:`detectors.bank_kernel` on the lane-wise kernels of :mod:`detectors.ukf_lanes`,
which share this module's covariance repair (:func:`_factor_or_repair`, the
``REPAIR_*`` floors) and sigma weights (:func:`merwe_weights`). `BatchUKF` implements
the same algorithm as filterpy 2.0's :class:`filterpy.kalman.UnscentedKalmanFilter` with
:class:`filterpy.kalman.MerweScaledSigmaPoints` (additive process and measurement noise,
Van der Merwe's scaled sigma points):

* ``predict``: draw ``2n+1`` sigma points from the posterior ``(x, P)``, pass all of them
  (for all filters at once) through ``fx``, take the unscented transform and add ``Q``;
  then *redraw* the sigma points from the prior ``(x, P)`` (filterpy 2.0 does this, so the
  innovation covariance of the following update contains ``Q``).
* ``update``: pass the redrawn sigma points through ``hx``, take the unscented transform
  and add ``R`` to get the innovation covariance ``S``, form the cross-covariance, the gain
  ``K = Pxz S^-1`` and the posterior ``x + K y``, ``P - K S K^T``.

The sigma weights are taken from filterpy's ``MerweScaledSigmaPoints`` and the sigma points
are ordered as filterpy orders them: ``x``, then ``x + U[k]`` for ``k = 0..n-1``, then
``x - U[k]``, where ``U`` is the upper Cholesky factor of ``(n + lambda) P`` (its rows are
the columns of the lower factor ``L``, which is what the kernels compute).

The linear algebra runs in numba kernels that loop over the filters (optionally in
parallel threads), so one ``predict``/``update`` costs a handful of Python calls whatever
``batch`` is. Covariances are kept exactly symmetric; a covariance whose Cholesky
factorisation fails is repaired (symmetrised, eigenvalues clipped to a small positive floor,
diagonal jitter as a last resort) and the repair is counted, so a step never raises
because of a non-positive-definite matrix.

Reference: Yang et al. (2013), Sec. III-A (UKF used in each filter of the fault-detection
bank); E. A. Wan and R. van der Merwe (2000), "The unscented Kalman filter for nonlinear
estimation".

Example:
    >>> import numpy as np
    >>> def fx(X, dt):
    ...     out = X.copy()
    ...     out[..., 0] += dt * X[..., 1]
    ...     return out
    >>> def hx(X):
    ...     return X[..., :1]
    >>> ukf = BatchUKF(dim_x=2, dim_z=1, dt=0.1, fx=fx, hx=hx, alpha=0.1, batch=3)
    >>> ukf.Q = 1e-4 * np.eye(2)
    >>> ukf.R = np.array([[0.01]])
    >>> ukf.predict()
    >>> ukf.update(np.array([[0.1], [0.0], [-0.1]]))
    >>> ukf.x.shape, ukf.P.shape, ukf.S.shape
    ((3, 2), (3, 2, 2), (3, 1, 1))
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

__all__ = ["BatchUKF", "sigma_points", "unscented_transform"]

FloatArray = NDArray[np.float64]

#: Relative eigenvalue floor used when repairing a covariance (times the largest |eigenvalue|).
REPAIR_REL_FLOOR = 1e-10
#: Absolute eigenvalue floor used when repairing a covariance (units of the matrix entries).
REPAIR_ABS_FLOOR = 1e-15
#: Batch size from which the kernels run in parallel threads when ``parallel=None``.
PARALLEL_MIN_BATCH = 256
#: Number of filters handled by one parallel work item (one scratch allocation each).
_CHUNK = 32

_LOG_2PI = math.log(2.0 * math.pi)
# Reassociation and FMA contraction only: NaN/inf semantics are kept (the failure checks need
# them); results differ from strict IEEE evaluation at the rounding level.
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


# --------------------------------------------------------------------------------------
# numba kernels (per matrix helpers)
# --------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _chol_lower(A: Any, scale: float, L: Any) -> bool:
    """Lower Cholesky factor of ``scale * A`` into ``L`` (lower triangle), reading A's lower
    triangle. Returns False when a pivot is not strictly positive (or is NaN)."""
    n = A.shape[0]
    for j in range(n):
        s = scale * A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:  # also catches NaN
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = scale * A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return True


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _symmetrise(A: Any) -> None:
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            m = 0.5 * (A[i, j] + A[j, i])
            A[i, j] = m
            A[j, i] = m


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _repair_spd(A: Any, rel_floor: float, abs_floor: float) -> None:
    """Replace ``A`` in place by a nearby symmetric positive definite matrix.

    Non-finite matrices become the identity; otherwise the matrix is symmetrised and its
    eigenvalues are clipped from below at ``max(rel_floor * max|eig|, abs_floor)``.
    """
    n = A.shape[0]
    finite = True
    for i in range(n):
        for j in range(n):
            if not np.isfinite(A[i, j]):
                finite = False
    if not finite:
        for i in range(n):
            for j in range(n):
                A[i, j] = 0.0
            A[i, i] = 1.0
        return
    _symmetrise(A)
    w, V = np.linalg.eigh(np.ascontiguousarray(A))
    wmax = 0.0
    for i in range(n):
        if abs(w[i]) > wmax:
            wmax = abs(w[i])
    floor = max(rel_floor * wmax, abs_floor)
    for i in range(n):
        if w[i] < floor:
            w[i] = floor
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += V[i, k] * w[k] * V[j, k]
            A[i, j] = s
            A[j, i] = s


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _factor_or_repair(
    A: Any, scale: float, L: Any, rel_floor: float, abs_floor: float
) -> int:
    """Cholesky of ``scale * A`` into ``L``; on failure repair ``A`` in place and retry.

    Returns 0 when no repair was needed, 1 otherwise. Never fails: after the eigenvalue
    clip, diagonal jitter growing tenfold per try is added until the factorisation works.
    """
    if _chol_lower(A, scale, L):
        return 0
    _repair_spd(A, rel_floor, abs_floor)
    if _chol_lower(A, scale, L):
        return 1
    n = A.shape[0]
    dmax = 0.0
    for i in range(n):
        dmax = max(dmax, abs(A[i, i]))
    jitter = max(rel_floor * dmax, abs_floor)
    for _ in range(60):
        for i in range(n):
            A[i, i] += jitter
        if _chol_lower(A, scale, L):
            return 1
        jitter *= 10.0
    # Unreachable for finite input; fall back to the identity.
    for i in range(n):
        for j in range(n):
            A[i, j] = 0.0
        A[i, i] = 1.0
    _chol_lower(A, scale, L)
    return 1


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _write_sigmas(x: Any, L: Any, out: Any) -> None:
    """filterpy ordering: out[0] = x, out[k+1] = x + L[:, k], out[n+k+1] = x - L[:, k]."""
    n = x.shape[0]
    for j in range(n):
        out[0, j] = x[j]
    for k in range(n):
        for j in range(n):
            out[k + 1, j] = x[j]
            out[n + k + 1, j] = x[j]
        for j in range(k, n):  # L is lower triangular: L[j, k] = 0 for j < k
            v = L[j, k]
            out[k + 1, j] = x[j] + v
            out[n + k + 1, j] = x[j] - v


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _ut_one(
    sig: Any, Wm: Any, Wc: Any, noise: Any, use_noise: bool, d: Any, mean: Any, cov: Any
) -> None:
    """Unscented transform of one filter's sigma points ``sig`` (S, k) into mean/cov.

    ``d`` is (k, S) scratch; on return it holds the deviations ``sig[i] - mean`` (transposed).
    ``noise`` (k, k) is added (symmetrised) when ``use_noise``.
    """
    ns, k = sig.shape
    for j in range(k):
        mean[j] = 0.0
    for i in range(ns):
        w = Wm[i]
        for j in range(k):
            mean[j] += w * sig[i, j]
    for i in range(ns):
        for j in range(k):
            d[j, i] = sig[i, j] - mean[j]
    for a in range(k):
        for b in range(a, k):
            s = 0.0
            for i in range(ns):
                s += d[a, i] * Wc[i] * d[b, i]
            if use_noise:
                s += 0.5 * (noise[a, b] + noise[b, a])
            cov[a, b] = s
            cov[b, a] = s


# --------------------------------------------------------------------------------------
# numba kernels (range workers and serial/parallel drivers)
# --------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _draw_range(
    lo: int, hi: int, x: Any, P: Any, scale: float, out: Any, rep: Any, rel: float, ab: float
) -> int:
    n = x.shape[1]
    L = np.zeros((n, n))
    total = 0
    for b in range(lo, hi):
        _symmetrise(P[b])
        r = _factor_or_repair(P[b], scale, L, rel, ab)
        rep[b] += r
        total += r
        _write_sigmas(x[b], L, out[b])
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _draw_serial(x: Any, P: Any, scale: float, out: Any, rep: Any, rel: float,
                 ab: float) -> int:
    """Sigma points of every filter (:class:`DrawArgs`); returns the repairs made."""
    return _draw_range(0, x.shape[0], x, P, scale, out, rep, rel, ab)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FASTMATH)
def _draw_parallel(x: Any, P: Any, scale: float, out: Any, rep: Any, rel: float,
                   ab: float) -> int:
    """:func:`_draw_serial` over chunks of filters in parallel threads (same results)."""
    nb = x.shape[0]
    nchunks = (nb + _CHUNK - 1) // _CHUNK
    total = 0
    for c in prange(nchunks):
        lo = c * _CHUNK
        hi = min(nb, lo + _CHUNK)
        total += _draw_range(lo, hi, x, P, scale, out, rep, rel, ab)
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _predict_range(
    lo: int,
    hi: int,
    sig_f: Any,
    Wm: Any,
    Wc: Any,
    Q: Any,
    scale: float,
    x: Any,
    P: Any,
    x_prior: Any,
    P_prior: Any,
    sig_out: Any,
    rep: Any,
    rel: float,
    ab: float,
) -> int:
    ns, n = sig_f.shape[1], sig_f.shape[2]
    d = np.empty((n, ns))
    L = np.zeros((n, n))
    shared_q = Q.shape[0] == 1
    total = 0
    for b in range(lo, hi):
        qb = 0 if shared_q else b
        _ut_one(sig_f[b], Wm, Wc, Q[qb], True, d, x[b], P[b])
        r = _factor_or_repair(P[b], scale, L, rel, ab)
        rep[b] += r
        total += r
        _write_sigmas(x[b], L, sig_out[b])
        for i in range(n):
            x_prior[b, i] = x[b, i]
            for j in range(n):
                P_prior[b, i, j] = P[b, i, j]
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _predict_serial(sig_f: Any, Wm: Any, Wc: Any, Q: Any, scale: float, x: Any, P: Any,
                    x_prior: Any, P_prior: Any, sig_out: Any, rep: Any, rel: float,
                    ab: float) -> int:
    """The prior of every filter (:class:`PredictArgs`); returns the repairs made."""
    return _predict_range(0, sig_f.shape[0], sig_f, Wm, Wc, Q, scale, x, P, x_prior, P_prior,
                          sig_out, rep, rel, ab)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FASTMATH)
def _predict_parallel(sig_f: Any, Wm: Any, Wc: Any, Q: Any, scale: float, x: Any, P: Any,
                      x_prior: Any, P_prior: Any, sig_out: Any, rep: Any, rel: float,
                      ab: float) -> int:
    """:func:`_predict_serial` over chunks of filters in parallel threads (same results)."""
    nb = sig_f.shape[0]
    nchunks = (nb + _CHUNK - 1) // _CHUNK
    total = 0
    for c in prange(nchunks):
        lo = c * _CHUNK
        hi = min(nb, lo + _CHUNK)
        total += _predict_range(lo, hi, sig_f, Wm, Wc, Q, scale, x, P, x_prior, P_prior,
                                sig_out, rep, rel, ab)
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def posterior(x_in: Any, P_in: Any, pxzT: Any, y: Any, L: Any, W: Any, u: Any, x: Any,
              P: Any) -> None:
    """One filter's posterior from its prior ``x_in`` (n,), ``P_in`` (n, n), the
    transposed cross-covariance ``pxzT`` (m, n), the innovation ``y`` (m,) and the lower
    Cholesky factor ``L`` (m, m) of its covariance S: into ``x`` ``x_in + W^T u`` and
    ``P`` ``P_in - W^T W`` (symmetric by construction), ``W = L^-1 Pxz^T`` and
    ``u = L^-1 y`` (scratch (m, n) and (m,), left holding them)."""
    m, n = pxzT.shape
    # forward substitution: W = L^-1 Pxz^T (all columns at once) and u = L^-1 y
    for c in range(m):
        t = y[c]
        for a in range(n):
            W[c, a] = pxzT[c, a]
        for e in range(c):
            f = L[c, e]
            t -= f * u[e]
            for a in range(n):
                W[c, a] -= f * W[e, a]
        inv = 1.0 / L[c, c]
        u[c] = t * inv
        for a in range(n):
            W[c, a] *= inv
    for a in range(n):
        t = x_in[a]
        for c in range(m):
            t += W[c, a] * u[c]
        x[a] = t
    for a in range(n):
        for e in range(a, n):
            t = 0.5 * (P_in[a, e] + P_in[e, a])
            for c in range(m):
                t -= W[c, a] * W[c, e]
            P[a, e] = t
            P[e, a] = t


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _gain_and_posterior(
    b: int, x_in: Any, P_in: Any, pxzT: Any, z: Any, x: Any, P: Any, x_post: Any,
    P_post: Any, zp: Any, S: Any, K: Any, y: Any, maha: Any, loglik: Any, L: Any, W: Any,
    V: Any, u: Any, rep: Any, rel: float, ab: float,
) -> int:
    """Filter ``b``'s update from its innovation statistics ``zp[b]``, ``S[b]`` and the
    transposed cross-covariance ``pxzT`` (m, n): gain, posterior, distance, likelihood.

    With ``S = L L^T``, ``W = L^-1 Pxz^T`` and ``u = L^-1 y``: the posterior mean is
    ``x + W^T u`` (``= x + K y``) and the covariance ``P - W^T W`` (``= P - K S K^T``),
    symmetric by construction; the gain is ``K^T = L^-T W``.
    ``L`` (m, m), ``W`` and ``V`` (m, n) and ``u`` (m,) are scratch. Returns the number of
    repairs of ``S[b]`` (0 or 1).
    """
    m, n = pxzT.shape
    r = _factor_or_repair(S[b], 1.0, L, rel, ab)
    rep[b] += r
    for c in range(m):
        y[b, c] = z[b, c] - zp[b, c]
    posterior(x_in[b], P_in[b], pxzT, y[b], L, W, u, x[b], P[b])
    # K^T = L^-T W by backward substitution
    for c in range(m - 1, -1, -1):
        for a in range(n):
            V[c, a] = W[c, a]
        for e in range(c + 1, m):
            f = L[e, c]
            for a in range(n):
                V[c, a] -= f * V[e, a]
        inv = 1.0 / L[c, c]
        for a in range(n):
            V[c, a] *= inv
    for a in range(n):
        x_post[b, a] = x[b, a]
        for c in range(m):
            K[b, a, c] = V[c, a]
        for e in range(n):
            P_post[b, a, e] = P[b, a, e]
    # Mahalanobis distance and Gaussian log-likelihood of the innovation
    dist2 = 0.0
    logdet = 0.0
    for c in range(m):
        dist2 += u[c] * u[c]
        logdet += 2.0 * math.log(L[c, c])
    maha[b] = math.sqrt(dist2)
    loglik[b] = -0.5 * (m * _LOG_2PI + logdet + dist2)
    return r


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _update_range(
    lo: int,
    hi: int,
    x_in: Any,
    P_in: Any,
    sig_f: Any,
    sig_h: Any,
    z: Any,
    R: Any,
    Wm: Any,
    Wc: Any,
    x: Any,
    P: Any,
    x_post: Any,
    P_post: Any,
    zp: Any,
    S: Any,
    K: Any,
    y: Any,
    maha: Any,
    loglik: Any,
    rep: Any,
    rel: float,
    ab: float,
) -> int:
    ns, n = sig_f.shape[1], sig_f.shape[2]
    m = sig_h.shape[2]
    dz = np.empty((m, ns))
    dx = np.empty((n, ns))  # Wc-weighted state deviations, transposed
    L = np.zeros((m, m))
    pxzT = np.empty((m, n))  # cross-covariance, transposed
    W = np.empty((m, n))  # L^-1 Pxz^T
    V = np.empty((m, n))  # K^T = L^-T L^-1 Pxz^T
    u = np.empty(m)
    shared_r = R.shape[0] == 1
    total = 0
    for b in range(lo, hi):
        rb = 0 if shared_r else b
        _ut_one(sig_h[b], Wm, Wc, R[rb], True, dz, zp[b], S[b])
        # cross-covariance  Pxz = sum_i Wc_i (X_i - x)(Z_i - zp)^T
        for i in range(ns):
            w = Wc[i]
            for a in range(n):
                dx[a, i] = w * (sig_f[b, i, a] - x_in[b, a])
        for c in range(m):
            for a in range(n):
                t = 0.0
                for i in range(ns):
                    t += dz[c, i] * dx[a, i]
                pxzT[c, a] = t
        total += _gain_and_posterior(b, x_in, P_in, pxzT, z, x, P, x_post, P_post, zp, S, K,
                                     y, maha, loglik, L, W, V, u, rep, rel, ab)
    return total


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _update_serial(x_in: Any, P_in: Any, sig_f: Any, sig_h: Any, z: Any, R: Any, Wm: Any,
                   Wc: Any, x: Any, P: Any, x_post: Any, P_post: Any, zp: Any, S: Any, K: Any,
                   y: Any, maha: Any, loglik: Any, rep: Any, rel: float, ab: float) -> int:
    """The posterior of every filter (:class:`UpdateArgs`); returns the repairs made."""
    return _update_range(0, x_in.shape[0], x_in, P_in, sig_f, sig_h, z, R, Wm, Wc, x, P,
                         x_post, P_post, zp, S, K, y, maha, loglik, rep, rel, ab)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FASTMATH)
def _update_parallel(x_in: Any, P_in: Any, sig_f: Any, sig_h: Any, z: Any, R: Any, Wm: Any,
                     Wc: Any, x: Any, P: Any, x_post: Any, P_post: Any, zp: Any, S: Any,
                     K: Any, y: Any, maha: Any, loglik: Any, rep: Any, rel: float,
                     ab: float) -> int:
    """:func:`_update_serial` over chunks of filters in parallel threads (same results)."""
    nb = x_in.shape[0]
    nchunks = (nb + _CHUNK - 1) // _CHUNK
    total = 0
    for c in prange(nchunks):
        lo = c * _CHUNK
        hi = min(nb, lo + _CHUNK)
        total += _update_range(lo, hi, x_in, P_in, sig_f, sig_h, z, R, Wm, Wc, x, P, x_post,
                               P_post, zp, S, K, y, maha, loglik, rep, rel, ab)
    return total


class DrawArgs(NamedTuple):
    """The arguments of :func:`_draw_serial` and :func:`_draw_parallel` by name."""

    x: FloatArray  #: (batch, n) means
    P: FloatArray  #: (batch, n, n) covariances (symmetrised, repaired in place if needed)
    scale: float  #: ``n + lambda``, the factor of P under the square root
    out: FloatArray  #: (batch, 2n+1, n) the sigma points, written
    rep: NDArray[np.int64]  #: (batch,) repairs per filter, incremented
    rel: float  #: :data:`REPAIR_REL_FLOOR`
    ab: float  #: :data:`REPAIR_ABS_FLOOR`


class PredictArgs(NamedTuple):
    """The arguments of :func:`_predict_serial` and :func:`_predict_parallel` by name."""

    sig_f: FloatArray  #: (batch, 2n+1, n) sigma points through ``fx``
    Wm: FloatArray  #: (2n+1,) mean weights
    Wc: FloatArray  #: (2n+1,) covariance weights
    Q: FloatArray  #: (1 | batch, n, n) process noise
    scale: float  #: ``n + lambda``
    x: FloatArray  #: (batch, n) the prior means, written
    P: FloatArray  #: (batch, n, n) the prior covariances, written
    x_prior: FloatArray  #: (batch, n) a copy of ``x``, written
    P_prior: FloatArray  #: (batch, n, n) a copy of ``P``, written
    sig_out: FloatArray  #: (batch, 2n+1, n) sigma points redrawn from the prior, written
    rep: NDArray[np.int64]  #: (batch,) repairs per filter, incremented
    rel: float  #: :data:`REPAIR_REL_FLOOR`
    ab: float  #: :data:`REPAIR_ABS_FLOOR`


class UpdateArgs(NamedTuple):
    """The arguments of :func:`_update_serial` and :func:`_update_parallel` by name."""

    x_in: FloatArray  #: (batch, n) prior means
    P_in: FloatArray  #: (batch, n, n) prior covariances
    sig_f: FloatArray  #: (batch, 2n+1, n) sigma points drawn from the prior
    sig_h: FloatArray  #: (batch, 2n+1, m) those through ``hx``
    z: FloatArray  #: (batch, m) measurements
    R: FloatArray  #: (1 | batch, m, m) measurement noise
    Wm: FloatArray  #: (2n+1,) mean weights
    Wc: FloatArray  #: (2n+1,) covariance weights
    x: FloatArray  #: (batch, n) posterior means, written
    P: FloatArray  #: (batch, n, n) posterior covariances, written
    x_post: FloatArray  #: (batch, n) a copy of ``x``, written
    P_post: FloatArray  #: (batch, n, n) a copy of ``P``, written
    zp: FloatArray  #: (batch, m) predicted measurements, written
    S: FloatArray  #: (batch, m, m) innovation covariances, written
    K: FloatArray  #: (batch, n, m) gains, written
    y: FloatArray  #: (batch, m) innovations, written
    maha: FloatArray  #: (batch,) Mahalanobis distances, written
    loglik: FloatArray  #: (batch,) log-likelihoods, written
    rep: NDArray[np.int64]  #: (batch,) repairs per filter, incremented
    rel: float  #: :data:`REPAIR_REL_FLOOR`
    ab: float  #: :data:`REPAIR_ABS_FLOOR`


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _ut_batch(sig: Any, Wm: Any, Wc: Any, noise: Any, use_noise: bool, mean: Any,
              cov: Any) -> None:
    """:func:`_ut_one` of every filter (:func:`unscented_transform`)."""
    ns, k = sig.shape[1], sig.shape[2]
    d = np.empty((k, ns))
    shared = noise.shape[0] == 1
    for b in range(sig.shape[0]):
        _ut_one(sig[b], Wm, Wc, noise[0 if shared else b], use_noise, d, mean[b], cov[b])


# --------------------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------------------
def sigma_points(
    x: ArrayLike, P: ArrayLike, alpha: float = 1e-3, kappa: float = 0.0
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Van der Merwe scaled sigma points for a batch of Gaussians, in filterpy's order.

    Args:
        x: Means, shape (batch, n).
        P: Covariances, shape (batch, n, n). Not modified; a non-positive-definite matrix
            is repaired on a copy.
        alpha: Spread of the sigma points (filterpy's ``alpha``), dimensionless.
        kappa: Secondary scaling parameter (filterpy's ``kappa``), dimensionless.

    Returns:
        ``(sigmas, repaired)``: sigma points of shape (batch, 2n+1, n), ordered
        ``x, x + U[0..n-1], x - U[0..n-1]`` with ``U`` the upper Cholesky factor of
        ``(n + lambda) P``; and per-filter repair counts (batch,) (0 or 1).
    """
    xa = np.array(x, dtype=np.float64, ndmin=2, order="C")
    Pa = np.array(P, dtype=np.float64, order="C", copy=True)
    if xa.ndim != 2 or Pa.shape != (xa.shape[0], xa.shape[1], xa.shape[1]):
        raise ValueError(
            f"x must have shape (batch, n) and P shape (batch, n, n); got {xa.shape}, {Pa.shape}"
        )
    nb, n = xa.shape
    lambda_ = alpha**2 * (n + kappa) - n
    out = np.empty((nb, 2 * n + 1, n))
    rep = np.zeros(nb, dtype=np.int64)
    _draw_serial(*DrawArgs(x=xa, P=Pa, scale=lambda_ + n, out=out, rep=rep,
                           rel=REPAIR_REL_FLOOR, ab=REPAIR_ABS_FLOOR))
    return out, rep


def merwe_weights(n: int, alpha: float, beta: float,
                  kappa: float) -> tuple[FloatArray, FloatArray]:
    """Mean and covariance weights, each (2n+1,), of Van der Merwe's scaled sigma points:
    filterpy's ``MerweScaledSigmaPoints(n, alpha, beta, kappa).Wm`` and ``.Wc``, with its
    arithmetic (so bit for bit), without importing filterpy.
    """
    lambda_ = alpha**2 * (n + kappa) - n
    c = 0.5 / (n + lambda_)
    wm = np.full(2 * n + 1, c)
    wc = np.full(2 * n + 1, c)
    wc[0] = lambda_ / (n + lambda_) + (1 - alpha**2 + beta)
    wm[0] = lambda_ / (n + lambda_)
    return wm, wc


def unscented_transform(
    sigmas: ArrayLike, Wm: ArrayLike, Wc: ArrayLike, noise_cov: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Batched unscented transform (filterpy's ``unscented_transform`` for many filters).

    Args:
        sigmas: Transformed sigma points, shape (batch, num_sigmas, k).
        Wm: Mean weights, shape (num_sigmas,).
        Wc: Covariance weights, shape (num_sigmas,).
        noise_cov: Optional additive noise covariance, shape (k, k) (shared) or
            (batch, k, k).

    Returns:
        ``(mean, cov)`` with shapes (batch, k) and (batch, k, k); ``cov`` is exactly
        symmetric.
    """
    sig = np.ascontiguousarray(sigmas, dtype=np.float64)
    if sig.ndim != 3:
        raise ValueError(f"sigmas must have shape (batch, num_sigmas, k); got {sig.shape}")
    nb, ns, k = sig.shape
    wm = np.ascontiguousarray(Wm, dtype=np.float64)
    wc = np.ascontiguousarray(Wc, dtype=np.float64)
    if wm.shape != (ns,) or wc.shape != (ns,):
        raise ValueError(f"Wm and Wc must have shape ({ns},); got {wm.shape}, {wc.shape}")
    if noise_cov is None:
        noise = np.zeros((1, k, k))
        use = False
    else:
        noise = _as_cov_stack(noise_cov, "noise_cov", k, nb)
        use = True
    mean = np.empty((nb, k))
    cov = np.empty((nb, k, k))
    _ut_batch(sig, wm, wc, noise, use, mean, cov)
    return mean, cov


def _as_cov_stack(value: ArrayLike, name: str, k: int, batch: int) -> FloatArray:
    """Validate a (k, k) or (batch, k, k) matrix and return it as (1 | batch, k, k)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (k, k):
        return np.ascontiguousarray(arr[np.newaxis])
    if arr.shape == (batch, k, k):
        return np.ascontiguousarray(arr)
    raise ValueError(
        f"{name} must have shape ({k}, {k}) (shared by all filters) or "
        f"({batch}, {k}, {k}) (one per filter); got {arr.shape}"
    )


# --------------------------------------------------------------------------------------
# the filter bank
# --------------------------------------------------------------------------------------
class BatchUKF:
    """``batch`` independent unscented Kalman filters of any model, advanced together.

    A public, general engine (the bank's own kernels are :mod:`detectors.ukf_lanes`).
    Same algorithm and conventions as filterpy 2.0's ``UnscentedKalmanFilter`` with
    ``MerweScaledSigmaPoints(dim_x, alpha, beta, kappa)``; see the module docstring.

    Args:
        dim_x: Number of states ``n``.
        dim_z: Number of measurements ``m``.
        dt: Default time step passed to ``fx``, s.
        fx: Batched process model ``fx(X, dt, **fx_args) -> X_next``. ``X`` holds all sigma
            points of all filters, shape (batch, 2n+1, n); the result must have the same
            shape. ``fx_args`` are forwarded unchanged (per-filter arrays of shape
            (batch, ...) are for ``fx`` to broadcast, e.g. ``u[:, None, :]``). ``fx`` must
            not modify ``X`` in place.
        hx: Batched measurement model ``hx(X, **hx_args) -> Z``, ``X`` of shape
            (batch, 2n+1, n), ``Z`` of shape (batch, 2n+1, m). Must not modify ``X``.
        alpha: Sigma point spread, dimensionless (filterpy default usage 1e-3).
        beta: Prior-distribution parameter (2 is optimal for Gaussians), dimensionless.
        kappa: Secondary scaling parameter, dimensionless.
        batch: Number of filters.
        parallel: Run the kernels in numba threads. ``None`` (default) selects threads when
            ``batch >= PARALLEL_MIN_BATCH`` and numba has more than one thread.

    Attributes:
        x: State estimates, shape (batch, n). Rebound to a new array by every step (as in
            filterpy), so keeping a reference to an old one is safe.
        P: State covariances, shape (batch, n, n), kept exactly symmetric.
        Q: Process noise covariance, (n, n) shared or (batch, n, n) per filter.
        R: Measurement noise covariance, (m, m) shared or (batch, m, m) per filter.
        x_prior, P_prior: Prior of the current epoch (after ``predict``).
        x_post, P_post: Posterior of the current epoch (after ``update``).
        sigmas_f: Sigma points redrawn from the prior, (batch, 2n+1, n).
        sigmas_h: Those sigma points passed through ``hx``, (batch, 2n+1, m).
        zp: Predicted measurement, (batch, m).
        y: Innovation ``z - zp``, (batch, m).
        S: Innovation covariance, (batch, m, m).
        K: Kalman gain, (batch, n, m).
        z: Last measurement, (batch, m), or None.
        mahalanobis: Mahalanobis distance of the last innovation, (batch,), dimensionless.
        log_likelihood: Gaussian log-likelihood of the last innovation, (batch,).
        Wm, Wc: Mean and covariance weights (2n+1,), from filterpy's MerweScaledSigmaPoints.
        points: The filterpy ``MerweScaledSigmaPoints`` object the weights come from.
        repairs: Total number of covariance repairs so far (int).
        repairs_per_filter: Repairs per filter, (batch,) int64.
    """

    def __init__(
        self,
        dim_x: int,
        dim_z: int,
        dt: float,
        fx: Callable[..., ArrayLike],
        hx: Callable[..., ArrayLike],
        alpha: float = 1e-3,
        beta: float = 2.0,
        kappa: float = 0.0,
        batch: int = 1,
        parallel: bool | None = None,
    ) -> None:
        if int(dim_x) < 1 or int(dim_z) < 1 or int(batch) < 1:
            raise ValueError(
                f"dim_x, dim_z and batch must be >= 1; got {dim_x}, {dim_z}, {batch}"
            )
        if not callable(fx) or not callable(hx):
            raise TypeError("fx and hx must be callables")
        n, m, nb = int(dim_x), int(dim_z), int(batch)
        self._dim_x, self._dim_z, self._batch = n, m, nb
        self._dt = float(dt)
        self.fx = fx
        self.hx = hx
        # Imported here, not with the module: filterpy's import pulls in scipy.stats.
        from filterpy.kalman import MerweScaledSigmaPoints

        self.points = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa)
        self.Wm: FloatArray = np.ascontiguousarray(self.points.Wm, dtype=np.float64)
        self.Wc: FloatArray = np.ascontiguousarray(self.points.Wc, dtype=np.float64)
        self._num_sigmas = 2 * n + 1
        # identical arithmetic to MerweScaledSigmaPoints.sigma_points: (lambda_ + n) * P
        lambda_ = self.points.alpha**2 * (n + self.points.kappa) - n
        self._scale = float(lambda_ + n)
        if parallel is None:
            parallel = nb >= PARALLEL_MIN_BATCH and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        if self.parallel:
            self._k_draw, self._k_pred, self._k_upd = (
                _draw_parallel, _predict_parallel, _update_parallel)
        else:
            self._k_draw, self._k_pred, self._k_upd = _draw_serial, _predict_serial, _update_serial

        self._x: FloatArray = np.zeros((nb, n))
        self._P: FloatArray = np.tile(np.eye(n), (nb, 1, 1))
        self._Q_user: FloatArray = np.eye(n)
        self._Q3: FloatArray = self._Q_user[np.newaxis].copy()
        self._R_user: FloatArray = np.eye(m)
        self._R3: FloatArray = self._R_user[np.newaxis].copy()

        self.x_prior: FloatArray = self._x.copy()
        self.P_prior: FloatArray = self._P.copy()
        self.x_post: FloatArray = self._x.copy()
        self.P_post: FloatArray = self._P.copy()
        self.sigmas_f: FloatArray = np.zeros((nb, self._num_sigmas, n))
        self.sigmas_h: FloatArray = np.zeros((nb, self._num_sigmas, m))
        self.zp: FloatArray = np.zeros((nb, m))
        self.y: FloatArray = np.zeros((nb, m))
        self.S: FloatArray = np.zeros((nb, m, m))
        self.K: FloatArray = np.zeros((nb, n, m))
        self.z: FloatArray | None = None
        self.mahalanobis: FloatArray = np.zeros(nb)
        self.log_likelihood: FloatArray = np.full(nb, math.log(np.finfo(float).tiny))
        self.repairs_per_filter: NDArray[np.int64] = np.zeros(nb, dtype=np.int64)
        self.repairs: int = 0

    # ---------------------------------------------------------------- properties
    @property
    def dim_x(self) -> int:
        """Number of states ``n``."""
        return self._dim_x

    @property
    def dim_z(self) -> int:
        """Number of measurements ``m``."""
        return self._dim_z

    @property
    def batch(self) -> int:
        """Number of filters."""
        return self._batch

    @property
    def dt(self) -> float:
        """Default time step passed to ``fx``, s."""
        return self._dt

    @property
    def x(self) -> FloatArray:
        """State estimates, shape (batch, dim_x)."""
        return self._x

    @x.setter
    def x(self, value: ArrayLike) -> None:
        arr = np.asarray(value, dtype=np.float64)
        n, nb = self._dim_x, self._batch
        if arr.shape == (n,):
            arr = np.broadcast_to(arr, (nb, n))
        elif arr.shape != (nb, n):
            raise ValueError(
                f"x must have shape ({nb}, {n}) or ({n},) (same for all filters); got {arr.shape}"
            )
        self._x = np.array(arr, dtype=np.float64, order="C", copy=True)

    @property
    def P(self) -> FloatArray:
        """State covariances, shape (batch, dim_x, dim_x)."""
        return self._P

    @P.setter
    def P(self, value: ArrayLike) -> None:
        arr = np.asarray(value, dtype=np.float64)
        n, nb = self._dim_x, self._batch
        if arr.shape == (n, n):
            arr = np.broadcast_to(arr, (nb, n, n))
        elif arr.shape != (nb, n, n):
            raise ValueError(
                f"P must have shape ({nb}, {n}, {n}) or ({n}, {n}) (same for all filters); "
                f"got {arr.shape}"
            )
        self._P = np.array(arr, dtype=np.float64, order="C", copy=True)

    @property
    def Q(self) -> FloatArray:
        """Process noise covariance: (dim_x, dim_x) shared or (batch, dim_x, dim_x)."""
        return self._Q_user

    @Q.setter
    def Q(self, value: ArrayLike) -> None:
        q3 = _as_cov_stack(value, "Q", self._dim_x, self._batch)
        self._Q3 = q3
        self._Q_user = q3[0] if np.ndim(value) == 2 else q3

    @property
    def R(self) -> FloatArray:
        """Measurement noise covariance: (dim_z, dim_z) shared or (batch, dim_z, dim_z)."""
        return self._R_user

    @R.setter
    def R(self, value: ArrayLike) -> None:
        r3 = _as_cov_stack(value, "R", self._dim_z, self._batch)
        self._R3 = r3
        self._R_user = r3[0] if np.ndim(value) == 2 else r3

    # ---------------------------------------------------------------- steps
    def _count(self, n_repairs: int) -> None:
        if n_repairs:
            self.repairs += int(n_repairs)

    def predict(self, dt: float | None = None, **fx_args: Any) -> None:
        """Predict step for all filters (filterpy 2.0 ``predict``).

        On return ``x``, ``P`` hold the prior, copied into ``x_prior``, ``P_prior``, and
        ``sigmas_f`` holds sigma points redrawn from it.

        Args:
            dt: Time step, s; defaults to the constructor's ``dt``.
            **fx_args: Forwarded to ``fx(X, dt, **fx_args)``.

        Raises:
            ValueError: If ``fx`` returns an array of the wrong shape.
        """
        if dt is None:
            dt = self._dt
        nb, ns, n = self._batch, self._num_sigmas, self._dim_x
        rel, ab = REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR
        sig = np.empty((nb, ns, n))
        self._count(self._k_draw(*DrawArgs(x=self._x, P=self._P, scale=self._scale, out=sig,
                                           rep=self.repairs_per_filter, rel=rel, ab=ab)))
        sig_f = np.ascontiguousarray(self.fx(sig, dt, **fx_args), dtype=np.float64)
        if sig_f.shape != (nb, ns, n):
            raise ValueError(
                f"fx must return shape (batch, 2*dim_x+1, dim_x) = {(nb, ns, n)}; "
                f"got {sig_f.shape}"
            )
        x = np.empty((nb, n))
        P = np.empty((nb, n, n))
        x_prior = np.empty((nb, n))
        P_prior = np.empty((nb, n, n))
        sig_out = np.empty((nb, ns, n))
        self._count(self._k_pred(*PredictArgs(
            sig_f=sig_f, Wm=self.Wm, Wc=self.Wc, Q=self._Q3, scale=self._scale, x=x, P=P,
            x_prior=x_prior, P_prior=P_prior, sig_out=sig_out, rep=self.repairs_per_filter,
            rel=rel, ab=ab)))
        self._x, self._P = x, P
        self.x_prior, self.P_prior = x_prior, P_prior
        self.sigmas_f = sig_out

    def update(self, z: ArrayLike | None, **hx_args: Any) -> None:
        """Update step for all filters (filterpy 2.0 ``update``).

        Args:
            z: Measurements, shape (batch, dim_z). ``None`` skips the update (the posterior
                is set to the prior), as in filterpy.
            **hx_args: Forwarded to ``hx(X, **hx_args)``.

        Raises:
            ValueError: If ``z`` has the wrong shape or contains NaN/inf, or if ``hx``
                returns an array of the wrong shape.
        """
        nb, ns, n, m = self._batch, self._num_sigmas, self._dim_x, self._dim_z
        if z is None:
            self.z = None
            self.x_post = self._x.copy()
            self.P_post = self._P.copy()
            return
        za = np.array(z, dtype=np.float64, order="C", copy=True)
        if za.shape != (nb, m):
            raise ValueError(f"z must have shape (batch, dim_z) = {(nb, m)}; got {za.shape}")
        if not np.isfinite(za).all():
            bad = np.flatnonzero(~np.isfinite(za).all(axis=1))
            raise ValueError(f"z contains NaN or inf (filters {bad.tolist()[:10]})")
        sig_h = np.ascontiguousarray(self.hx(self.sigmas_f, **hx_args), dtype=np.float64)
        if sig_h.shape != (nb, ns, m):
            raise ValueError(
                f"hx must return shape (batch, 2*dim_x+1, dim_z) = {(nb, ns, m)}; "
                f"got {sig_h.shape}"
            )
        x = np.empty((nb, n))
        P = np.empty((nb, n, n))
        x_post = np.empty((nb, n))
        P_post = np.empty((nb, n, n))
        zp = np.empty((nb, m))
        S = np.empty((nb, m, m))
        K = np.empty((nb, n, m))
        y = np.empty((nb, m))
        maha = np.empty(nb)
        loglik = np.empty(nb)
        self._count(self._k_upd(*UpdateArgs(
            x_in=self._x, P_in=self._P, sig_f=self.sigmas_f, sig_h=sig_h, z=za, R=self._R3,
            Wm=self.Wm, Wc=self.Wc, x=x, P=P, x_post=x_post, P_post=P_post, zp=zp, S=S, K=K,
            y=y, maha=maha, loglik=loglik, rep=self.repairs_per_filter, rel=REPAIR_REL_FLOOR,
            ab=REPAIR_ABS_FLOOR)))
        self._x, self._P = x, P
        self.x_post, self.P_post = x_post, P_post
        self.sigmas_h, self.zp, self.S, self.K, self.y = sig_h, zp, S, K, y
        self.mahalanobis, self.log_likelihood = maha, loglik
        self.z = za

    # ---------------------------------------------------------------- reset
    def reset(
        self,
        index: int | Sequence[int] | ArrayLike,
        x0: ArrayLike,
        P0: ArrayLike,
        clear_repairs: bool = False,
    ) -> None:
        """Re-initialise the selected filters; the others are left untouched.

        Sets ``x``, ``P``, ``x_prior``, ``P_prior``, ``x_post``, ``P_post`` of the selected
        filters to ``(x0, P0)``, clears their innovation quantities and redraws their
        ``sigmas_f`` from ``(x0, P0)``. Q and R are not changed.

        Args:
            index: Filter index, sequence of indices, or boolean mask of shape (batch,).
            x0: Initial state, (dim_x,) for all selected filters or (k, dim_x), with ``k``
                the number of selected filters.
            P0: Initial covariance, (dim_x, dim_x) or (k, dim_x, dim_x).
            clear_repairs: Also zero ``repairs_per_filter`` of the selected filters
                (``repairs`` keeps the running total).

        Raises:
            ValueError: On an out-of-range index, a mask of the wrong length, or wrongly
                shaped ``x0``/``P0``.
        """
        nb, n = self._batch, self._dim_x
        idx_arr = np.asarray(index)
        if idx_arr.dtype == bool:
            if idx_arr.shape != (nb,):
                raise ValueError(f"boolean index must have shape ({nb},); got {idx_arr.shape}")
            idx = np.flatnonzero(idx_arr)
        else:
            idx = np.atleast_1d(idx_arr).astype(np.int64, copy=False).ravel()
            if idx.size and (idx.min() < -nb or idx.max() >= nb):
                raise ValueError(f"index out of range for batch={nb}: {idx.tolist()[:10]}")
            idx = np.unique(np.where(idx < 0, idx + nb, idx))
        k = idx.size
        if k == 0:
            return
        xa = np.asarray(x0, dtype=np.float64)
        Pa = np.asarray(P0, dtype=np.float64)
        if xa.shape not in ((n,), (k, n)):
            raise ValueError(f"x0 must have shape ({n},) or ({k}, {n}); got {xa.shape}")
        if Pa.shape not in ((n, n), (k, n, n)):
            raise ValueError(f"P0 must have shape ({n}, {n}) or ({k}, {n}, {n}); got {Pa.shape}")
        xk = np.array(np.broadcast_to(xa, (k, n)), order="C")
        Pk = np.array(np.broadcast_to(Pa, (k, n, n)), order="C")
        # symmetrises Pk in place and repairs it if it is not positive definite
        sig = np.empty((k, self._num_sigmas, n))
        rep = np.zeros(k, dtype=np.int64)
        _draw_serial(*DrawArgs(x=xk, P=Pk, scale=self._scale, out=sig, rep=rep,
                               rel=REPAIR_REL_FLOOR, ab=REPAIR_ABS_FLOOR))
        if clear_repairs:
            self.repairs_per_filter[idx] = 0
        self.repairs_per_filter[idx] += rep
        self.repairs += int(rep.sum())
        for arr in (self._x, self.x_prior, self.x_post):
            arr[idx] = xk
        for arr in (self._P, self.P_prior, self.P_post):
            arr[idx] = Pk
        self.sigmas_f[idx] = sig
        self.sigmas_h[idx] = 0.0
        for arr in (self.zp, self.y, self.S, self.K, self.mahalanobis):
            arr[idx] = 0.0
        self.log_likelihood[idx] = math.log(np.finfo(float).tiny)
        if self.z is not None:
            self.z[idx] = np.nan

    def __repr__(self) -> str:
        return (
            f"BatchUKF(dim_x={self._dim_x}, dim_z={self._dim_z}, dt={self._dt}, "
            f"alpha={self.points.alpha}, beta={self.points.beta}, kappa={self.points.kappa}, "
            f"batch={self._batch}, parallel={self.parallel})"
        )
