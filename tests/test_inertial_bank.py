"""Tests of :class:`detectors.inertial_bank.InertialBank`, the bank on a small UAS's sensors.

References: filterpy's UKF with the same process and measurement functions (the batched
engine's arithmetic), the simulator's truth (effective surfaces, the realised turn-on
biases), and the suites' data sheets.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers the envs)
from agents import PIDAutopilot
from detectors import UKFBankObservation
from detectors.decision import FaultDecision
from detectors.inertial_bank import (
    BIAS,
    BIASED,
    CHANNELS,
    PARALLEL_MIN_AIRCRAFT,
    InertialBank,
    unsupported,
)
from uasfault_env.sensing import Spec
from uasfault_env.sensors import PRESETS, SensorGroup, SensorSuite

DEG = math.pi / 180.0


def surfaces(cmd: np.ndarray) -> np.ndarray:
    """The effective aileron and elevator of a command row (5,)."""
    return np.array([0.5 * (cmd[0] - cmd[1]), 0.5 * (cmd[2] + cmd[3])])


def fly_bank(sensors: SensorSuite | str, steps: int, seed: int, engines: tuple[str, ...] = (
        "batched",), **env_kwargs: Any) -> tuple[list[InertialBank], list[dict[str, Any]],
                                                 Any]:
    """Fly the PID autopilot with manoeuvres on ``UASFault-v1`` and feed every sub-step's
    samples to a bank per engine (the healthy servos' inputs from a decision's replica).
    Returns the banks, per step the truth (``info["actuators"]``) and the bank's estimates
    after it, and the env."""
    env = gym.make("UASFault-v1", sensors=sensors, faults="none", manoeuvres=True,
                   duration=steps * 0.01 + 1.0, **env_kwargs)
    pilot = PIDAutopilot.from_env(env)
    obs, info = env.reset(seed=seed)
    pilot.reset()
    sim = env.unwrapped.sim
    banks = [InertialBank(1, sim.dt, env.unwrapped.sensors, engine=e) for e in engines]
    decision = FaultDecision(1, sim.dt)
    for bank in banks:
        bank.reset(0, sim.meas_sub[0, -1], surfaces(sim.cmd[0]))
    decision.reset(0, sim.cmd[0])
    trace = []
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(pilot.act(obs, info))
        assert not terminated, info["termination"]
        for k in range(sim.meas_sub.shape[1]):
            inputs = decision.healthy(sim.cmd)
            for bank in banks:
                bank.step(sim.meas_sub[:, k], inputs)
        a = info["actuators"]
        trace.append({"time": info["time"], "true": np.array([a["aileron"], a["elevator"]]),
                      "hat": banks[0].delta_hat[0].copy()})
    return banks, trace, env


def test_batched_engine_matches_filterpy_on_a_multi_rate_suite() -> None:
    """Same samples, same inputs: the compiled kernel and filterpy's UKF (fed the same
    process and measurement functions) agree step by step, through turbulence, model error
    and the suite's channels arriving at 100, 50 and 20 Hz."""
    env = gym.make("UASFault-v1", sensors="small-uas", wind="moderate", plant_uncertainty=0.1,
                   faults="none", manoeuvres=True)
    pilot = PIDAutopilot.from_env(env)
    obs, info = env.reset(seed=5)
    pilot.reset()
    sim = env.unwrapped.sim
    fast, ref = (InertialBank(1, sim.dt, env.unwrapped.sensors, engine=e)
                 for e in ("batched", "filterpy"))
    decision = FaultDecision(1, sim.dt)
    for bank in (fast, ref):
        bank.reset(0, sim.meas_sub[0, -1], surfaces(sim.cmd[0]))
    decision.reset(0, sim.cmd[0])
    arrived = set()
    for _ in range(300):
        obs, _, _, _, info = env.step(pilot.act(obs, info))
        sample = sim.meas_sub[:, 0]
        arrived.add(int(np.isfinite(sample).sum()))
        inputs = decision.healthy(sim.cmd)
        fast.step(sample, inputs)
        ref.step(sample, inputs)
        np.testing.assert_allclose(fast.states, ref.states, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fast.covariances, ref.covariances, rtol=1e-7, atol=1e-15)
        np.testing.assert_allclose(fast.delta_std, ref.delta_std, rtol=1e-9)
    assert len(arrived) >= 3  # steps with different sets of channels
    assert fast.repairs == 0


