"""Contract tests of :class:`detectors.wrappers.UKFBankObservation` on ``UASFault-v0``.

Expectations come from the wrapper's docstring (observation layout, ``info["detector"]``
keys, types and units, ``replace_measurements``), Gymnasium's environment checker, the
env's own outputs (its observation, truth and sensor samples), and an independent
:class:`detectors.bank.UKFBank` fed every sub-step's sensor sample.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import fly_episode
from gymnasium.utils.env_checker import check_env

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents import PIDAutopilot
from agents.pid import PIDGains
from detectors import BankParams, DecisionParams, FaultDecision, UKFBank, UKFBankObservation
from detectors import decision as decision_module
from detectors.decision import HISTORY_STRIDE, KIND_NAMES
from detectors.wrappers import DETECTOR_OBSERVATION
from uasfault_env.actuators import CHANNELS, ActuatorParams
from uasfault_env.params import AerosondeParams

DEG = math.pi / 180.0
ACTUATORS = ("aileron", "elevator")
STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta")
DETECTOR_KEYS = frozenset(["delta_hat", "delta_std", "delta_calibrated", "x_hat", "residual",
                           "fault", "fault_kind", "kind_confidence", "detection_time",
                           "onset_time", "healthy"])
#: check_env warnings expected for this wrapper: it is checked wrapped (as asked) and the
#: documented observation space is Box(-inf, inf).
EXPECTED_CHECKER_WARNINGS = ("unwrapped", "infinity")


def make(faults: str = "paper-lock-in-place", **kwargs: Any) -> UKFBankObservation:
    env_kwargs = {k: kwargs.pop(k) for k in ("substeps", "noise", "sensors") if k in kwargs}
    return UKFBankObservation(gym.make("UASFault-v0", faults=faults, **env_kwargs), **kwargs)


def fly(env: gym.Env, steps: int, seed: int, dt: float = 0.01
        ) -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """Reset with ``seed`` and fly ``steps`` under the PID autopilot (for the env's
    sensors); the step outputs."""
    pilot = PIDAutopilot(PIDGains(dt=dt), sensors=env.unwrapped.sensors)
    flight = fly_episode(env, pilot, seed=seed, steps=steps)
    assert not (flight.terminated or flight.truncated), flight.info["termination"]
    return flight.observations, flight.infos


def detector_equal(a: dict[str, Any], b: dict[str, Any]) -> bool:
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(a[k], b[k]) if k == "x_hat" else a[k] == b[k] for k in a)


@pytest.fixture(scope="module")
def lock_run() -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """16 s of the paper's lock-in-place scenario: the aileron locks at 15 s."""
    return fly(make(), 1600, seed=0)


# ------------------------------------------------------------------ 1. Gymnasium contract
def test_check_env_passes_on_the_wrapper():
    env = make()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    unexpected = [str(w.message) for w in caught
                  if not any(s in str(w.message) for s in EXPECTED_CHECKER_WARNINGS)]
    assert not unexpected, unexpected


def test_spec_rebuilds_the_wrapper_with_its_arguments():
    params = BankParams(integrator="euler")
    env = make(bank_params=params, replace_measurements=True)
    wrapper_spec = env.spec.additional_wrappers[-1]
    assert wrapper_spec.name == "UKFBankObservation"
    assert wrapper_spec.kwargs["bank_params"] == params
    assert wrapper_spec.kwargs["replace_measurements"] is True
    rebuilt = gym.make(env.spec)
    assert isinstance(rebuilt, UKFBankObservation)
    assert rebuilt.replace_measurements and rebuilt.bank.params == params
    a, b = fly(env, 20, seed=3)[0], fly(rebuilt, 20, seed=3)[0]
    np.testing.assert_array_equal(np.array(a), np.array(b))


