"""The bank's process model against the plant's own derivative, integrated by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detectors import process_model as pm
from detectors.process_model import SMALL_ANGLE, air_terms_near, propagate, trig, turned
from uasfault_env.aerodynamics import air_terms
from uasfault_env.atmosphere import isa
from uasfault_env.dynamics import derivatives
from uasfault_env.params import AerosondeParams

ALTITUDE = 200.0  # m
#: Process-model states (u v w p q r phi theta) in the plant's 12-state order.
_PLANT_INDEX = [3, 4, 5, 9, 10, 11, 6, 7]


@pytest.mark.parametrize("near", [False, True])
def test_turned_equals_the_library_trig_of_the_sum(near: bool):
    """Angle addition with the series for small steps equals the library's trig of the sum;
    larger steps take the library, or, if ``near``, are flagged."""
    rng = np.random.default_rng(0)
    flagged = 0
    for _ in range(2000):
        phi, theta = rng.uniform(-1.5, 1.5, 2)
        # steps inside and outside the series' range
        d_phi, d_theta = rng.uniform(-4 * SMALL_ANGLE, 4 * SMALL_ANGLE, 2)
        got, held = turned(trig(phi, theta), d_phi, d_theta, near)
        small = abs(d_phi) <= SMALL_ANGLE and abs(d_theta) <= SMALL_ANGLE
        assert held == (small or not near)
        flagged += not held
        if held:
            want = (math.cos(phi + d_phi), math.sin(phi + d_phi), math.cos(theta + d_theta),
                    math.sin(theta + d_theta))
            np.testing.assert_allclose(got, want, rtol=0, atol=6e-16)
    assert flagged == (0 if not near else pytest.approx(2000 * (1 - 0.25**2), rel=0.1))


def test_air_terms_near_equal_the_library_air_terms():
    """Angles from a nearby air velocity's by the series equal atan2/asin of the velocity
    (all other terms are the same expressions); increments beyond the series' range or a
    reference flying backwards are flagged."""
    rng = np.random.default_rng(1)
    kp = AerosondeParams().kernel()
    rho = isa(ALTITUDE)[2]
    counts = {True: 0, False: 0}
    for _ in range(3000):
        u0, v0, w0 = rng.normal([24.0, 0.0, 1.0], [3.0, 4.0, 4.0])
        if rng.random() < 0.05:
            u0 = -abs(u0)
        u, v, w = np.array([u0, v0, w0]) + rng.normal(0.0, 1.0, 3) * rng.choice([0.01, 2.0])
        ref = air_terms(u0, v0, w0, rho, kp)
        got, held = air_terms_near(u, v, w, u0, w0, ref[0], ref[1], ref[4], ref[5], rho, kp)
        want = air_terms(u, v, w, rho, kp)
        d_alpha, d_beta = want[0] - ref[0], want[1] - ref[1]
        inside = (u0 > 0 and abs(math.tan(d_alpha)) < 0.99 * SMALL_ANGLE
                  and abs(math.sin(d_beta)) < 0.99 * SMALL_ANGLE)
        outside = u0 <= 0 or max(abs(d_alpha), abs(d_beta)) > 1.01 * SMALL_ANGLE
        assert held or not inside
        assert not held or not outside
        counts[held] += 1
        if held:
            np.testing.assert_allclose(got[:2], want[:2], rtol=0, atol=2e-16 * (1 + abs(
                want[0]) + abs(want[1])) * 4)
            assert got[2:] == want[2:]
    assert min(counts.values()) > 500  # both branches exercised


def _plant_rate(x8: np.ndarray, aileron: float, elevator: float, thrust: float) -> np.ndarray:
    state = np.zeros(12)
    state[2] = -ALTITUDE
    state[_PLANT_INDEX] = x8
    return derivatives(state, aileron, elevator, thrust)[_PLANT_INDEX]


@pytest.mark.parametrize("order", [1, 2, 4])
def test_propagate_integrates_the_plant_derivative(order: int):
    """One step equals Euler, Heun or RK4 on ``uasfault_env.dynamics.derivatives``, the
    own surface moved by its increment before the step and held over it."""
    rng = np.random.default_rng(order)
    kp = AerosondeParams().kernel()
    rho = isa(ALTITUDE)[2]
    dt, thrust = 0.01, 18.0
    for _ in range(50):
        x8 = np.array([25.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.05])
        x8 += rng.normal(0.0, [1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.4, 0.2])
        ail, ele = rng.normal(0.0, 0.1, 2)
        inc = rng.normal(0.0, 0.01)
        xa = np.r_[x8, ail]
        out = np.empty(9)
        propagate(xa, True, inc, ele, thrust, rho, dt, pm.order_key(order), kp, out)

        def f(y: np.ndarray, a: float = float(ail + inc), e: float = float(ele)) -> np.ndarray:
            return _plant_rate(y, a, e, thrust)

        k1 = f(x8)
        if order == 1:
            want = x8 + dt * k1
        elif order == 2:
            want = x8 + 0.5 * dt * (k1 + f(x8 + dt * k1))
        else:
            k2 = f(x8 + 0.5 * dt * k1)
            k3 = f(x8 + 0.5 * dt * k2)
            k4 = f(x8 + dt * k3)
            want = x8 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(out[:8], want, rtol=1e-13, atol=1e-13)
        assert out[8] == ail + inc  # the own surface moved by its increment


@pytest.mark.parametrize("order", [1, 2, 4])
@pytest.mark.parametrize("lanes", [2, 64])
def test_propagate_points_equals_propagate(order: int, lanes: int):
    """The vector kernel on sigma-point clouds around their filters' means equals
    :func:`propagate` point by point (1e-14 relative); points whose increments leave the
    series' range are redone by ``propagate``'s own path, bit for bit."""
    rng = np.random.default_rng(10 * order + lanes)
    kp = AerosondeParams().kernel()
    rho = isa(ALTITUDE)[2]
    dt, thrust, npt = 0.01, 18.0, pm.NS * lanes
    pts = np.full(pm.POINT_FIELDS * pm.POINTS, np.nan)
    row = lambda f: pts[f * pm.POINTS:(f + 1) * pm.POINTS]  # noqa: E731
    states = np.empty((npt, 9))
    for lane in range(lanes):
        mean = np.array([25.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.05, 0.0])
        mean += rng.normal(0.0, [2.0, 2.0, 2.0, 0.5, 0.5, 0.5, 0.4, 0.2, 0.1])
        spread = rng.choice([0.01, 0.5]) * np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1,
                                                     0.1])
        ref = air_terms(mean[0], mean[1], mean[2], rho, kp)
        near = (mean[0], mean[2], ref[0], ref[1], ref[4], ref[5], mean[6], mean[7],
                *trig(mean[6], mean[7]))
        for k in range(pm.NS):
            p = k * lanes + lane
            states[p] = mean + (rng.normal(0.0, spread) if k else 0.0)
            for j in range(8):
                row(pm.PT_X + j)[p] = states[p, j]
            row(pm.PT_AIL)[p], row(pm.PT_ELE)[p] = states[p, 8], -0.02
            row(pm.PT_THRUST)[p], row(pm.PT_RHO)[p] = thrust, rho
            for r, value in enumerate(near):
                row(pm.PT_NEAR_AIR + r)[p] = value
    redone = pm.propagate_points(pts, npt, dt, pm.order_key(order), kp)
    held = row(pm.PT_HELD)[:npt] == 1.0
    assert redone == np.count_nonzero(~held)
    assert 0 < redone < npt  # both paths exercised
    out = np.empty(9)
    for p in range(npt):
        propagate(states[p], True, 0.0, -0.02, thrust, rho, dt, pm.order_key(order), kp,
                  out)
        got = np.array([row(pm.PT_OUT + j)[p] for j in range(8)])
        if held[p]:
            np.testing.assert_allclose(got, out[:8], rtol=1e-14, atol=1e-14)
        else:
            assert np.array_equal(got, out[:8])
