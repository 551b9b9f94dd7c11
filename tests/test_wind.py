"""Tests for uasfault_env.wind: steady wind rotation and Dryden turbulence.

References are independent of the module: the MIL-F-8785C formulas are re-derived here from
the spec's numbers, the discretisation is checked against scipy's matrix exponential (Van
Loan's method) applied to the MIL transfer-function realisation, the statistics against the
Dryden autocorrelation functions, and the rotation against scipy's Rotation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.spatial.transform import Rotation

from uasfault_env import wind
from uasfault_env.wind import (
    DrydenTurbulence,
    WindParams,
    dryden_discrete_model,
    dryden_scales,
    steady_wind_body,
)

FT = 0.3048  # m per ft
KT = 1852.0 / 3600.0  # m/s per international knot
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}  # MIL-HDBK-1797 low altitude


def mil_scales(h_m: float, level: str) -> tuple[float, float, float, float]:
    """(sigma_u, sigma_w, L_u, L_w) in SI from MIL-F-8785C 3.7.2.3, 10 ft < h < 1000 ft."""
    h = h_m / FT
    sigma_w = 0.1 * W20_KT[level] * KT
    sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    length_u = h / (0.177 + 0.000823 * h) ** 1.2 * FT
    return sigma_u, sigma_w, length_u, h * FT


def van_loan(a: np.ndarray, bq: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation (Ad, Qd) of dx = A x dt + dW, E[dW dW^T] = bq dt (Van Loan 1978)."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = bq
    m[n:, n:] = a.T
    g = expm(m * dt)
    ad = g[n:, n:].T
    return ad, ad @ g[:n, n:]


A_NORM = np.array([[0.0, 1.0], [-1.0, -2.0]])  # normalised 2nd-order Dryden, time in units T


# ----------------------------------------------------------------------------- parameters


@pytest.mark.parametrize("level", ["light", "moderate", "severe"])
@pytest.mark.parametrize("h_m", [5.0, 30.0, 100.0, 250.0])
def test_scales_match_mil_formulas(level: str, h_m: float) -> None:
    sigma_u, sigma_w, length_u, length_w = mil_scales(h_m, level)
    s = dryden_scales(h_m, level)
    np.testing.assert_allclose(s.sigma_u, sigma_u, rtol=1e-5)
    np.testing.assert_allclose(s.sigma_v, sigma_u, rtol=1e-5)
    np.testing.assert_allclose(s.sigma_w, sigma_w, rtol=1e-5)
    np.testing.assert_allclose(s.length_u, length_u, rtol=1e-9)
    np.testing.assert_allclose(s.length_v, length_u, rtol=1e-9)
    np.testing.assert_allclose(s.length_w, length_w, rtol=1e-9)
    # The gust readout applies the same sigmas: a unit state in each channel.
    turb = DrydenTurbulence(WindParams(turbulence=level), dt=0.01)
    unit = np.array([[1.0, 1.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0 / math.sqrt(3.0), 0.0, 0.0]])
    g = turb.gust(unit, h_m)
    np.testing.assert_allclose(g[0], [sigma_u, 0.5 * sigma_u, 0.5 * sigma_w], rtol=1e-5)
    np.testing.assert_allclose(g[1], [0.0, sigma_u, 0.0], rtol=1e-5, atol=1e-15)


def test_scales_at_100m_hand_value() -> None:
    # h = 328.084 ft: 0.177 + 0.000823 h = 0.447013; sigma_w = 3 kt = 1.54333 m/s.
    s = dryden_scales(100.0, "moderate")
    assert s.sigma_w[0] == pytest.approx(1.54333, rel=1e-5)
    assert s.sigma_u[0] == pytest.approx(1.54333 / 0.447013**0.4, rel=1e-5)
    assert s.length_u[0] == pytest.approx(328.084 / 0.447013**1.2 * FT, rel=1e-5)


@pytest.mark.parametrize("h_m", [3.5, 50.0, 150.0, 300.0])
def test_intensity_ordering(h_m: float) -> None:
    light, moderate, severe = (dryden_scales(h_m, lv) for lv in ("light", "moderate", "severe"))
    for name in ("sigma_u", "sigma_v", "sigma_w"):
        assert 0.0 < getattr(light, name)[0] < getattr(moderate, name)[0]
        assert getattr(moderate, name)[0] < getattr(severe, name)[0]
    assert np.all(np.asarray(dryden_scales(h_m, "none").sigma_u) == 0.0)


def test_altitude_clamped_to_low_altitude_range() -> None:
    s = dryden_scales(np.array([0.0, -5.0, 1000.0 * FT, 2000.0]), "light")
    ref_lo = mil_scales(10.0 * FT, "light")
    ref_hi = mil_scales(1000.0 * FT, "light")
    for i, ref in ((0, ref_lo), (1, ref_lo), (2, ref_hi), (3, ref_hi)):
        np.testing.assert_allclose(
            [s.sigma_u[i], s.sigma_w[i], s.length_u[i], s.length_w[i]], ref, rtol=1e-5
        )


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"turbulence": "strong"}, "turbulence"),
        ({"turbulence": "Moderate"}, "turbulence"),
        ({"steady_ned": (1.0, 2.0)}, "steady_ned"),
        ({"steady_ned": (1.0, float("nan"), 0.0)}, "steady_ned"),
        ({"steady_ned": "abc"}, "steady_ned"),
    ],
)
def test_params_validation_names_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        WindParams(**kwargs)  # type: ignore[arg-type]


def test_turbulence_error_lists_allowed_values() -> None:
    with pytest.raises(ValueError, match=r"none.*light.*moderate.*severe"):
        WindParams(turbulence="extreme")


def test_params_defaults_off_and_frozen() -> None:
    p = WindParams()
    assert p.steady_ned == (0.0, 0.0, 0.0)
    assert p.turbulence == "none"
    assert not p.turbulence_enabled
    with pytest.raises(AttributeError):
        p.turbulence = "light"  # type: ignore[misc]


@pytest.mark.parametrize("dt", [0.0, -0.01, float("inf")])
def test_dt_validation(dt: float) -> None:
    with pytest.raises(ValueError, match="dt"):
        DrydenTurbulence(WindParams(turbulence="light"), dt=dt)


def test_step_shape_validation() -> None:
    turb = DrydenTurbulence(WindParams(turbulence="light"), dt=0.01)
    state = turb.initial_state(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="noise"):
        turb.step(state, np.zeros((3, 3)), 27.5, 100.0)
    with pytest.raises(ValueError, match="airspeed"):
        turb.step(state, np.zeros((3, 5)), np.full(2, 27.5), 100.0)
    with pytest.raises(ValueError, match="state"):
        turb.step(np.zeros((3, 4)), np.zeros((3, 5)), 27.5, 100.0)
    with pytest.raises(ValueError, match="noise"):
        turb.initial_state(np.zeros((3, 3)))


# ----------------------------------------------------------------------------- turbulence off


def test_none_gives_exact_zeros_and_consumes_no_noise() -> None:
    turb = DrydenTurbulence(WindParams(steady_ned=(3.0, -2.0, 0.5)), dt=0.01)
    assert not turb.enabled
    assert turb.noise_dim == 0
    assert turb.init_noise_dim == 0
    rng = np.random.default_rng(7)
    before = rng.bit_generator.state
    n = 6
    state = turb.initial_state(rng.standard_normal((n, turb.init_noise_dim)))
    for _ in range(5):
        g = turb.step(state, rng.standard_normal((n, turb.noise_dim)), 27.5, 100.0)
        assert g.shape == (n, 3)
        assert np.all(g == 0.0)
    assert rng.bit_generator.state == before
    g = turb.step(turb.initial_state(None, n=2), None, 27.5, 100.0)
    assert np.all(g == 0.0)
    assert np.all(turb.gust(state, 100.0) == 0.0)


# ----------------------------------------------------------------------------- discretisation


@pytest.mark.parametrize("level", ["light", "severe"])
@pytest.mark.parametrize("beta", [1e-3, 0.05, 0.7, 3.0])
def test_matches_van_loan_of_mil_transfer_function(level: str, beta: float) -> None:
    """Output autocovariances of the discrete model equal those of the MIL H_v(s).

    H_v is realised in controllable canonical form in physical time, driven by white noise
    of two-sided intensity pi (the MIL spectra are one-sided), and discretised by Van Loan.
    """
    airspeed, h = 27.5, 80.0
    sigma, _, length, _ = mil_scales(h, level)
    tc = length / airspeed
    dt = beta * tc
    k_gain = sigma * math.sqrt(length / (math.pi * airspeed))
    a = np.array([[0.0, 1.0], [-1.0 / tc**2, -2.0 / tc]])
    b = np.array([[0.0], [1.0]])
    c = k_gain / tc**2 * np.array([[1.0, math.sqrt(3.0) * tc]])
    q = math.pi
    p_ss = solve_continuous_lyapunov(a, -q * b @ b.T)
    assert (c @ p_ss @ c.T).item() == pytest.approx(sigma**2, rel=1e-10)
    ad, _ = van_loan(a, q * b @ b.T, dt)

    # Module: gust after k steps with zero noise from state e_j gives sigma c Phi^k e_j.
    turb = DrydenTurbulence(WindParams(turbulence=level), dt=dt)
    state = np.array([[0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]])
    readout = turb.gust(state, h)[:, 1]  # sigma * c_norm, with stationary covariance I
    mod_state = state.copy()
    mil_k = np.eye(2)
    for k in range(1, 6):
        g = turb.step(mod_state, np.zeros((2, 5)), airspeed, h)[:, 1]
        mil_k = ad @ mil_k
        gamma_mil = (c @ mil_k @ p_ss @ c.T).item()
        gamma_mod = float(g @ readout)  # sigma^2 c Phi^k I c^T
        dryden = sigma**2 * (1.0 - k * beta / 2.0) * math.exp(-k * beta)
        assert gamma_mod == pytest.approx(gamma_mil, rel=1e-8, abs=1e-12 * sigma**2)
        assert gamma_mod == pytest.approx(dryden, rel=1e-8, abs=1e-12 * sigma**2)


@settings(max_examples=60, deadline=None)
@given(beta=st.floats(min_value=1e-4, max_value=20.0))
def test_discrete_model_is_exact(beta: float) -> None:
    a, b, phi, chol = dryden_discrete_model(beta)
    assert a == pytest.approx(math.exp(-beta), rel=1e-14)
    assert a * a + b * b == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(phi, expm(A_NORM * beta), rtol=1e-10, atol=1e-14)
    if beta <= 3.0:  # Van Loan's block exponential grows like exp(2 beta): loses accuracy
        _, qd = van_loan(A_NORM, np.diag([0.0, 4.0]), beta)  # B = [0, 2]: stationary cov I
        np.testing.assert_allclose(chol @ chol.T, qd, rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(chol @ chol.T + phi @ phi.T, np.eye(2), atol=1e-13)
    assert chol[0, 1] == 0.0


def test_small_beta_noise_has_no_cancellation() -> None:
    # q11 = e^{-2b} sum_{k>=3} (2b)^k / k! = (4/3) b^3 (1 - 1.5 b + O(b^2)).
    for beta in (1e-7, 1e-6, 1e-5):
        _, _, _, chol = dryden_discrete_model(beta)
        assert chol[0, 0] ** 2 == pytest.approx(4.0 / 3.0 * beta**3 * (1.0 - 1.5 * beta), rel=1e-9)
    # Both branches of the series switch (at 2 beta = 0.5) agree.
    lo = dryden_discrete_model(0.25 * (1 - 1e-12))[3]
    hi = dryden_discrete_model(0.25 * (1 + 1e-12))[3]
    np.testing.assert_allclose(lo, hi, rtol=1e-9)


def test_heterogeneous_batch_matches_scipy_update() -> None:
    """Each aircraft uses its own V and h: compare one step with a scipy-built update."""
    dt = 0.01
    airspeed = np.array([15.0, 27.5, 35.0, 0.0])
    alt = np.array([20.0, 100.0, 250.0, 60.0])
    turb = DrydenTurbulence(WindParams(turbulence="moderate"), dt=dt)
    rng = np.random.default_rng(3)
    state0 = turb.initial_state(rng.standard_normal((4, 5)))
    noise = rng.standard_normal((4, 5))
    state = state0.copy()
    g = turb.step(state, noise, airspeed, alt)
    for i in range(4):
        sigma_u, sigma_w, length_u, length_w = mil_scales(alt[i], "moderate")
        bu = airspeed[i] * dt / length_u
        bw = airspeed[i] * dt / length_w
        au = math.exp(-bu)
        x0 = au * state0[i, 0] + math.sqrt(1 - au * au) * noise[i, 0]
        out = [x0]
        for beta, sl in ((bu, slice(1, 3)), (bw, slice(3, 5))):
            ad, qd = van_loan(A_NORM, np.diag([0.0, 4.0]), beta)
            lq = np.linalg.cholesky(qd) if beta > 0 else np.zeros((2, 2))
            out.extend(ad @ state0[i, sl] + lq @ noise[i, sl])
        np.testing.assert_allclose(state[i], out, rtol=1e-6, atol=1e-9)
        r3 = math.sqrt(3.0)
        expected = [
            sigma_u * out[0],
            sigma_u * (out[1] + r3 * out[2]) / 2,
            sigma_w * (out[3] + r3 * out[4]) / 2,
        ]
        np.testing.assert_allclose(g[i], expected, rtol=1e-5, atol=1e-9)
    # Zero airspeed freezes the turbulence.
    np.testing.assert_array_equal(state[3], state0[3])


# ----------------------------------------------------------------------------- statistics


def test_initial_state_is_stationary() -> None:
    turb = DrydenTurbulence(WindParams(turbulence="severe"), dt=0.01)
    n = 200_000
    rng = np.random.default_rng(11)
    sigma_u, sigma_w, _, _ = mil_scales(100.0, "severe")
    state = turb.initial_state(rng.standard_normal((n, turb.init_noise_dim)))
    g0 = turb.gust(state, 100.0)
    g1 = turb.step(state, rng.standard_normal((n, turb.noise_dim)), 27.5, 100.0)
    np.testing.assert_allclose(turb.gust(state, 100.0), g1, rtol=1e-12)
    var = np.array([sigma_u**2, sigma_u**2, sigma_w**2])
    for g in (g0, g1):
        np.testing.assert_allclose(g.var(axis=0), var, rtol=0.02)  # std of estimate 0.3 %


@pytest.mark.slow
def test_long_run_variance_and_autocorrelation() -> None:
    """512 aircraft x 25,000 steps at V = 27.5 m/s, h = 100 m, moderate, dt = 0.02 s."""
    airspeed, h, dt = 27.5, 100.0, 0.02
    n, steps = 512, 25_000
    sigma_u, sigma_w, length_u, length_w = mil_scales(h, "moderate")
    tu, tw = length_u / airspeed, length_w / airspeed
    # Lags (in steps) at which autocorrelations are accumulated, per component.
    lags = {
        0: [1, round(tu / dt)],
        1: [1, round(0.5 * tu / dt), round(tu / dt), round(2 * tu / dt)],
        2: [1, round(0.5 * tw / dt), round(tw / dt), round(2 * tw / dt)],
    }
    depth = max(max(v) for v in lags.values()) + 1
    turb = DrydenTurbulence(WindParams(turbulence="moderate"), dt=dt)
    rng = np.random.default_rng(2024)
    state = turb.initial_state(rng.standard_normal((n, turb.init_noise_dim)))
    vv, hh = np.full(n, airspeed), np.full(n, h)
    ring = np.zeros((depth, n, 3))
    sum_g = np.zeros(3)
    sum_sq = np.zeros(3)
    sum_uv = 0.0
    sum_lag = {c: np.zeros(len(v)) for c, v in lags.items()}
    count_lag = {c: np.zeros(len(v)) for c, v in lags.items()}
    chunk = 500
    for start in range(0, steps, chunk):
        noise = rng.standard_normal((chunk, n, turb.noise_dim))
        for j in range(chunk):
            k = start + j
            g = turb.step(state, noise[j], vv, hh, out=ring[k % depth])
            sum_g += g.sum(axis=0)
            sum_sq += np.einsum("ij,ij->j", g, g)
            sum_uv += float(g[:, 0] @ g[:, 1])
            for c, lag_list in lags.items():
                for m, lag in enumerate(lag_list):
                    if k >= lag:
                        sum_lag[c][m] += float(g[:, c] @ ring[(k - lag) % depth, :, c])
                        count_lag[c][m] += n
    total = n * steps
    var = sum_sq / total
    sigma2 = np.array([sigma_u**2, sigma_u**2, sigma_w**2])
    # Mean zero (std of the estimate 0.009 sigma for u), variance sigma^2 (std < 1 %).
    assert np.all(np.abs(sum_g / total) < 0.05 * np.sqrt(sigma2))
    np.testing.assert_allclose(var, sigma2, rtol=0.04)
    # u: first-order filter, rho(k) = exp(-k V dt / L_u); lag one checked on 1 - rho.
    # Autocorrelations are normalised by the sample variance (the estimator is a ratio).
    rho_u = sum_lag[0] / count_lag[0] / var[0]
    beta_u = airspeed * dt / length_u
    assert 1.0 - rho_u[0] == pytest.approx(-math.expm1(-beta_u), rel=0.05)
    assert rho_u[1] == pytest.approx(math.exp(-lags[0][1] * beta_u), abs=0.03)
    # v, w: R(tau) / sigma^2 = (1 - V tau / (2 L)) exp(-V tau / L).
    for c, length in ((1, length_u), (2, length_w)):
        rho = sum_lag[c] / count_lag[c] / var[c]
        x = np.array(lags[c]) * airspeed * dt / length
        theory = (1.0 - x / 2.0) * np.exp(-x)
        assert 1.0 - rho[0] == pytest.approx(1.0 - theory[0], rel=0.1)
        np.testing.assert_allclose(rho[1:], theory[1:], atol=0.03)
    # Components independent.
    assert sum_uv / total / math.sqrt(var[0] * var[1]) == pytest.approx(0.0, abs=0.03)


# ----------------------------------------------------------------------------- determinism


def test_determinism_and_batch_equals_single() -> None:
    turb = DrydenTurbulence(WindParams(turbulence="light"), dt=0.01)
    n, steps = 5, 50
    rng = np.random.default_rng(5)
    init = rng.standard_normal((n, 5))
    noise = rng.standard_normal((steps, n, 5))
    v = np.linspace(20.0, 32.0, n)
    h = np.linspace(30.0, 200.0, n)

    def run(rows: slice) -> np.ndarray:
        state = turb.initial_state(init[rows])
        return np.stack([turb.step(state, noise[k, rows], v[rows], h[rows]) for k in range(steps)])

    batch = run(slice(None))
    np.testing.assert_array_equal(batch, run(slice(None)))
    for i in range(n):
        np.testing.assert_array_equal(batch[:, i : i + 1], run(slice(i, i + 1)))
    other = noise.copy()
    other[10, 2, 3] += 1.0
    state = turb.initial_state(init)
    changed = np.stack([turb.step(state, other[k], v, h) for k in range(steps)])
    assert not np.array_equal(changed[:, 2], batch[:, 2])
    np.testing.assert_array_equal(changed[:, [0, 1, 3, 4]], batch[:, [0, 1, 3, 4]])
    np.testing.assert_array_equal(changed[:10], batch[:10])


# ----------------------------------------------------------------------------- steady wind


def test_steady_wind_heading_east() -> None:
    # Air moving north seen from an aircraft heading east: from the left, along -y body.
    w = steady_wind_body((5.0, 0.0, 0.0), 0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(w, [[0.0, -5.0, 0.0]], atol=1e-12)


def test_steady_wind_matches_scipy_rotation() -> None:
    rng = np.random.default_rng(9)
    n = 50
    phi = rng.uniform(-math.pi, math.pi, n)
    theta = rng.uniform(-1.4, 1.4, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    w_ned = np.array([4.0, -3.0, 1.0])
    body_to_ned = Rotation.from_euler("ZYX", np.column_stack([psi, theta, phi]))
    expected = body_to_ned.inv().apply(w_ned)
    np.testing.assert_allclose(steady_wind_body(w_ned, phi, theta, psi), expected, atol=1e-12)
    # Per-aircraft winds (N, 3) are rotated row by row.
    w_rows = rng.normal(size=(n, 3))
    got = steady_wind_body(w_rows, phi, theta, psi)
    np.testing.assert_allclose(got, body_to_ned.inv().apply(w_rows), atol=1e-12)
    assert got.shape == (n, 3)


def test_module_exports() -> None:
    assert set(wind.__all__) >= {"WindParams", "DrydenTurbulence", "steady_wind_body"}


def test_kernel_callable_from_njit_matches_step() -> None:
    from numba import njit

    @njit
    def outer(state, noise, v, h, sigma_w, dt, out):
        wind.dryden_step_kernel(state, noise, v, h, sigma_w, dt, out)

    turb = DrydenTurbulence(WindParams(turbulence="severe"), dt=0.02)
    rng = np.random.default_rng(1)
    state = turb.initial_state(rng.standard_normal((3, 5)))
    noise = rng.standard_normal((3, 5))
    v, h = np.array([20.0, 27.5, 30.0]), np.array([40.0, 100.0, 900.0])
    s1, s2, out = state.copy(), state.copy(), np.empty((3, 3))
    sigma_w = wind.vertical_intensity("severe")
    assert sigma_w == pytest.approx(0.1 * 45.0 * KT, rel=1e-12)
    outer(s1, noise, v, h, sigma_w, 0.02, out)
    np.testing.assert_array_equal(out, turb.step(s2, noise, v, h))
    np.testing.assert_array_equal(s1, s2)
