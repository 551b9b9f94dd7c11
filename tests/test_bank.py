"""Tests of :class:`detectors.bank.UKFBank`, the paper's bank of two UKFs (Yang et al. 2013).

Oracles:

* filterpy: the ``"filterpy"`` engine runs one :class:`filterpy.kalman.UnscentedKalmanFilter`
  per filter; fed the same sensor samples, the batched engine must agree with it to 1e-9;
* the plant: with the sensor noise off, the bank's surface estimates must converge to the
  simulator's true effective surfaces;
* the docstrings: ``x_hat``, ``delta_hat``, ``delta_std`` are documented read-outs of
  ``states`` and ``covariances`` (filter ``2i`` is aircraft i's UKF1, ``2i + 1`` its UKF2;
  lateral states from UKF1, longitudinal ones from UKF2), and ``reset`` starts a filter at
  the measurement (the air velocity at the air data's) with the sensor noise as spread;
* turbulence: a gust moves the air velocity, not the aircraft; the bank's surface
  estimates hold in moderate turbulence, where a still-air model fails.

Only public attributes are used, so the tests hold across optimisations of the engine.
"""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import fly_episode

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents import PIDAutopilot
from detectors import BankParams, UKFBank, bank_kernel
from detectors.bank import PARALLEL_MIN_AIRCRAFT
from uasfault_env.sensors import SensorParams

DEG = math.pi / 180.0
DT = 0.01  #: s, the env's default step
SENSOR_STD = SensorParams().std()  #: the paper's noise (13,), last entry altitude
LATERAL = [1, 3, 5, 6]  #: v p r phi: documented to come from UKF1
LONGITUDINAL = [0, 2, 4, 7]  #: u w q theta: from UKF2
#: Typical size of each augmented state, for the norm-relative comparisons: the paper's
#: sensor noise of u v w p q r phi theta, and 1 deg for the surface.
STATE_SCALE = np.r_[SENSOR_STD[:8], 1.0 * DEG]
RTOL = 1e-9


def fly(faults: str, steps: int, *, noise: bool = True, seed: int = 0,
        wind: str = "none") -> dict[str, Any]:
    """Fly ``steps`` env steps under the PID autopilot; record sensor samples and truth."""
    env = gym.make("UASFault-v0", faults=faults, noise=noise, wind=wind)
    flight = fly_episode(env, seed=seed, steps=steps)
    assert not (flight.terminated or flight.truncated), flight.info["termination"]
    env.close()
    acts = [info["actuators"] for info in flight.infos]
    out = {"meas": np.array([info["measurement_substeps"][-1] for info in flight.infos]),
           "cmd": np.array([[a["aileron_cmd"], a["elevator_cmd"]] for a in acts]),
           "true": np.array([[a["aileron"], a["elevator"]] for a in acts]),
           "time": np.array([info["time"] for info in flight.infos])}
    out["sensor_std"] = env.unwrapped.sensor_params.std()
    # The bank's surface inputs: the true surfaces' moves over each step as the expected
    # increments, but for the aileron from its lock (15 s) on, which is suspect then.
    inputs = np.zeros((len(out["time"]), 4))
    inputs[:, :2] = np.diff(out["true"], axis=0, prepend=out["true"][:1])
    suspect = out["time"] >= 15.0
    inputs[suspect, 0], inputs[suspect, 2] = 0.0, 1.0
    out["inputs"] = inputs
    return out


@pytest.fixture(scope="module")
def lock_flight() -> dict[str, Any]:
    """25 s of the paper's lock-in-place scenario at the paper's noise (aileron locks at 15 s,
    elevator at 22 s)."""
    return fly("paper-lock-in-place", 2500)


def assert_close_scaled(a: np.ndarray, b: np.ndarray, scale: np.ndarray, what: str) -> None:
    """|a - b| <= RTOL (|b| + scale), elementwise, with a readable failure."""
    err = np.abs(a - b)
    bound = RTOL * (np.abs(b) + scale)
    worst = np.unravel_index(np.argmax(err / bound), err.shape)
    assert np.all(err <= bound), (
        f"{what}: worst at {worst}: {a[worst]!r} vs {b[worst]!r} "
        f"(|diff| {err[worst]:.3e} > bound {bound[worst]:.3e})")