def test_noiseless_sensors_in_still_air_track_the_true_surfaces() -> None:
    """A noiseless small-UAS suite, the exact model, still air, manoeuvres: both effective
    surfaces within 0.1 degrees of the truth after a second (the accelerometers carry the
    angle of attack the vanes would have measured)."""
    _, trace, _ = fly_bank(SensorSuite.small_uas().noiseless(), 3000, seed=4)
    err = np.array([t["hat"] - t["true"] for t in trace if t["time"] > 1.0])
    assert np.abs(err).max() < 0.1 * DEG
    truth = np.array([t["true"] for t in trace])
    assert np.ptp(truth, axis=0).min() > 2.0 * DEG  # the surfaces moved


def realised_bias(env: Any, channel: str) -> float:
    """The turn-on bias the episode drew for ``channel`` (the simulator's sensor state)."""
    sensing = env.unwrapped.sim.sensing
    spec = sensing.spec[sensing.suite[0]]
    slot = int(spec[sensing.channels.index(channel), Spec.TURN_ON_STATE])
    return float(sensing.state[0, slot])


#: Per biased channel, the error allowed after a minute, in turn-on spreads: the gyros'
#: and the normal accelerometer's biases are observable through the attitude and the
#: lift; the axial and side ones share the thrust and drag model's error and the
#: sideslip's, and are only reduced.
BIAS_TOLERANCE = {"p": 0.2, "q": 0.2, "r": 0.2, "accel_z": 0.2, "accel_x": 0.6,
                  "accel_y": 0.6}


@pytest.mark.parametrize("seed", [4, 5])
def test_gyro_and_accelerometer_turn_on_biases_are_estimated(seed: int) -> None:
    """The small UAS's data sheet (turn-on biases of 0.5 deg/s and 0.2 m/s^2, white noise,
    the attitude's slow error) in still air: after a minute each filter's bias states are
    within :data:`BIAS_TOLERANCE` of the biases the episode drew, and the surfaces follow
    the truth within 0.2 degrees about an offset of under a degree (the pitot's turn-on
    bias, which the bank leaves to the decision's calibration)."""
    suite = SensorSuite.small_uas()
    banks, trace, env = fly_bank(suite, 6000, seed=seed)
    bank = banks[0]
    for f, owned in enumerate(BIASED):
        for j, channel in enumerate(owned):
            spread = suite.channel_values("turn_on")[suite.channels.index(channel)]
            got = bank.states[f, BIAS + j]
            want = realised_bias(env, channel)
            assert abs(got - want) < BIAS_TOLERANCE[channel] * spread, (channel, got, want)
    err = np.array([t["hat"] - t["true"] for t in trace if t["time"] > 20.0])
    assert np.abs(err.mean(axis=0)).max() < 1.0 * DEG  # the pitot's bias: not estimated
    assert err.std(axis=0).max() < 0.2 * DEG


def test_a_bank_of_many_aircraft_in_threads_gives_each_its_lone_bank_s_estimates() -> None:
    """N aircraft in one bank (past the threaded kernel's threshold) fed N flights'
    samples: aircraft i's filters equal those of a bank of one fed flight i, bit for
    bit."""
    n = PARALLEL_MIN_AIRCRAFT + 7
    vec = gym.make_vec("UASFault-v1", num_envs=n, wind="moderate", faults="none")
    vec.reset(seed=3)
    sim = vec.unwrapped.sim
    suite = vec.unwrapped.sensors
    many = InertialBank(n, sim.dt, suite)
    lone = [InertialBank(1, sim.dt, suite) for _ in range(n)]
    rng = np.random.default_rng(0)
    for i in range(n):
        start = surfaces(sim.cmd[i])
        many.reset(i, sim.meas_sub[i, -1], start)
        lone[i].reset(0, sim.meas_sub[i, -1], start)
    trim = np.zeros((n, 3), dtype=np.float32)
    for _ in range(30):
        vec.step(trim)
        inputs = np.c_[rng.normal(0.0, 1e-3, (n, 2)), np.zeros((n, 2))]
        many.step(sim.meas_sub[:, 0], inputs)
        for i in range(n):
            lone[i].step(sim.meas_sub[i:i + 1, 0], inputs[i:i + 1])
    for i in range(n):
        assert np.array_equal(many.states[2 * i:2 * i + 2], lone[i].states), i
        assert np.array_equal(many.covariances[2 * i:2 * i + 2], lone[i].covariances), i


def test_a_non_finite_sample_is_left_out_as_one_that_did_not_arrive() -> None:
    suite = SensorSuite.small_uas()
    env = gym.make("UASFault-v1", sensors=suite, faults="none")
    env.reset(seed=1)
    sim = env.unwrapped.sim
    a, b = (InertialBank(1, sim.dt, suite) for _ in range(2))
    for bank in (a, b):
        bank.reset(0, sim.meas_sub[0, -1], surfaces(sim.cmd[0]))
    env.step(env.action_space.sample() * 0.0)
    sample = sim.meas_sub[:, 0].copy()
    q = suite.channels.index("q")
    missing, broken = sample.copy(), sample.copy()
    missing[0, q], broken[0, q] = math.nan, math.inf
    a.step(missing, np.zeros((1, 4)))
    b.step(broken, np.zeros((1, 4)))
    assert np.array_equal(a.states, b.states) and np.isfinite(b.states).all()


