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
from uasfault_env.env import UASFaultEnv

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
