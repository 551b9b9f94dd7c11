"""The detector issue's targets on the seed paper's scenarios (Yang et al. 2013, Sec. IV).

Each paper preset is flown for 100 s at the paper's sensor noise, seed 0, under the
fault-blind PID autopilot, with the batched UKF bank in :class:`UKFBankObservation`, and
evaluated with :func:`detectors.metrics.evaluate`. Targets (the issue's): initial transient
< 1 s; estimation delay < 0.1 s; detection delay < 0.2 s with no missed detection; no false
alarm; every state's estimation-error spread below its sensor noise; actuator RMS error
< 0.3 deg while a fault acts. The paper's own Table I (hard-coded below from
``shared/reference/aerosonde.md``) is a further bound on the state-error spreads.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import pytest
from conftest import fly_episode

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents import PIDAutopilot
from detectors import UKFBankObservation
from detectors.metrics import RunRecorder, evaluate
from uasfault_env.faults import PRESETS, Fault

PRESET_NAMES = ("paper-floating", "paper-lock-in-place")
ACTUATORS = ("aileron", "elevator")
STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta")
#: Sensor noise of Yang et al. (2013), Sec. IV: m/s for u v w, deg/s for rates, deg angles.
SENSOR_NOISE = {"u": 0.3, "v": 0.3, "w": 1.2, "p": 0.1, "q": 0.1, "r": 0.1,
                "phi": 0.1, "theta": 0.1}
#: Table I of Yang et al. (2013): standard deviations of the estimated states,
#: (floating, lock-in-place), in m/s, deg/s and deg.
PAPER_TABLE_I = {"u": (0.0646, 0.1203), "v": (0.0412, 0.0674), "w": (0.3634, 0.5068),
                 "p": (0.6892, 1.1382), "q": (5.0234, 2.8900), "r": (0.7236, 1.1959),
                 "phi": (0.9348, 1.0170), "theta": (0.9610, 1.5909)}
DURATION = 100.0  #: s, the paper's runs


def to_paper_units(state: str, value: float) -> float:
    return value if state in ("u", "v", "w") else math.degrees(value)


def fly(faults: str, seed: int = 0) -> dict[str, Any]:
    env = UKFBankObservation(gym.make("UASFault-v0", faults=faults), engine="batched")
    flight = fly_episode(env, seed=seed)
    flight.assert_survived()
    recorder = RunRecorder()
    for info in flight.infos[1:]:
        recorder.add(info)
    data = recorder.arrays()
    assert data["time"][-1] == pytest.approx(DURATION)
    return data


@pytest.fixture(scope="module")
def results() -> dict[str, dict[str, Any]]:
    return {name: evaluate(fly(name)) for name in PRESET_NAMES}


@pytest.fixture(scope="module")
def nominal() -> dict[str, Any]:
    return fly("none")


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_every_paper_fault_window_is_an_episode(results: dict[str, dict[str, Any]],
                                                 preset: str):
    """Not vacuous: each actuator's two fault windows show up as evaluated episodes."""
    for a in ACTUATORS:
        windows = [f for f in PRESETS[preset] if f.surface == a]
        assert results[preset][a]["episodes"] == len(windows) == 2


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_initial_transient_below_one_second(results: dict[str, dict[str, Any]], preset: str):
    assert results[preset]["initial_transient"] < 1.0


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("actuator", ACTUATORS)
def test_estimation_delay_below_a_tenth_of_a_second(results: dict[str, dict[str, Any]],
                                                    preset: str, actuator: str):
    assert results[preset][actuator]["estimation_delay"] < 0.1


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("actuator", ACTUATORS)
def test_detection_delay_below_a_fifth_of_a_second_none_missed(
        results: dict[str, dict[str, Any]], preset: str, actuator: str):
    m = results[preset][actuator]
    assert m["missed"] == 0
    assert len(m["detection_delays"]) == m["episodes"]
    assert m["max_detection_delay"] < 0.2


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("actuator", ACTUATORS)
def test_no_false_alarm(results: dict[str, dict[str, Any]], preset: str, actuator: str):
    m = results[preset][actuator]
    assert m["false_alarms"] == 0 and m["false_alarms_per_hour"] == 0.0
    assert m["isolation_accuracy"] == 1.0


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("actuator", ACTUATORS)
def test_fault_kind_is_identified(results: dict[str, dict[str, Any]], preset: str,
                                  actuator: str):
    assert results[preset][actuator]["kind_accuracy"] == 1.0


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("actuator", ACTUATORS)
def test_actuator_rms_error_while_faulty_below_0_3_deg(results: dict[str, dict[str, Any]],
                                                        preset: str, actuator: str):
    assert math.degrees(results[preset][actuator]["rms_error_faulty"]) < 0.3


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("state", STATES)
def test_state_error_below_sensor_noise(results: dict[str, dict[str, Any]], preset: str,
                                        state: str):
    s = results[preset]["states"][state]
    error = to_paper_units(state, s["error_std"])
    assert error < SENSOR_NOISE[state]
    # The sensors themselves show the paper's noise in this flight (the comparison's basis).
    measured = to_paper_units(state, s["measurement_error_std"])
    assert measured == pytest.approx(SENSOR_NOISE[state], rel=0.05)


