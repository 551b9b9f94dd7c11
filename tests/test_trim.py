"""Trim against the independent reference model of ``test_dynamics.py``.

The reference (plain NumPy, numbers transcribed from ``shared/reference/aerosonde.md``)
checks that the package's trim really is an equilibrium; an independent trim solved here
with :func:`scipy.optimize.root` on the reference model checks that it is the same one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.optimize import root

# The reference model lives in the sibling test module (pytest puts tests/ on sys.path).
from test_dynamics import (
    CL0,
    CLA,
    CLDE,
    G0,
    KP,
    MASS,
    PROP_RADIUS,
    SHAFT_INERTIA,
    S,
    ref_derivatives,
    ref_engine_power,
    ref_isa,
    ref_propeller,
)

import uasfault_env
from uasfault_env.dynamics import plant_derivatives

DYNAMIC = slice(3, 12)  # u, v, w, phi, theta, psi, p, q, r (the Euler rates vanish too)
ALTITUDE = 200.0
# The 0.05 rad climb once broke trim.py's Newton iteration (throttle overshoot past the
# engine table's edge); the independent solve finds alpha 0.05462 rad, elevator -0.08733
# rad, throttle 0.9154.
CASES = [(22.0, 0.0), (27.5, 0.0), (32.0, 0.0), (27.5, 0.02), (27.5, 0.05)]


@functools.cache
def trimmed(airspeed: float, gamma: float) -> uasfault_env.TrimPoint:
    return uasfault_env.trim(airspeed=airspeed, altitude=ALTITUDE, flight_path_angle=gamma)


def ref_shaft_acceleration(state: np.ndarray, throttle: float) -> float:
    temperature, pressure, rho = ref_isa(-state[2])
    _, prop_w = ref_propeller(float(np.linalg.norm(state[3:6])), state[12], rho)
    engine_w = ref_engine_power(state[12], throttle, pressure, temperature)
    return (engine_w - prop_w) / (SHAFT_INERTIA * state[12])


def ref_trim_state(alpha: float, omega: float, airspeed: float, gamma: float) -> np.ndarray:
    x = np.zeros(13)
    x[2] = -ALTITUDE
    x[3], x[5] = airspeed * math.cos(alpha), airspeed * math.sin(alpha)
    x[7] = alpha + gamma
    x[12] = omega
    return x


def ref_trim(airspeed: float, gamma: float) -> np.ndarray:
    """(alpha, elevator, throttle, omega) zeroing u', w', q', omega' of the reference."""

    def residual(z: np.ndarray) -> np.ndarray:
        alpha, elevator, throttle, omega_100 = z
        x = ref_trim_state(alpha, 100.0 * omega_100, airspeed, gamma)
        rho = ref_isa(ALTITUDE)[2]
        thrust, _ = ref_propeller(airspeed, x[12], rho)
        xdot, _ = ref_derivatives(x[:12], 0.0, elevator, thrust)
        return np.array([xdot[3], xdot[5], xdot[10], ref_shaft_acceleration(x, throttle)])

    # Initial guess from physics alone: lift = weight, and J ~ 0.57 (near peak efficiency).
    cl = MASS * G0 / (0.5 * ref_isa(ALTITUDE)[2] * airspeed**2 * S)
    omega_guess = 2.0 * math.pi * airspeed / (0.57 * 2.0 * PROP_RADIUS)
    guess = np.array([(cl - CL0) / CLA, -0.1, 0.8, omega_guess / 100.0])
    sol = root(residual, guess, method="hybr", tol=1e-13)
    assert sol.success, sol.message
    return sol.x * np.array([1.0, 1.0, 1.0, 100.0])


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"Va{c[0]}-gamma{c[1]}")
def case(request: pytest.FixtureRequest) -> tuple[float, float]:
    # (airspeed, flight path angle); trim() runs inside each test (cached).
    return request.param


def test_trim_point_geometry(case: tuple[float, float]) -> None:
    airspeed, gamma = case
    tp = trimmed(airspeed, gamma)
    x = tp.state
    assert x.shape == (13,)
    assert float(np.linalg.norm(x[3:6])) == pytest.approx(airspeed, rel=1e-12)
    assert math.atan2(x[5], x[3]) == pytest.approx(tp.alpha, abs=1e-12)
    assert x[4] == 0.0 and x[6] == 0.0 and tp.aileron == 0.0
    assert x[7] - tp.alpha == pytest.approx(gamma, abs=1e-12)
    assert -x[2] == pytest.approx(ALTITUDE)
    assert 0.0 < tp.throttle < 1.0
    assert -0.1 < tp.alpha < 0.3  # inside the AeroSim validity box
    assert abs(tp.elevator) < math.radians(25.0)  # inside the paper's surface limit


def test_trim_is_equilibrium_of_reference(
        case: tuple[float, float]) -> None:
    airspeed, gamma = case
    tp = trimmed(airspeed, gamma)
    x = tp.state
    rho = ref_isa(ALTITUDE)[2]
    thrust, _ = ref_propeller(airspeed, x[12], rho)
    assert tp.thrust == pytest.approx(thrust, rel=1e-9)
    xdot, alpha_dot = ref_derivatives(x[:12], tp.aileron, tp.elevator, thrust)
    assert np.max(np.abs(xdot[DYNAMIC])) < 1e-6, xdot
    assert abs(alpha_dot) < 1e-6
    assert abs(ref_shaft_acceleration(x, tp.throttle)) < 1e-6
    # Steady climb along the flight path angle, due north.
    np.testing.assert_allclose(xdot[:3], airspeed * np.array([math.cos(gamma), 0.0,
                                                               -math.sin(gamma)]), atol=1e-9)


def test_trim_is_equilibrium_of_package(
        case: tuple[float, float]) -> None:
    tp = trimmed(*case)
    out = np.zeros(13)
    thrust = plant_derivatives(tp.state.copy(), tp.aileron, tp.elevator, tp.throttle,
                               np.zeros(3), np.zeros(3), KP, out)
    assert thrust == pytest.approx(tp.thrust, rel=1e-12)
    assert np.max(np.abs(out[3:])) < 1e-6, out
    assert tp.residual < 1e-6


def test_lift_balances_weight(case: tuple[float, float]) -> None:
    """Wind-axis balance with q = alpha-dot = 0: L + T sin(alpha) = m g cos(gamma)."""
    airspeed, gamma = case
    tp = trimmed(airspeed, gamma)
    rho = ref_isa(ALTITUDE)[2]
    lift = 0.5 * rho * airspeed**2 * S * (CL0 + CLA * tp.alpha + CLDE * tp.elevator)
    weight = MASS * G0
    assert lift + tp.thrust * math.sin(tp.alpha) == pytest.approx(weight * math.cos(gamma),
                                                                  abs=1e-4)
    assert 0.95 < lift / weight <= 1.0


def test_trim_matches_independent_trim(
        case: tuple[float, float]) -> None:
    airspeed, gamma = case
    tp = trimmed(airspeed, gamma)
    alpha, elevator, throttle, omega = ref_trim(airspeed, gamma)
    assert tp.alpha == pytest.approx(alpha, abs=1e-8)
    assert tp.elevator == pytest.approx(elevator, abs=1e-8)
    assert tp.throttle == pytest.approx(throttle, abs=1e-8)
    assert tp.state[12] == pytest.approx(omega, rel=1e-8)


def test_climb_trim_exists() -> None:
    """The 0.05 rad climb at 200 m is feasible: the reference trims it, and the package's
    own plant is in equilibrium there."""
    alpha, elevator, throttle, omega = ref_trim(27.5, 0.05)
    assert 0.0 < throttle < 0.95
    x = ref_trim_state(alpha, omega, 27.5, 0.05)
    out = np.zeros(13)
    plant_derivatives(x, 0.0, elevator, throttle, np.zeros(3), np.zeros(3), KP, out)
    assert np.max(np.abs(out[3:])) < 1e-6


def test_trim_trends() -> None:
    """Faster flight needs less alpha; climbing needs more throttle."""
    slow, mid, fast = (trimmed(v, 0.0) for v in (22.0, 27.5, 32.0))
    assert slow.alpha > mid.alpha > fast.alpha
    climb = trimmed(27.5, 0.02)
    assert climb.throttle > mid.throttle
    assert climb.thrust > mid.thrust


def test_infeasible_climb_raises_runtime_error() -> None:
    """At 1000 m the engine cannot hold a 0.05 rad climb (throttle would exceed 1)."""
    with pytest.raises(RuntimeError, match="throttle"):
        uasfault_env.trim(airspeed=27.5, altitude=1000.0, flight_path_angle=0.05)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"airspeed": float("nan")}, "airspeed"),
    ({"airspeed": -10.0}, "airspeed"),
    ({"airspeed": 0.0}, "airspeed"),
    ({"flight_path_angle": 0.6}, "flight_path_angle"),
    ({"flight_path_angle": -0.6}, "flight_path_angle"),
    ({"flight_path_angle": float("inf")}, "flight_path_angle"),
    ({"altitude": float("nan")}, "altitude"),
])
def test_bad_inputs_raise(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        uasfault_env.trim(**{"airspeed": 27.5, "altitude": ALTITUDE, **kwargs})
