"""The fault-detection campaign's bookkeeping against hand-computed cases, and a tiny
campaign end to end.

A known sequence of flags, statistics, kinds and surfaces gives, by the definitions of
:mod:`detectors.campaign` (worked out here by hand), known false alarms, detectability,
delays, kind confusion and ROC points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from detectors.campaign import (
    CampaignSpec,
    Condition,
    _Tracker,
    effective_kind,
    fault_scenarios,
    run_campaign,
    score,
)
from uasfault_env.faults import FAULT_KINDS, Fault

DEG = math.pi / 180.0
DT, DURATION, WARMUP, CLEAR, GRACE = 0.01, 50.0, 10.0, 0.5, 1.0


def scripted_flights() -> tuple[_Tracker, list[tuple[Fault, ...]]]:
    """Three flights: 0 fault-free; 1 an aileron lock [15, 25) s; 2 a bias of one
    elevator side [15, 30) s, with a spurious aileron flag at 40 s."""
    faults = [(Fault("aileron", "lock_in_place", 15.0, 25.0),),
              (Fault("elevator_left", "bias", 15.0, 30.0, bias=2.0 * DEG),)]
    win = np.full((3, 2, 2), np.nan)
    win[1, 0], win[2, 1] = (15.0, 25.0), (15.0, 30.0)
    kinds = np.zeros((3, 2), dtype=np.int64)
    kinds[1, 0], kinds[2, 1] = 1, 5
    track = _Tracker(3, DT, WARMUP, CLEAR, GRACE, win, kinds)
    steps = round(DURATION / DT)
    for k in range(1, steps + 1):
        t = k * DT
        flag = np.zeros((3, 2), dtype=np.bool_)
        g = np.zeros((3, 2))
        kind = np.zeros((3, 2), dtype=np.int64)
        truth = np.zeros((3, 2))
        healthy = np.zeros((3, 2))
        # Flight 0: two alarms after the warm-up (statistic maxima 8 and 30), and an
        # excursion of the statistic without an alarm (maximum 4).
        if 12.0 <= t < 12.5:
            flag[0, 0], g[0, 0] = True, 8.0
        if 20.0 <= t < 20.2:
            flag[0, 1], g[0, 1] = True, 30.0
        if 30.0 <= t < 30.1:
            g[0, 0] = 4.0
        # Flight 1: the aileron deviates by 1.5 deg from 16 s, 3 deg from 17 s; the flag
        # rises at 17.2 s and the kind settles to lock-in-place.
        if 16.0 <= t < 25.0:
            truth[1, 0] = (1.5 if t < 17.0 else 3.0) * DEG
        if 17.2 <= t < 25.5:
            flag[1, 0], g[1, 0], kind[1, 0] = True, 25.0, 1
        # Flight 2: the effective elevator deviates by 1 deg (never detectable, never
        # flagged); a spurious aileron flag at 40 s.
        if 15.0 <= t < 30.0:
            truth[2, 1] = 1.0 * DEG
        if 40.0 <= t < 40.3:
            flag[2, 0], g[2, 0] = True, 12.0
        track.update(t, flag, g, kind, truth, truth, truth, healthy,
                     np.zeros(3, dtype=np.bool_))
    track.finish()
    return track, faults


def test_scripted_flights_give_the_hand_computed_figures():
    track, faults = scripted_flights()
    r = score(Condition("none", 0.0), track, 1, faults, threshold=20.0)
    hours = (DURATION - WARMUP + DT) / 3600.0  # armed from 10.00 s to 50.00 s inclusive
    assert r["armed_flight_hours"] == pytest.approx(hours, rel=1e-9)
    assert r["false_alarms"] == 2
    assert r["false_alarms_per_hour"] == pytest.approx(2 / hours)
    assert r["spurious_alarms_in_fault_flights"] == 1
    # Detectability: only the aileron lock held >= 2 deg for >= 0.5 s.
    assert (r["detectable"], r["detected"], r["detected_fraction"]) == (1, 1, 1.0)
    lock, bias = r["fault_records"]
    assert lock["visible_at"] == pytest.approx(16.0)  # first sample above 1 deg
    assert lock["delay"] == pytest.approx(1.2)  # flag at 17.2 s
    assert r["delay_median"] == pytest.approx(1.2)
    assert not bias["detectable"] and not bias["detected"] and bias["visible_at"] is None
    # Kinds: the lock reported as a lock; the one-sided bias keeps its kind.
    assert lock["reported_kind"] == "lock_in_place" and bias["reported_kind"] is None
    counts = np.array(r["confusion"]["counts"])
    assert counts.sum() == 1 and counts[FAULT_KINDS.index("lock_in_place"), 1] == 1
    assert r["kind_correct_fraction"] == r["kind_effective_fraction"] == 1.0
    # Precision: one true alarm, one spurious one.
    assert r["precision"] == pytest.approx(0.5)
    # ROC: the fault-free flight's clusters have maxima 8, 30 and 4; the lock's 25.
    roc = {p["threshold"]: p for p in r["roc"]}
    assert roc[3.0]["false_alarms_per_hour"] == pytest.approx(3 / hours)
    assert roc[7.0]["false_alarms_per_hour"] == pytest.approx(2 / hours)
    assert roc[10.0]["false_alarms_per_hour"] == pytest.approx(1 / hours)
    assert roc[40.0]["false_alarms_per_hour"] == 0.0
    assert roc[20.0]["detected"] == 1.0 and roc[30.0]["detected"] == 0.0


@pytest.mark.parametrize(("fault", "kind"), [
    (Fault("aileron", "hard_over", 1.0), "hard_over"),
    (Fault("aileron_left", "hard_over", 1.0), "loss_of_effectiveness"),
    (Fault("elevator_right", "lock_in_place", 1.0), "loss_of_effectiveness"),
    (Fault("elevator_right", "bias", 1.0), "bias"),
    (Fault("aileron_right", "floating", 1.0), "floating"),
    (Fault("elevator", "loss_of_effectiveness", 1.0, effectiveness=0.0), "lock_in_place"),
    (Fault("elevator", "loss_of_effectiveness", 1.0, effectiveness=0.5),
     "loss_of_effectiveness"),
])
def test_the_effective_surface_shows_the_documented_kind(fault: Fault, kind: str):
    assert effective_kind(fault) == kind


def test_fault_scenarios_cover_every_kind_and_surface_and_are_seeded():
    a = fault_scenarios(60, 60.0, 15.0, np.random.default_rng(1))
    b = fault_scenarios(60, 60.0, 15.0, np.random.default_rng(1))
    assert a == b
    pairs = {(f.kind, f.surface) for fs in a for f in fs}
    assert len({k for k, _ in pairs}) == len(FAULT_KINDS)
    assert len({s for _, s in pairs}) == 6
    assert any(len(fs) == 2 for fs in a)
    assert all(15.0 <= f.start <= 50.0 for fs in a for f in fs)
    for fs in a:  # simultaneous faults on different axes
        assert len({f.surface[:3] for f in fs}) == len(fs)


@pytest.mark.slow
@pytest.mark.parametrize("sensors", ["paper", "small-uas"])
def test_a_tiny_campaign_runs_end_to_end_and_detects_in_still_air(sensors: str):
    spec = CampaignSpec(nominal_flights=2, fault_flights=30,
                        conditions=(Condition("none", 0.0),), sensors=sensors)
    report = run_campaign(spec, progress=False)
    assert report["spec"]["sensors"] == sensors
    (r,) = report["conditions"]
    assert r["false_alarms"] == 0 and r["detectable"] > 10
    assert r["detected_fraction"] >= 0.9
    assert r["delay_median"] < 0.1
