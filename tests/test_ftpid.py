"""Closed-loop tests of :class:`agents.ftpid.FaultTolerantPID` on ``UASFault-v0``.

The fault scenarios are ones in which the fault-blind :class:`agents.PIDAutopilot`
loses the aircraft within 100 s while a level trim still exists with the failed surface
held where it is (``uasfault_env.trim``: a level trim needs -0.99 deg of elevator at
30 m/s and +1.98 deg at 33 m/s, so an elevator stuck at +2 deg trims near 33 m/s with the
throttle at about 0.92).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from conftest import fly_episode

from agents import Controller, PIDAutopilot
from agents.evaluation import fly as fly_scenario
from agents.ftpid import (
    FaultTolerantPID,
    FTParams,
    MissingDetectorError,
    unload_bank,
)
from agents.observation import climb_rate
from agents.suites import standard_suite
from detectors.wrappers import UKFBankObservation
from uasfault_env.env import UASFaultEnv
from uasfault_env.faults import Fault
from uasfault_env.trim import TrimError, trim

STEPS_100_S = 10_000
ALTITUDE_REF = 200.0


def fly(pilot: PIDAutopilot, faults: Any, mode: str = "effective", seed: int = 0,
        detector: bool = True) -> dict[str, Any]:
    env: Any = UASFaultEnv(faults=faults, action_mode=mode, noise=True)
    if detector:
        env = UKFBankObservation(env)
    flight = fly_episode(env, pilot, seed=seed, steps=STEPS_100_S)
    return {"time": flight.time, "terminated": flight.terminated,
            "termination": flight.info["termination"],
            "altitude": -flight.true("down") - ALTITUDE_REF,
            "airspeed": flight.true("airspeed"), "roll": flight.true("phi"),
            "actions": np.array(flight.actions)}


def assert_survived(result: dict[str, Any]) -> None:
    assert not result["terminated"], (
        f"terminated at {result['time']:.2f} s: {result['termination']}")
    assert result["time"] == pytest.approx(100.0, abs=1e-6)


def test_ftpid_satisfies_controller_protocol() -> None:
    assert isinstance(FaultTolerantPID(), Controller)


def test_ftpid_requires_the_detector() -> None:
    env = UASFaultEnv(faults="none")
    obs, info = env.reset(seed=0)
    pilot = FaultTolerantPID()
    with pytest.raises(MissingDetectorError, match="UKFBankObservation"):
        pilot.act(obs, info)
    with pytest.raises(ValueError, match="paper"):
        FaultTolerantPID(PIDAutopilot.preset("paper").gains)


@pytest.mark.parametrize("mode", ["effective", "surfaces"])
def test_ftpid_flies_nominal_cruise_like_the_pid(mode: str) -> None:
    """No fault, no false alarm: the same loops, so the same actions as the PID."""
    ft = fly(FaultTolerantPID(action_mode=mode), "none", mode)
    pid = fly(PIDAutopilot(action_mode=mode), "none", mode, detector=False)
    assert_survived(ft)
    np.testing.assert_allclose(ft["actions"], pid["actions"], atol=1e-6)
    assert np.abs(ft["altitude"]).max() < 5.0
    assert np.abs(ft["airspeed"][100:] - 27.5).max() < 1.0


def test_ftpid_survives_a_stuck_elevator_that_kills_the_pid() -> None:
    """Effective elevator locked at +2 deg (nose down of trim, -4.3 deg) from 10 s.

    The fault-blind PID holds 27.5 m/s with the throttle, which with the elevator stuck
    nose-down means a dive: it hits the ground (measured at 63.6 s). The FTPID moves
    altitude to the throttle and gives up the airspeed reference: it survives, within
    about 35 m of the altitude (measured -29 / +7 m) at 27-38 m/s, settling near the
    locked elevator's trim speed.
    """
    assert trim(33.0).elevator == pytest.approx(math.radians(1.98), abs=math.radians(0.05))
    faults = [Fault("elevator", "lock_in_place", 10.0, position=math.radians(2.0))]
    pid = fly(PIDAutopilot(), faults, detector=False)
    assert pid["terminated"] and pid["termination"] == "ground"
    assert pid["time"] < 80.0
    pilot = FaultTolerantPID()
    ft = fly(pilot, faults)
    assert_survived(ft)
    assert pilot.status["elevator"][0] == "lost" and pilot.throttle_for_altitude
    assert np.abs(ft["altitude"]).max() < 45.0
    assert 24.0 < ft["airspeed"].min() and ft["airspeed"].max() < 42.0
    assert np.abs(ft["airspeed"][-1000:].mean() - 33.0) < 3.0


@pytest.mark.parametrize("mode", ["effective", "surfaces"])
def test_ftpid_banks_to_unload_a_nose_up_elevator_hard_over(mode: str) -> None:
    """Both elevator sides hard over to -25 deg (nose up) from 10 s, still air (in
    ``"surfaces"`` mode the null-channel probe names both sides stuck).

    Level flight exists with the elevator there (the trim needs -24.2 deg at 20 m/s), but
    at the cruise's 27.5 m/s the angle of attack it holds lifts nearly twice the weight:
    without the unloading bank (``unload_gain`` 0) the aircraft zooms and its airspeed
    falls below the envelope's 15 m/s within 4 s. With it, the excess lift turns the
    aircraft instead: it survives, banked up to the bank's limit, and ends wings level
    near the stuck elevator's trim speed.
    """
    assert math.degrees(trim(20.0).elevator) == pytest.approx(-24.2, abs=0.1)
    faults = [Fault("elevator", "hard_over", 10.0, direction=-1)]
    pilot = FaultTolerantPID(action_mode=mode, params=FTParams(unload_gain=0.0))
    stalled = fly(pilot, faults, mode)
    assert stalled["terminated"] and stalled["termination"] == "airspeed"
    assert stalled["time"] < 14.0
    pilot = FaultTolerantPID(action_mode=mode)
    ft = fly(pilot, faults, mode)
    assert_survived(ft)
    assert pilot.status["elevator"] == ("lost", None if mode == "effective" else "both")
    assert pilot.throttle_for_altitude
    assert 45.0 < math.degrees(np.abs(ft["roll"]).max()) <= 62.0  # measured 53.5 deg
    assert math.degrees(np.abs(ft["roll"][-1000:]).max()) < 2.0 and pilot.unload_bank == 0.0
    assert ft["airspeed"].min() > 16.0  # measured 17.0 m/s
    # The speed at which the trim needs the elevator at its -25 deg stop (bisection; below
    # it the elevator would need more than its travel and the trim refuses).
    lo, hi = 18.0, 20.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        try:
            trim(mid)
            hi = mid
        except TrimError:
            lo = mid
    assert abs(ft["airspeed"][-1000:].mean() - hi) < 0.5  # measured 19.85 against 19.82
    assert np.abs(ft["altitude"]).max() < 35.0 and np.abs(ft["altitude"][-1000:]).max() < 5.0


def test_the_unloading_bank_grows_with_the_flight_path_angle_to_its_limit() -> None:
    p = FTParams()
    va = 25.0
    assert climb_rate(va, 0.0, 0.0, 0.0, math.radians(10.0)) == pytest.approx(
        va * math.sin(math.radians(10.0)))  # wings level, air along the body: Va sin(theta)
    assert climb_rate(va, 0.1, 0.0, 0.0, 0.1) == pytest.approx(0.0, abs=1e-12)
    assert unload_bank(va * math.sin(p.unload_gamma), va, p) == pytest.approx(0.0, abs=1e-12)
    assert unload_bank(-5.0, va, p) == 0.0
    gamma = p.unload_gamma + math.radians(4.0)
    assert unload_bank(va * math.sin(gamma), va, p) == pytest.approx(
        p.unload_gain * math.radians(4.0))
    assert unload_bank(va, va, p) == p.max_unload_bank  # climbing vertically
    assert unload_bank(va, va, FTParams(unload_gain=0.0)) == 0.0


def test_ftpid_counters_a_hard_over_elevator_side_with_the_other() -> None:
    """Surfaces mode, left elevator hard over to +25 deg from 10 s.

    The effective elevator (left + right)/2 can then be no less than 0 deg, nose down of
    trim. The PID hits the ground (measured 77.4 s). The FTPID names the left side from
    its null-channel probe, drives the right side to -25 deg (effective 0 deg) and flies
    the altitude on the throttle: survives and ends within a few metres of the altitude
    (measured -0.2 m at 100 s, lowest -24 m).
    """
    faults = [Fault("elevator_left", "hard_over", 10.0, direction=1)]
    pid = fly(PIDAutopilot(action_mode="surfaces"), faults, "surfaces", detector=False)
    assert pid["terminated"] and pid["termination"] == "ground"
    pilot = FaultTolerantPID(action_mode="surfaces")
    ft = fly(pilot, faults, "surfaces")
    assert_survived(ft)
    assert pilot.status["elevator"] == ("lost", "left")
    assert ft["actions"][-1, 3] == pytest.approx(-1.0)  # the right side at -25 deg
    assert np.abs(ft["altitude"]).max() < 35.0
    assert np.abs(ft["altitude"][-500:]).max() < 10.0


def test_ftpid_identifies_and_tracks_a_floating_right_elevator() -> None:
    """Surfaces mode, right elevator floating (8 deg): the side is found and the left side
    compensates; the flight stays closer to the cruise than the PID's."""
    faults = [Fault("elevator_right", "floating", 10.0, amplitude=math.radians(8.0))]
    pilot = FaultTolerantPID(action_mode="surfaces")
    ft = fly(pilot, faults, "surfaces")
    pid = fly(PIDAutopilot(action_mode="surfaces"), faults, "surfaces", detector=False)
    assert_survived(ft)
    assert_survived(pid)
    assert pilot.status["elevator"] == ("lost", "right")
    assert np.abs(ft["altitude"]).max() < np.abs(pid["altitude"]).max()


