"""Sensor suites (uasfault_env.sensors, uasfault_env.sensing): each channel against an
independent computation of what it measures, its rate, delay and lag from the sample
times, the noise and bias processes against their statistics, and the suites' argument
checks.

The references are computed here from the true state the env reports: the ground
velocity rotated to NED with SciPy's rotations, the pitot's lag with SciPy's ``lfilter``,
the specific force from the plant's derivatives (``uasfault_env.derivatives``) and,
independently of the plant's equations, from the finite difference of the ground
velocity.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal
from scipy.spatial.transform import Rotation

import uasfault_env
from agents import PIDAutopilot
from uasfault_env import EnvConfig, SensorGroup, SensorParams, SensorSuite, UASFaultEnv
from uasfault_env.env import UASFaultV1Env
from uasfault_env.sensors import PRESETS, SENSOR_CHANNELS

DEG = math.pi / 180.0
DT = 0.01
G = 9.80665
SMALL_UAS_CHANNELS = ("p", "q", "r", "accel_x", "accel_y", "accel_z", "phi", "theta", "psi",
                      "gnss_v_north", "gnss_v_east", "gnss_v_down", "gnss_north", "gnss_east",
                      "gnss_down", "airspeed", "altitude", "rpm")


def fly(env: gym.Env[Any, Any], seconds: float, seed: int = 3,
        pilot: PIDAutopilot | None = None) -> tuple[list[dict[str, Any]], np.ndarray]:
    """Fly ``env`` with its PID (manoeuvres make it move); the infos of reset and every
    step, and the plant's shaft speed after each (rad/s)."""
    pilot = pilot or PIDAutopilot.from_env(env)
    obs, info = env.reset(seed=seed)
    pilot.reset()
    infos, omega = [info], [env.unwrapped.sim.x[0, 12]]
    for _ in range(round(seconds / env.unwrapped.dt)):
        obs, _, terminated, _, info = env.step(pilot.act(obs, info))
        assert not terminated, info["termination"]
        infos.append(info)
        omega.append(env.unwrapped.sim.x[0, 12])
    return infos, np.array(omega)


def column(infos: list[dict[str, Any]], key: str, channel: int) -> np.ndarray:
    """``info[key][channel]`` of every info (the reset's first)."""
    return np.array([i[key][channel] for i in infos])


def truth(infos: list[dict[str, Any]], name: str) -> np.ndarray:
    return np.array([i["true_state"][name] for i in infos])


def ned_velocity(infos: list[dict[str, Any]]) -> np.ndarray:
    """(K, 3) true ground velocity in NED, the body velocity rotated by the Euler angles."""
    ts = [i["true_state"] for i in infos]
    euler = np.array([[t["psi"], t["theta"], t["phi"]] for t in ts])
    body = np.array([[t["u"], t["v"], t["w"]] for t in ts])
    out: np.ndarray = Rotation.from_euler("ZYX", euler).apply(body)
    return out


@pytest.fixture(scope="module")
def clean_flight() -> tuple[UASFaultEnv, list[dict[str, Any]], np.ndarray]:
    """20 s of the small UAS with vanes, noise off, still air, the references stepping."""
    env = gym.make("UASFault-v1", sensors="small-uas-vanes", noise=False, faults="none",
                   manoeuvres=True, duration=30.0)
    infos, omega = fly(env, 20.0)
    return env.unwrapped, infos, omega


# --------------------------------------------------------------------------- presets
def test_presets_carry_the_documented_channels() -> None:
    assert PRESETS["paper"].channels == SENSOR_CHANNELS
    assert PRESETS["small-uas"].channels == SMALL_UAS_CHANNELS
    vanes = PRESETS["small-uas-vanes"].channels
    assert vanes == (*SMALL_UAS_CHANNELS[:16], "alpha", "beta", "altitude", "rpm")
    assert "thrust" not in vanes and "u" not in vanes