def test_observation_space_is_the_envs_plus_eight_entries():
    inner = gym.make("UASFault-v0")
    env = make()
    assert len(DETECTOR_OBSERVATION) == 8
    assert env.observation_space.shape == (inner.observation_space.shape[0] + 8,)
    assert env.observation_space.dtype == np.float32
    assert env.action_space == inner.action_space


def test_observation_layout(lock_run: tuple[list[np.ndarray], list[dict[str, Any]]]):
    """The env's observation, then hat, std, residual, flag of aileron and elevator."""
    observations, infos = lock_run
    plain = fly(gym.make("UASFault-v0", faults="paper-lock-in-place"), 1600, seed=0)[0]
    n = plain[0].shape[0]
    space = make().observation_space
    for k in (0, 1, 700, 1520, 1600):
        obs, det = observations[k], infos[k]["detector"]
        assert obs.dtype == np.float32 and space.contains(obs)
        np.testing.assert_array_equal(obs[:n], plain[k])
        expected = [det[key][a] for key in ("delta_hat", "delta_std", "residual", "fault")
                    for a in ACTUATORS]
        np.testing.assert_array_equal(obs[n:], np.array(expected, dtype=np.float32))
    # The layout was exercised with a raised aileron flag (index n + 6).
    assert observations[-1][n + 6] == 1.0 and observations[-1][n + 7] == 0.0


# ------------------------------------------------------------------ 2. info["detector"]
#: Steps (0.01 s) after a flag's rise by which a kind is named: once the kind's fits can
#: leave the surface's run out (``_SETTLE`` s, then half a second of history).
VERDICT_STEPS = HISTORY_STRIDE * (round(decision_module._SETTLE / (0.01 * HISTORY_STRIDE))
                                  + max(5, round(0.5 / (0.01 * HISTORY_STRIDE))))


def test_detector_info_keys_types_and_units(
        lock_run: tuple[list[np.ndarray], list[dict[str, Any]]]):
    _, infos = lock_run
    flagged_for = dict.fromkeys(ACTUATORS, 0)
    for info in infos:
        det = info["detector"]
        assert set(det) == DETECTOR_KEYS | {"covariance_repairs"}
        assert isinstance(det["covariance_repairs"], int) and det["covariance_repairs"] >= 0
        for key in DETECTOR_KEYS - {"x_hat"}:
            assert set(det[key]) == set(ACTUATORS), key
        assert isinstance(det["x_hat"], np.ndarray) and det["x_hat"].shape == (8,)
        assert det["x_hat"].dtype == np.float64
        for a in ACTUATORS:
            for key in ("delta_hat", "delta_std", "delta_calibrated", "residual",
                        "kind_confidence", "healthy"):
                assert isinstance(det[key][a], float) and math.isfinite(det[key][a]), key
            assert isinstance(det["fault"][a], bool)
            assert det["fault_kind"][a] in KIND_NAMES
            flagged_for[a] = flagged_for[a] + 1 if det["fault"][a] else 0
            if not det["fault"][a]:
                assert det["fault_kind"][a] == "none"
            elif flagged_for[a] > VERDICT_STEPS:
                assert det["fault_kind"][a] != "none"
            assert 0.0 <= det["kind_confidence"][a] <= 1.0
            assert det["delta_std"][a] > 0.0
            for key in ("detection_time", "onset_time"):
                value = det[key][a]
                assert (value is None) == (not det["fault"][a])
                assert value is None or isinstance(value, float)
    # Units: radians and SI, against the truth (well after the initial transient).
    for info in infos[100::100]:
        det, act, truth = info["detector"], info["actuators"], info["true_state"]
        for a in ACTUATORS:
            assert abs(det["delta_hat"][a] - act[a]) < 1.0 * DEG
            assert det["delta_std"][a] < 1.0 * DEG
            if info["faults"][f"{a}_left"] == "none":
                assert abs(det["healthy"][a] - act[a]) < 0.05 * DEG
        x_true = np.array([truth[s] for s in STATES])
        noise = np.array([0.3, 0.3, 1.2] + [0.1 * DEG] * 5)  # the paper's sensor noise
        assert np.all(np.abs(det["x_hat"] - x_true) < 3.0 * noise)


