"""Small dense linear algebra that gives the same bits on every CPU.

NumPy's ``linalg`` and its ``@`` on float arrays call BLAS and LAPACK (OpenBLAS in the
NumPy wheels), which choose their kernels by CPU (Haswell on AVX2 machines, SkylakeX on
AVX-512 ones): the same least-squares problem comes out with other last bits on another
machine, and a flight that starts from a trim solved with it does too. The solvers here
use only correctly rounded operations: ``+ - * /`` and square roots in compiled loops in
a fixed order (numba without fast-math: LLVM then neither reorders nor fuses
floating-point operations), correctly rounded sums (:func:`math.fsum`, and its algorithm,
Shewchuk's exact partial sums, compiled) and CPython's ``hypot`` algorithm, compiled
(libm's, whose last bit may depend on the CPU's instruction set, is not used). So their
results depend on the inputs alone. They are meant for the small systems of the trim, the
steady-flight search and the controllers' fits (a few to a few hundred rows, at most
about ten unknowns).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from uasfault_env._numba_cache import ChildCompile, compile_in_child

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


@njit(cache=True)
def _exact_dot(x: np.ndarray, i: int, y: np.ndarray, j: int, partials: np.ndarray) -> float:
    """``math.fsum(x[i] * y[j])`` of rows of the finite 2-D arrays ``x`` and ``y``: the
    products' sum held exactly as non-overlapping partial sums (``partials``: scratch of a
    row's length or more), rounded once, to nearest even."""
    count = 0
    for k in range(x.shape[1]):
        term = x[i, k] * y[j, k]
        kept = 0
        for n in range(count):
            other = partials[n]
            if abs(term) < abs(other):
                term, other = other, term
            hi = term + other
            lo = other - (hi - term)
            if lo != 0.0:
                partials[kept] = lo
                kept += 1
            term = hi
        count = kept
        if term != 0.0:
            partials[count] = term
            count += 1
    if count == 0:
        return 0.0
    count -= 1
    hi = partials[count]
    lo = 0.0
    while count > 0:
        term = hi
        count -= 1
        other = partials[count]
        hi = term + other
        lo = other - (hi - term)
        if lo != 0.0:
            break
    # Round half to even across the partials below: if the next one has lo's sign, the
    # exact sum lies beyond the half-way point hi + lo.
    if count > 0 and ((lo < 0.0 and partials[count - 1] < 0.0)
                      or (lo > 0.0 and partials[count - 1] > 0.0)):
        other = lo * 2.0
        term = hi + other
        if other == term - hi:
            hi = term
    return hi


@njit(cache=True)
def _two_product(a: float, b: float) -> tuple[float, float]:
    """``a * b`` rounded and its exact rounding error (Dekker's product, Veltkamp's split;
    for ``|a|, |b| < 1`` away from underflow)."""
    product = a * b
    c = 134217729.0 * a  # 2**27 + 1
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = 134217729.0 * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    return product, a_lo * b_lo - (((product - a_hi * b_hi) - a_lo * b_hi) - a_hi * b_lo)