@pytest.fixture(scope="module")
def gusty_flight() -> dict[str, Any]:
    """The same scenario in moderate turbulence."""
    return fly("paper-lock-in-place", 2500, wind="moderate")


# ------------------------------------------------------------------ 1. filterpy as oracle
@pytest.mark.parametrize(("integrator", "gusts", "increments"),
                         [("heun", False, True), ("euler", False, False),
                          ("heun", True, True)])
def test_batched_engine_equals_filterpy_engine(lock_flight: dict[str, Any],
                                               gusty_flight: dict[str, Any], integrator: str,
                                               gusts: bool, increments: bool):
    """1,000 steps through the aileron lock (15 s), with and without the surface inputs
    (increments, a suspect aileron from 15 s) and in turbulence (the adaptive noises at
    work): the engines agree to 1e-9."""
    params = BankParams(integrator=integrator)
    start, steps = 1000, 1000  # t = 10 s .. 20 s: steady cruise, then the lock's onset
    flight = gusty_flight if gusts else lock_flight
    meas, cmd = flight["meas"], flight["cmd"]
    banks = {e: UKFBank(1, DT, flight["sensor_std"], params=params, engine=e)
             for e in ("batched", "filterpy")}
    for bank in banks.values():
        bank.reset(0, meas[start], cmd[start])
    fast, ref = banks["batched"], banks["filterpy"]
    for k in range(start + 1, start + 1 + steps):
        inc = flight["inputs"][k][np.newaxis] if increments else None
        for bank in banks.values():
            bank.step(meas[k][np.newaxis], inc)
        if (k - start) % 50 and k != start + steps:
            continue
        tag = f"{integrator}, step {k - start}"
        assert_close_scaled(fast.states, ref.states, STATE_SCALE, f"states ({tag})")
        assert_close_scaled(fast.delta_hat, ref.delta_hat, np.full(2, DEG), f"delta ({tag})")
        assert_close_scaled(fast.x_hat, ref.x_hat, STATE_SCALE[:8], f"x_hat ({tag})")
        sd = np.sqrt(np.einsum("bii->bi", np.abs(ref.covariances)))
        cov_scale = sd[:, :, None] * sd[:, None, :]
        assert_close_scaled(fast.covariances, ref.covariances, cov_scale,
                            f"covariances ({tag})")
        assert_close_scaled(fast.delta_std, ref.delta_std, 1e-3 * np.full(2, DEG),
                            f"delta_std ({tag})")
    # The comparison is not vacuous: the lock moved the aileron and the filters followed.
    true = flight["true"][start + steps]
    assert abs(true[0] - flight["true"][start][0]) > 1.0 * DEG
    assert np.all(np.abs(ref.delta_hat[0] - true) < 0.5 * DEG)


def test_integrator_choice_changes_the_estimates(lock_flight: dict[str, Any]):
    """``BankParams.integrator`` reaches the process model (Euler differs from Heun)."""
    meas, cmd = lock_flight["meas"], lock_flight["cmd"]
    out = {}
    for integrator in ("euler", "heun", "rk4"):
        bank = UKFBank(1, DT, lock_flight["sensor_std"], params=BankParams(integrator=integrator))
        bank.reset(0, meas[1000], cmd[1000])
        for k in range(1001, 1101):
            bank.step(meas[k][np.newaxis])
        out[integrator] = bank.states.copy()
    scale = np.abs(out["heun"]) + STATE_SCALE
    assert np.max(np.abs(out["euler"] - out["heun"]) / scale) > 1e-7
    # Heun and RK4 are both accurate at 0.01 s: they differ far less from each other than
    # Euler does from either.
    assert (np.max(np.abs(out["rk4"] - out["heun"]) / scale)
            < np.max(np.abs(out["euler"] - out["heun"]) / scale))