def test_detection_and_onset_times_are_env_seconds(
        lock_run: tuple[list[np.ndarray], list[dict[str, Any]]]):
    _, infos = lock_run
    flags = np.array([info["detector"]["fault"]["aileron"] for info in infos])
    first = int(np.argmax(flags))
    assert flags[first:].all() and not flags[:first].any()
    det = infos[first]["detector"]
    assert det["detection_time"]["aileron"] == pytest.approx(infos[first]["time"], abs=1e-9)
    assert 15.0 <= det["onset_time"]["aileron"] <= det["detection_time"]["aileron"]
    assert det["detection_time"]["aileron"] - 15.0 < 0.2
    assert infos[-1]["detector"]["fault_kind"]["aileron"] == "lock_in_place"
    assert infos[-1]["detector"]["detection_time"]["aileron"] == det["detection_time"]["aileron"]
    assert not any(info["detector"]["fault"]["elevator"] for info in infos)


# ------------------------------------------------------------------ 3. replace_measurements
def test_replace_measurements_puts_the_estimate_first():
    obs_m, infos_m = fly(make(), 200, seed=1)
    # Replay the same actions (the autopilot would see different observations).
    actions = [info["actuators"] for info in infos_m[1:]]
    env = make(replace_measurements=True)
    obs, info = env.reset(seed=1)
    obs_r, infos_r = [obs], [info]
    lim = np.array([15.0, 25.0]) * DEG
    for act in actions:
        action = np.r_[np.array([act["aileron_cmd"], act["elevator_cmd"]]) / lim,
                       2.0 * act["throttle_cmd"] - 1.0]
        obs, _, _, _, info = env.step(action.astype(np.float32))
        obs_r.append(obs)
        infos_r.append(info)
    for k in (0, 50, 200):
        x_hat = infos_r[k]["detector"]["x_hat"]
        np.testing.assert_array_equal(obs_r[k][:8], x_hat.astype(np.float32))
        np.testing.assert_array_equal(obs_r[k][8:], obs_m[k][8:])
    later = slice(1, None)
    measured = np.array([info["measurement"][:8] for info in infos_r[later]], np.float32)
    replaced = np.array(obs_r[later])[:, :8]
    assert np.all(np.any(replaced != measured, axis=1))
    # ... and it is the smoother of the two: closer to the truth than the sensors.
    truth = np.array([[info["true_state"][s] for s in STATES] for info in infos_r[later]])
    err_hat = np.abs(replaced - truth).mean(axis=0)
    err_meas = np.abs(measured - truth).mean(axis=0)
    assert np.all(err_hat < err_meas)


# ------------------------------------------------------------------ 4. reset and seeding
def test_reset_reinitialises_and_runs_are_deterministic():
    """Episode 1 ends with a raised flag; a reset with the same seed replays the episode
    exactly, as does a second wrapper."""
    env = make()
    first_obs, first_infos = fly(env, 1550, seed=11)
    assert first_infos[-1]["detector"]["fault"]["aileron"]
    again_obs, again_infos = fly(env, 1550, seed=11)
    other_obs, other_infos = fly(make(), 1550, seed=11)
    assert not again_infos[0]["detector"]["fault"]["aileron"]
    assert again_infos[0]["detector"]["detection_time"]["aileron"] is None
    for run_obs, run_infos in ((again_obs, again_infos), (other_obs, other_infos)):
        np.testing.assert_array_equal(np.array(run_obs), np.array(first_obs))
        for a, b in zip(run_infos, first_infos, strict=True):
            assert detector_equal(a["detector"], b["detector"])


def test_different_seeds_give_different_detector_outputs():
    _, a = fly(make(), 30, seed=1)
    _, b = fly(make(), 30, seed=2)
    assert not detector_equal(a[-1]["detector"], b[-1]["detector"])