def test_small_uas_numbers_are_the_issue_table() -> None:
    """Each preset number as the sensor table gives it (written out here by hand)."""
    s = PRESETS["small-uas"]
    assert (s.gyro.rate, s.gyro.noise, s.gyro.turn_on, s.gyro.random_walk) == (
        100.0, pytest.approx(0.2 * DEG), pytest.approx(0.5 * DEG), 3.9e-5)
    assert (s.accel.rate, s.accel.noise, s.accel.turn_on, s.accel.random_walk) == (
        100.0, 0.15, 0.2, 6e-3)
    assert (s.attitude.markov, s.attitude.markov_tau) == (pytest.approx(0.3 * DEG), 60.0)
    assert (s.heading.markov, s.heading.markov_tau) == (pytest.approx(1.0 * DEG), 60.0)
    assert (s.gnss_velocity.rate, s.gnss_velocity.delay, s.gnss_velocity.noise) == (
        5.0, 0.12, (0.2, 0.2, 0.4))
    assert (s.gnss_position.rate, s.gnss_position.delay, s.gnss_position.markov,
            s.gnss_position.markov_tau) == (5.0, 0.12, (1.5, 1.5, 3.0), 60.0)
    assert (s.airspeed.rate, s.airspeed.noise, s.airspeed.lag, s.airspeed.turn_on) == (
        50.0, 0.5, 0.05, 0.3)
    assert (s.altitude.rate, s.altitude.noise, s.altitude.markov,
            s.altitude.markov_tau) == (20.0, 0.3, 1.0, 300.0)
    assert (s.rpm.rate, s.rpm.noise_fraction) == (50.0, 0.01)
    assert s.vanes is None and s.thrust is None and s.body_velocity is None
    v = PRESETS["small-uas-vanes"].vanes
    assert v is not None and (v.rate, v.noise, v.lag) == (50.0, pytest.approx(DEG), 0.05)
    shaken = SensorSuite.small_uas(vibration=4.0).channel_values("noise")
    assert shaken[:3] == pytest.approx([0.8 * DEG] * 3)  # the gyros, 4x
    assert shaken[3:6] == pytest.approx([0.6] * 3)  # the accelerometers, 4x


def test_v0_flies_the_paper_and_v1_the_small_uas() -> None:
    v0, v1 = gym.make("UASFault-v0"), gym.make("UASFault-v1")
    assert v0.unwrapped.sensor_channels == SENSOR_CHANNELS
    assert v1.unwrapped.sensor_channels == SMALL_UAS_CHANNELS
    assert v1.observation_space.shape == (20 + 3,)
    names = v1.unwrapped.observation_names
    assert names[:3] == ("p", "q", "r") and "altitude" not in names
    assert names[-6:] == ("airspeed_error", "altitude_error", "roll_error", "prev_aileron",
                          "prev_elevator", "prev_throttle")
    # Every suite on either version; a config's own suite wins over v1's default.
    assert UASFaultV1Env(config=EnvConfig(sensors="paper")).sensor_channels == SENSOR_CHANNELS
    assert UASFaultV1Env(config=EnvConfig()).sensor_channels == SMALL_UAS_CHANNELS
    vec = gym.make_vec("UASFault-v1", num_envs=2)
    assert vec.unwrapped.sensor_channels == SMALL_UAS_CHANNELS
    assert vec.single_observation_space.shape == (23,)
    # SensorParams still gives the paper's suite at those noise levels.
    env = UASFaultEnv(sensors=SensorParams(u=0.6))
    assert env.sensors == SensorSuite.paper(SensorParams(u=0.6))
    assert env.sensor_params == SensorParams(u=0.6)


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"sensors": "noisy"}, ValueError, r"sensors: unknown preset 'noisy'; known presets: "
                                       r"\['paper', 'small-uas', 'small-uas-vanes'\]"),
    ({"sensors": 3}, TypeError, r"sensors must be a preset name"),
    ({"dt": 0.02}, ValueError, r"sensors\.gyro\.rate = 100 Hz exceeds the simulation rate "
                               r"1/dt = 50 Hz"),
    ({"sensors": ["paper"]}, ValueError, r"a list, one per environment, is for "
                                         r"gym\.make_vec"),
    ({"faults": [uasfault_env.SensorFault("alpha", "bias", 1.0, bias=0.1)]}, ValueError,
     r"SensorFault on channel 'alpha', which the suite flown does not carry"),
])
def test_bad_suites_are_refused_naming_the_field(kwargs: dict[str, Any], error: type,
                                                 match: str) -> None:
    with pytest.raises(error, match=match):
        UASFaultV1Env(**kwargs)