# ------------------------------------------------------------------ 2. the plant as oracle
def test_noiseless_estimates_converge_to_the_truth():
    """Noise off, surfaces started 3 deg wrong: in steady flight delta is within 0.05 deg."""
    flight = fly("paper-lock-in-place", 3000, noise=False)
    assert np.all(flight["sensor_std"] == 0.0)
    bank = UKFBank(1, DT, flight["sensor_std"])
    start = flight["cmd"][0] + np.array([3.0, -3.0]) * DEG
    bank.reset(0, flight["meas"][0], start)
    hat = [bank.delta_hat[0].copy()]
    for sample in flight["meas"][1:]:
        bank.step(sample[np.newaxis])
        hat.append(bank.delta_hat[0].copy())
    t, true, err = flight["time"], flight["true"], np.abs(np.array(hat) - flight["true"])
    assert np.all(err[0] > 2.9 * DEG)
    # Steady: the true surface moved by less than 0.01 deg over the last 0.5 s.
    hold = 50
    steady = np.zeros_like(true, dtype=bool)
    for k in range(hold, len(t)):
        window = true[k - hold:k + 1]
        steady[k] = np.ptp(window, axis=0) < 0.01 * DEG
    mask = steady & (t[:, None] > 1.0)
    assert mask.mean(axis=0).min() > 0.5, "too little steady flight to test"
    worst = np.degrees(np.where(mask, err, 0.0).max(axis=0))
    assert np.all(worst < 0.05), f"steady-state error (deg) aileron, elevator: {worst}"
    # Both steady levels are covered: cruise trim and the aileron locked at 2 deg.
    locked = mask[:, 0] & (t > 16.5) & (t < 25.0)
    assert locked.sum() > 300 and np.all(np.abs(true[locked, 0] - 2.0 * DEG) < 1e-6)


@pytest.mark.parametrize("wind", ["moderate", "severe"])
def test_estimates_hold_in_turbulence(wind: str):
    """30 s of fault-free flight in turbulence, the surfaces' inputs from the decision's
    healthy servos (as in the wrappers): aileron and elevator RMS errors below 0.15 and
    0.3 deg (a filter flying its model in still air errs by 0.3-0.5 and 1.4-2.5 deg RMS
    there: shared/reference/gusts.md), and no flag."""
    from detectors import FaultDecision
    from uasfault_env.actuators import CHANNELS

    env = gym.make("UASFault-v0", faults="none", wind=wind)
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=7)
    pilot.reset()
    bank = UKFBank(1, DT, SENSOR_STD)
    decision = FaultDecision(1, DT)
    act = info["actuators"]
    bank.reset(0, info["measurement_substeps"][-1],
               np.array([act["aileron_cmd"], act["elevator_cmd"]]))
    decision.reset(0, np.array([act[f"{c}_cmd"] for c in CHANNELS]))
    err = []
    for _ in range(3000):
        obs, _, terminated, _, info = env.step(pilot.act(obs, info))
        assert not terminated
        act = info["actuators"]
        sample = info["measurement_substeps"][-1][np.newaxis]
        bank.step(sample, decision.healthy(np.array([[act[f"{c}_cmd"] for c in CHANNELS]])))
        decision.step(bank.angle_of_attack(sample), bank.delta_hat, bank.delta_std)
        assert not decision.flag.any()
        err.append(bank.delta_hat[0] - [act["aileron"], act["elevator"]])
    rms = np.degrees(np.sqrt(np.mean(np.array(err[200:]) ** 2, axis=0)))
    assert rms[0] < 0.15 and rms[1] < 0.3, f"RMS error (deg) aileron, elevator: {rms}"


# ------------------------------------------------------------------ 3. documented read-outs
def test_readouts_follow_the_documented_layout(lock_flight: dict[str, Any]):
    meas, cmd = lock_flight["meas"], lock_flight["cmd"]
    bank = UKFBank(2, DT, lock_flight["sensor_std"])
    for i in range(2):
        bank.reset(i, meas[1000 + 300 * i], cmd[1000 + 300 * i])
    for k in range(1001, 1201):
        bank.step(np.stack([meas[k], meas[k + 300]]))
    x, cov = bank.states, bank.covariances
    assert x.shape == (4, 9) and cov.shape == (4, 9, 9)
    assert bank.x_hat.shape == (2, 8) and bank.delta_hat.shape == bank.delta_std.shape == (2, 2)
    for i in range(2):
        ukf1, ukf2 = 2 * i, 2 * i + 1
        np.testing.assert_array_equal(bank.x_hat[i, LATERAL], x[ukf1, LATERAL])
        np.testing.assert_array_equal(bank.x_hat[i, LONGITUDINAL], x[ukf2, LONGITUDINAL])
        np.testing.assert_array_equal(bank.delta_hat[i], [x[ukf1, 8], x[ukf2, 8]])
        np.testing.assert_allclose(bank.delta_std[i], np.sqrt([cov[ukf1, 8, 8], cov[ukf2, 8, 8]]),
                                   rtol=1e-15)
        np.testing.assert_allclose(cov[2 * i:2 * i + 2], np.swapaxes(cov[2 * i:2 * i + 2], 1, 2),
                                   rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(cov[2 * i:2 * i + 2]) > 0.0)


