"""Small dense linear algebra that gives the same bits on every CPU.

NumPy's ``linalg`` and its ``@`` on float arrays call BLAS and LAPACK (OpenBLAS in the
NumPy wheels), which choose their kernels by CPU (Haswell on AVX2 machines, SkylakeX on
AVX-512 ones): the same least-squares problem comes out with other last bits on another
machine, and a flight that starts from a trim solved with it does too. The solvers here
use only element-wise NumPy arithmetic (correctly rounded, whatever its SIMD width) with
:func:`math.fsum` (a correctly rounded sum), or compiled loops in a fixed order (numba
without fast-math: LLVM then neither reorders nor fuses floating-point operations), so
their results depend on the inputs alone. They are meant for the small systems of the
trim, the steady-flight search and the controllers' fits (a few to a few hundred rows, at
most about ten unknowns).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = float(np.finfo(np.float64).eps)
#: Sweeps of the one-sided Jacobi SVD after which :func:`lstsq` stops rotating (its
#: columns are orthogonal to rounding after some 5-10 sweeps for these sizes).
_MAX_SWEEPS = 60


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """The inner product of the 1-D arrays ``a`` and ``b``, correctly rounded."""
    return math.fsum(np.multiply(a, b))


def norm(a: np.ndarray) -> float:
    """The Euclidean norm of the 1-D array ``a``."""
    return math.sqrt(dot(a, a))


def lstsq(a: np.ndarray, b: np.ndarray, rcond: float | None = None) -> np.ndarray:
    """The minimum-norm least-squares solution ``x`` of ``a @ x = b``, as
    ``numpy.linalg.lstsq(a, b, rcond)[0]`` (to rounding), for any rank.

    ``a`` (M, N); ``b`` (M,) or (M, K). Singular values at or below ``rcond`` times the
    largest are taken as zero; None is NumPy's default, machine epsilon times ``max(M,
    N)``. By the one-sided Jacobi SVD (Hestenes): plane rotations of the columns of ``a``
    until they are orthogonal, the same rotations applied to the identity.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim not in (1, 2) or b.shape[0] != a.shape[0]:
        raise ValueError(f"lstsq needs a (M, N) matrix and a right-hand side of M rows, got "
                         f"shapes {a.shape} and {b.shape}")
    m, n = a.shape
    cols = a.T.copy()  # the columns of a, rotated in place
    basis = np.eye(n)  # rows: the columns of V
    tol = _EPS * max(m, 1)
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha, beta = dot(cols[p], cols[p]), dot(cols[q], cols[q])
                gamma = dot(cols[p], cols[q])
                if gamma == 0.0 or abs(gamma) <= tol * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.hypot(1.0, zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for rows in (cols, basis):
                    rp = rows[p].copy()
                    rows[p] = c * rp - s * rows[q]
                    rows[q] = s * rp + c * rows[q]
        if not rotated:
            break
    sq = np.array([dot(col, col) for col in cols])  # squared singular values
    sigma = np.sqrt(sq)
    cutoff = (_EPS * max(m, n) if rcond is None else rcond) * (sigma.max() if n else 0.0)
    rhs = b.reshape(m, -1)
    x = np.zeros((n, rhs.shape[1]))
    for j in range(n):
        if sigma[j] > cutoff:
            coef = np.array([dot(cols[j], rhs[:, k]) for k in range(rhs.shape[1])]) / sq[j]
            x += np.multiply.outer(basis[j], coef)
    return x.reshape(n) if b.ndim == 1 else x


@njit(cache=True)
def gram(a: np.ndarray) -> np.ndarray:
    """``a.T @ a`` of the (M, N) matrix ``a``, summed over the rows in their order."""
    m, n = a.shape
    out = np.zeros((n, n))
    for k in range(m):
        for i in range(n):
            for j in range(n):
                out[i, j] += a[k, i] * a[k, j]
    return out


@njit(cache=True)
def transpose_times(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a.T @ v`` of the (M, N) matrix ``a`` and the (M,) vector ``v``, summed over the
    rows in their order."""
    m, n = a.shape
    out = np.zeros(n)
    for k in range(m):
        for j in range(n):
            out[j] += a[k, j] * v[k]
    return out


@njit(cache=True)
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``a @ x = b`` for a symmetric positive definite (N, N) ``a`` and (N,)
    ``b``, by Cholesky factorisation. Raises ``ValueError`` if ``a`` is not positive
    definite."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            raise ValueError("solve_spd: the matrix is not positive definite")
        low[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            e = a[i, j]
            for k in range(j):
                e -= low[i, k] * low[j, k]
            low[i, j] = e / low[j, j]
    x = np.empty(n)
    for i in range(n):  # forward: low y = b
        e = b[i]
        for k in range(i):
            e -= low[i, k] * x[k]
        x[i] = e / low[i, i]
    for i in range(n - 1, -1, -1):  # backward: low.T x = y
        e = x[i]
        for k in range(i + 1, n):
            e -= low[k, i] * x[k]
        x[i] = e / low[i, i]
    return x