def test_the_roll_loop_integrates_while_the_aileron_is_lost() -> None:
    """No other effector rolls the aircraft, and "lost" may be a wrong verdict (a
    hard-over of one side looks like floating while it runs): the roll integrator runs on
    (the PID's anti-windup bounds it), as the fault-blind PID's does."""
    env = UKFBankObservation(UASFaultEnv(faults="none"))
    obs, info = env.reset(seed=0)
    pilot, pid = FaultTolerantPID(), PIDAutopilot()
    pilot.reset(0)
    pid.reset(0)
    obs = obs.copy()
    obs[6] += math.radians(10.0)  # phi: banked 10 deg right of the reference
    det = dict(info["detector"])
    det["fault"] = {**det["fault"], "aileron": True}
    det["fault_kind"] = {**det["fault_kind"], "aileron": "floating"}
    ft_info = {**info, "detector": det}
    pilot.act(obs, ft_info)
    pid.act(obs, info)
    taken_over = pilot._i_roll
    for _ in range(20):
        pilot.act(obs, ft_info)
        pid.act(obs, info)
    assert pilot.status["aileron"][0] == "lost"
    assert pilot._i_roll < taken_over  # banked right: the integrator rolls left
    assert pilot._i_roll == pytest.approx(pid._i_roll, rel=1e-12)


@pytest.mark.slow
def test_ftpid_keeps_a_turbulent_scenario_the_pid_survives() -> None:
    """Standard suite: the right aileron runs hard over (down) at 30 s in moderate
    turbulence. The detector's first verdict is floating (the surface still runs to its
    limit), then a loss of effectiveness (the left side still rolls the aircraft, at its
    limit). Holding the roll loop's integrator while the aileron was lost, the FTPID hit
    the ground at 95.6 s; the fault-blind PID flies the 100 s (measured 2026-12-16)."""
    name = "aileron_right:hard_over:down@30s|moderate|seed1468635829"
    scenario = next(s for s in standard_suite() if s.name == name)
    assert fly_scenario(PIDAutopilot(), scenario)["survived"]
    result = fly_scenario(FaultTolerantPID(), scenario)
    assert result["survived"], result["termination"]
