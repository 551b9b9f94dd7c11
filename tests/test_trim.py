"""Trim and steady flight against the independent reference model of ``test_dynamics.py``.

The reference (plain NumPy, numbers transcribed from ``shared/reference/aerosonde.md``)
checks that the package's trim really is an equilibrium; an independent trim solved here
with :func:`scipy.optimize.root` on the reference model checks that it is the same one.
The shared steady-flight equations and solvers (:mod:`uasfault_env.steady`) are checked the
same way: the state of a climbing turn against its kinematics, and a steady turn found by
the level-flight search against the reference's derivatives and a force balance by hand.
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
    ref_aero,
    ref_derivatives,
    ref_engine_power,
    ref_isa,
    ref_propeller,
)

import uasfault_env
from uasfault_env import steady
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


# --- the shared steady-flight equations and solvers (uasfault_env.steady) -------------------


def _unknowns(airspeed: float, alpha: float, beta: float, bank: float, turn_rate: float,
              omega: float = 600.0) -> np.ndarray:
    v = np.zeros(steady.UNKNOWNS)
    v[steady.AIRSPEED], v[steady.ALPHA], v[steady.BETA] = airspeed, alpha, beta
    v[steady.BANK], v[steady.TURN_RATE], v[steady.SHAFT_SPEED] = bank, turn_rate, omega
    return v


@pytest.mark.parametrize("gamma", [0.0, 0.08, -0.05])
def test_steady_state_is_a_steady_climbing_turn(gamma: float) -> None:
    """The reference's kinematics (3-2-1 Euler angles, NED velocity) of the state: airspeed,
    alpha and beta as asked, climb rate V sin(gamma), phi' = theta' = 0, psi' = Omega."""
    va, alpha, beta, bank, turn = 24.0, 0.07, 0.03, -0.5, -0.35
    x = np.empty(13)
    steady.steady_state(_unknowns(va, alpha, beta, bank, turn), ALTITUDE, gamma, 0.4, x)
    u, v, w = x[3:6]
    assert math.sqrt(u * u + v * v + w * w) == pytest.approx(va, rel=1e-12)
    assert math.atan2(w, u) == pytest.approx(alpha, abs=1e-12)
    assert math.asin(v / va) == pytest.approx(beta, abs=1e-12)
    assert (x[6], x[8], -x[2]) == (bank, 0.4, ALTITUDE)
    xdot, _ = ref_derivatives(x[:12], 0.0, 0.0, 0.0)
    assert -xdot[2] == pytest.approx(va * math.sin(gamma), abs=1e-12)
    np.testing.assert_allclose(xdot[6:9], [0.0, 0.0, turn], atol=1e-12)


def test_steady_state_wings_level_pitch_is_alpha_plus_gamma() -> None:
    x = np.empty(13)
    steady.steady_state(_unknowns(27.0, 0.06, 0.0, 0.0, 0.0), ALTITUDE, 0.03, 0.0, x)
    assert x[7] == 0.06 + 0.03
    assert not np.signbit(x[9:12]).any() and not x[9:12].any()  # +0 rates, no turn


def test_newton_on_a_box_against_closed_forms() -> None:
    """z0^2 = 2, z1 = z0 from (0.2, 0), z1 boxed in [0, 1.42]: the root (sqrt 2, sqrt 2),
    every trial inside the box (the Jacobian's 1e-7 probes aside); unboxed, the iteration
    overshoots to z1 = 1.455."""
    seen: list[float] = []

    def residual(z: np.ndarray) -> np.ndarray:
        seen.append(float(z[1]))
        return np.array([z[0] ** 2 - 2.0, z[0] - z[1]])

    z, f = steady.newton(residual, np.array([0.2, 0.0]), np.array([-np.inf, 0.0]),
                         np.array([np.inf, 1.42]))
    np.testing.assert_allclose(z, math.sqrt(2.0), atol=1e-12)
    assert np.max(np.abs(f)) < 1e-12
    assert -1e-6 < min(seen) and max(seen) < 1.42 + 1e-6


def test_newton_takes_minimum_norm_steps_with_more_unknowns_than_equations() -> None:
    """z0 + 2 z1 = 5 from the origin: the minimum-norm point (1, 2), reached in steps of
    at most 0.5 per unknown (|f| falls by 1.25 a step); with tol = 3 the iteration stops
    after two steps, at |f| = 2.5."""
    def residual(z: np.ndarray) -> np.ndarray:
        return np.array([z[0] + 2.0 * z[1] - 5.0])

    unbounded = np.full(2, np.inf)
    z, f = steady.newton(residual, np.zeros(2), -unbounded, unbounded)
    np.testing.assert_allclose(z, [1.0, 2.0], atol=1e-12)
    assert abs(f[0]) < 1e-12
    z, f = steady.newton(residual, np.zeros(2), -unbounded, unbounded, tol=3.0)
    np.testing.assert_allclose(z, [0.5, 1.0], atol=1e-8)
    assert f[0] == pytest.approx(-2.5, abs=1e-8)


