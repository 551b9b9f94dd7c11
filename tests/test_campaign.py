"""The fault-detection campaign's bookkeeping against hand-computed cases, its seeds and
sizes, and a tiny campaign end to end.

A known sequence of flags, statistics, kinds and surfaces gives, by the definitions of
:mod:`detectors.campaign` (worked out here by hand), known false alarms, sizes, delays,
sensor-fault blame, kinds and ROC points. Poisson bounds are checked against their
closed forms.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from detectors.campaign import (
    CONDITIONS,
    HEADLINE,
    REPORTING_SEED,
    SEED_STRIDE,
    TUNING_SEED,
    CampaignSpec,
    Condition,
    Tracker,
    _windows,
    effective_kind,
    env_seed,
    fault_scenarios,
    poisson_upper,
    run_campaign,
    score,
    sensor_fault_scenarios,
)
from uasfault_env.faults import FAULT_KINDS, Fault
from uasfault_env.sensor_faults import SensorFault

DEG = math.pi / 180.0
DT, DURATION, WARMUP, CLEAR, GRACE = 0.01, 50.0, 10.0, 0.5, 1.0


def scripted_flights() -> tuple[Tracker, list[tuple[Fault, ...] | SensorFault]]:
    """Five flights after one fault-free: 1 an aileron lock [15, 25) s; 2 a bias of one
    elevator side [15, 30) s of 1 deg, with a spurious aileron flag at 40 s; 3 a pitot
    bias [20, 30) s blamed on the elevator at 25 s; 4 an aileron bias [15, 25) s whose
    flag was already up at its onset."""
    faults: list[tuple[Fault, ...] | SensorFault] = [
        (Fault("aileron", "lock_in_place", 15.0, 25.0),),
        (Fault("elevator_left", "bias", 15.0, 30.0, bias=2.0 * DEG),),
        SensorFault("airspeed", "bias", 20.0, 30.0, bias=-3.0),
        (Fault("aileron", "bias", 15.0, 25.0, bias=2.0 * DEG),)]
    win, kinds, sensor = _windows([(), *faults], DURATION)
    track = Tracker(5, DT, WARMUP, CLEAR, GRACE, win, kinds, sensor)
    for k in range(1, round(DURATION / DT) + 1):
        t = k * DT
        flag = np.zeros((5, 2), dtype=np.bool_)
        g = np.zeros((5, 2))
        kind = np.zeros((5, 2), dtype=np.int64)
        truth = np.zeros((5, 2))
        healthy = np.zeros((5, 2))
        # Flight 0: two alarms after the warm-up (statistic maxima 8 and 30), an
        # excursion of the statistic without an alarm (maximum 4), and an alarm in the
        # warm-up (not counted).
        if 5.0 <= t < 5.5:
            flag[0, 0], g[0, 0] = True, 50.0
        if 12.0 <= t < 12.5:
            flag[0, 0], g[0, 0] = True, 8.0
        if 20.0 <= t < 20.2:
            flag[0, 1], g[0, 1] = True, 30.0
        if 30.0 <= t < 30.1:
            g[0, 0] = 4.0
        # Flight 1: the aileron deviates by 1.5 deg from 16 s, 3 deg from 17 s; the flag
        # rises at 17.2 s and the kind settles to lock-in-place.
        if 16.0 - 1e-9 <= t < 25.0:
            truth[1, 0] = (1.5 if t < 17.0 - 1e-9 else 3.0) * DEG
        if 17.2 - 1e-9 <= t < 25.5:
            flag[1, 0], g[1, 0], kind[1, 0] = True, 25.0, 1
        # Flight 2: the effective elevator deviates by 1 deg (never flagged); a
        # spurious aileron flag at 40 s.
        if 15.0 - 1e-9 <= t < 30.0:
            truth[2, 1] = 1.0 * DEG
        if 40.0 - 1e-9 <= t < 40.3:
            flag[2, 0], g[2, 0] = True, 12.0
        # Flight 3: a surface flag in the pitot fault's window.
        if 25.0 - 1e-9 <= t < 25.6:
            flag[3, 1], g[3, 1] = True, 40.0
        # Flight 4: the flag rises at 14 s, before the fault (spurious), and stays up.
        if 15.0 - 1e-9 <= t < 25.0:
            truth[4, 0] = 2.0 * DEG
        if 14.0 - 1e-9 <= t < 26.0:
            flag[4, 0], g[4, 0], kind[4, 0] = True, 35.0, 5
        track.update(t, flag, g, kind, truth, truth, truth, healthy,
                     np.zeros(5, dtype=np.bool_))
    track.finish()
    return track, faults


def test_scripted_flights_give_the_hand_computed_figures() -> None:
    track, faults = scripted_flights()
    r = score(Condition("none", 0.0), [(track, 1, faults)], threshold=20.0)
    # False alarms: flight 0's two after the warm-up, in its armed samples (t = 10 s to
    # 50 s, the first armed as the decision arms it: 4001 of them).
    armed = 4001 * DT / 3600.0
    assert r["false_alarms"] == 2
    assert r["armed_flight_hours"] == pytest.approx(armed, rel=1e-9)
    assert r["false_alarms_upper_95"] == pytest.approx(6.2958 / armed, rel=1e-4)
    # Spurious: flight 2's at 40 s and flight 4's at 14 s; not the pitot fault's flag.
    assert r["spurious_alarms_in_fault_flights"] == 2
    rows = {(row["flight"], row["surface"]): row for row in r["fault_records"]}
    lock, small, late = (rows[(0, "aileron")], rows[(1, "elevator_left")],
                         rows[(3, "aileron")])
    # The lock: 3 deg held for 8 s (size 3), visible at 16 s (1 deg), flagged at 17.2 s.
    assert lock["size_deg"] == pytest.approx(3.0)
    assert lock["visible_at"] == pytest.approx(16.0)
    assert lock["detected"] and lock["delay"] == pytest.approx(1.2, abs=1e-6)
    assert lock["reported_kind"] == "lock_in_place"
    # The small bias: 1 deg held (size 1), visible at half its size, never flagged.
    assert small["size_deg"] == pytest.approx(1.0) and not small["detected"]
    assert small["visible_at"] == pytest.approx(15.0)
    # A flag already up at the onset is not a detection.
    assert late["flag_at_onset"] and not late["detected"]
    assert late["size_deg"] == pytest.approx(2.0)
    # The pitot fault was blamed on a surface.
    assert r["sensor_faults"] == 1 and r["sensor_surface_flag_fraction"] == 1.0
    assert r["sensor_fault_records"][0]["surface_flag"]
    # Sizes >= 2 deg after the early seconds: the lock (detected) and the late bias (not).
    assert (r["faults_2deg"], r["detected_2deg"]) == (2, 0.5)
    assert (r["faults_3deg"], r["detected_3deg"]) == (1, 1.0)
    assert r["delay_median"] == pytest.approx(1.2, abs=1e-6)
    # Curve bins: [1, 1.5) the small bias, [2, 3) the late bias, [3, 4) the lock.
    by_bin = {c["size_from_deg"]: c for c in r["curve"]}
    assert by_bin[1.0]["faults"] == 1 and by_bin[1.0]["detected"] == 0.0
    assert by_bin[2.0]["faults"] == 1 and by_bin[2.0]["detected"] == 0.0
    assert by_bin[3.0]["faults"] == 1 and by_bin[3.0]["detected"] == 1.0
    # The kind: the lock named right, against its effective kind and its physical one.
    assert r["kind_correct_fraction"] == 1.0 and r["kind_physical_fraction"] == 1.0
    # ROC: flight 0's clusters have maxima 8, 30 and 4 (the warm-up's excluded); the
    # faults >= 2 deg have statistic maxima 25 (lock) and 35 (the late bias's flag).
    roc = {p["threshold"]: p for p in r["roc"]}
    per_hour = 1.0 / armed
    assert roc[3.0]["false_alarms_per_hour"] == pytest.approx(3 * per_hour)
    assert roc[7.0]["false_alarms_per_hour"] == pytest.approx(2 * per_hour)
    assert roc[10.0]["false_alarms_per_hour"] == pytest.approx(1 * per_hour)
    assert roc[30.0]["false_alarms_per_hour"] == 0.0
    assert roc[30.0]["detected"] == 0.5 and roc[40.0]["detected"] == 0.0


@pytest.mark.parametrize(("count", "bound"), [(0, 2.9957), (1, 4.7439), (2, 6.2958),
                                               (5, 10.5130), (20, 29.0620)])
def test_the_poisson_upper_bound_is_the_chi_square_one(count: int, bound: float) -> None:
    """The one-sided 95 % bound ``chi2(0.95; 2k + 2) / 2`` (tabulated values)."""
    assert poisson_upper(count, 1.0) == pytest.approx(bound, abs=2e-4)
    assert poisson_upper(count, 4.0) == pytest.approx(bound / 4.0, abs=1e-4)


@pytest.mark.parametrize(("fault", "kind"), [
    (Fault("aileron", "lock_in_place", 1.0), "lock_in_place"),
    (Fault("aileron", "loss_of_effectiveness", 1.0, effectiveness=0.0), "lock_in_place"),
    (Fault("aileron", "loss_of_effectiveness", 1.0, effectiveness=0.5),
     "loss_of_effectiveness"),
    (Fault("aileron_left", "lock_in_place", 1.0), "loss_of_effectiveness"),
    (Fault("elevator_right", "hard_over", 1.0), "loss_of_effectiveness"),
    (Fault("elevator_right", "bias", 1.0, bias=0.05), "bias"),
    (Fault("elevator_left", "floating", 1.0), "floating"),
])
def test_the_effective_surface_shows_the_documented_kind(fault: Fault, kind: str) -> None:
    assert effective_kind(fault) == kind


def test_fault_scenarios_cover_kinds_surfaces_sizes_and_early_onsets() -> None:
    a = fault_scenarios(180, 60.0, np.random.default_rng(3))
    b = fault_scenarios(180, 60.0, np.random.default_rng(3))
    assert a == b
    firsts = [fs[0] for fs in a]
    assert {f.kind for f in firsts} == set(FAULT_KINDS)
    assert len({f.surface for f in firsts}) == 6
    starts = np.array([f.start for f in firsts])
    assert (starts == 0.0).sum() == 30  # a sixth at t = 0
    assert ((starts > 0.0) & (starts < 5.0)).sum() == 30  # a sixth in the first 5 s
    assert starts.max() <= 50.0
    biases = {round(abs(f.parameters["bias"]) / DEG, 6) for f in firsts if f.kind == "bias"}
    assert biases <= {0.5, 1.0, 2.0, 3.0, 4.0, 6.0} and len(biases) >= 4
    for fs in a:  # a second fault is on the other axis
        assert len({f.surface[:3] for f in fs}) == len(fs)


@pytest.mark.parametrize("sensors", ["paper", "small-uas", "small-uas-vanes"])
def test_sensor_fault_scenarios_fault_what_the_suite_carries(sensors: str) -> None:
    faults = sensor_fault_scenarios(30, sensors, 60.0, np.random.default_rng(1))
    channels = {f.channel for f in faults}
    assert {"airspeed", "q", "p"} <= channels
    assert ("gnss_v_north" in channels) == (sensors != "paper")
    assert ("alpha" in channels) == (sensors == "small-uas-vanes")
    assert all(5.0 <= f.start and f.end == f.start + 10.0 <= 50.0 for f in faults)


def test_tuning_and_reporting_campaigns_share_no_flight() -> None:
    """The defaults were tuned on TUNING_SEED; a report's flights (the env seeds of every
    batch, the scenarios drawn) are others."""
    tuning, report = CampaignSpec(seed=TUNING_SEED), CampaignSpec()
    assert report.seed == REPORTING_SEED != TUNING_SEED
    batches = len(CONDITIONS) + 3  # one per condition, then the long flights
    flights = 10_000  # more than any batch holds

    def seeds(spec: CampaignSpec) -> set[int]:
        return {env_seed(spec.seed, b) + i for b in range(1, batches + 1)
                for i in range(0, flights, 997)}

    assert not seeds(tuning) & seeds(report)
    assert env_seed(REPORTING_SEED, 1) - env_seed(TUNING_SEED, batches) > SEED_STRIDE / 2
    assert (fault_scenarios(30, 60.0, np.random.default_rng(tuning.seed))
            != fault_scenarios(30, 60.0, np.random.default_rng(report.seed)))


def test_the_default_campaign_flies_the_hours_the_issue_asks() -> None:
    spec = CampaignSpec()
    assert spec.sensors == "small-uas"
    for condition in CONDITIONS:
        short, long = spec.flights(condition, 0.5)
        hours = (short * (spec.duration - 0.5) + long * (spec.long_duration - 0.5)) / 3600
        assert hours >= (20.0 if condition in HEADLINE else 5.0)
        assert long * (spec.long_duration - 0.5) / 3600 >= 0.1 * spec.hours(condition)
    with pytest.raises(ValueError, match=r"CampaignSpec\.sensors"):
        CampaignSpec(sensors="vanes")


@pytest.mark.slow
@pytest.mark.parametrize("sensors", ["paper", "small-uas"])
def test_a_tiny_campaign_runs_end_to_end_and_detects_in_still_air(sensors: str) -> None:
    spec = replace(CampaignSpec.quick(), sensors=sensors, conditions=(Condition("none", 0.0),),
                   headline_hours=0.05, fault_flights=36, sensor_fault_flights=4)
    report = run_campaign(spec, progress=False)
    (r,) = report["conditions"]
    assert report["spec"]["sensors"] == sensors and report["spec"]["seed"] == REPORTING_SEED
    assert r["false_alarms"] == 0 and r["faults_3deg"] >= 5
    assert r["detected_3deg"] >= 0.8
    assert r["delay_median"] < 0.2
    assert r["sensor_faults"] == 4