@njit(cache=True)
def _hypot(a: float, b: float) -> float:
    """``sqrt(a**2 + b**2)`` of ``a``, ``b`` (not NaN), as CPython's :func:`math.hypot`
    computes it (bit for bit): scaled by a power of two, squared and summed without
    error but for two compensation terms, rooted, and corrected by one Newton step."""
    a, b = abs(a), abs(b)
    largest = max(a, b)
    if largest == 0.0 or math.isinf(largest):
        return largest
    scale = math.ldexp(1.0, -math.frexp(largest)[1])
    total, frac1, frac2 = 1.0, 0.0, 0.0
    for x in (a * scale, b * scale):
        hi, lo = _two_product(x, x)
        new = total + hi
        frac1 += lo
        frac2 += (total - new) + hi
        total = new
    h = math.sqrt(total - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    new = total + hi
    frac1 += lo
    frac2 += (total - new) + hi
    h += (new - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


@njit(cache=True)
def _rotation_tangent(alpha: float, beta: float, gamma: float) -> float:
    """``tan`` of the Jacobi rotation that makes two columns of squared norms ``alpha``,
    ``beta`` and inner product ``gamma`` (non-zero) orthogonal (Rutishauser's formula)."""
    zeta = (beta - alpha) / (2.0 * gamma)
    return math.copysign(1.0, zeta) / (abs(zeta) + _hypot(1.0, zeta))


@njit(cache=True)
def _rotate(rows: np.ndarray, p: int, q: int, c: float, s: float) -> None:
    """Rotate rows ``p`` and ``q`` of ``rows`` by the cosine ``c`` and sine ``s``."""
    for k in range(rows.shape[1]):
        rp, rq = rows[p, k], rows[q, k]
        rows[p, k] = c * rp - s * rq
        rows[q, k] = s * rp + c * rq


@njit(cache=True)
def _lstsq(cols: np.ndarray, basis: np.ndarray, rhs: np.ndarray, cutoff: float,
           x: np.ndarray) -> None:
    """:func:`lstsq` into the zeroed (N, K) ``x``: ``cols`` (N, M) the columns of the
    matrix and ``basis`` (N, N) the identity, both rotated in place; ``rhs`` (K, M) the
    right-hand sides; ``cutoff`` the relative singular value cut (module docstring)."""
    n, m = cols.shape
    partials = np.empty(m + 1)
    tol = _EPS * max(m, 1)
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = _exact_dot(cols, p, cols, p, partials)
                beta = _exact_dot(cols, q, cols, q, partials)
                gamma = _exact_dot(cols, p, cols, q, partials)
                if gamma == 0.0 or abs(gamma) <= tol * math.sqrt(alpha * beta):
                    continue
                rotated = True
                t = _rotation_tangent(alpha, beta, gamma)
                c = 1.0 / math.sqrt(1.0 + t * t)
                _rotate(cols, p, q, c, c * t)
                _rotate(basis, p, q, c, c * t)
        if not rotated:
            break
    sq = np.empty(n)  # squared singular values
    largest = 0.0
    for j in range(n):
        sq[j] = _exact_dot(cols, j, cols, j, partials)
        largest = max(largest, math.sqrt(sq[j]))
    for j in range(n):
        if math.sqrt(sq[j]) > cutoff * largest:
            for k in range(rhs.shape[0]):
                coef = _exact_dot(cols, j, rhs, k, partials) / sq[j]
                for i in range(n):
                    x[i, k] += basis[j, i] * coef


def lstsq(a: np.ndarray, b: np.ndarray, rcond: float | None = None) -> np.ndarray:
    """The minimum-norm least-squares solution ``x`` of ``a @ x = b``, as
    ``numpy.linalg.lstsq(a, b, rcond)[0]`` (to rounding), for any rank.

    ``a`` (M, N); ``b`` (M,) or (M, K). Singular values at or below ``rcond`` times the
    largest are taken as zero; None is NumPy's default, machine epsilon times ``max(M,
    N)``. By the one-sided Jacobi SVD (Hestenes), compiled: plane rotations of the columns
    of ``a`` until they are orthogonal, the same rotations applied to the identity.

    Raises:
        ValueError: if the shapes do not match, an entry is not finite or ``rcond`` < 0.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim not in (1, 2) or b.shape[0] != a.shape[0]:
        raise ValueError(f"lstsq needs a (M, N) matrix and a right-hand side of M rows, got "
                         f"shapes {a.shape} and {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("lstsq needs finite a and b, got a NaN or an infinity")
    if rcond is not None and not rcond >= 0.0:
        raise ValueError(f"lstsq: rcond must be >= 0 or None, got {rcond!r}")
    m, n = a.shape
    rhs = b.reshape(m, -1)
    x = np.zeros((n, rhs.shape[1]))
    _lstsq(a.T.copy(), np.eye(n), rhs.T.copy(), _EPS * max(m, n) if rcond is None else
           float(rcond), x)
    return x.reshape(n) if b.ndim == 1 else x


def compile_lstsq_in_child() -> ChildCompile | None:
    """From an empty cache, start compiling :func:`lstsq`'s kernel in a child process
    (:func:`uasfault_env._numba_cache.compile_in_child`; None if there is nothing to do),
    so that the caller compiles others meanwhile. ``wait()`` on it before the first
    :func:`lstsq`."""
    one = np.ones((1, 1))
    return compile_in_child([(_lstsq, (one, one, one, 0.0, one))])
