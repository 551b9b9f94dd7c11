"""Plant dynamics against an independent 6-DOF reference written here in plain NumPy.

The reference takes every number straight from ``shared/reference/aerosonde.md`` (AeroSim
``aerosondecfg``), not from :mod:`uasfault_env.params`, so that a mistyped coefficient in
the package makes these tests fail. It is built the textbook way (Beard & McLain ch. 3-4,
Stevens & Lewis ch. 2-3) with matrices rather than the package's expanded scalar forms:

* wind-to-body rotation as the product ``R_y(alpha) R_z(beta)^T`` of two plane rotations;
* aerodynamic moments about the aerodynamic centre, transferred to the CG with
  ``np.cross(r_ac - r_cg, F)``; thrust at the hub with ``np.cross(r_hub - r_cg, [T, 0, 0])``;
* ``J omega' = M - omega x J omega`` solved with the full inertia tensor (no Gamma constants);
* gravity and NED position rates through the 3-2-1 direction cosine matrix;
* ISA density from the troposphere formulas;
* alpha-dot found by fixed-point iteration of the implicit equation
  ``alpha' = (u_r w' - w_r u') / (u_r^2 + w_r^2)``.

Package sign convention (params.py): positive effective aileron rolls right, so AeroSim's
aileron derivatives CYda, Clda, Cnda enter with their signs flipped.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import RegularGridInterpolator

import uasfault_env
from uasfault_env.dynamics import derivatives, plant_derivatives, rk4_step
from uasfault_env.params import AerosondeParams
from uasfault_env.propulsion import engine_power, propeller

#: Airframe constants the compiled plant and propulsion kernels take (package defaults).
KP = AerosondeParams().kernel()

# ---------------------------------------------------------------------------------------
# Reference data, transcribed from aerosonde.md (AeroSim aerosondecfg).
# ---------------------------------------------------------------------------------------
G0 = 9.80665  # m/s^2, standard gravity (ISA)
S, B, C = 0.55, 2.8956, 0.189941  # m^2, m, m
MASS = 13.5  # kg, gross
JX, JY, JZ, JXZ = 0.8244, 1.135, 1.759, 0.1204  # kg m^2, gross
J_TENSOR = np.array([[JX, 0.0, -JXZ], [0.0, JY, 0.0], [-JXZ, 0.0, JZ]])
R_CG = np.array([0.159, 0.0, 0.090])
R_AC = np.array([0.1425, 0.0, 0.0])
R_HUB = np.array([0.0, 0.0, 0.0])

AEROSIM_AILERON = {"CYda": -0.075, "Clda": -0.1695, "Cnda": 0.0108}  # AeroSim's own signs
FLIP = -1.0  # AeroSim positive aileron rolls left; the package's rolls right

CL0, CLA, CLQ, CLAD, CLDE = 0.23, 5.6106, 7.9543, 1.9724, 0.13
CDMIN, CLMIND, OSWALD, CDDE, CDDA = 0.0434, 0.23, 0.75, 0.0135, 0.0302
CYB, CYP, CYR, CYDA = -0.83, 0.0, 0.0, FLIP * AEROSIM_AILERON["CYda"]
CM0, CMA, CMQ, CMAD, CMDE = 0.135, -2.7397, -38.2067, -10.3796, -0.9918
CLB, CLP, CLR, CLDA = -0.13, -0.5051, 0.2519, FLIP * AEROSIM_AILERON["Clda"]
CNB, CNP, CNR, CNDA = 0.0726, -0.069, -0.0946, FLIP * AEROSIM_AILERON["Cnda"]
ASPECT_RATIO = B**2 / S

PROP_RADIUS = 0.254  # m
SHAFT_INERTIA = 0.002 + 1e-4  # propeller + engine shaft, kg m^2
J_TABLE = [-1, 0, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 1, 1.2, 2]
CT_TABLE = [0.0492, 0.0286, 0.0266, 0.0232, 0.0343, 0.034, 0.0372, 0.0314, 0.0254, 0.0117,
            -0.005, -0.0156, -0.0203, -0.0295, -0.04, -0.1115]
CP_TABLE = [0.0199, 0.0207, 0.0191, 0.0169, 0.0217, 0.0223, 0.0254, 0.0235, 0.0212, 0.0146,
            0.0038, -0.005, -0.0097, -0.018, -0.0273, -0.0737]
RPM_GRID = [1500, 2100, 2800, 3500, 4500, 5100, 5500, 6000, 7000]
MAP_GRID = [60, 70, 80, 90, 92, 94, 96, 98, 100]  # kPa
POWER_TABLE = np.array([
    [18.85, 47.12, 65.97, 67.54, 69.12, 67.54, 67.54, 69.12, 86.39],
    [59.38, 98.96, 127.55, 149.54, 151.74, 160.54, 178.13, 200.12, 224.31],
    [93.83, 149.54, 187.66, 237.50, 249.23, 255.10, 307.88, 366.52, 398.77],
    [109.96, 161.27, 245.57, 307.88, 326.20, 351.86, 421.50, 491.14, 531.45],
    [164.93, 245.04, 339.29, 438.25, 447.68, 494.80, 565.49, 673.87, 772.83],
    [181.58, 245.67, 389.87, 496.69, 528.73, 571.46, 662.25, 822.47, 993.37],
    [184.31, 293.74, 403.17, 535.64, 570.20, 622.04, 748.75, 956.09, 1059.76],
    [163.36, 276.46, 420.97, 565.49, 609.47, 691.15, 860.80, 1130.97, 1193.81],
    [124.62, 249.23, 417.83, 586.43, 645.07, 762.36, 996.93, 1246.17, 1429.42],
])  # W, sea-level shaft power, rows RPM, columns MAP
TABLE_TEMPERATURE = 291.15  # K, reference temperature of the power table
MAP_MIN_KPA = 60.0  # documented modelling choice (propulsion.py): MAP at zero throttle

# ISA troposphere (ISO 2533): base values, lapse rate, gas constant of dry air.
ISA_T0, ISA_P0, ISA_LAPSE = 288.15, 101325.0, 0.0065
ISA_R = 287.05287  # J/(kg K), specific gas constant of dry air as fixed by ISO 2533


# ---------------------------------------------------------------------------------------
# Reference model.
# ---------------------------------------------------------------------------------------
def ref_isa(altitude: float) -> tuple[float, float, float]:
    """ISA troposphere: temperature (K), pressure (Pa), density (kg/m^3)."""
    temperature = ISA_T0 - ISA_LAPSE * altitude
    pressure = ISA_P0 * (temperature / ISA_T0) ** (G0 / (ISA_R * ISA_LAPSE))
    return temperature, pressure, pressure / (ISA_R * temperature)


def rot_x(a: float) -> np.ndarray:
    """Passive (frame) rotation about x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def rot_y(a: float) -> np.ndarray:
    """Passive (frame) rotation about y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Passive (frame) rotation about z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def body_from_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """DCM of the 3-2-1 Euler sequence: v_body = C @ v_ned."""
    return rot_x(phi) @ rot_y(theta) @ rot_z(psi)


def body_from_wind(alpha: float, beta: float) -> np.ndarray:
    """v_body = C @ v_wind: body is the stability frame pitched up by alpha, and the wind
    frame is the stability frame yawed by beta."""
    return rot_y(alpha) @ rot_z(beta).T


def euler_rates_matrix(phi: float, theta: float) -> np.ndarray:
    """(phi', theta', psi') = E @ (p, q, r)."""
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def ref_aero(vel: np.ndarray, omega: np.ndarray, alpha_dot: float, aileron: float,
             elevator: float, rho: float,
             alpha_dot_terms: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Aerodynamic force (N) and moment about the CG (N m), body axes."""
    clad, cmad = (CLAD, CMAD) if alpha_dot_terms else (0.0, 0.0)
    va = float(np.linalg.norm(vel))
    alpha = math.atan2(vel[2], vel[0])
    beta = math.asin(vel[1] / va)
    p, q, r = omega
    qbar_s = 0.5 * rho * va**2 * S
    ch, bh = C / (2.0 * va), B / (2.0 * va)
    cl_no_ad = CL0 + CLA * alpha + CLQ * ch * q + CLDE * elevator
    cl = cl_no_ad + clad * ch * alpha_dot
    cd = (CDMIN + (cl_no_ad - CLMIND) ** 2 / (math.pi * OSWALD * ASPECT_RATIO)
          + CDDE * abs(elevator) + CDDA * abs(aileron))
    cy = CYB * beta + CYP * bh * p + CYR * bh * r + CYDA * aileron
    c_l = CLB * beta + CLP * bh * p + CLR * bh * r + CLDA * aileron
    c_m = CM0 + CMA * alpha + CMQ * ch * q + cmad * ch * alpha_dot + CMDE * elevator
    c_n = CNB * beta + CNP * bh * p + CNR * bh * r + CNDA * aileron
    force = body_from_wind(alpha, beta) @ (qbar_s * np.array([-cd, cy, -cl]))
    moment_ac = qbar_s * np.array([B * c_l, C * c_m, B * c_n])
    return force, moment_ac + np.cross(R_AC - R_CG, force)


def ref_derivatives(state: np.ndarray, aileron: float, elevator: float, thrust: float,
                    alpha_dot_terms: bool = True) -> tuple[np.ndarray, float]:
    """12-state derivative (still air) and the converged alpha-dot."""
    phi, theta, psi = state[6:9]
    vel, omega = state[3:6], state[9:12]
    rho = ref_isa(-state[2])[2]
    dcm = body_from_ned(phi, theta, psi)
    thrust_vec = np.array([thrust, 0.0, 0.0])

    def rates(alpha_dot: float) -> np.ndarray:
        force, moment = ref_aero(vel, omega, alpha_dot, aileron, elevator, rho,
                                 alpha_dot_terms)
        force = force + thrust_vec
        moment = moment + np.cross(R_HUB - R_CG, thrust_vec)
        xdot = np.empty(12)
        xdot[0:3] = dcm.T @ vel
        xdot[3:6] = force / MASS + dcm @ np.array([0.0, 0.0, G0]) - np.cross(omega, vel)
        xdot[6:9] = euler_rates_matrix(phi, theta) @ omega
        xdot[9:12] = np.linalg.solve(J_TENSOR, moment - np.cross(omega, J_TENSOR @ omega))
        return xdot

    u, w = vel[0], vel[2]
    alpha_dot = 0.0
    for _ in range(100):
        xdot = rates(alpha_dot)
        new = (u * xdot[5] - w * xdot[3]) / (u * u + w * w)
        if abs(new - alpha_dot) <= 1e-15 * max(1.0, abs(new)):
            alpha_dot = new
            break
        alpha_dot = new
    else:
        raise AssertionError("alpha-dot fixed point did not converge")
    return rates(alpha_dot), alpha_dot


def ref_propeller(airspeed: float, omega: float, rho: float) -> tuple[float, float]:
    """Thrust (N) and shaft power (W) by linear interpolation of CT(J), CP(J)."""
    n = omega / (2.0 * math.pi)
    d = 2.0 * PROP_RADIUS
    j = airspeed / (n * d)
    ct = np.interp(j, J_TABLE, CT_TABLE)
    cp = np.interp(j, J_TABLE, CP_TABLE)
    return rho * n**2 * d**4 * ct, rho * n**3 * d**5 * cp


_POWER_INTERP = RegularGridInterpolator((RPM_GRID, MAP_GRID), POWER_TABLE, method="linear")


def ref_engine_power(omega: float, throttle: float, pressure: float,
                     temperature: float) -> float:
    """Engine power with the package's documented throttle map and temperature correction."""
    rpm = omega * 60.0 / (2.0 * math.pi)
    map_kpa = MAP_MIN_KPA + throttle * (pressure / 1000.0 - MAP_MIN_KPA)
    rpm = min(max(rpm, RPM_GRID[0]), RPM_GRID[-1])
    map_kpa = min(max(map_kpa, MAP_GRID[0]), MAP_GRID[-1])
    power = float(_POWER_INTERP([[rpm, map_kpa]])[0])
    return power * math.sqrt(TABLE_TEMPERATURE / temperature)


def random_states(n: int, seed: int) -> list[tuple[np.ndarray, float, float, float]]:
    """States, aileron, elevator and thrust drawn inside the AeroSim validity box."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        va = rng.uniform(15.0, 50.0)
        alpha = rng.uniform(-0.1, 0.3)
        beta = rng.uniform(-0.5, 0.5)
        x = np.empty(12)
        x[0:2] = rng.uniform(-1000.0, 1000.0, 2)
        x[2] = -rng.uniform(0.0, 3000.0)
        x[3:6] = body_from_wind(alpha, beta) @ np.array([va, 0.0, 0.0])
        x[6] = rng.uniform(-1.0, 1.0)
        x[7] = rng.uniform(-0.6, 0.6)
        x[8] = rng.uniform(-math.pi, math.pi)
        x[9:12] = rng.uniform(-1.0, 1.0, 3)
        aileron = rng.uniform(-1.0, 1.0) * math.radians(15.0)
        elevator = rng.uniform(-1.0, 1.0) * math.radians(25.0)
        thrust = rng.uniform(0.0, 60.0)
        cases.append((x, aileron, elevator, thrust))
    return cases


@pytest.fixture(scope="module")
def trim_point() -> uasfault_env.TrimPoint:
    return uasfault_env.trim(airspeed=27.5, altitude=200.0)


# ---------------------------------------------------------------------------------------
# 0. The reference itself.
# ---------------------------------------------------------------------------------------
def test_reference_self_consistency() -> None:
    """Rotations recover (alpha, beta); ISA matches tabulated values; Gamma-free solve."""
    alpha, beta, va = 0.2, -0.3, 30.0
    uvw = body_from_wind(alpha, beta) @ np.array([va, 0.0, 0.0])
    assert math.atan2(uvw[2], uvw[0]) == pytest.approx(alpha, abs=1e-14)
    assert math.asin(uvw[1] / va) == pytest.approx(beta, abs=1e-14)
    # ISA table (geopotential altitude): rho(0) = 1.2250, rho(1000 m) = 1.1116,
    # rho(3000 m) = 0.90912 kg/m^3; T(3000 m) = 268.65 K, p(3000 m) = 70108.5 Pa.
    assert ref_isa(0.0)[2] == pytest.approx(1.2250, abs=5e-5)
    assert ref_isa(1000.0)[2] == pytest.approx(1.1116, abs=5e-5)
    assert ref_isa(3000.0)[2] == pytest.approx(0.90912, abs=5e-5)
    assert ref_isa(3000.0)[:2] == pytest.approx((268.65, 70108.5), abs=1.0)
    # Gravity in body axes at theta = 90 deg points along -x.
    np.testing.assert_allclose(body_from_ned(0.0, math.pi / 2, 0.0) @ [0, 0, 1], [-1, 0, 0],
                               atol=1e-15)


def test_package_isa_density() -> None:
    from uasfault_env.atmosphere import isa

    for h in (0.0, 200.0, 1000.0, 2500.0, 6000.0):
        np.testing.assert_allclose(isa(h), ref_isa(h), rtol=1e-9)


# ---------------------------------------------------------------------------------------
# 1. Package derivatives against the reference at random states.
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_derivatives_match_reference(seed: int) -> None:
    for x, aileron, elevator, thrust in random_states(100, seed):
        expected, _ = ref_derivatives(x, aileron, elevator, thrust)
        got = derivatives(x, aileron, elevator, thrust)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9,
                                   err_msg=f"state {x}, da {aileron}, de {elevator}, T {thrust}")


def test_aero_forces_match_reference() -> None:
    """aerodynamics.aero_forces on its own, at a non-zero alpha-dot, and its alpha-dot slopes.

    Also guards against a stale numba cache: ``cache=True`` only invalidates a kernel when
    its own file changes, so an edit to aerodynamics.py can leave dynamics.py's cached
    kernels running the old code; this test calls the aerodynamics kernel directly.
    """
    from uasfault_env.aerodynamics import aero_forces

    rng = np.random.default_rng(11)
    for x, aileron, elevator, _ in random_states(50, 5):
        rho = ref_isa(-x[2])[2]
        alpha_dot = rng.uniform(-1.0, 1.0)
        got = np.array(aero_forces(*x[3:6], *x[9:12], alpha_dot, aileron, elevator, rho, KP))
        force, moment = ref_aero(x[3:6], x[9:12], alpha_dot, aileron, elevator, rho)
        np.testing.assert_allclose(got[:6], np.concatenate([force, moment]), rtol=1e-10,
                                   atol=1e-9)
        # Forces and moments are affine in alpha-dot: the slope is a difference quotient.
        f0, m0 = ref_aero(x[3:6], x[9:12], 0.0, aileron, elevator, rho)
        f1, m1 = ref_aero(x[3:6], x[9:12], 1.0, aileron, elevator, rho)
        slope = np.concatenate([f1 - f0, m1 - m0])
        np.testing.assert_allclose(got[6:], slope[[0, 2, 3, 4, 5]], rtol=1e-8, atol=1e-9)
        assert abs(slope[1]) < 1e-12  # no side force from alpha-dot


def test_alpha_dot_matches_implicit_solution() -> None:
    """The package's exact alpha-dot solves the implicit equation of the reference."""
    from uasfault_env.dynamics import rigid_body

    zero = np.zeros(3)
    for x, aileron, elevator, thrust in random_states(30, 7):
        _, ref_ad = ref_derivatives(x, aileron, elevator, thrust)
        out = np.zeros(12)
        _, _, _, alpha_dot = rigid_body(x, aileron, elevator, thrust, zero, zero, KP, out)
        assert alpha_dot == pytest.approx(ref_ad, rel=1e-9, abs=1e-10)
        # and it is consistent with the returned u', w'
        implied = (x[3] * out[5] - x[5] * out[3]) / (x[3] ** 2 + x[5] ** 2)
        assert alpha_dot == pytest.approx(implied, rel=1e-12, abs=1e-12)


def test_alpha_dot_terms_matter() -> None:
    """Guard that the comparison is sensitive: dropping CL_alphadot changes w' visibly."""
    x, aileron, elevator, thrust = random_states(1, 3)[0]
    x[10] = 0.8  # strong pitch rate -> strong alpha-dot
    full, alpha_dot = ref_derivatives(x, aileron, elevator, thrust)
    assert abs(alpha_dot) > 0.1
    reduced, _ = ref_derivatives(x, aileron, elevator, thrust, alpha_dot_terms=False)
    assert abs(full[5] - reduced[5]) > 1e-3
    assert abs(full[10] - reduced[10]) > 1e-3
    np.testing.assert_allclose(derivatives(x, aileron, elevator, thrust), full, rtol=1e-9,
                               atol=1e-9)


# ---------------------------------------------------------------------------------------
# 2. Control sign conventions.
# ---------------------------------------------------------------------------------------
def test_positive_aileron_rolls_right(trim_point: uasfault_env.TrimPoint) -> None:
    x = trim_point.state[:12]
    base = derivatives(x, trim_point.aileron, trim_point.elevator, trim_point.thrust)
    step = derivatives(x, trim_point.aileron + math.radians(5.0), trim_point.elevator,
                       trim_point.thrust)
    assert abs(base[9]) < 1e-8
    assert step[9] > 1.0  # rad/s^2: a clear positive roll acceleration
    ref_step, _ = ref_derivatives(x, trim_point.aileron + math.radians(5.0),
                                  trim_point.elevator, trim_point.thrust)
    assert step[9] == pytest.approx(ref_step[9], rel=1e-9)


def test_positive_elevator_pitches_nose_down(trim_point: uasfault_env.TrimPoint) -> None:
    x = trim_point.state[:12]
    base = derivatives(x, trim_point.aileron, trim_point.elevator, trim_point.thrust)
    step = derivatives(x, trim_point.aileron, trim_point.elevator + math.radians(2.0),
                       trim_point.thrust)
    assert abs(base[10]) < 1e-8
    assert step[10] < -1.0  # rad/s^2: nose down
    ref_step, _ = ref_derivatives(x, trim_point.aileron,
                                  trim_point.elevator + math.radians(2.0), trim_point.thrust)
    assert step[10] == pytest.approx(ref_step[10], rel=1e-9)


# ---------------------------------------------------------------------------------------
# 3. Energy: an unpowered glide only loses energy.
# ---------------------------------------------------------------------------------------
def total_energy(x: np.ndarray) -> float:
    omega = x[9:12]
    return (0.5 * MASS * float(x[3:6] @ x[3:6]) + 0.5 * float(omega @ J_TENSOR @ omega)
            + MASS * G0 * (-x[2]))


def test_energy_decreases_without_thrust(trim_point: uasfault_env.TrimPoint) -> None:
    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return derivatives(x, trim_point.aileron, trim_point.elevator, 0.0)

    times = np.arange(0.0, 20.0 + 1e-9, 0.5)
    sol = solve_ivp(rhs, (0.0, 20.0), trim_point.state[:12], method="DOP853", t_eval=times,
                    rtol=1e-9, atol=1e-9)
    assert sol.success
    energy = np.array([total_energy(x) for x in sol.y.T])
    assert np.all(np.diff(energy) < 0.0), np.diff(energy)
    # Drag power at trim is roughly D * Va ~ (T_trim) * Va: the loss is of that order.
    loss_rate = (energy[0] - energy[1]) / 0.5
    assert 0.5 * trim_point.thrust * 27.5 < loss_rate < 2.0 * trim_point.thrust * 27.5


# ---------------------------------------------------------------------------------------
# 4. The plant's RK4 against a high-accuracy integrator.
# ---------------------------------------------------------------------------------------
def _rk4_run(x0: np.ndarray, controls: tuple[float, float, float], dt: float,
             t_end: float) -> np.ndarray:
    zero, work = np.zeros(3), np.zeros((5, 13))
    x = x0.copy()
    for _ in range(round(t_end / dt)):
        rk4_step(x, *controls, zero, zero, dt, KP, work)
    return x


def test_rk4_step_is_fourth_order(trim_point: uasfault_env.TrimPoint) -> None:
    zero = np.zeros(3)
    controls = (trim_point.aileron, trim_point.elevator, trim_point.throttle)
    x0 = trim_point.state.copy()
    x0[9] += math.radians(5.0)  # roll rate
    x0[5] += 2.0  # w

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        out = np.zeros(13)
        plant_derivatives(x, *controls, zero, zero, KP, out)
        return out

    t_end = 5.0
    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-11, atol=1e-11)
    assert sol.success
    exact = sol.y[:, -1]
    # Scale each state by its natural size: positions 100 m, velocities 1 m/s, angles 0.1 rad,
    # rates 0.1 rad/s, shaft speed 100 rad/s.
    scale = np.array([100, 100, 100, 1, 1, 1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 100.0])
    err_fine = np.max(np.abs(_rk4_run(x0, controls, 0.01, t_end) - exact) / scale)
    err_coarse = np.max(np.abs(_rk4_run(x0, controls, 0.02, t_end) - exact) / scale)
    # Observed ~1.3e-7 (u, m/s); a 4th-order method at dt = 0.01 s is C dt^4 with C ~ 10.
    assert err_fine < 5e-7
    assert 16.0 / 2.5 < err_coarse / err_fine < 16.0 * 2.5


# ---------------------------------------------------------------------------------------
# 6. Propulsion tables against hand calculations.
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("advance_ratio", "ct", "cp"), [
    # J = 0.65 halfway between 0.6 and 0.7.
    (0.65, 0.5 * (0.0117 - 0.005), 0.5 * (0.0146 + 0.0038)),
    # J = 0.42: 40 % of the way from 0.4 to 0.45.
    (0.42, 0.0372 + 0.4 * (0.0314 - 0.0372), 0.0254 + 0.4 * (0.0235 - 0.0254)),
    # J = 0.1 exactly on a node.
    (0.1, 0.0266, 0.0191),
])
def test_propeller_hand_calculation(advance_ratio: float, ct: float, cp: float) -> None:
    omega = 550.0  # rad/s
    n = omega / (2.0 * math.pi)  # rev/s
    d = 0.508  # m
    rho = 1.2
    airspeed = advance_ratio * n * d
    thrust, power = propeller(airspeed, omega, rho, KP)
    assert thrust == pytest.approx(rho * n**2 * d**4 * ct, rel=1e-9)
    assert power == pytest.approx(rho * n**3 * d**5 * cp, rel=1e-9)


