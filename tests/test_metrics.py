"""Tests of :mod:`detectors.metrics` on synthetic records with answers known by construction.

Every record here is built by hand (a 0.01 s clock, faults and flags placed at chosen
times), so each figure has an exact or analytic expected value taken from the definitions
in the module docstring.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from detectors.decision import KIND_NAMES
from detectors.metrics import (
    MetricParams,
    RunRecorder,
    estimation_delay,
    evaluate,
    fault_episodes,
    initial_transient,
)

DEG = math.pi / 180.0
DT = 0.01
P = MetricParams()
LOCK = KIND_NAMES.index("lock_in_place")
FLOATING = KIND_NAMES.index("floating")


def clock(duration: float = 10.0, start: float = 0.0) -> np.ndarray:
    """Sample times start + dt, start + 2 dt, ... (the env's info["time"] after each step)."""
    n = round(duration / DT)
    return start + DT * np.arange(1, n + 1)


def record(t: np.ndarray, **columns: np.ndarray) -> dict[str, np.ndarray]:
    """A healthy, perfectly estimated flight, overridden by ``columns``."""
    n = t.size
    rec = {"time": t, "true": np.zeros((n, 2)), "hat": np.zeros((n, 2)),
           "std": np.full((n, 2), 0.1 * DEG), "healthy": np.zeros((n, 2)),
           "flag": np.zeros((n, 2), dtype=bool), "kind": np.zeros((n, 2), dtype=np.int64),
           "true_kind": np.zeros((n, 2), dtype=np.int64),
           "x_true": np.tile(np.array([27.5, 0, 1.0, 0, 0, 0, 0, 0.03]), (n, 1)),
           "x_hat": np.tile(np.array([27.5, 0, 1.0, 0, 0, 0, 0, 0.03]), (n, 1)),
           "x_meas": np.tile(np.array([27.5, 0, 1.0, 0, 0, 0, 0, 0.03]), (n, 1))}
    for key, value in columns.items():
        assert key in rec, key
        rec[key] = value
    return rec


def between(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """Samples with start <= t < end (half a sample of slack against rounding)."""
    return (t >= start - DT / 2) & (t < end - DT / 2)


def faulty_record(t: np.ndarray, windows: list[tuple[float, float]], j: int = 0,
                  size: float = 2.0 * DEG) -> dict[str, np.ndarray]:
    """Actuator ``j`` away from its healthy value by ``size`` (a lock) in each window,
    estimated perfectly."""
    true = np.zeros((t.size, 2))
    true_kind = np.zeros((t.size, 2), dtype=np.int64)
    for start, end in windows:
        m = between(t, start, end)
        true[m, j] = size
        true_kind[m, j] = LOCK
    return record(t, true=true, hat=true.copy(), true_kind=true_kind)


# ------------------------------------------------------------------ detection and alarms
def test_flag_0_05_s_after_the_episode_start_is_a_0_05_s_detection_delay():
    t = clock()
    rec = faulty_record(t, [(2.0, 3.0)])
    rec["flag"][between(t, 2.05, 3.2), 0] = True
    rec["kind"][rec["flag"][:, 0], 0] = LOCK
    m = evaluate(rec)["aileron"]
    assert m["episodes"] == 1 and m["missed"] == 0
    assert m["detection_delays"] == [pytest.approx(0.05, abs=1e-9)]
    assert m["max_detection_delay"] == pytest.approx(0.05, abs=1e-9)
    assert m["false_alarms"] == 0 and m["false_alarms_per_hour"] == 0.0
    assert m["isolation_accuracy"] == 1.0 and m["kind_accuracy"] == 1.0


def test_flag_outside_every_episode_is_a_false_alarm_per_flight_hour():
    t = clock(10.0)
    rec = faulty_record(t, [(2.0, 3.0)])
    rec["flag"][between(t, 2.02, 3.0), 0] = True
    rec["flag"][between(t, 6.0, 6.2), 1] = True  # elevator: no fault anywhere
    rec["flag"][between(t, 8.0, 8.5), 0] = True  # aileron: 5 s after its episode ended
    out = evaluate(rec)
    assert out["duration"] == pytest.approx(10.0)
    for a in ("aileron", "elevator"):
        assert out[a]["false_alarms"] == 1
        assert out[a]["false_alarms_per_hour"] == pytest.approx(1 / (10.0 / 3600.0))
    assert out["elevator"]["episodes"] == 0
    assert math.isnan(out["elevator"]["max_detection_delay"])
    assert out["aileron"]["isolation_accuracy"] == 1.0  # the stray flag came later


def test_flag_in_the_grace_period_detects_late_and_is_no_false_alarm():
    t = clock()
    rec = faulty_record(t, [(2.0, 3.0)])
    rec["flag"][between(t, 3.5, 3.7), 0] = True  # end + 0.5 s < end + grace (1 s)
    m = evaluate(rec)["aileron"]
    assert m["missed"] == 0 and m["false_alarms"] == 0
    assert m["detection_delays"] == [pytest.approx(1.5, abs=1e-9)]


def test_episode_without_a_flag_is_missed():
    t = clock()
    rec = faulty_record(t, [(2.0, 3.0), (5.0, 6.0)])
    rec["flag"][between(t, 2.1, 3.0), 0] = True
    rec["flag"][between(t, 4.5, 4.6), 0] = True  # past the grace of the first, before the 2nd
    m = evaluate(rec)["aileron"]
    assert m["episodes"] == 2 and m["missed"] == 1
    assert m["detection_delays"] == [pytest.approx(0.1, abs=1e-9)]
    assert m["false_alarms"] == 1


def test_flag_on_the_other_actuator_breaks_isolation():
    t = clock()
    rec = faulty_record(t, [(2.0, 3.0)])
    rec["flag"][between(t, 2.03, 3.0), 0] = True
    rec["flag"][between(t, 2.5, 2.6), 1] = True  # the healthy elevator flags too
    out = evaluate(rec)
    assert out["aileron"]["isolation_accuracy"] == 0.0
    assert out["elevator"]["false_alarms"] == 1


def test_kind_accuracy_compares_the_most_frequent_kinds():
    t = clock()
    rec = faulty_record(t, [(2.0, 3.0), (5.0, 6.0)])
    for start in (2.0, 5.0):
        rec["flag"][between(t, start + 0.03, start + 1.0), 0] = True
    first, second = between(t, 2.0, 3.0), between(t, 5.0, 6.0)
    rec["kind"][first & rec["flag"][:, 0], 0] = LOCK
    # Second episode: mostly called floating (wrong), briefly lock.
    rec["kind"][second & rec["flag"][:, 0], 0] = FLOATING
    rec["kind"][between(t, 5.03, 5.2), 0] = LOCK
    assert evaluate(rec)["aileron"]["kind_accuracy"] == 0.5


# ------------------------------------------------------------------ estimation figures
def test_estimation_delay_of_a_first_order_lag():
    """A 5 deg step seen through a lag tau: |error| > 0.5 deg for tau ln(10) seconds."""
    t, tau = clock(), 0.1
    true = np.where(t >= 5.0 - DT / 2, 5.0 * DEG, 0.0)
    hat = np.where(t >= 5.0 - DT / 2, 5.0 * DEG * (1.0 - np.exp(-(t - 5.0) / tau)), 0.0)
    delay = estimation_delay(t, hat - true, 0.0, P)
    assert delay == pytest.approx(tau * math.log(10.0), abs=DT)


def test_estimation_delay_of_a_pure_delay_through_evaluate():
    t = clock()
    true = np.zeros((t.size, 2))
    true[between(t, 4.0, 7.0), 1] = -3.0 * DEG
    hat = true.copy()
    hat[7:, 1] = true[:-7, 1]  # the estimate lags by 7 samples
    out = evaluate(record(t, true=true, hat=hat))
    assert out["elevator"]["estimation_delay"] == pytest.approx(0.07, abs=1e-9)
    assert out["aileron"]["estimation_delay"] == 0.0


def test_estimation_delay_ignores_the_time_before_after():
    t = clock()
    err = np.zeros(t.size)
    err[between(t, 0.0, 0.8)] = 1.0 * DEG  # the initial transient
    err[between(t, 6.0, 6.05)] = 1.0 * DEG
    assert estimation_delay(t, err, 0.8, P) == pytest.approx(0.05, abs=1e-9)
    assert estimation_delay(t, err, 0.0, P) == pytest.approx(0.79, abs=1e-9)
    assert estimation_delay(t, np.zeros(t.size), 0.0, P) == 0.0
    # A run still open at the end of the record counts up to the last sample.
    err[-3:] = 1.0 * DEG
    assert estimation_delay(t, err, 7.0, P) == pytest.approx(0.03, abs=1e-9)


def test_initial_transient_of_an_exponential_convergence():
    """|error| = 3 deg exp(-t / 0.5) is within 0.5 deg from t = 0.5 ln 6."""
    t = clock()
    err = np.stack([3.0 * DEG * np.exp(-t / 0.5), np.zeros(t.size)], axis=1)
    assert initial_transient(t, err, P) == pytest.approx(0.5 * math.log(6.0), abs=DT)


def test_initial_transient_waits_for_the_hold_and_for_both_surfaces():
    t = clock()
    err = np.zeros((t.size, 2))
    err[between(t, 0.0, 0.5), 0] = 1.0 * DEG
    err[between(t, 0.8, 2.0), 0] = 1.0 * DEG  # back out after 0.3 s (< 1 s hold)
    assert initial_transient(t, err, P) == pytest.approx(2.0, abs=1e-9)
    err[between(t, 0.0, 3.0), 1] = -1.0 * DEG  # the elevator settles later
    assert initial_transient(t, err, P) == pytest.approx(3.0, abs=1e-9)
    assert initial_transient(t, np.full((t.size, 2), 1.0 * DEG), P) == math.inf


def test_state_spreads_are_taken_after_the_transient():
    t = clock()
    x_true = np.tile(np.array([27.5, 0, 1.0, 0, 0, 0, 0, 0.03]), (t.size, 1))
    x_true[:, 6] = 0.1 * np.sin(t)
    offsets = np.array([0.05, 0.01, 0.2, 1e-3, 2e-3, 5e-4, 3e-4, 1e-4])
    sign = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)[:, None]
    x_hat = x_true + 0.7 + sign * offsets  # a constant bias and an alternating error
    x_meas = x_true - 3.0 * sign * offsets
    err = np.zeros((t.size, 2))
    err[between(t, 0.0, 1.0), :] = 2.0 * DEG  # the transient: 1 s
    x_hat[between(t, 0.0, 1.0)] += 100.0  # must not count
    out = evaluate(record(t, hat=err, x_true=x_true, x_hat=x_hat, x_meas=x_meas))
    assert out["initial_transient"] == pytest.approx(1.0, abs=1e-9)
    after = t > out["initial_transient"]
    for k, s in enumerate(("u", "v", "w", "p", "q", "r", "phi", "theta")):
        figures = out["states"][s]
        assert figures["error_std"] == pytest.approx(offsets[k], rel=1e-6)
        e = x_hat[after, k] - x_true[after, k]
        assert figures["error_rms"] == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
        assert figures["error_rms"] == pytest.approx(math.hypot(0.7, offsets[k]), rel=1e-3)
        assert figures["estimate_std"] == pytest.approx(x_hat[after, k].std(), rel=1e-12)
        assert figures["measurement_error_std"] == pytest.approx(3.0 * offsets[k], rel=1e-6)


def test_rms_errors_of_the_surfaces():
    t = clock()
    rec = faulty_record(t, [(2.0, 4.0)], j=1, size=-3.0 * DEG)
    faulty = rec["true_kind"][:, 1] > 0
    rec["hat"][faulty, 1] += 0.2 * DEG
    rec["hat"][~faulty & (t > 5.0), 1] -= 0.1 * DEG
    out = evaluate(rec)
    assert out["elevator"]["rms_error_faulty"] == pytest.approx(0.2 * DEG, rel=1e-9)
    n_after = np.sum(t > out["initial_transient"])
    expected = math.sqrt((200 * (0.2 * DEG) ** 2 + np.sum(t > 5.0) * (0.1 * DEG) ** 2)
                         / n_after)
    assert out["elevator"]["rms_error"] == pytest.approx(expected, rel=1e-9)
    assert math.isnan(out["aileron"]["rms_error_faulty"])


# ------------------------------------------------------------------ episodes (run edges)
@pytest.mark.parametrize(("windows", "expected"), [
    ([], []),
    ([(0.0, 1.0)], [(0.01, 0.99)]),  # starts at the first sample
    ([(9.0, 11.0)], [(9.0, 10.0)]),  # ends at the last sample
    ([(0.0, 11.0)], [(0.01, 10.0)]),  # the whole record
    ([(5.0, 5.01)], [(5.0, 5.0)]),  # a single sample
    ([(2.0, 3.0), (3.3, 4.0)], [(2.0, 3.99)]),  # a 0.31 s gap < merge_gap: merged
    ([(2.0, 3.0), (3.6, 4.0)], [(2.0, 2.99), (3.6, 3.99)]),  # a 0.61 s gap: kept apart
    ([(1.0, 1.5), (1.7, 2.0), (2.2, 2.5)], [(1.0, 2.49)]),  # chained merges
])
def test_fault_episodes_at_the_edges(windows: list[tuple[float, float]],
                                     expected: list[tuple[float, float]]):
    t = clock()
    rec = faulty_record(t, windows)
    got = fault_episodes(t, rec["true"][:, 0], rec["healthy"][:, 0], P)
    assert len(got) == len(expected)
    for (a, b), (ea, eb) in zip(got, expected, strict=True):
        assert a == pytest.approx(ea, abs=1e-9) and b == pytest.approx(eb, abs=1e-9)


def test_fault_episodes_use_the_tolerance_against_the_healthy_surface():
    t = clock()
    healthy = 0.02 * np.sin(t)  # the healthy surface moves: no episode by itself
    true = healthy.copy()
    true[between(t, 3.0, 4.0)] += 0.9 * DEG  # below the 1 deg tolerance
    true[between(t, 6.0, 7.0)] += 1.1 * DEG
    got = fault_episodes(t, true, healthy, P)
    assert got == [(pytest.approx(6.0), pytest.approx(6.99))]


# ------------------------------------------------------------------ recorder
def info_at(time: float, aileron: float, flag: bool, kind: str) -> dict[str, Any]:
    states = ("u", "v", "w", "p", "q", "r", "phi", "theta")
    return {
        "time": time,
        "actuators": {"aileron": aileron, "elevator": -0.05, "aileron_healthy": 0.0,
                      "elevator_healthy": -0.05},
        "true_state": {s: float(k) for k, s in enumerate(states)},
        "measurement": np.arange(12, dtype=float) + 0.5,
        "faults": {"aileron_left": kind, "aileron_right": kind, "elevator_left": "none",
                   "elevator_right": "none"},
        "detector": {"delta_hat": {"aileron": aileron + 0.001, "elevator": -0.05},
                     "delta_std": {"aileron": 0.002, "elevator": 0.003},
                     "healthy": {"aileron": 0.0, "elevator": -0.05},
                     "fault": {"aileron": flag, "elevator": False},
                     "fault_kind": {"aileron": kind if flag else "none", "elevator": "none"},
                     "x_hat": np.arange(8, dtype=float) + 0.1},
    }


def test_recorder_collects_the_info_dicts():
    rec = RunRecorder()
    rec.add(info_at(0.01, 0.0, False, "none"))
    rec.add(info_at(0.02, 0.1, True, "hard_over"))
    arrays = rec.arrays()
    np.testing.assert_array_equal(arrays["time"], [0.01, 0.02])
    np.testing.assert_array_equal(arrays["true"], [[0.0, -0.05], [0.1, -0.05]])
    np.testing.assert_array_equal(arrays["hat"], [[0.001, -0.05], [0.101, -0.05]])
    np.testing.assert_array_equal(arrays["std"][1], [0.002, 0.003])
    np.testing.assert_array_equal(arrays["flag"], [[False, False], [True, False]])
    hard_over = KIND_NAMES.index("hard_over")
    np.testing.assert_array_equal(arrays["kind"], [[0, 0], [hard_over, 0]])
    np.testing.assert_array_equal(arrays["true_kind"], [[0, 0], [hard_over, 0]])
    np.testing.assert_array_equal(arrays["x_true"][0], np.arange(8.0))
    np.testing.assert_array_equal(arrays["x_hat"][1], np.arange(8.0) + 0.1)
    np.testing.assert_array_equal(arrays["x_meas"][0], np.arange(8.0) + 0.5)


# ------------------------------------------------------------------ time-shift invariance
def lagging_flight(start: float) -> dict[str, np.ndarray]:
    """A 1.5 s initial transient, then an estimate that lags a step by 7 samples."""
    t = clock(10.0, start)
    true = np.zeros((t.size, 2))
    true[t >= start + 4.0 - DT / 2, 0] = 3.0 * DEG
    hat = true.copy()
    hat[7:, 0] = true[:-7, 0]
    hat[t < start + 1.5 - DT / 2, :] += 2.0 * DEG
    return record(t, true=true, hat=hat)


def test_initial_transient_is_measured_from_the_record_start():
    assert evaluate(lagging_flight(0.0))["initial_transient"] == pytest.approx(1.5, abs=1e-9)
    assert evaluate(lagging_flight(100.0))["initial_transient"] == pytest.approx(1.5, abs=1e-9)


def test_figures_do_not_depend_on_the_record_start_time():
    a, b = evaluate(lagging_flight(0.0)), evaluate(lagging_flight(100.0))
    assert a["aileron"]["estimation_delay"] == pytest.approx(0.07, abs=1e-9)
    assert b["aileron"]["estimation_delay"] == pytest.approx(0.07, abs=1e-9)