# ------------------------------------------------------------------ 5. sub-steps
def test_bank_steps_every_sub_step():
    """substeps=2: the wrapper's bank equals one fed every sub-step's sample, and the
    estimates track the truth."""
    env = make(substeps=2)
    base = env.unwrapped
    bank = UKFBank(1, base.sim.dt, base.sensor_params.std())
    decision = FaultDecision(1, base.sim.dt)
    pilot = PIDAutopilot(PIDGains(dt=0.02))
    obs, info = env.reset(seed=0)
    pilot.reset(seed=0)
    assert info["measurement_substeps"].shape == (2, 13)
    act = info["actuators"]
    bank.reset(0, info["measurement_substeps"][-1],
               np.array([act["aileron_cmd"], act["elevator_cmd"]]))
    decision.reset(0, np.array([act[f"{c}_cmd"] for c in CHANNELS]))
    err, flagged_at = [], None
    for _ in range(800):  # 16 s
        obs, _, terminated, _, info = env.step(pilot.act(obs, info))
        assert not terminated
        cmd = np.array([[info["actuators"][f"{c}_cmd"] for c in CHANNELS]])
        for sample in info["measurement_substeps"]:
            bank.step(sample[np.newaxis], decision.healthy(cmd))
            decision.step(bank.angle_of_attack(sample[np.newaxis]), bank.delta_hat, bank.delta_std)
        det, act = info["detector"], info["actuators"]
        np.testing.assert_allclose([det["delta_hat"][a] for a in ACTUATORS], bank.delta_hat[0],
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(det["x_hat"], bank.x_hat[0], rtol=1e-12, atol=1e-15)
        err.append([det["delta_hat"][a] - act[a] for a in ACTUATORS])
        if flagged_at is None and det["fault"]["aileron"]:
            flagged_at = info["time"]
            detection = det["detection_time"]["aileron"]
    assert info["time"] == pytest.approx(16.0)
    err_arr = np.degrees(np.abs(np.array(err)[50:]))
    assert np.quantile(err_arr, 0.99, axis=0).max() < 0.5
    assert np.sqrt(np.mean(err_arr**2, axis=0)).max() < 0.2
    # The aileron lock (15 s) is detected; decisions run at the 0.01 s sub-step.
    assert flagged_at is not None and 15.0 < flagged_at < 15.2
    assert flagged_at - 0.02 < detection <= flagged_at
    assert detection == pytest.approx(round(detection / 0.01) * 0.01, abs=1e-9)


# ------------------------------------------------------------------ 6. engines and arguments
@pytest.mark.parametrize("sensors", ["paper", "small-uas"])
def test_filterpy_engine_agrees_with_the_batched_engine(sensors: str):
    _, fast = fly(make(sensors=sensors), 15, seed=4)
    _, ref = fly(make(engine="filterpy", sensors=sensors), 15, seed=4)
    for a, b in zip(fast, ref, strict=True):
        da, db = a["detector"], b["detector"]
        np.testing.assert_allclose(da["x_hat"], db["x_hat"], rtol=1e-9)
        for key in ("delta_hat", "delta_std", "residual", "healthy"):
            for act in ACTUATORS:
                assert da[key][act] == pytest.approx(db[key][act], rel=1e-9, abs=1e-12)
        assert da["fault"] == db["fault"]


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"engine": "numba"}, "engine"),
    ({"engine": None}, "engine"),
    ({"replace_measurements": 1}, "replace_measurements"),
])
def test_invalid_arguments_raise(kwargs: dict[str, Any], field: str):
    with pytest.raises(ValueError, match=field):
        UKFBankObservation(gym.make("UASFault-v0"), **kwargs)


def test_other_environments_are_refused():
    with pytest.raises(ValueError, match="UASFault-v0"):
        UKFBankObservation(gym.make("CartPole-v1"))