def test_engine_power_at_table_nodes() -> None:
    """Every node of the 9 x 9 power table, at three altitudes."""
    for altitude in (0.0, 200.0, 1500.0):
        temperature, pressure, _ = ref_isa(altitude)
        correction = math.sqrt(291.15 / temperature)
        for i, rpm in enumerate(RPM_GRID):
            omega = rpm * 2.0 * math.pi / 60.0
            for j, map_kpa in enumerate(MAP_GRID):
                throttle = (map_kpa - 60.0) / (pressure / 1000.0 - 60.0)
                if throttle > 1.0:
                    continue  # manifold pressure above ambient is out of reach
                got = engine_power(omega, throttle, pressure, temperature, KP)
                assert got == pytest.approx(POWER_TABLE[i, j] * correction, rel=1e-9), (
                    f"RPM {rpm}, MAP {map_kpa} kPa, altitude {altitude} m")


def test_engine_power_between_nodes() -> None:
    temperature, pressure = 285.0, 95000.0
    for omega, throttle in ((400.0, 0.3), (620.0, 0.9), (250.0, 0.55)):
        got = engine_power(omega, throttle, pressure, temperature, KP)
        assert got == pytest.approx(ref_engine_power(omega, throttle, pressure, temperature),
                                    rel=1e-9)


def test_shaft_speed_derivative(trim_point: uasfault_env.TrimPoint) -> None:
    """Plant omega' = (P_engine - P_prop) / (J_shaft omega), off trim."""
    x = trim_point.state.copy()
    x[12] *= 0.9
    out = np.zeros(13)
    thrust = plant_derivatives(x, 0.0, trim_point.elevator, 0.7, np.zeros(3), np.zeros(3),
                               KP, out)
    temperature, pressure, rho = ref_isa(-x[2])
    va = float(np.linalg.norm(x[3:6]))
    ref_thrust, prop_w = ref_propeller(va, x[12], rho)
    engine_w = ref_engine_power(x[12], 0.7, pressure, temperature)
    assert thrust == pytest.approx(ref_thrust, rel=1e-9)
    assert out[12] == pytest.approx((engine_w - prop_w) / (SHAFT_INERTIA * x[12]), rel=1e-9)
    expected, _ = ref_derivatives(x[:12], 0.0, trim_point.elevator, ref_thrust)
    np.testing.assert_allclose(out[:12], expected, rtol=1e-9, atol=1e-9)