def test_trim_gets_past_a_kink_of_the_propulsion_tables() -> None:
    """At 37 m/s at sea level the root sits next to a kink of the engine tables, where a
    Levenberg-Marquardt stalled at throttle 0.97-1.0 (residual 0.04 m/s^2); the trim
    reaches it, as SciPy's hybrid Powell solver does from a nearby start."""
    kp = uasfault_env.AerosondeParams().kernel()
    v, _, _, out = steady.wings_level(37.0, 0.0, 0.0, 0.0, kp)
    assert np.max(np.abs(out[[3, 5, 10, 12]])) < 1e-10

    def residual(z: np.ndarray) -> np.ndarray:
        w = np.array([37.0, z[0], 0.0, 0.0, 0.0, 0.0, z[1], z[2], 100.0 * z[3]])
        f = np.empty(13)
        steady.steady_derivatives(w, 0.0, 0.0, 0.0, kp, np.empty(13), f)
        return f[[3, 5, 10, 12]]

    sol = root(residual, [v[1] + 0.01, v[6] - 0.01, 0.95, v[8] / 100.0 + 0.1],
               method="hybr", tol=1e-13)
    assert sol.success and np.max(np.abs(sol.fun)) < 1e-9
    np.testing.assert_allclose(v[[1, 6, 7]], sol.x[:3], atol=1e-7)
    assert v[7] == pytest.approx(0.961, abs=1e-3)


def test_level_flight_finds_a_steady_turn_of_the_reference() -> None:
    """With the aileron held 0.5 deg off centre (no rudder) the only steady level flight is
    a turn. Checked against the reference model: every dynamic derivative ~0, psi' = the
    turn rate; and by hand: the aerodynamic force and thrust (NED) hold the weight and
    supply the centripetal force m V Omega, perpendicular to the horizontal velocity."""
    tp = trimmed(27.5, 0.0)
    start = np.array([27.5, tp.alpha, 0.0, 0.0, 0.0, 0.0, tp.elevator, tp.throttle,
                      tp.state[12]])
    held = math.radians(0.5)
    sf = steady.level_flight((held, held), (-0.4, 0.4), airspeed=(17.0, 48.0),
                             alpha=(-0.08, 0.28), beta=0.4, bank=0.8, turn_rate=1.0,
                             tolerance=1e-7, start=start, kp=KP, altitude=ALTITUDE)
    assert sf.found and sf.aileron == held and abs(sf.turn_rate) > 0.05
    # The shaft speed where the reference's engine and propeller balance at this throttle
    # (bisection: the propeller's load grows faster with speed than the engine's power).
    x = np.empty(13)
    lo, hi = 200.0, 1500.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        steady.steady_state(_unknowns(sf.airspeed, sf.alpha, sf.beta, sf.bank,
                                      sf.turn_rate, mid), ALTITUDE, 0.0, 0.0, x)
        lo, hi = (mid, hi) if ref_shaft_acceleration(x, sf.throttle) > 0.0 else (lo, mid)
    rho = ref_isa(ALTITUDE)[2]
    thrust, _ = ref_propeller(sf.airspeed, x[12], rho)
    xdot, _ = ref_derivatives(x[:12], sf.aileron, sf.elevator, thrust)
    np.testing.assert_allclose(xdot[3:6], 0.0, atol=1e-5)  # u' v' w', m/s^2
    np.testing.assert_allclose(xdot[9:12], 0.0, atol=1e-5)  # p' q' r', rad/s^2
    np.testing.assert_allclose(xdot[6:9], [0.0, 0.0, sf.turn_rate], atol=1e-9)
    assert abs(xdot[2]) < 1e-9  # level
    # By hand: F_ned = m a, a = Omega x v_ned (the velocity turns at Omega), no climb.
    force, _ = ref_aero(x[3:6], x[9:12], 0.0, sf.aileron, sf.elevator, rho, True)
    phi, theta, psi = x[6:9]
    cf, sf_, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta),
                               math.sin(theta), math.cos(psi), math.sin(psi))
    ned_from_body = np.array([
        [ct * cp, sf_ * st * cp - cf * sp, cf * st * cp + sf_ * sp],
        [ct * sp, sf_ * st * sp + cf * cp, cf * st * sp - sf_ * cp],
        [-st, sf_ * ct, cf * ct]])
    f_ned = ned_from_body @ (force + np.array([thrust, 0.0, 0.0]))
    v_ned = ned_from_body @ x[3:6]
    assert f_ned[2] == pytest.approx(-MASS * G0, abs=1e-3)  # N
    centripetal = MASS * sf.turn_rate * np.array([-v_ned[1], v_ned[0]])
    np.testing.assert_allclose(f_ned[:2], centripetal, atol=1e-3)
    assert np.linalg.norm(centripetal) > 20.0  # a real turn: tens of newtons


def test_level_flight_refuses_an_empty_range() -> None:
    with pytest.raises(ValueError, match="empty range aileron"):
        steady.level_flight((0.1, 0.0), (0.0, 0.0), airspeed=(17.0, 48.0),
                            alpha=(-0.08, 0.28), beta=0.4, bank=0.8, turn_rate=1.0,
                            tolerance=1e-6, start=np.zeros(steady.UNKNOWNS), kp=KP,
                            altitude=ALTITUDE)