@pytest.mark.parametrize(("make", "match"), [
    (lambda: SensorGroup(rate=-5.0), r"SensorGroup\.rate must be None .* > 0 Hz"),
    (lambda: SensorGroup(rate=0.0), r"SensorGroup\.rate"),
    (lambda: SensorGroup(delay=-0.1), r"SensorGroup\.delay must be a time >= 0 s"),
    (lambda: SensorGroup(lag=math.inf), r"SensorGroup\.lag must be a time >= 0 s"),
    (lambda: SensorGroup(noise=(0.1, -0.1)), r"SensorGroup\.noise must be finite and >= 0"),
    (lambda: SensorGroup(markov_tau=0.0), r"SensorGroup\.markov_tau must be a time > 0"),
    (lambda: SensorGroup(rate="fast"), r"SensorGroup\.rate must be a number"),
    (lambda: dataclasses.replace(PRESETS["small-uas"],
                                 gnss_velocity=SensorGroup(noise=(0.2, 0.2))),
     r"SensorSuite\.gnss_velocity\.noise has 2 entries; the group has 3 channels"),
    (lambda: dataclasses.replace(PRESETS["small-uas"], airspeed=None),
     r"groups \['airspeed'\] missing; every suite carries"),
    (lambda: dataclasses.replace(PRESETS["small-uas"], gyro={"rate": 100}),
     r"SensorSuite\.gyro must be a SensorGroup or None"),
    (lambda: dataclasses.replace(PRESETS["small-uas"], vibration=-1.0),
     r"SensorSuite\.vibration must be finite and >= 0"),
    (lambda: uasfault_env.SensorFault("pitot", "bias", 1.0),
     r"SensorFault 'channel' must be one of \['u', 'v'"),
    (lambda: uasfault_env.SensorFault("airspeed", "frozen", 1.0),
     r"SensorFault 'kind' must be one of \('bias', 'drift', 'stuck', 'dropout', 'noise'\)"),
    (lambda: uasfault_env.SensorFault("airspeed", "bias", 1.0, rate=0.1),
     r"parameter 'rate' does not belong to kind 'bias', which takes only 'bias'"),
    (lambda: uasfault_env.SensorFault("airspeed", "stuck", 2.0, 1.0),
     r"SensorFault 'end' must be > start"),
    (lambda: uasfault_env.SensorFault("airspeed", "noise", 2.0, factor=-1.0),
     r"SensorFault 'factor' must be >= 0"),
    (lambda: UASFaultV1Env(faults=[uasfault_env.SensorFault("airspeed", "stuck", 1.0, 5.0),
                                   uasfault_env.SensorFault("airspeed", "bias", 4.0,
                                                            bias=1.0)]),
     r"two sensor faults on channel 'airspeed' at the same time"),
])
def test_bad_groups_and_sensor_faults_are_refused(make: Any, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        make()


# --------------------------------------------------------------------------- channels
def test_gyros_and_attitude_measure_the_true_state(clean_flight: Any) -> None:
    env, infos, _ = clean_flight
    names = env.sensor_channels
    for channel in ("p", "q", "r", "phi", "theta"):
        k = names.index(channel)
        assert np.array_equal(column(infos, "measurement", k), truth(infos, channel)), channel
    psi = truth(infos, "psi")
    wrapped = np.angle(np.exp(1j * psi))  # in (-pi, pi]
    np.testing.assert_allclose(column(infos, "measurement", names.index("psi")), wrapped,
                               rtol=0, atol=1e-12)


def test_accelerometers_measure_the_specific_force(clean_flight: Any) -> None:
    """Against the plant's derivatives at the true state (the specific force is dV/dt +
    omega x V - g), and independently against the finite difference of the true ground
    velocity in NED: the mean specific force over a step (trapezoid of its samples)
    equals the change of velocity over the step less gravity."""
    env, infos, _ = clean_flight
    names = env.sensor_channels
    accel = np.stack([column(infos, "measurement", names.index(c))
                      for c in ("accel_x", "accel_y", "accel_z")], axis=1)
    states = ("north", "east", "down", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
    env_twin = gym.make("UASFault-v1", sensors="small-uas-vanes", noise=False,
                        faults="none", manoeuvres=True, duration=30.0).unwrapped
    pilot = PIDAutopilot.from_env(env_twin)
    obs, info = env_twin.reset(seed=3)
    pilot.reset()
    for k in range(1, 400):
        obs, *_, info = env_twin.step(pilot.act(obs, info))
        ts = info["true_state"]
        x = np.array([ts[s] for s in states])
        a = info["actuators"]
        d = uasfault_env.derivatives(x, a["aileron"], a["elevator"],
                                     float(env_twin.sim.air[0, 3]))
        (u, v, w), (p, q, r) = x[3:6], x[9:12]
        expected = [d[3] + q * w - r * v + G * math.sin(x[7]),
                    d[4] + r * u - p * w - G * math.sin(x[6]) * math.cos(x[7]),
                    d[5] + p * v - q * u - G * math.cos(x[6]) * math.cos(x[7])]
        np.testing.assert_allclose(info["measurement"][3:6], expected, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(info["measurement"][3:6], accel[k])
    # Finite differences of the flown velocity (no use of the plant's equations).
    euler = np.array([[i["true_state"][n] for n in ("psi", "theta", "phi")] for i in infos])
    rot = Rotation.from_euler("ZYX", euler)
    f_ned = rot.apply(accel)
    v_ned = ned_velocity(infos)
    dv = np.diff(v_ned, axis=0) / DT - np.array([0.0, 0.0, G])
    mean_f = 0.5 * (f_ned[1:] + f_ned[:-1])
    err = np.abs(mean_f[1:] - dv[1:])
    # The trapezoid's error, O(dt^2), and the surfaces' step at each sample (a sample holds
    # the step's surfaces, the next step moves them): below 0.05 m/s^2 against 9.8.
    assert err.max() < 0.05 and np.percentile(err, 99) < 0.01, err.max()
    assert np.ptp(accel[:, 2]) > 1.0  # the flight manoeuvres: the test has something to see


def test_gnss_measures_the_ground_velocity_and_position_0p12_s_late(clean_flight: Any
                                                                     ) -> None:
    env, infos, _ = clean_flight
    names = env.sensor_channels
    v_ned = ned_velocity(infos)
    pos = np.stack([truth(infos, n) for n in ("north", "east", "down")], axis=1)
    stamps = column(infos, "measurement_stamp", names.index("gnss_v_north"))
    times = np.array([i["time"] for i in infos])
    fresh = np.flatnonzero(np.isclose(stamps, times, atol=1e-9))
    assert np.allclose(np.diff(times[fresh]), 0.2)  # 5 Hz, from t = 0
    for j, (vel, p) in enumerate((("gnss_v_north", "gnss_north"), ("gnss_v_east", "gnss_east"),
                                  ("gnss_v_down", "gnss_down"))):
        for k in fresh:
            source = max(k - 12, 0)  # 0.12 s = 12 steps earlier (before t = 0: the start)
            m = infos[k]["measurement"]
            assert m[names.index(vel)] == pytest.approx(v_ned[source, j], abs=1e-9)
            assert m[names.index(p)] == pytest.approx(pos[source, j], abs=1e-9)
            assert infos[k]["measurement_time"][names.index(vel)] == pytest.approx(
                times[k] - 0.12, abs=1e-12)
    # Between samples the channel holds its latest, and the sub-steps show nothing new.
    k = fresh[3] + 5
    assert infos[k]["measurement"][names.index("gnss_east")] == \
        infos[fresh[3]]["measurement"][names.index("gnss_east")]
    assert np.isnan(infos[k]["measurement_substeps"][0, names.index("gnss_east")])
    assert infos[k]["measurement_stamp"][names.index("gnss_east")] == times[fresh[3]]


def test_pitot_and_vanes_see_the_air_data_through_their_lag(clean_flight: Any) -> None:
    env, infos, _ = clean_flight
    names = env.sensor_channels
    a = 1.0 - math.exp(-DT / 0.05)
    times = np.array([i["time"] for i in infos])
    for channel, rate in (("airspeed", 50.0), ("alpha", 50.0), ("beta", 50.0)):
        x = truth(infos, channel)
        lagged = np.concatenate([[x[0]], signal.lfilter([a], [1.0, a - 1.0], x[1:],
                                                        zi=[(1.0 - a) * x[0]])[0]])
        k = names.index(channel)
        stamps = column(infos, "measurement_stamp", k)
        fresh = np.flatnonzero(np.isclose(stamps, times, atol=1e-9))
        assert np.allclose(np.diff(times[fresh]), 1.0 / rate)
        np.testing.assert_allclose(column(infos, "measurement", k)[fresh], lagged[fresh],
                                   rtol=1e-12, atol=1e-12)
        if channel != "beta":  # wings level: no sideslip to lag
            assert np.abs(lagged - x).max() > 1e-3  # the lag shows


def test_baro_and_rpm_measure_altitude_and_shaft_speed(clean_flight: Any) -> None:
    env, infos, omega = clean_flight
    names = env.sensor_channels
    times = np.array([i["time"] for i in infos])
    for channel, rate, expected in (("altitude", 20.0, -truth(infos, "down")),
                                    ("rpm", 50.0, omega * 60.0 / (2.0 * math.pi))):
        k = names.index(channel)
        fresh = np.flatnonzero(np.isclose(column(infos, "measurement_stamp", k), times,
                                          atol=1e-9))
        assert np.allclose(np.diff(times[fresh]), 1.0 / rate)
        np.testing.assert_allclose(column(infos, "measurement", k)[fresh], expected[fresh],
                                   rtol=1e-13)
        sub = np.array([i["measurement_substeps"][0, k] for i in infos[1:]])
        assert np.isnan(sub).sum() == len(sub) - (len(fresh) - 1)  # NaN where none came


def test_observation_holds_the_latest_samples(clean_flight: Any) -> None:
    env, infos, _ = clean_flight
    obs = env.flight.obs[0]
    latest = infos[-1]["measurement"]
    names = env.observation_names
    for k, channel in enumerate(env.sensor_channels):
        if channel != "altitude":
            assert obs[names.index(channel)] == np.float32(latest[k]), channel
    ref = infos[-1]["references"]
    assert obs[names.index("altitude_error")] == pytest.approx(
        latest[env.sensor_channels.index("altitude")] - ref["altitude"], abs=1e-4)


# --------------------------------------------------------------------------- noise
def test_white_noise_has_the_documented_spread() -> None:
    """60 s of the small UAS: the gyros' white noise (their slow bias fitted out), the
    GNSS velocity's and the motor's relative noise have the preset spreads."""
    env = gym.make("UASFault-v1", faults="none", duration=70.0)
    infos, omega = fly(env, 60.0, seed=11)
    base = env.unwrapped
    names = base.sensor_channels
    times = np.array([i["time"] for i in infos])
    for channel in ("p", "q", "r"):
        e = column(infos, "measurement", names.index(channel)) - truth(infos, channel)
        n = np.arange(len(e))
        e -= np.polyval(np.polyfit(n, e, 2), n)  # turn-on bias and random walk
        assert np.std(e) == pytest.approx(0.2 * DEG, rel=0.05), channel
    vel = ned_velocity(infos)
    fresh = np.flatnonzero(np.isclose(column(infos, "measurement_stamp",
                                             names.index("gnss_v_down")), times))
    for j, sigma in ((0, 0.2), (1, 0.2), (2, 0.4)):
        m = column(infos, "measurement", names.index("gnss_v_north") + j)[fresh]
        e = m - vel[np.maximum(fresh - 12, 0), j]
        assert np.std(e) == pytest.approx(sigma, rel=0.15), j
    k = names.index("rpm")
    fresh = np.isclose(column(infos, "measurement_stamp", k), times)
    rpm = omega * 60.0 / (2.0 * math.pi)
    relative = column(infos, "measurement", k)[fresh] / rpm[fresh] - 1.0
    assert np.std(relative) == pytest.approx(0.01, rel=0.1)


def test_turn_on_biases_are_drawn_at_every_reset() -> None:
    """Across 400 power-ups (a vector env's resets), each channel's error at t = 0 has the
    turn-on spread (plus its white noise), and none repeats."""
    vec = gym.make_vec("UASFault-v1", num_envs=400, faults="none")
    _, info = vec.reset(seed=0)
    names = vec.unwrapped.sensor_channels
    ts = info["true_state"]
    p = info["measurement"][:, names.index("p")] - ts["p"]
    va = info["measurement"][:, names.index("airspeed")] - ts["airspeed"]
    assert np.std(p) == pytest.approx(math.hypot(0.5, 0.2) * DEG, rel=0.1)
    assert np.std(va) == pytest.approx(math.hypot(0.3, 0.5), rel=0.1)
    assert len(np.unique(p)) == 400
    _, again = vec.reset(seed=0)
    assert np.array_equal(again["measurement"], info["measurement"])  # from the seed


def test_random_walk_and_gauss_markov_have_their_statistics() -> None:
    """A suite of a pure random walk on the gyros and a fast Gauss-Markov error on the
    attitude, over 400 aircraft: the walk's spread grows as walk * sqrt(t), the error keeps
    its stationary spread and decorrelates as exp(-T / tau)."""
    base = PRESETS["small-uas"]
    suite = dataclasses.replace(
        base, gyro=SensorGroup(rate=100.0, random_walk=0.01),
        attitude=SensorGroup(rate=100.0, markov=1.0 * DEG, markov_tau=0.5))
    vec = gym.make_vec("UASFault-v1", num_envs=400, faults="none", sensors=suite)
    obs, info = vec.reset(seed=5)
    names = vec.unwrapped.sensor_channels
    k_p, k_phi = names.index("p"), names.index("phi")
    e0 = info["measurement"][:, k_phi] - info["true_state"]["phi"]
    assert np.std(e0) == pytest.approx(DEG, rel=0.1)
    for _ in range(50):  # 0.5 s
        obs, *_, info = vec.step(obs[:, -3:])
    e1 = info["measurement"][:, k_phi] - info["true_state"]["phi"]
    assert np.std(e1) == pytest.approx(DEG, rel=0.1)
    assert np.corrcoef(e0, e1)[0, 1] == pytest.approx(math.exp(-1.0), abs=0.1)
    for _ in range(150):  # 2 s in all
        obs, *_, info = vec.step(obs[:, -3:])
    walk = info["measurement"][:, k_p] - info["true_state"]["p"]
    assert np.std(walk) == pytest.approx(0.01 * math.sqrt(2.0), rel=0.1)


def test_noise_false_turns_every_suite_s_noise_and_biases_off() -> None:
    for name in PRESETS:
        env = gym.make("UASFault-v1", sensors=name, noise=False, faults="none")
        _, info = env.reset(seed=1)
        suite = env.unwrapped.sensors
        assert not suite.sigma().any() and not suite.channel_values("turn_on").any()
        for k, channel in enumerate(env.unwrapped.sensor_channels):
            if channel in info["true_state"] and channel != "psi":
                assert info["measurement"][k] == info["true_state"][channel], channel


# --------------------------------------------------------------------------- plant and seeds
def test_uncertain_delays_are_drawn_and_flown() -> None:
    """With plant uncertainty the GNSS delay is drawn within its spread and the samples
    measure the instant that many steps earlier."""
    delays = set()
    for seed in range(6):
        env = gym.make("UASFault-v1", faults="none", plant_uncertainty=0.1)
        obs, info = env.reset(seed=seed)
        names = env.unwrapped.sensor_channels
        k = names.index("gnss_v_east")
        d = info["plant"]["sensor_delay"][k]
        assert 0.108 <= d <= 0.132
        delays.add(round(d / DT))
        for _ in range(25):
            obs, *_, info = env.step(obs[-3:])
        assert info["measurement_time"][k] == pytest.approx(
            info["measurement_stamp"][k] - round(d / DT) * DT, abs=1e-12)
    assert len(delays) > 1  # 11, 12 or 13 steps


@pytest.mark.parametrize("sensors", ["small-uas", "small-uas-vanes"])
def test_every_suite_is_deterministic_and_the_vector_env_is_the_single_env(sensors: str
                                                                           ) -> None:
    sampler = uasfault_env.FaultSampler(
        p_nominal=0.0, onset_range=(0.5, 2.0),
        sensor_faults=uasfault_env.SensorFaultSampler(p_fault=1.0, onset_range=(0.5, 2.0)))
    kwargs: dict[str, Any] = {"sensors": sensors, "wind": "moderate", "sampler": sampler,
                              "plant_uncertainty": 0.1}
    vec = gym.make_vec("UASFault-v1", num_envs=3, **kwargs)
    vobs, vinfo = vec.reset(seed=40)
    runs = []
    for _ in range(2):
        env = gym.make("UASFault-v1", **kwargs)
        obs, info = env.reset(seed=41)
        trace = [obs]
        for k in range(300):
            obs, *_, info = env.step(trace[0][-3:] + 0.01 * math.sin(k / 7.0))
            trace.append(obs)
        runs.append((np.array(trace), info))
    assert np.array_equal(runs[0][0], runs[1][0])
    trace = [vobs[1]]
    for k in range(300):
        actions = np.tile(vobs[1][-3:] + 0.01 * math.sin(k / 7.0), (3, 1))
        vobs_k, *_, vinfo = vec.step(actions.astype(np.float32))
        trace.append(vobs_k[1])
    assert np.array_equal(np.array(trace), runs[0][0])
    assert np.array_equal(vinfo["measurement_stamp"][1], runs[0][1]["measurement_stamp"])


def test_detector_wrappers_never_read_the_measurement_time() -> None:
    """The instants the samples measured are for scoring, not for a detector: with them
    replaced in every info by an object that fails when read, the detector's outputs are
    the same."""
    from detectors.wrappers import UKFBankObservation

    class Unreadable:
        def __getattr__(self, name: str) -> Any:
            raise AssertionError("the detector read info['measurement_time']")

        def __getitem__(self, key: Any) -> Any:
            raise AssertionError("the detector read info['measurement_time']")

    class Scramble(gym.Wrapper[Any, Any, Any, Any]):
        def reset(self, **kwargs: Any) -> Any:
            obs, info = self.env.reset(**kwargs)
            return obs, {**info, "measurement_time": Unreadable()}

        def step(self, action: Any) -> Any:
            *out, info = self.env.step(action)
            return (*out, {**info, "measurement_time": Unreadable()})

    outputs = []
    for scramble in (False, True):
        inner = gym.make("UASFault-v0", faults="paper-lock-in-place", duration=20.0)
        env = UKFBankObservation(Scramble(inner) if scramble else inner)
        obs, info = env.reset(seed=2)
        pilot = PIDAutopilot()
        pilot.reset()
        trace = []
        for _ in range(300):
            obs, *_, info = env.step(pilot.act(obs, info))
            trace.append(obs.copy())
        outputs.append(np.array(trace))
    assert np.array_equal(outputs[0], outputs[1])


def test_detector_refuses_a_suite_it_cannot_use_naming_what_it_lacks() -> None:
    from detectors import UKFBankVectorObservation
    from detectors.wrappers import UKFBankObservation

    blind = dataclasses.replace(PRESETS["small-uas"], accel=None)
    with pytest.raises(ValueError, match=r"cannot use the sensor suite 'custom': it lacks "
                                         r"the aerodynamic force or angles \(accelerometers "
                                         r"or vanes\)"):
        UKFBankObservation(gym.make("UASFault-v1", sensors=blind))
    late = dataclasses.replace(PRESETS["small-uas"], airspeed=SensorGroup(
        rate=50.0, noise=0.3, delay=0.02))
    with pytest.raises(ValueError, match=r"'custom': the channels \['airspeed'\] come late"):
        UKFBankVectorObservation(gym.make_vec("UASFault-v1", num_envs=2, sensors=late))


# --------------------------------------------------------------------------- sensor faults
WINDOW = (1.0, 2.0)  #: s, every fault's window
FAULT_PARAMETERS = {"bias": {"bias": 0.05}, "drift": {"rate": 0.2}, "stuck": {},
                    "dropout": {}, "noise": {"factor": 4.0}}


def white_only(suite: SensorSuite) -> SensorSuite:
    """``suite`` with white noise alone (no turn-on, walk or Gauss-Markov error), so that a
    sample less its noiseless value is its noise."""
    return dataclasses.replace(suite, **{name: dataclasses.replace(
        g, turn_on=0.0, random_walk=0.0, markov=0.0) for name, g in suite.groups()})


def fly_open_loop(sensors: SensorSuite, faults: list[Any], noise: bool = True,
                  seconds: float = 3.0) -> list[dict[str, Any]]:
    """A vector env, one env per fault list, flown at its trim action (open loop: the
    plant does not depend on the sensors), seeded alike: the infos of every step."""
    vec = gym.make_vec("UASFault-v1", num_envs=len(faults), faults=faults, sensors=sensors,
                       noise=noise, wind="light")
    obs, info = vec.reset(seed=[9] * len(faults))
    trim = obs[:, -3:].copy()
    infos = [info]
    for _ in range(round(seconds / DT)):
        _, _, terminated, _, info = vec.step(trim)
        assert not terminated.any()
        infos.append(info)
    return infos


@pytest.mark.parametrize("preset", ["paper", "small-uas-vanes"])
def test_every_sensor_fault_kind_on_every_channel_acts_as_specified(preset: str) -> None:
    """One env per (channel, kind), each fault acting on what is measured in [1, 2) s,
    against the same flight without faults and without noise: bias adds its step, drift
    its ramp, stuck holds the last sample before the fault, dropout delivers nothing (NaN,
    stamps frozen, the latest held), noise multiplies the white noise; before and after,
    nothing changes; ``info["sensor_faults"]`` names the kind while the fault acts."""
    suite = white_only(PRESETS[preset])
    channels = suite.channels
    cases = [(c, kind) for c in channels for kind in FAULT_PARAMETERS]
    faults = [[uasfault_env.SensorFault(c, kind, *WINDOW, **FAULT_PARAMETERS[kind])]
              for c, kind in cases]
    faulty = fly_open_loop(suite, faults)
    clean = fly_open_loop(suite, [[]] * len(cases))
    quiet = fly_open_loop(suite, [[]] * len(cases), noise=False)
    lo, hi = WINDOW
    for row, (channel, kind) in enumerate(cases):
        k = channels.index(channel)
        held = previous = held_stamp = None
        for step, (f, c, q) in enumerate(zip(faulty, clean, quiet, strict=True)):
            t = float(c["time"][row])
            assert f["true_state"]["u"][row] == c["true_state"]["u"][row]  # the same flight
            active = lo <= t < hi
            assert f["sensor_faults"][channel][row] == (kind if active else "none")
            y, y_clean, y0 = (f["measurement"][row, k], c["measurement"][row, k],
                              q["measurement"][row, k])
            where = f"{channel} {kind} at t = {t:.2f} s"
            if step and np.isnan(c["measurement_substeps"][row, -1, k]):
                # No sample due: none arrives, and the channel holds its latest.
                assert np.isnan(f["measurement_substeps"][row, -1, k]), where
                assert y == previous, where
                continue
            previous = y
            tm = float(c["measurement_time"][row, k])
            if not lo <= tm < hi:
                assert y == y_clean, where
                if tm < lo:
                    held, held_stamp = y_clean, t
                continue
            if kind == "bias":
                assert y == pytest.approx(y_clean + 0.05, abs=1e-9), where
            elif kind == "drift":
                assert y == pytest.approx(y_clean + 0.2 * (tm - lo), abs=1e-9), where
            elif kind == "stuck":
                assert y == held and f["measurement_stamp"][row, k] == t, where
            elif kind == "dropout":
                assert np.isnan(f["measurement_substeps"][row, -1, k]), where
                assert y == held and f["measurement_stamp"][row, k] == held_stamp, where
            else:
                assert y - y0 == pytest.approx(4.0 * (y_clean - y0), rel=1e-9, abs=1e-12), where
        assert held is not None, f"{channel}: no sample before the fault"


def test_sampled_sensor_faults_are_opt_in_and_leave_the_actuator_draws_alone() -> None:
    plain = uasfault_env.FaultSampler(p_nominal=0.0)
    with_sensors = dataclasses.replace(plain, sensor_faults=uasfault_env.SensorFaultSampler(
        p_fault=1.0))
    kinds, channels = set(), set()
    for seed in range(40):
        _, a = gym.make("UASFault-v1", sampler=plain).reset(seed=seed)
        _, b = gym.make("UASFault-v1", sampler=with_sensors).reset(seed=seed)
        assert a["scheduled_faults"] == b["scheduled_faults"]
        assert a["scheduled_sensor_faults"] == ()
        (fault,) = b["scheduled_sensor_faults"]
        kinds.add(fault.kind)
        channels.add(fault.channel)
        assert fault.channel in SMALL_UAS_CHANNELS and 5.0 <= fault.start <= 60.0
        if fault.kind == "bias":  # 3 to 10 scales of error of its channel
            sigma = {"p": 0.2 * DEG, "airspeed": 0.5, "gnss_north": 1.5}.get(fault.channel)
            if sigma is not None:
                assert 3.0 * sigma <= abs(fault.bias) <= 10.0 * sigma
    assert kinds == {"bias", "drift", "stuck", "dropout", "noise"} and len(channels) > 8


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_made_mid_flight_on_the_small_uas_flies_on_identically(how: str) -> None:
    import copy
    import pickle

    copier = {"pickle": lambda e: pickle.loads(pickle.dumps(e)), "deepcopy": copy.deepcopy}
    env = gym.make("UASFault-v1", sensors="small-uas-vanes", wind="moderate",
                   plant_uncertainty=0.1, faults=[
                       uasfault_env.SensorFault("gnss_east", "dropout", 0.5, 1.5),
                       uasfault_env.SensorFault("airspeed", "drift", 0.2, rate=0.5)])
    pilot = PIDAutopilot.from_env(env)
    obs, info = env.reset(seed=6)
    for _ in range(37):  # mid GNSS interval, lag and walks running
        obs, *_, info = env.step(pilot.act(obs, info))
    twin, twin_pilot = copier[how](env), copy.deepcopy(pilot)
    twin_obs, twin_info = obs.copy(), info
    for _ in range(200):
        obs, *_, info = env.step(pilot.act(obs, info))
        twin_obs, *_, twin_info = twin.step(twin_pilot.act(twin_obs, twin_info))
        assert np.array_equal(obs, twin_obs)
        assert np.array_equal(info["measurement_substeps"], twin_info["measurement_substeps"],
                              equal_nan=True)
        assert info["sensor_faults"] == twin_info["sensor_faults"]