def test_reset_starts_at_the_measurement_with_sensor_spread(lock_flight: dict[str, Any]):
    """Rates and attitude at their measurements, the air velocity at the measured air
    data's (u = V cos a cos b, v = V sin b, w = V sin a cos b), each with its sensor
    noise as spread (airspeed for u, V times the sideslip's and alpha's for v and w)."""
    bank = UKFBank(1, DT, SENSOR_STD)
    surfaces = np.array([1.0, -4.0]) * DEG
    sample = lock_flight["meas"][700]
    va, alpha, beta = sample[8:11]
    air = va * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                         math.sin(alpha) * math.cos(beta)])
    spread = np.r_[SENSOR_STD[8], va * SENSOR_STD[10], va * SENSOR_STD[9], SENSOR_STD[3:8]]
    bank.reset(0, sample, surfaces)
    for b in range(2):
        np.testing.assert_allclose(bank.states[b, :3], air, rtol=1e-15)
        np.testing.assert_array_equal(bank.states[b, 3:8], sample[3:8])
        expected = np.diag(np.r_[spread**2, BankParams().initial_surface_std ** 2])
        np.testing.assert_allclose(bank.covariances[b], expected, rtol=1e-14, atol=0)
    np.testing.assert_array_equal(bank.delta_hat[0], surfaces)
    np.testing.assert_allclose(bank.delta_std[0], BankParams().initial_surface_std, rtol=1e-15)


def _group_sizes(lo: int, hi: int) -> set[int]:
    """The aircraft per group of ``bank_range(lo, hi)`` with every width given."""
    sizes, at = set(), lo
    for size in (bank_kernel._LARGE, bank_kernel._SMALL, 1):
        if (hi - at) // size:
            sizes.add(size)
        at += (hi - at) // size * size
    return sizes


@pytest.mark.parametrize("num", [*range(1, 80), 127, 128, 129, 255, 256, 300, 1000, 1024])
def test_group_widths_are_those_of_the_groups(num: int):
    """The bank compiles a group size only if one of its groups has it, serial over all
    aircraft or in parallel chunks, and every group's size has its width."""
    chunk = bank_kernel._CHUNK
    serial = _group_sizes(0, num)
    chunks = set().union(*(_group_sizes(lo, min(num, lo + chunk))
                           for lo in range(0, num, chunk)))
    assert serial == chunks
    widths = bank_kernel.group_widths(num)
    sizes = (bank_kernel._LARGE, bank_kernel._SMALL, 1)
    assert {size for size, w in zip(sizes, widths, strict=True) if w is not None} == serial
    for size, w in zip(sizes, widths, strict=True):
        assert w is None or len(w) == 2 * size


#: Aircraft of the threaded bank's tests: two work items, the second with every group width.
_THREADED = bank_kernel._CHUNK + 2 * bank_kernel._LARGE + bank_kernel._SMALL + 3


def test_parallel_bank_equals_single_aircraft_banks(lock_flight: dict[str, Any]):
    """N >= PARALLEL_MIN_AIRCRAFT runs the threaded kernel (with 2+ numba threads), here
    with aircraft in large and small SIMD groups and alone: each aircraft's filters equal
    a one-aircraft bank's fed the same samples, bit for bit."""
    meas, cmd, std = lock_flight["meas"], lock_flight["cmd"], lock_flight["sensor_std"]
    n = _THREADED
    assert PARALLEL_MIN_AIRCRAFT <= n <= 2 * bank_kernel._CHUNK
    offsets = np.arange(n) * 11  # n different stretches of flight
    many = UKFBank(n, DT, std)
    singles = [UKFBank(1, DT, std) for _ in range(n)]
    for i in range(n):
        many.reset(i, meas[offsets[i]], cmd[offsets[i]])
        singles[i].reset(0, meas[offsets[i]], cmd[offsets[i]])
    for k in range(1, 101):
        many.step(meas[offsets + k])
        for i, bank in enumerate(singles):
            bank.step(meas[offsets[i] + k][np.newaxis])
    for i, bank in enumerate(singles):
        np.testing.assert_array_equal(many.states[2 * i:2 * i + 2], bank.states)
        np.testing.assert_array_equal(many.covariances[2 * i:2 * i + 2], bank.covariances)