def test_decision_params_reach_the_decision_logic():
    params = DecisionParams(threshold=7.0)
    env = make(decision_params=params)
    assert env.decision.params is params


@pytest.mark.parametrize("vector", [False, True])
def test_the_detector_model_is_nominal_when_the_plant_is_not(vector: bool):
    """With plant uncertainty the episode flies a realised plant; the detector keeps the
    nominal Aerosonde and servos unless given its own models."""
    from detectors import UKFBankVectorObservation

    def build(**kwargs: Any) -> Any:
        if vector:
            return UKFBankVectorObservation(gym.make_vec(
                "UASFault-v0", num_envs=2, plant_uncertainty=0.1), **kwargs)
        return UKFBankObservation(gym.make("UASFault-v0", plant_uncertainty=0.1), **kwargs)

    env = build()
    _, info = env.reset(seed=3)
    realised = info["plant"]["airframe"]
    realised = realised[0] if vector else realised
    assert realised != AerosondeParams()
    assert env.bank.kernel_params == AerosondeParams().kernel()
    assert env.decision.actuators == ActuatorParams()
    mine = replace(AerosondeParams(), cm_de=-0.9)
    slow = ActuatorParams(tau_surface=0.07)
    env = build(airframe=mine, actuators=slow)
    assert env.bank.kernel_params == mine.kernel() and env.decision.actuators == slow


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"airframe": "x"}, "airframe"),
    ({"actuators": {}}, "actuators"),
])
def test_detector_models_of_the_wrong_type_raise(kwargs: dict[str, Any], field: str):
    with pytest.raises(ValueError, match=field):
        UKFBankObservation(gym.make("UASFault-v0"), **kwargs)


def test_observation_of_a_wrong_shape_raises():
    """The compiled read-out writes by index: a wrong shape must stop before it."""
    env = UKFBankObservation(gym.make("UASFault-v0"))
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="observation must have shape"):
        env.observation(obs)  # the wrapper's own (longer) observation, not the env's


@pytest.mark.parametrize("vector", [False, True])
def test_env_feed_reads_what_the_env_reports(vector: bool):
    """EnvFeed, the wrappers' one way of reading the env, gives the numbers of the env's own
    info: sub-step samples, commands, reset samples and effective trim commands, dt and the
    sensors' data sheet."""
    from detectors.wrappers import EnvFeed
    from uasfault_env.sensors import SensorParams

    kwargs: dict[str, Any] = {"substeps": 2, "dt": 0.005}
    env: Any = (gym.make_vec("UASFault-v0", num_envs=3, **kwargs) if vector
                else gym.make("UASFault-v0", **kwargs))
    feed = EnvFeed(env.unwrapped)
    assert feed.dt == 0.005
    np.testing.assert_array_equal(feed.sensor_std, SensorParams().std())

    def rows(value: Any) -> np.ndarray:  # the single env's info has no leading N axis
        return np.asarray(value) if vector else np.asarray(value)[np.newaxis]

    def check(info: dict[str, Any]) -> None:
        act = info["actuators"]
        np.testing.assert_array_equal(feed.samples(), rows(info["measurement_substeps"]))
        assert feed.samples().shape[1] == 2
        np.testing.assert_array_equal(
            feed.commands(), np.stack([rows(act[f"{c}_cmd"]) for c in CHANNELS], axis=1))
        sample, surfaces, commands = feed.start()
        np.testing.assert_array_equal(sample, rows(info["measurement_substeps"])[:, -1])
        np.testing.assert_array_equal(
            surfaces, np.stack([rows(act["aileron_cmd"]), rows(act["elevator_cmd"])], axis=1))
        np.testing.assert_array_equal(commands, feed.commands())

    _, info = env.reset(seed=4)
    check(info)
    action = env.action_space.sample()
    for _ in range(3):
        *_, info = env.step(0.3 * np.ones_like(action))
        check(info)
    env.close()
