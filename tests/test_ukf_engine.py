"""Oracle tests of `detectors.ukf.BatchUKF` against filterpy 2.0."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray

from detectors.ukf import BatchUKF, merwe_weights, sigma_points, unscented_transform

Array = NDArray[np.float64]


def _random_spd(rng: np.random.Generator, n: int, scale: float = 1.0) -> Array:
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T / n + 0.1 * np.eye(n))


def _rel(a: Array, b: Array) -> float:
    return float(np.linalg.norm(a - b)) / max(float(np.linalg.norm(b)), 1e-300)


# ----------------------------------------------------------------------------- 1. weights
@pytest.mark.parametrize(
    ("n", "alpha", "beta", "kappa"),
    [(9, 1e-3, 2.0, 0.0), (4, 0.1, 2.0, -1.0), (3, 1.0, 0.0, 3.0), (1, 0.5, 2.0, 0.0)],
)
def test_weights_sum_to_one_and_equal_filterpy(n: int, alpha: float, beta: float, kappa: float):
    ukf = BatchUKF(n, 1, 0.1, lambda X, dt: X, lambda X: X[..., :1], alpha, beta, kappa)
    ref = MerweScaledSigmaPoints(n, alpha, beta, kappa)
    assert ukf.Wm.shape == ukf.Wc.shape == (2 * n + 1,)
    assert np.isclose(ukf.Wm.sum(), 1.0, rtol=0, atol=1e-9 * max(1.0, abs(ref.Wm[0])))
    np.testing.assert_array_equal(ukf.Wm, ref.Wm)
    np.testing.assert_array_equal(ukf.Wc, ref.Wc)
    wm, wc = merwe_weights(n, alpha, beta, kappa)  # the bank's copy, without filterpy
    np.testing.assert_array_equal(wm, ref.Wm)
    np.testing.assert_array_equal(wc, ref.Wc)


@pytest.mark.parametrize("alpha", [1e-3, 0.1, 1.0])
def test_sigma_points_order_matches_filterpy(alpha: float):
    rng = np.random.default_rng(1)
    n, nb = 6, 4
    x = rng.standard_normal((nb, n))
    P = np.stack([_random_spd(rng, n) for _ in range(nb)])
    ours, repaired = sigma_points(x, P, alpha=alpha)
    ref = MerweScaledSigmaPoints(n, alpha, 2.0, 0.0)
    assert not repaired.any()
    for b in range(nb):
        expected = ref.sigma_points(x[b], P[b])
        np.testing.assert_allclose(ours[b], expected, rtol=1e-13, atol=1e-13)


# ----------------------------------------------------------------------------- 2. linear
@pytest.mark.parametrize("alpha", [1e-3, 0.1, 1.0])
def test_linear_model_equals_kalman_filter(alpha: float):
    dt, n_steps = 0.1, 200
    F = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1]], dtype=float)
    H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    q = 0.05
    Q = q * np.kron(np.eye(2), np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
    R = np.diag([0.3, 0.2])

    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F, kf.H, kf.Q, kf.R = F, H, Q, R
    kf.x = np.array([[0.0], [1.0], [0.0], [-0.5]])
    kf.P = np.diag([4.0, 1.0, 4.0, 1.0])

    ukf = BatchUKF(4, 2, dt, lambda X, dt: X @ F.T, lambda X: X @ H.T, alpha=alpha)
    ukf.x = kf.x[:, 0]
    ukf.P = kf.P
    ukf.Q, ukf.R = Q, R

    rng = np.random.default_rng(2)
    truth = np.array([0.0, 1.0, 0.0, -0.5])
    for _ in range(n_steps):
        truth = F @ truth + rng.multivariate_normal(np.zeros(4), Q)
        z = H @ truth + rng.multivariate_normal(np.zeros(2), R)
        kf.predict()
        ukf.predict()
        assert _rel(ukf.x_prior[0], kf.x_prior[:, 0]) < 1e-9
        assert _rel(ukf.P_prior[0], kf.P_prior) < 1e-9
        kf.update(z)
        ukf.update(z[None])
        assert _rel(ukf.x[0], kf.x[:, 0]) < 1e-9
        assert _rel(ukf.P[0], kf.P) < 1e-9
        assert _rel(ukf.S[0], kf.S) < 1e-9
        assert _rel(ukf.K[0], kf.K) < 1e-9
        # predicted measurement z - y (y itself is a difference of nearly equal numbers)
        assert _rel(ukf.zp[0], z - kf.y[:, 0]) < 1e-9


# -------------------------------------------------------------------------- 3. nonlinear
G, ARM, SENSOR = 9.81, 1.0, np.array([0.5, -2.0])


def _pend_f(x: Array, dt: float, u: float = 0.0) -> Array:
    """Damped pendulum with unknown damping: state [angle rad, rate rad/s, damping 1/s]."""
    th, om, c = x
    return np.array([th + dt * om, om + dt * (-G / ARM * np.sin(th) - c * om + u), c])


def _pend_h(x: Array) -> Array:
    """Range (m) and bearing (rad) of the bob from a fixed sensor."""
    px, py = ARM * np.sin(x[0]) - SENSOR[0], -ARM * np.cos(x[0]) - SENSOR[1]
    return np.array([np.hypot(px, py), np.arctan2(py, px)])


def _pend_f_batch(X: Array, dt: float, u: Array) -> Array:
    th, om, c = X[..., 0], X[..., 1], X[..., 2]
    acc = -G / ARM * np.sin(th) - c * om + u[:, None]
    return np.stack([th + dt * om, om + dt * acc, c], axis=-1)


def _pend_h_batch(X: Array) -> Array:
    px, py = ARM * np.sin(X[..., 0]) - SENSOR[0], -ARM * np.cos(X[..., 0]) - SENSOR[1]
    return np.stack([np.hypot(px, py), np.arctan2(py, px)], axis=-1)


@pytest.mark.parametrize(
    ("alpha", "per_filter_q", "tol"),
    [
        (0.1, False, 1e-9),
        (0.5, True, 1e-9),
        # default alpha: Wm[0] = 1 - 1/alpha**2 ~ -1e6 amplifies rounding by ~1e6, in
        # filterpy as much as here, so the two agree only to ~1e-8
        (1e-3, False, 1e-7),
    ],
)
def test_nonlinear_batch_matches_independent_filterpy_ukfs(
    alpha: float, per_filter_q: bool, tol: float
):
    nb, dt, n_steps = 5, 0.01, 1000
    rng = np.random.default_rng(3)
    truth = np.c_[rng.uniform(-1, 1, nb), rng.uniform(-1, 1, nb), rng.uniform(0.1, 0.5, nb)]
    u = rng.uniform(-1.0, 1.0, nb)  # per-filter torque, passed through fx_args
    P0 = np.diag([0.1, 0.2, 0.05])
    Qs = np.stack([np.diag([1e-6, 1e-4 * (b + 1), 1e-6]) for b in range(nb)])
    Rs = np.stack([np.diag([1e-3 * (b + 1), 2e-3]) for b in range(nb)])
    x0 = truth + rng.normal(0.0, 0.1, truth.shape)

    refs = []
    for b in range(nb):
        ref = UnscentedKalmanFilter(
            3, 2, dt, _pend_h, _pend_f, MerweScaledSigmaPoints(3, alpha, 2.0, 0.0)
        )
        ref.x, ref.P = x0[b].copy(), P0.copy()
        ref.Q = Qs[b].copy() if per_filter_q else Qs[0].copy()
        ref.R = Rs[0].copy() if per_filter_q else Rs[b].copy()
        refs.append(ref)

    ukf = BatchUKF(3, 2, dt, _pend_f_batch, _pend_h_batch, alpha=alpha, batch=nb)
    ukf.x, ukf.P = x0, P0
    ukf.Q = Qs if per_filter_q else Qs[0]
    ukf.R = Rs[0] if per_filter_q else Rs
    assert ukf.Q.shape == ((nb, 3, 3) if per_filter_q else (3, 3))

    for _ in range(n_steps):
        truth = _pend_f_batch(truth[:, None, :], dt, u)[:, 0]
        z = _pend_h_batch(truth[:, None, :])[:, 0] + rng.normal(0.0, 0.03, (nb, 2))
        ukf.predict(u=u)
        ukf.update(z)
        for b, ref in enumerate(refs):
            ref.predict(u=u[b])
            ref.update(z[b])
            assert _rel(ukf.x[b], ref.x) < tol
            assert _rel(ukf.P[b], ref.P) < tol
    for b, ref in enumerate(refs):
        assert _rel(ukf.x_prior[b], ref.x_prior) < tol
        assert _rel(ukf.P_prior[b], ref.P_prior) < tol
        assert _rel(ukf.sigmas_f[b], ref.sigmas_f) < tol
        assert _rel(ukf.S[b], ref.S) < tol
        assert _rel(ukf.K[b], ref.K) < tol
        assert _rel(ukf.y[b], ref.y) < 1e3 * tol  # a difference of nearly equal numbers
        assert ukf.mahalanobis[b] == pytest.approx(ref.mahalanobis, rel=1e3 * tol)
        assert ukf.log_likelihood[b] == pytest.approx(ref.log_likelihood, rel=1e3 * tol)
    assert ukf.repairs == 0
    # the estimates track the truth (guards against both filters being equally wrong)
    assert np.abs(ukf.x[:, 0] - truth[:, 0]).max() < 0.05


def test_parallel_kernels_equal_serial():
    rng = np.random.default_rng(4)
    nb, dt = 300, 0.01
    x0 = np.c_[rng.uniform(-1, 1, nb), rng.uniform(-1, 1, nb), rng.uniform(0.1, 0.5, nb)]
    u = rng.uniform(-1.0, 1.0, nb)
    filters = [
        BatchUKF(3, 2, dt, _pend_f_batch, _pend_h_batch, alpha=0.1, batch=nb, parallel=p)
        for p in (False, True)
    ]
    for f in filters:
        f.x, f.P, f.Q, f.R = x0, 0.1 * np.eye(3), 1e-5 * np.eye(3), 1e-3 * np.eye(2)
    for _ in range(50):
        z = _pend_h_batch(x0[:, None, :])[:, 0] + rng.normal(0.0, 0.03, (nb, 2))
        for f in filters:
            f.predict(u=u)
            f.update(z)
    np.testing.assert_array_equal(filters[0].x, filters[1].x)
    np.testing.assert_array_equal(filters[0].P, filters[1].P)


# --------------------------------------------------------------------- 4. unscented transform
@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
def test_unscented_transform_recovers_linear_transform(alpha: float):
    rng = np.random.default_rng(5)
    n, k, nb = 5, 3, 4
    x = rng.standard_normal((nb, n))
    P = np.stack([_random_spd(rng, n) for _ in range(nb)])
    A = rng.standard_normal((k, n))
    c = rng.standard_normal(k)
    noise = _random_spd(rng, k, 0.01)
    sig, _ = sigma_points(x, P, alpha=alpha)
    points = MerweScaledSigmaPoints(n, alpha, 2.0, 0.0)
    mean, cov = unscented_transform(sig @ A.T + c, points.Wm, points.Wc, noise)
    for b in range(nb):
        assert _rel(mean[b], A @ x[b] + c) < 1e-12
        assert _rel(cov[b], A @ P[b] @ A.T + noise) < 1e-12
        np.testing.assert_array_equal(cov[b], cov[b].T)


# ---------------------------------------------------------------------- 5. covariance repair
def _cv_filter(batch: int) -> BatchUKF:
    F = np.array([[1.0, 0.1], [0.0, 1.0]])
    ukf = BatchUKF(2, 1, 0.1, lambda X, dt: X @ F.T, lambda X: X[..., :1], 0.5, batch=batch)
    ukf.Q = 1e-3 * np.eye(2)
    ukf.R = np.array([[0.1]])
    return ukf


def test_non_positive_definite_covariance_is_repaired():
    ukf = _cv_filter(batch=3)
    bad = np.array([[1.0, 0.0], [0.0, -1e-3]])  # one slightly negative eigenvalue
    P = np.stack([np.eye(2), bad, np.eye(2)])
    ukf.P = P
    ukf.predict()
    ukf.update(np.zeros((3, 1)))
    assert ukf.repairs == 1
    np.testing.assert_array_equal(ukf.repairs_per_filter, [0, 1, 0])
    for Pb in ukf.P:
        np.testing.assert_array_equal(Pb, Pb.T)
        assert np.linalg.eigvalsh(Pb).min() > 0.0
    # the untouched filters equal a fresh run without the bad member
    ref = _cv_filter(batch=1)
    ref.predict()
    ref.update(np.zeros((1, 1)))
    np.testing.assert_allclose(ukf.P[[0, 2]], np.repeat(ref.P, 2, axis=0), rtol=1e-14)
    # a matrix with NaN and an asymmetric indefinite one are repaired too
    ukf.P = np.stack([np.full((2, 2), np.nan), np.array([[1.0, 3.0], [2.0, 1.0]]), np.eye(2)])
    ukf.predict()
    ukf.update(np.zeros((3, 1)))
    assert ukf.repairs == 3
    assert np.isfinite(ukf.P).all()
    assert all(np.linalg.eigvalsh(Pb).min() > 0.0 for Pb in ukf.P)


def test_indefinite_innovation_covariance_is_repaired():
    ukf = _cv_filter(batch=2)
    ukf.R = np.stack([np.array([[0.1]]), np.array([[-50.0]])])  # S < 0 for filter 1
    ukf.predict()
    ukf.update(np.ones((2, 1)))
    np.testing.assert_array_equal(ukf.repairs_per_filter, [0, 1])
    assert ukf.S[1, 0, 0] > 0.0
    assert np.isfinite(ukf.x).all() and np.isfinite(ukf.P).all()


# ------------------------------------------------------------------------ 6. validation
def test_shape_and_value_validation():
    ukf = _cv_filter(batch=3)
    with pytest.raises(ValueError, match=r"Q must have shape \(2, 2\).*\(3, 2, 2\)"):
        ukf.Q = np.eye(3)
    with pytest.raises(ValueError, match="R must have shape"):
        ukf.R = np.eye(2)
    with pytest.raises(ValueError, match="R must have shape"):
        ukf.R = np.ones((2, 1, 1))  # per-filter R for the wrong batch size
    with pytest.raises(ValueError, match="x must have shape"):
        ukf.x = np.zeros((2, 2))
    with pytest.raises(ValueError, match="P must have shape"):
        ukf.P = np.zeros((3, 2, 3))
    ukf.predict()
    with pytest.raises(ValueError, match=r"z must have shape"):
        ukf.update(np.zeros(3))
    with pytest.raises(ValueError, match=r"z must have shape"):
        ukf.update(np.zeros((3, 2)))
    z = np.zeros((3, 1))
    z[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"z contains NaN or inf \(filters \[1\]\)"):
        ukf.update(z)
    z[1, 0] = np.inf
    with pytest.raises(ValueError, match="z contains NaN or inf"):
        ukf.update(z)
    bad_fx = BatchUKF(2, 1, 0.1, lambda X, dt: X[..., :1], lambda X: X[..., :1], batch=2)
    with pytest.raises(ValueError, match="fx must return shape"):
        bad_fx.predict()
    with pytest.raises(ValueError, match="batch must be >= 1"):
        BatchUKF(2, 1, 0.1, lambda X, dt: X, lambda X: X[..., :1], batch=0)


# ---------------------------------------------------------------------------- 7. reset
@pytest.mark.parametrize("index", [[1, 3], np.array([False, True, False, True])])
def test_reset_subset_leaves_others_untouched(index: list[int] | NDArray[np.bool_]):
    rng = np.random.default_rng(6)
    nb = 4
    a, b = _cv_filter(nb), _cv_filter(nb)
    x0 = rng.standard_normal((nb, 2))
    a.x = b.x = x0
    zs = rng.standard_normal((40, nb, 1))
    for z in zs[:20]:
        for f in (a, b):
            f.predict()
            f.update(z)
    new_x = np.array([[5.0, -1.0], [7.0, 2.0]])
    new_P = np.diag([2.0, 3.0])
    b.reset(index, new_x, new_P)
    np.testing.assert_array_equal(b.x[[1, 3]], new_x)
    np.testing.assert_array_equal(b.P[[1, 3]], np.stack([new_P, new_P]))
    np.testing.assert_array_equal(b.x[[0, 2]], a.x[[0, 2]])
    np.testing.assert_array_equal(b.P[[0, 2]], a.P[[0, 2]])
    fresh = _cv_filter(2)
    fresh.x, fresh.P = new_x, new_P
    for z in zs[20:]:
        for f in (a, b):
            f.predict()
            f.update(z)
        fresh.predict()
        fresh.update(z[[1, 3]])
    np.testing.assert_array_equal(b.x[[0, 2]], a.x[[0, 2]])
    np.testing.assert_array_equal(b.P[[0, 2]], a.P[[0, 2]])
    np.testing.assert_allclose(b.x[[1, 3]], fresh.x, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(b.P[[1, 3]], fresh.P, rtol=1e-14, atol=1e-14)


def test_reset_validation():
    ukf = _cv_filter(3)
    with pytest.raises(ValueError, match="index out of range"):
        ukf.reset([3], np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="boolean index"):
        ukf.reset(np.array([True, False]), np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="x0 must have shape"):
        ukf.reset([0, 1], np.zeros((3, 2)), np.eye(2))
    ukf.reset(2, np.ones(2), np.array([[1.0, 0.0], [0.0, -1.0]]), clear_repairs=True)
    np.testing.assert_array_equal(ukf.repairs_per_filter, [0, 0, 1])
    assert np.linalg.eigvalsh(ukf.P[2]).min() > 0.0