def test_a_copied_threaded_bank_flies_as_the_original(lock_flight: dict[str, Any]):
    """A threaded bank's copies (pickled, deep-copied) fly on as the bank does, bit for bit:
    the address its chunks call :func:`~detectors.bank_kernel.bank_range` at is found
    again, not copied."""
    meas, cmd, std = lock_flight["meas"], lock_flight["cmd"], lock_flight["sensor_std"]
    n = _THREADED  # the widths of test_parallel_bank_equals_single_aircraft_banks
    offsets = np.arange(n) * 7
    bank = UKFBank(n, DT, std)
    for i in range(n):
        bank.reset(i, meas[offsets[i]], cmd[offsets[i]])
    for k in range(1, 6):
        bank.step(meas[offsets + k])
    copies = [pickle.loads(pickle.dumps(bank)), copy.deepcopy(bank)]
    for k in range(6, 31):
        for b in (bank, *copies):
            b.step(meas[offsets + k])
    for b in copies:
        np.testing.assert_array_equal(b.states, bank.states)
        np.testing.assert_array_equal(b.covariances, bank.covariances)


def test_the_threaded_bank_refuses_an_address_for_other_types(lock_flight: dict[str, Any]):
    """bank_parallel checks that the number naming bank_range's argument types is its
    chunks', rather than calling at the address: a ValueError in the threads, which numba
    raises as the cause of a SystemError."""
    meas, std = lock_flight["meas"], lock_flight["sensor_std"]
    n = _THREADED
    bank = UKFBank(n, DT, std)
    args = (0, n, meas[:n].copy(), np.zeros((n, 4)), *bank.kernel_state())
    steps = bank_kernel.group_step_addresses(*args[2:])
    at, key = bank_kernel.compiled_address(bank_kernel.bank_range, (*args, steps))
    with pytest.raises(SystemError) as raised:
        bank_kernel.bank_parallel(*args, steps, at, key ^ 1)
    assert isinstance(raised.value.__cause__, ValueError)
    assert "a kernel's for other argument types" in str(raised.value.__cause__)


@pytest.mark.parametrize("width", [0, 1, 2])
def test_the_bank_refuses_a_group_step_address_for_other_types(lock_flight: dict[str, Any],
                                                               width: int):
    """bank_range checks the number naming group_step's argument types for each group
    width (large, small, lone) before calling at its address: a ValueError (for the first,
    the large groups, before any filter moves)."""
    meas, std = lock_flight["meas"], lock_flight["sensor_std"]
    n = bank_kernel._LARGE + bank_kernel._SMALL + 1  # one group of each width
    bank = UKFBank(n, DT, std)
    args = (0, n, meas[:n].copy(), np.zeros((n, 4)), *bank.kernel_state())
    steps = list(bank_kernel.group_step_addresses(*args[2:]))
    assert all(steps)
    steps[2 * width + 1] ^= 1
    before = bank.states.copy()
    with pytest.raises(ValueError, match="a kernel's for other argument types"):
        bank_kernel.bank_range(*args, tuple(steps))
    if width == 0:
        np.testing.assert_array_equal(bank.states, before)