@pytest.mark.parametrize(("column", "preset"), list(enumerate(PRESET_NAMES)))
@pytest.mark.parametrize("state", STATES)
def test_state_error_below_paper_table_i(results: dict[str, dict[str, Any]], column: int,
                                         preset: str, state: str):
    error = to_paper_units(state, results[preset]["states"][state]["error_std"])
    assert error < PAPER_TABLE_I[state][column]


def test_nominal_flight_raises_no_flag(nominal: dict[str, Any]):
    assert not nominal["flag"].any()
    assert (nominal["kind"] == 0).all() and (nominal["true_kind"] == 0).all()
    m = evaluate(nominal)
    for a in ACTUATORS:
        assert m[a]["episodes"] == 0 and m[a]["false_alarms"] == 0
        assert math.degrees(m[a]["rms_error"]) < 0.3
    assert m["initial_transient"] < 1.0


# ------------------------------------------------------------------ beyond the paper presets
def named_kinds_in_cruise(kind: str, parameters: dict[str, float]) -> list[str]:
    """The elevator's kinds while flagged after 11 s, for an elevator fault over
    [10 s, 20 s) in cruise."""
    faults = [Fault("elevator", kind, 10.0, 20.0, **parameters)]
    env = UKFBankObservation(gym.make("UASFault-v0", faults=faults))
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=0)
    pilot.reset(seed=0)
    named = []
    while info["time"] < 20.0 - 1e-9:
        obs, _, terminated, _, info = env.step(pilot.act(obs, info))
        assert not terminated
        det = info["detector"]
        if info["time"] > 11.0 and det["fault"]["elevator"]:
            named.append(det["fault_kind"]["elevator"])
    assert len(named) > 500, "the fault was not flagged"
    return named


def test_bias_in_cruise_is_named():
    """Flagged while neither the command nor the surface moved, the surface stepped by
    itself: most flagged samples name a bias."""
    named = named_kinds_in_cruise("bias", {"bias": math.radians(3.0)})
    assert named.count("bias") > 0.5 * len(named), {k: named.count(k) for k in set(named)}


@pytest.mark.xfail(strict=True, reason=(
    "known limitation: in steady cruise the elevator command barely moves during the "
    "classification window, so a loss of effectiveness cannot be told from a bias or a "
    "lock (they differ only in how the surface follows a moving command)"))
def test_loss_of_effectiveness_in_cruise_is_named():
    named = named_kinds_in_cruise("loss_of_effectiveness", {"effectiveness": 0.5})
    assert named.count("loss_of_effectiveness") > 0.5 * len(named), \
        {k: named.count(k) for k in set(named)}