def test_the_vanes_are_measurements_through_their_lag_where_the_suite_has_them() -> None:
    """On ``small-uas-vanes`` the bank takes the vanes too, through their lag (a reading
    state each, as the pitot's); still air, exact model: the surfaces follow the truth
    within 0.2 degrees about a steady offset of under a degree (the pitot's turn-on bias,
    which the bank leaves to the decision's calibration)."""
    suite = PRESETS["small-uas-vanes"]
    banks, trace, _ = fly_bank(suite, 1500, seed=2)
    bank = banks[0]
    assert (bank.columns[[CHANNELS.index("alpha"), CHANNELS.index("beta")]] >= 0).all()
    assert bank.state_names[-3:] == ("airspeed_reading", "alpha_reading", "beta_reading")
    err = np.array([t["hat"] - t["true"] for t in trace if t["time"] > 5.0])
    assert np.abs(err.mean(axis=0)).max() < 1.0 * DEG
    assert err.std(axis=0).max() < 0.2 * DEG


@pytest.mark.parametrize(("change", "message"), [
    ({"accel": None}, r"it lacks the aerodynamic force or angles \(accelerometers or vanes\)"),
    ({"rpm": None}, r"it lacks the thrust or the motor's RPM"),
    ({"gyro": SensorGroup(rate=100.0, delay=0.01)}, r"the channels \['p', 'q', 'r'\] come late"),
    ({"accel": SensorGroup(rate=100.0, lag=0.02)},
     r"the channels \['accel_x', 'accel_y', 'accel_z'\] come through a lag"),
])
def test_a_suite_the_bank_cannot_fly_is_refused_naming_why(change: dict[str, Any],
                                                           message: str) -> None:
    suite = dataclasses.replace(SensorSuite.small_uas(), **change)
    assert unsupported(suite)
    with pytest.raises(ValueError, match=message):
        InertialBank(1, 0.01, suite)
    with pytest.raises(ValueError, match=message):
        UKFBankObservation(gym.make("UASFault-v1", sensors=suite))
    assert not unsupported(SensorSuite.small_uas())


def test_the_wrapper_flies_the_small_uas_with_this_bank_deterministically() -> None:
    """``UASFault-v1`` (the small UAS's suite) under the detector wrapper: the bank is this
    one, the wrapper's estimates are a bank's fed the same samples, a seed gives the same
    flight twice and the estimates follow the truth."""
    outputs = []
    for _ in range(2):
        env = UKFBankObservation(gym.make("UASFault-v1", wind="light", faults="none",
                                          manoeuvres=True))
        assert isinstance(env.bank, InertialBank)
        pilot = PIDAutopilot.from_env(env)
        obs, info = env.reset(seed=8)
        pilot.reset()
        trace = []
        for _ in range(1000):
            obs, _, terminated, _, info = env.step(pilot.act(obs, info))
            assert not terminated
            d, a = info["detector"], info["actuators"]
            trace.append([d["delta_hat"]["aileron"] - a["aileron"],
                          d["delta_hat"]["elevator"] - a["elevator"], *obs])
        outputs.append(np.array(trace))
    assert np.array_equal(outputs[0], outputs[1])
    err = outputs[0][200:, :2]
    assert np.sqrt(np.mean(err**2, axis=0)).max() < 1.0 * DEG


def test_a_mid_flight_copy_of_the_wrapper_flies_on_identically() -> None:
    """Pickle and deepcopy of the detector wrapper on ``UASFault-v1`` mid-flight (the
    bank's child compile, if any, is inert in a copy): each copy flies the next steps as
    the original does, bit for bit."""
    import copy
    import pickle

    env = UKFBankObservation(gym.make("UASFault-v1", wind="moderate", faults="random"))
    pilot = PIDAutopilot.from_env(env)
    obs, info = env.reset(seed=11)
    pilot.reset()
    for _ in range(150):
        obs, _, _, _, info = env.step(pilot.act(obs, info))
    copies = [pickle.loads(pickle.dumps((env, pilot, obs, info))),
              copy.deepcopy((env, pilot, obs, info))]
    runs = []
    for e, p, o, i in [(env, pilot, obs, info), *copies]:
        trace = []
        for _ in range(100):
            o, _, _, _, i = e.step(p.act(o, i))
            trace.append(np.r_[o, i["detector"]["delta_hat"]["elevator"]])
        runs.append(np.array(trace))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
