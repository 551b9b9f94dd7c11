"""The lane-wise UKF kernels against numpy's linear algebra and filterpy's transforms."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, unscented_transform
from numpy.typing import NDArray

from detectors import ukf_lanes as lanes
from detectors.ukf import REPAIR_ABS_FLOOR, REPAIR_REL_FLOOR

Array = NDArray[np.float64]
N, TAIL = 9, 3  # states, computed channels (as in the bank)


def _random_spd(rng: np.random.Generator, n: int) -> Array:
    A = rng.standard_normal((n, n))
    return A @ A.T / n + 0.1 * np.eye(n)


def _lanes(mats: list[Array]) -> Array:
    """Stack per-filter arrays with the filter index last."""
    return np.ascontiguousarray(np.stack(mats, axis=-1))


@pytest.mark.parametrize("num", [2, 16])
def test_factor_or_repair_equals_numpy_and_repairs_only_the_bad_lane(num: int):
    rng = np.random.default_rng(0)
    mats = [_random_spd(rng, N) for _ in range(num)]
    bad = np.diag(np.r_[np.ones(N - 1), -1e-3])  # one negative eigenvalue
    mats[1] = bad
    A = _lanes(mats)
    L = np.zeros_like(A)
    repairs = np.zeros(num, dtype=np.int64)
    scale = 3.0
    made = lanes.factor_or_repair(A, scale, L, (0,) * num, repairs, REPAIR_REL_FLOOR,
                                  REPAIR_ABS_FLOOR, np.zeros(num, dtype=np.bool_),
                                  np.empty(num))
    assert made == 1
    np.testing.assert_array_equal(repairs, [0, 1] + [0] * (num - 2))
    for k in range(num):
        if k == 1:
            # repaired in place: the negative eigenvalue clipped to a small positive floor
            eig = np.linalg.eigvalsh(A[..., k])
            assert 0.0 < eig[0] < 1e-8
            np.testing.assert_allclose(eig[1:], 1.0, rtol=1e-12)
        else:
            np.testing.assert_array_equal(A[..., k], mats[k])
        np.testing.assert_allclose(L[..., k], np.linalg.cholesky(scale * A[..., k]),
                                   rtol=1e-12, atol=1e-14)


def test_predict_equals_filterpy_unscented_transform():
    rng = np.random.default_rng(1)
    points = MerweScaledSigmaPoints(N, alpha=1.0, beta=2.0, kappa=0.0)
    num = 4
    sig = [rng.standard_normal((2 * N + 1, N)) for _ in range(num)]
    Q = [np.diag(rng.uniform(0.1, 1.0, N)) for _ in range(num)]
    x, P = np.empty((N, num)), np.empty((N, N, num))
    lanes.predict(_lanes(sig), points.Wm, points.Wc, _lanes([np.diag(q) for q in Q]), x, P,
                  np.empty((N, 2 * N + 1, num)), (0,) * num)
    for k in range(num):
        mean, cov = unscented_transform(sig[k], points.Wm, points.Wc, Q[k])
        np.testing.assert_allclose(x[:, k], mean, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(P[..., k], cov, rtol=1e-12, atol=1e-14)


def _tail(X: Array) -> Array:
    """A nonlinear measurement of the first three states (the bank's air data's role)."""
    return np.stack([np.sqrt(1.0 + X[..., 0] ** 2 + X[..., 1] ** 2),
                     np.arctan2(X[..., 2], 2.0 + X[..., 0]), np.sin(X[..., 1])], axis=-1)


@pytest.mark.parametrize(("first", "direct"), [(0, 8), (3, 5)])
def test_update_equals_the_textbook_ukf_update(first: int, direct: int):
    """Lane update (``direct`` identity channels from state ``first`` on, in closed form)
    against the UKF update of the full measurement ``[x[first:first + direct], g(x)]``
    with filterpy's transform and numpy's solve (the bank measures states 3-7 and air
    data)."""
    M = direct + TAIL
    rng = np.random.default_rng(2)
    points = MerweScaledSigmaPoints(N, alpha=1.0, beta=2.0, kappa=0.0)
    num = 2
    xs = [rng.standard_normal(N) for _ in range(num)]
    Ps = [0.1 * _random_spd(rng, N) for _ in range(num)]
    sig = [points.sigma_points(xs[k], Ps[k]) for k in range(num)]
    R = np.diag(rng.uniform(0.01, 0.1, M))
    z = [rng.standard_normal(M) for _ in range(num)]
    x, P = np.empty((N, num)), np.empty((N, N, num))
    zp, y, S = np.empty((M, num)), np.empty((M, num)), np.empty((M, M, num))
    scratch = (np.empty((TAIL, 2 * N + 1, num)), np.empty((TAIL, N, num)),
               np.empty((M, N, num)), np.zeros((M, M, num)), np.empty((M, num)))
    # filterpy's points are x +- the rows of the upper factor of (n + lambda) P: the
    # columns of the lower factor.
    scale = points.alpha**2 * (N + points.kappa)
    factors = [np.linalg.cholesky(scale * P) for P in Ps]
    made = lanes.update_state_head(
        _lanes(xs), _lanes(Ps), _lanes(factors), _lanes([_tail(s) for s in sig]), _lanes(z), R,
        points.Wm, points.Wc, x, P, zp, S, y, (0,) * num, first, np.zeros(num, dtype=np.int64),
        REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR, scratch, np.zeros(num, dtype=np.bool_),
        np.empty(num))
    assert made == 0
    for k in range(num):
        Z = np.concatenate([sig[k][:, first:first + direct], _tail(sig[k])], axis=1)
        zm, Sk = unscented_transform(Z, points.Wm, points.Wc, R)
        Pxz = np.einsum("i,ia,ic->ac", points.Wc, sig[k] - xs[k], Z - zm)
        K = np.linalg.solve(Sk, Pxz.T).T
        np.testing.assert_allclose(zp[:, k], zm, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(S[..., k], Sk, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(x[:, k], xs[k] + K @ (z[k] - zm), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(P[..., k], Ps[k] - K @ Sk @ K.T, rtol=1e-10, atol=1e-12)
