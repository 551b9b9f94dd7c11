"""Closed-loop tests of :class:`agents.PIDAutopilot` on ``UASFault-v0``.

The references are the env's documented cruise (27.5 m/s, 200 m, wings level). Errors are
taken from ``info["true_state"]`` (what the aircraft does), not from the noisy observation.

Stated bounds (100 s flights, errors after the first second):

============================  ==============  =================  ==========================
flight                        |airspeed err|  |altitude err|     attitude
============================  ==============  =================  ==========================
noise off, calm               < 1e-3 m/s      < 1e-3 m           |roll| < 1e-3 deg
sensor noise, calm            < 1 m/s         < 5 m              |roll| < 3 deg
sensor noise, moderate        < 8 m/s,        < 30 m,            |roll| < 5 deg,
Dryden turbulence             RMS < 3 m/s     RMS < 12 m         |pitch| < 20 deg
============================  ==============  =================  ==========================
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from conftest import fly_episode

from agents import Controller, PIDAutopilot
from agents.pid import PIDGains
from uasfault_env.env import UASFaultEnv
from uasfault_env.faults import Fault

DEG = math.pi / 180.0
STEPS_100_S = 10_000  # at the env's default dt = 0.01 s
AIRSPEED_REF = 27.5  # m/s
ALTITUDE_REF = 200.0  # m


def fly(env: UASFaultEnv, seed: int, steps: int = STEPS_100_S,
        pilot: PIDAutopilot | None = None) -> dict[str, Any]:
    """Fly the autopilot; return per-step true errors (after 1 s), actions and the end."""
    flight = fly_episode(env, pilot or PIDAutopilot(), seed=seed, steps=steps)
    # The episode lasts 100 s: truncated exactly at its last step, and not before.
    assert flight.truncated is (flight.steps == env.episode_steps)
    after = np.array([i["time"] > 1.0 + 1e-9 for i in flight.infos[1:]])
    return {"airspeed": flight.true("airspeed")[after] - AIRSPEED_REF,
            "altitude": -flight.true("down")[after] - ALTITUDE_REF,
            "roll": flight.true("phi")[after], "pitch": flight.true("theta")[after],
            "actions": np.array(flight.actions), "flight": flight}


def assert_survived(result: dict[str, Any]) -> None:
    result["flight"].assert_survived(100.0)


def assert_valid_actions(result: dict[str, Any], env: UASFaultEnv) -> None:
    actions = result["actions"]
    assert actions.shape[1:] == env.action_space.shape
    assert actions.dtype == env.action_space.dtype
    assert np.isfinite(actions).all()
    assert actions.min() >= -1.0 and actions.max() <= 1.0
    assert all(env.action_space.contains(a) for a in actions[::100])


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def test_pid_satisfies_controller_protocol() -> None:
    assert isinstance(PIDAutopilot(), Controller)


def test_pid_takes_over_at_trim_without_transient() -> None:
    """The first action is the trim the env reports (obs[15:18]); the flight stays there."""
    env = UASFaultEnv(faults="none", noise=False)
    obs, info = env.reset(seed=0)
    pilot = PIDAutopilot()
    pilot.reset()
    np.testing.assert_allclose(pilot.act(obs, info), obs[15:18], atol=1e-6)
    result = fly(env, seed=0)
    assert_survived(result)
    assert np.abs(result["airspeed"]).max() < 1e-3
    assert np.abs(result["altitude"]).max() < 1e-3
    assert np.abs(result["roll"]).max() < 1e-3 * DEG


@pytest.mark.parametrize("seed", [0, 1])
def test_pid_holds_cruise_with_sensor_noise(seed: int) -> None:
    env = UASFaultEnv(faults="none", noise=True, wind=None)
    result = fly(env, seed)
    assert_survived(result)
    assert_valid_actions(result, env)
    assert np.abs(result["airspeed"]).max() < 1.0
    assert np.abs(result["altitude"]).max() < 5.0
    assert np.abs(result["roll"]).max() < 3.0 * DEG


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pid_survives_moderate_turbulence(seed: int) -> None:
    env = UASFaultEnv(faults="none", noise=True, wind="moderate")
    result = fly(env, seed)
    assert_survived(result)
    assert_valid_actions(result, env)
    assert np.abs(result["airspeed"]).max() < 8.0
    assert rms(result["airspeed"]) < 3.0
    assert np.abs(result["altitude"]).max() < 30.0
    assert rms(result["altitude"]) < 12.0
    assert np.abs(result["roll"]).max() < 5.0 * DEG
    assert np.abs(result["pitch"]).max() < 20.0 * DEG


def test_pid_reset_clears_state_between_episodes() -> None:
    """One pilot, two episodes with the same seed: same actions, so reset really resets."""
    env = UASFaultEnv(faults="none", noise=True, wind="moderate")
    pilot = PIDAutopilot()
    first = fly(env, seed=3, steps=500, pilot=pilot)
    fly(env, seed=4, steps=300, pilot=pilot)  # wind up the integrators differently
    second = fly(env, seed=3, steps=500, pilot=pilot)
    np.testing.assert_array_equal(first["actions"], second["actions"])


# --- action modes -----------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_pid_holds_cruise_in_surfaces_mode(seed: int) -> None:
    """Same bounds as the effective mode; the mix is left = +a, right = -a, elevator both."""
    env = UASFaultEnv(faults="none", noise=True, action_mode="surfaces")
    result = fly(env, seed, pilot=PIDAutopilot(action_mode="surfaces"))
    assert_survived(result)
    assert_valid_actions(result, env)
    assert np.abs(result["airspeed"]).max() < 1.0
    assert np.abs(result["altitude"]).max() < 5.0
    assert np.abs(result["roll"]).max() < 3.0 * DEG
    a = result["actions"]
    np.testing.assert_allclose(a[:, 0], -a[:, 1], atol=1e-7)
    np.testing.assert_allclose(a[:, 2], a[:, 3], atol=1e-7)


def test_pid_surfaces_mode_flies_like_effective_mode() -> None:
    """The mixed per-side commands give the same effective surfaces: same flight."""
    eff = fly(UASFaultEnv(faults="none"), seed=2, steps=2000)
    srf = fly(UASFaultEnv(faults="none", action_mode="surfaces"), seed=2, steps=2000,
              pilot=PIDAutopilot(action_mode="surfaces"))
    np.testing.assert_allclose(srf["altitude"], eff["altitude"], atol=1e-4)
    np.testing.assert_allclose(srf["actions"][:, [0, 2, 4]], eff["actions"], atol=1e-6)


def test_pid_rejects_an_observation_of_the_other_action_mode() -> None:
    env = UASFaultEnv(faults="none", action_mode="surfaces")
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="action_mode"):
        PIDAutopilot(action_mode="effective").act(obs, info)


@pytest.mark.parametrize("lateral", ["heading", "sideslip"])
def test_pid_outer_lateral_loops_hold_cruise_in_turbulence(lateral: str) -> None:
    env = UASFaultEnv(faults="none", wind="moderate")
    result = fly(env, seed=0, pilot=PIDAutopilot.preset("default").with_gains(lateral=lateral))
    assert_survived(result)
    assert np.abs(result["roll"]).max() < 10.0 * DEG
    assert np.abs(result["altitude"]).max() < 30.0


# --- the paper's gains ------------------------------------------------------------------
# Measured on this model (see agents/pid.py): the paper's structure stabilises the nominal
# cruise, but with no altitude loop and no roll-angle loop it does not hold the cruise once
# a surface misbehaves.
def test_paper_preset_holds_nominal_cruise() -> None:
    env = UASFaultEnv(faults="none", noise=True)
    result = fly(env, seed=0, pilot=PIDAutopilot.preset("paper"))
    assert_survived(result)
    assert np.abs(result["airspeed"]).max() < 1.0  # measured 0.37 m/s
    assert np.abs(result["altitude"]).max() < 5.0  # measured 2.2 m
    assert np.abs(result["roll"]).max() < 2.0 * DEG  # measured 0.7 deg


def test_paper_preset_loses_the_aircraft_where_the_default_does_not() -> None:
    """``paper-floating``, seed 1: paper gains hit the ground (measured 75.6 s, roll up to
    86 deg); the tuned default survives (roll up to 53 deg, altitude within 29 m)."""
    env = UASFaultEnv(faults="paper-floating", noise=True)
    paper = fly(env, seed=1, pilot=PIDAutopilot.preset("paper"))
    flight = paper["flight"]
    assert flight.terminated and flight.info["termination"] == "ground"
    assert 60.0 < flight.time < 90.0
    default = fly(env, seed=1, pilot=PIDAutopilot.preset("default"))
    assert_survived(default)
    assert np.abs(default["altitude"]).max() < 40.0


@pytest.mark.slow
@pytest.mark.parametrize("faults, seed, wind", [
    ("paper-floating", 0, None), ("paper-lock-in-place", 0, None),
    ("paper-lock-in-place", 1, None), ("none", 1, "moderate")])
def test_paper_and_default_presets_in_the_paper_scenarios(faults: str, seed: int,
                                                          wind: str | None) -> None:
    """The rest of agents/pid.py's table: both presets fly these 100 s; the paper's, with
    no altitude loop, ends far below the reference after a surface fault (measured 96-98 m
    low) where the default comes back (within 3 m), and in turbulence it drifts 34 m where
    the default stays within 10 m."""
    env = UASFaultEnv(faults=faults, noise=True, wind=wind)
    paper = fly(env, seed, pilot=PIDAutopilot.preset("paper"))
    default = fly(env, seed, pilot=PIDAutopilot.preset("default"))
    assert_survived(paper)
    assert_survived(default)
    if faults == "none":
        assert 20.0 < np.abs(paper["altitude"]).max() < 40.0  # measured 34.1 m
        assert np.abs(default["altitude"]).max() < 12.0  # measured 9.1 m
        return
    assert paper["altitude"][-1] < -80.0  # measured -96 to -98 m
    assert np.abs(default["roll"]).max() < 85.0 * DEG  # measured 62.8-79.6 deg
    if faults == "paper-floating":
        assert np.abs(default["altitude"]).max() < 35.0  # measured 29.3 m
    else:
        assert abs(default["altitude"][-1]) < 5.0  # measured 2.6-2.7 m


def test_paper_gains_on_the_literal_error_sign_diverge() -> None:
    """On ``error = reference - measured`` the gains feed back positively: the nose rises,
    the aircraft slows and pitches past 60 deg (measured: 14.7 s with noise)."""
    env = UASFaultEnv(faults="none", noise=True)
    pilot = PIDAutopilot.preset("paper").with_gains(paper_literal_sign=True)
    result = fly(env, seed=0, pilot=pilot)
    flight = result["flight"]
    assert flight.terminated and flight.info["termination"] == "pitch"
    assert flight.time < 30.0


def test_preset_names_are_checked() -> None:
    with pytest.raises(ValueError, match="known presets"):
        PIDAutopilot.preset("tuned")
    with pytest.raises(ValueError, match="lateral"):
        PIDAutopilot.preset("default").with_gains(lateral="yaw")


@pytest.mark.parametrize("action_mode", ["effective", "surfaces"])
def test_batch_pid_acts_as_one_pid_per_environment(action_mode: str) -> None:
    """Four environments (random faults, moderate turbulence) for 1,500 steps: the batched
    autopilot's actions equal, bit for bit, four PIDAutopilot's on the same observations,
    across a reset of one environment."""
    import gymnasium as gym

    from agents.pid import BatchPIDAutopilot

    n = 4
    envs = gym.make_vec("UASFault-v0", num_envs=n, faults="random", wind="moderate",
                        action_mode=action_mode)
    batch = BatchPIDAutopilot(n, action_mode=action_mode)
    singles = [PIDAutopilot(action_mode=action_mode) for _ in range(n)]
    obs, _ = envs.reset(seed=5)
    for k in range(1500):
        if k == 700:  # a new episode for environment 2
            mask = np.array([False, False, True, False])
            obs, _ = envs.reset(options={"reset_mask": mask})
            batch.reset(mask)
            singles[2].reset()
        actions = batch.act(obs)
        want = np.stack([p.act(obs[i], {}) for i, p in enumerate(singles)])
        np.testing.assert_array_equal(actions, want)
        obs, *_ = envs.step(actions)
    envs.close()


def test_batch_pid_rejects_other_loops_and_shapes() -> None:
    from agents.pid import BatchPIDAutopilot, PIDGains

    with pytest.raises(ValueError, match="lateral"):
        BatchPIDAutopilot(2, PIDGains(lateral="heading"))
    with pytest.raises(ValueError, match="observations"):
        BatchPIDAutopilot(2).act(np.zeros((3, 18)))


@pytest.mark.slow
def test_pid_holds_the_cruise_on_the_small_uas_as_on_the_paper_sensors() -> None:
    """Built from the env, the PID flies the small UAS (no vanes, no thrust gauge, GNSS
    late) for 100 s in moderate turbulence on a plant 10 % off, holding altitude and roll
    within 3 m and 2 deg of what it holds on the paper's sensors in the same air and plant
    (the same seed)."""
    import gymnasium as gym

    worst = {}
    for version in ("UASFault-v0", "UASFault-v1"):
        env = gym.make(version, faults="none", wind="moderate", plant_uncertainty=0.1)
        flight = fly_episode(env, PIDAutopilot.from_env(env), seed=4)
        flight.assert_survived(100.0)
        worst[version] = (np.abs(flight.true("down") + 200.0).max(),
                          np.abs(flight.true("phi")).max())
    assert worst["UASFault-v1"][0] < worst["UASFault-v0"][0] + 3.0, worst
    assert worst["UASFault-v1"][1] < worst["UASFault-v0"][1] + math.radians(2.0), worst


def test_pid_reads_every_suite_by_name() -> None:
    """One built for the paper's observation refuses another suite's, naming both; built
    from the env, the batched form equals the single one row by row on the small UAS."""
    import gymnasium as gym

    env = gym.make("UASFault-v1", faults="none")
    assert PIDAutopilot.from_env(env).sensors.channels[:3] == ("p", "q", "r")
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expects an observation of shape \(18,\).*the "
                                         r"sensor suite 'paper'.*got \(23,\).*from_env"):
        PIDAutopilot().act(obs, info)
    vec = gym.make_vec("UASFault-v1", num_envs=3, faults="random", wind="light")
    batch = PIDAutopilot.from_env(vec).batch(3)
    singles = [PIDAutopilot.from_env(vec) for _ in range(3)]
    vobs, vinfo = vec.reset(seed=1)
    for _ in range(200):
        actions = batch.act(vobs, vinfo)
        for i, one in enumerate(singles):
            assert np.array_equal(actions[i], one.act(vobs[i], {"time": vinfo["time"][i]}))
        vobs, *_, vinfo = vec.step(actions)


def test_sideslip_without_vanes_comes_from_the_lateral_accelerometer() -> None:
    """On the small UAS (no vanes) the sideslip estimate, m a_y / (q S CY_beta), follows the
    true sideslip of a flight with the aileron locked 1.1 deg off (noise off: the model's
    own error, within 0.3 deg), and the sideslip loops fly on it."""
    import gymnasium as gym

    from agents.observation import ObservationReader

    env = gym.make("UASFault-v1", noise=False, duration=20.0,
                   faults=[Fault("aileron", "lock_in_place", 2.0, position=0.02)])
    reader = ObservationReader("small-uas")
    flight = fly_episode(env, PIDAutopilot.from_env(env), seed=0)
    flight.assert_survived(20.0)
    estimate = np.array([reader.sideslip(o) for o in flight.observations[1:]])
    beta = flight.true("beta")
    assert np.abs(beta).max() > math.radians(0.5)  # something to follow
    assert np.abs(estimate - beta).max() < math.radians(0.3)
    sideslip = PIDAutopilot.from_env(env, PIDGains(lateral="sideslip"))
    fly_episode(gym.make("UASFault-v1", faults="none", duration=30.0), sideslip,
                seed=2).assert_survived(30.0)
    with pytest.raises(ValueError, match=r"reads the sideslip: the sensor suite 'custom' "
                                         r"carries neither vanes nor accelerometers"):
        import dataclasses

        from uasfault_env.sensors import PRESETS
        PIDAutopilot(PIDGains(lateral="paper"),
                     sensors=dataclasses.replace(PRESETS["small-uas"], accel=None))