@pytest.mark.parametrize(("engine", "steps"), [("batched", 300), ("filterpy", 60)])
def test_reset_of_one_aircraft_leaves_the_others_untouched(lock_flight: dict[str, Any],
                                                           engine: str, steps: int):
    """num=3: resetting aircraft 1 changes neither aircraft 0 nor 2, now or later, and
    aircraft 1 then runs as a fresh single-aircraft bank would."""
    meas, cmd, std = lock_flight["meas"], lock_flight["cmd"], lock_flight["sensor_std"]
    offsets = np.array([1000, 1250, 1500])  # three different stretches of flight

    def samples(k: int) -> np.ndarray:
        return meas[offsets + k]

    a, b = (UKFBank(3, DT, std, engine=engine) for _ in range(2))
    for bank in (a, b):
        for i in range(3):
            bank.reset(i, meas[offsets[i]], cmd[offsets[i]])
    for k in range(1, steps + 1):
        a.step(samples(k))
        b.step(samples(k))
    np.testing.assert_array_equal(a.states, b.states)

    k_reset = steps
    a.reset(1, samples(k_reset)[1], cmd[offsets[1] + k_reset])
    single = UKFBank(1, DT, std, engine=engine)
    single.reset(0, samples(k_reset)[1], cmd[offsets[1] + k_reset])
    others = [0, 1, 4, 5]  # filters of aircraft 0 and 2
    np.testing.assert_array_equal(a.states[others], b.states[others])
    np.testing.assert_array_equal(a.covariances[others], b.covariances[others])
    np.testing.assert_array_equal(a.states[2:4], single.states)
    assert not np.allclose(a.states[2:4], b.states[2:4])

    for k in range(k_reset + 1, k_reset + steps + 1):
        a.step(samples(k))
        b.step(samples(k))
        single.step(samples(k)[1][np.newaxis])
    for got, want in ((a.states[others], b.states[others]), (a.states[2:4], single.states)):
        assert_close_scaled(got, want, STATE_SCALE, "states after reset")
    for got, want in ((a.covariances[others], b.covariances[others]),
                      (a.covariances[2:4], single.covariances)):
        sd = np.sqrt(np.einsum("bii->bi", want))
        assert_close_scaled(got, want, sd[:, :, None] * sd[:, None, :], "covariances")
    assert_close_scaled(a.delta_hat[[0, 2]], b.delta_hat[[0, 2]], np.full(2, DEG), "delta")


# ------------------------------------------------------------------ 4. argument checks
@pytest.mark.parametrize(("kwargs", "field"), [
    ({"integrator": "rk5"}, "integrator"),
    ({"alpha": 0.0}, "alpha"),
    ({"beta": -1.0}, "beta"),
    ({"kappa": math.nan}, "kappa"),
    ({"q_velocity": math.nan}, "q_velocity"),
    ({"q_rate": math.inf}, "q_rate"),
    ({"q_angle": -1e-4}, "q_angle"),
    ({"q_surface_min": 0.0}, "q_surface_min"),
    ({"q_surface_min": 2.0 * DEG, "q_surface_max": 1.0 * DEG}, "q_surface_min"),
    ({"adapt_low": 30.0}, "adapt_low"),
    ({"initial_surface_std": -1.0}, "initial_surface_std"),
    ({"noise_floor": 0.0}, "noise_floor"),
    ({"alpha": "1"}, "alpha"),
])
def test_bank_params_reject_invalid_values(kwargs: dict[str, Any], field: str):
    with pytest.raises(ValueError, match=field):
        BankParams(**kwargs)


def test_bank_params_accept_a_negative_kappa():
    assert BankParams(kappa=-1.0).kappa == -1.0


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"engine": "numpy"}, "engine"),
    ({"engine": "Batched"}, "engine"),
    ({"num": 0}, "num"),
    ({"num": 2.0}, "num"),
    ({"dt": 0.0}, "dt"),
    ({"dt": -0.01}, "dt"),
    ({"dt": math.nan}, "dt"),
])
def test_bank_rejects_invalid_arguments(kwargs: dict[str, Any], field: str):
    args: dict[str, Any] = {"num": 1, "dt": DT, "sensor_std": SENSOR_STD, **kwargs}
    with pytest.raises(ValueError, match=field):
        UKFBank(**args)


def test_the_batched_bank_flies_without_importing_filterpy() -> None:
    """filterpy's import pulls in scipy.stats, slower to import than the whole package
    (README, Speed): only the ``"filterpy"`` engine may import it."""
    code = ("import sys, gymnasium as gym, uasfault_env\n"
            "from detectors import UKFBankObservation, UKFBankVectorObservation\n"
            "env = UKFBankObservation(gym.make('UASFault-v0'))\n"
            "env.reset(seed=0)\n"
            "vec = UKFBankVectorObservation(gym.make_vec('UASFault-v0', num_envs=2))\n"
            "vec.reset(seed=0)\n"
            "print(sorted(m for m in ('filterpy', 'scipy.stats') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=600)
    assert done.stdout.strip() == "[]"
