"""The bank's process model against the plant's own derivative, integrated by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detectors.process_model import SMALL_ANGLE, propagate, trig, turned
from uasfault_env.atmosphere import isa
from uasfault_env.dynamics import derivatives
from uasfault_env.params import AerosondeParams

ALTITUDE = 200.0  # m
#: Process-model states (u v w p q r phi theta) in the plant's 12-state order.
_PLANT_INDEX = [3, 4, 5, 9, 10, 11, 6, 7]


def test_turned_equals_the_library_trig_of_the_sum():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        phi, theta = rng.uniform(-1.5, 1.5, 2)
        # steps inside and outside the polynomial range
        d_phi, d_theta = rng.uniform(-4 * SMALL_ANGLE, 4 * SMALL_ANGLE, 2)
        got = turned(trig(phi, theta), d_phi, d_theta)
        want = (math.cos(phi + d_phi), math.sin(phi + d_phi), math.cos(theta + d_theta),
                math.sin(theta + d_theta))
        np.testing.assert_allclose(got, want, rtol=0, atol=6e-16)


def _plant_rate(x8: np.ndarray, aileron: float, elevator: float, thrust: float) -> np.ndarray:
    state = np.zeros(12)
    state[2] = -ALTITUDE
    state[_PLANT_INDEX] = x8
    return derivatives(state, aileron, elevator, thrust)[_PLANT_INDEX]


@pytest.mark.parametrize("order", [1, 2, 4])
def test_propagate_integrates_the_plant_derivative(order: int):
    """One step equals Euler, Heun or RK4 on ``uasfault_env.dynamics.derivatives``."""
    rng = np.random.default_rng(order)
    kp = AerosondeParams().kernel()
    rho = isa(ALTITUDE)[2]
    dt, thrust = 0.01, 18.0
    for _ in range(50):
        x8 = np.array([25.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.05])
        x8 += rng.normal(0.0, [1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.4, 0.2])
        ail, ele = rng.normal(0.0, 0.1, 2)
        xa = np.r_[x8, ail]
        out = np.empty(9)
        propagate(xa, True, ele, thrust, rho, dt, order, kp, out)

        def f(y: np.ndarray, a: float = float(ail), e: float = float(ele)) -> np.ndarray:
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
        assert out[8] == ail  # the filter's own surface is held
