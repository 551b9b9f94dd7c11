"""The frozen benchmark suites and their recoverability labels."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from agents.suites import (
    CONDITIONS,
    SIZES,
    STANDARD_SIZE,
    TARGETS,
    VALIDATION_SIZES,
    RecoveryMargins,
    Scenario,
    SteadyFlight,
    load_suite,
    make_scenario,
    nominal_suite,
    recoverability,
    standard_suite,
    steady_flight,
    surface_ranges,
    test_suite,
    train_sampler,
    validation_suite,
)
from uasfault_env import steady
from uasfault_env.actuators import ActuatorParams
from uasfault_env.aerodynamics import aero_forces
from uasfault_env.faults import FAULT_KINDS, Fault
from uasfault_env.params import GRAVITY, AerosondeParams
from uasfault_env.sensor_faults import SensorFault
from uasfault_env.task import TaskParams
from uasfault_env.trim import trim
from uasfault_env.wind import TURBULENCE_LEVELS

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def suite() -> list[Scenario]:
    return standard_suite()


def test_standard_suite_size_and_unique_names(suite: list[Scenario]) -> None:
    assert len(suite) == STANDARD_SIZE >= 100
    assert len({s.name for s in suite}) == len(suite)


def test_standard_suite_covers_kinds_surfaces_pairs_and_turbulence(
        suite: list[Scenario]) -> None:
    singles = [s for s in suite if len(s.faults) == 1]
    for surface in ("aileron", "elevator", "aileron_left", "aileron_right", "elevator_left",
                    "elevator_right"):
        for kind in FAULT_KINDS:
            hits = [s for s in singles if (s.faults[0].surface, s.faults[0].kind)
                    == (surface, kind)]
            assert {s.turbulence for s in hits} == {"none", "moderate"}, (surface, kind)
    pairs = [s for s in suite if len(s.faults) == 2]
    assert len(pairs) >= 25
    for s in pairs:
        families = sorted(f.surface.split("_")[0] for f in s.faults)
        assert families == ["aileron", "elevator"]
        # Simultaneous: both active together after the later onset.
        later = max(f.start for f in s.faults)
        assert all(f.active(later) for f in s.faults)
    effective_pairs = {tuple(f.kind for f in s.faults) for s in pairs
                       if {f.surface for f in s.faults} == {"aileron", "elevator"}}
    assert len(effective_pairs) == len(FAULT_KINDS) ** 2
    assert len({f.start for s in suite for f in s.faults}) >= 3  # several onsets
    sizes = {f.parameters["bias"] for s in suite for f in s.faults if f.kind == "bias"}
    assert len({abs(float(b)) for b in sizes if b is not None}) >= 2  # several sizes
    assert {s.turbulence for s in pairs} == {"none", "moderate"}


def test_standard_suite_is_deterministic(suite: list[Scenario]) -> None:
    again = standard_suite()
    assert again == suite
    assert again is not suite  # a fresh list each call: callers may slice or mutate it


def test_nominal_suite() -> None:
    nominal = nominal_suite()
    assert all(s.faults == () and s.recoverable for s in nominal)
    assert {(s.turbulence, s.plant_uncertainty) for s in nominal} == set(CONDITIONS)
    assert len({s.seed for s in nominal}) >= 3


# --- the protocol's suites: train, validation, test ----------------------------------------


def _content_hash(suite: list[Scenario]) -> str:
    """sha256 of the suite's content: faults, seeds, durations, conditions, labels (not the
    labels' one-line notes, whose digits come from a numerical solver)."""
    rows = [{k: v for k, v in s.to_dict().items() if k != "recoverability"} for s in suite]
    return hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest()


@pytest.fixture(scope="module")
def frozen_test() -> list[Scenario]:
    return test_suite()


@pytest.fixture(scope="module")
def frozen_validation() -> list[Scenario]:
    return validation_suite()


def test_suites_are_frozen(frozen_test: list[Scenario],
                           frozen_validation: list[Scenario]) -> None:
    """The pinned contents: a change of a draw, a size, a seed or a label fails here."""
    assert _content_hash(frozen_test) == TEST_HASH
    assert _content_hash(frozen_validation) == VALIDATION_HASH
    assert load_suite("test") == frozen_test
    assert load_suite("validation") == frozen_validation


TEST_HASH = "461f308baaae93605af816e87fe909ce7d87df4bcfb5c6f8c966cdd529bb5db2"
VALIDATION_HASH = "af169f569dcb93e167ff17b10ad5fb98fa30a599cc022f943ca5e3cabfb1373a"


@pytest.mark.parametrize("which", ["test", "validation"])
def test_protocol_suites_cover_every_target_kind_pair_and_both_conditions(
        which: str, frozen_test: list[Scenario],
        frozen_validation: list[Scenario]) -> None:
    suite = frozen_test if which == "test" else frozen_validation
    sizes = SIZES if which == "test" else VALIDATION_SIZES
    assert len(suite) == STANDARD_SIZE and len({s.name for s in suite}) == len(suite)
    assert all(s.duration == 100.0 for s in suite)
    assert {(s.turbulence, s.plant_uncertainty) for s in suite} == set(CONDITIONS)
    singles = [s for s in suite if len(s.faults) == 1]
    assert len(singles) == 60
    for surface in TARGETS:
        for kind in FAULT_KINDS:
            hits = [s for s in singles if (s.faults[0].surface, s.faults[0].kind)
                    == (surface, kind)]
            # Two sizes, one in each condition.
            assert {(s.turbulence, s.plant_uncertainty) for s in hits} == set(CONDITIONS)
            assert len(hits) == 2
    pairs = [s for s in suite if len(s.faults) == 2]
    assert len(pairs) == 45
    assert len({tuple(f.kind for f in s.faults) for s in pairs
                if {f.surface for f in s.faults} == {"aileron", "elevator"}}) == 25
    # Every fault's size is one of the suite's own two sizes of its kind.
    for s in suite:
        for f in s.faults:
            allowed = [{k: (abs(v) if isinstance(v, float) else v) for k, v in d.items()}
                       for d in sizes[f.kind]]
            got = {k: (abs(v) if isinstance(v, float) else v) for k, v in f.params}
            assert got in allowed or (f.kind == "lock_in_place" and got["position"] is None)
    assert {s.recoverable for s in suite} == {True, False}


def test_validation_and_test_share_no_scenario(frozen_test: list[Scenario],
                                               frozen_validation: list[Scenario]) -> None:
    def key(s: Scenario) -> tuple:
        return (s.faults, s.seed, s.duration, s.turbulence, s.plant_uncertainty)

    assert not {key(s) for s in frozen_test} & {key(s) for s in frozen_validation}
    assert not {s.name for s in frozen_test} & {s.name for s in frozen_validation}
    assert not {s.seed for s in frozen_test} & {s.seed for s in frozen_validation}
    # Not even one fault (target, kind, onset and size) in common.
    faults = {f for s in frozen_test for f in s.faults}
    assert not faults & {f for s in frozen_validation for f in s.faults}


def test_test_suite_is_the_standard_draws_with_the_protocol_conditions(
        frozen_test: list[Scenario]) -> None:
    """``standard`` (before issue 14) = the test suite's draws, turbulent half on the
    nominal plant: same faults, seeds and labels; names differ only in the condition."""
    standard = standard_suite()
    assert [(s.faults, s.seed, s.recoverable) for s in standard] == [
        (s.faults, s.seed, s.recoverable) for s in frozen_test]
    for old, new in zip(standard, frozen_test, strict=True):
        assert old.plant_uncertainty == 0.0
        if old.turbulence == "none":
            assert new == old
        else:
            assert (new.turbulence, new.plant_uncertainty) == ("moderate", 0.1)
            assert new.name == old.name.replace("|moderate|", "|moderate+10%|")


def test_train_sampler_covers_every_target_kind_size_and_onset_of_the_suites(
        frozen_test: list[Scenario], frozen_validation: list[Scenario]) -> None:
    sampler = train_sampler(100.0)
    lo, hi = sampler.onset_range
    for s in frozen_test + frozen_validation:
        for f in s.faults:
            assert f.surface in sampler.surfaces and f.kind in sampler.kinds
            assert lo <= f.start <= hi
            p = f.parameters
            if f.kind == "lock_in_place" and p["position"] is not None:
                assert abs(float(p["position"])) <= sampler.lock_position_max + 1e-12
            elif f.kind == "floating":
                a0, a1 = sampler.floating_amplitude_range
                b0, b1 = sampler.floating_bandwidth_range
                assert a0 <= p["amplitude"] <= a1 and b0 <= p["bandwidth"] <= b1
            elif f.kind == "loss_of_effectiveness":
                e0, e1 = sampler.effectiveness_range
                assert e0 <= p["effectiveness"] <= e1
            elif f.kind == "bias":
                c0, c1 = sampler.bias_range
                assert c0 <= abs(float(p["bias"])) <= c1
    assert sampler.max_faults >= 2  # simultaneous pairs
    with pytest.raises(ValueError, match="episode_seconds"):
        train_sampler(6.0)


def test_plant_uncertainty_in_json_and_its_check(tmp_path) -> None:
    path = tmp_path / "rough.json"
    path.write_text(json.dumps([{"faults": [], "seed": 1, "duration": 2.0,
                                 "turbulence": "moderate", "plant_uncertainty": 0.1}]))
    (scenario,) = load_suite(path)
    assert scenario.plant_uncertainty == 0.1 and scenario.condition == "moderate/10%"
    assert Scenario.from_dict(scenario.to_dict()) == scenario
    path.write_text(json.dumps([{"faults": [], "seed": 1, "duration": 2.0,
                                 "turbulence": "none", "plant_uncertainty": 2}]))
    with pytest.raises(ValueError, match="plant_uncertainty"):
        load_suite(path)


def test_json_round_trip(suite: list[Scenario], tmp_path) -> None:
    path = tmp_path / "suite.json"
    path.write_text(json.dumps([s.to_dict() for s in suite]))
    assert load_suite(path) == suite
    assert load_suite("standard") == suite
    assert load_suite("nominal") == nominal_suite()


def test_json_file_without_name_or_label_gets_them_computed(tmp_path) -> None:
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"scenarios": [
        {"faults": [{"surface": "elevator", "kind": "hard_over", "start": 1.0,
                     "direction": 1}], "seed": 3, "duration": 10, "turbulence": "none"},
        {"faults": [], "seed": 4, "duration": 5.0, "turbulence": "moderate"},
    ]}))
    first, second = load_suite(path)
    assert first.name == "scenario-0" and not first.recoverable
    assert first.faults == (Fault("elevator", "hard_over", 1.0, direction=1),)
    assert second.recoverable and second.duration == 5.0 and second.turbulence == "moderate"


def test_json_scenarios_accept_every_turbulence_level(tmp_path) -> None:
    path = tmp_path / "levels.json"
    path.write_text(json.dumps([{"faults": [], "seed": 1, "duration": 2.0, "turbulence": level}
                                for level in ("none", "light", "moderate", "severe")]))
    suite = load_suite(path)
    assert [s.turbulence for s in suite] == ["none", "light", "moderate", "severe"]
    assert set(TURBULENCE_LEVELS) == {"none", "light", "moderate", "severe"}
    assert Scenario.from_dict(suite[3].to_dict()) == suite[3]


def test_sensor_suites_and_sensor_faults_in_json(tmp_path) -> None:
    """A file's ``"sensors"`` flies its scenarios on that suite (a scenario's own wins);
    a fault dict with a ``channel`` is a sensor fault; both round-trip, and a named suite
    takes a suite too (``load_suite(name, sensors)``)."""
    path = tmp_path / "small.json"
    path.write_text(json.dumps({"sensors": "small-uas", "scenarios": [
        {"faults": [{"surface": "elevator", "kind": "bias", "start": 1.0, "bias": 0.02},
                    {"channel": "airspeed", "kind": "stuck", "start": 2.0, "end": 4.0}],
         "seed": 3, "duration": 10, "turbulence": "none"},
        {"faults": [], "seed": 4, "duration": 5.0, "turbulence": "none",
         "sensors": "small-uas-vanes",
         "sensor_faults": [{"channel": "alpha", "kind": "noise", "start": 1.0,
                            "factor": 3.0}]},
    ]}))
    first, second = load_suite(path)
    assert first.sensors == "small-uas" and second.sensors == "small-uas-vanes"
    assert first.faults == (Fault("elevator", "bias", 1.0, bias=0.02),)
    assert first.sensor_faults == (SensorFault("airspeed", "stuck", 2.0, 4.0),)
    assert second.sensor_faults == (SensorFault("alpha", "noise", 1.0, factor=3.0),)
    for s in (first, second):
        assert Scenario.from_dict(s.to_dict()) == s
    assert "sensors" not in make_scenario_paper().to_dict()  # the default is left out
    assert {s.sensors for s in load_suite("test", "small-uas")} == {"small-uas"}
    assert [s.name for s in load_suite("test", "small-uas")] == [s.name for s in
                                                                  load_suite("test")]
    one = [{"faults": [], "seed": 1, "duration": 2.0, "turbulence": "none"}]
    alpha = [{"faults": [{"channel": "alpha", "kind": "bias", "start": 1.0, "bias": 0.1}],
              "seed": 1, "duration": 2.0, "turbulence": "none", "sensors": "small-uas"}]
    for bad, match in (({"sensors": "vanes", "scenarios": one}, "'sensors' must be one of"),
                       ({"sensor": "small-uas", "scenarios": one},
                        r"unknown field\(s\) \['sensor'\]"),
                       (alpha, "does not carry")):
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=match):
            load_suite(path)
    with pytest.raises(ValueError, match="sensors must be one of"):
        load_suite("test", "vanes")


def make_scenario_paper() -> Scenario:
    return Scenario.from_dict({"faults": [], "seed": 1, "duration": 2.0,
                               "turbulence": "none"})


@pytest.mark.parametrize("bad, match", [
    ([{"faults": [], "seed": 1, "duration": 1.0}], "turbulence"),
    ([{"faults": [], "seed": 1, "duration": 1.0, "turbulence": "gale"}], "turbulence"),
    ([{"faults": [{"surface": "rudder", "kind": "bias", "start": 0}], "seed": 1,
       "duration": 1.0, "turbulence": "none"}], "surface"),
    ([{"faults": [], "seed": 1, "duration": 1.0, "turbulence": "none", "wind": 3}],
     "unknown"),
    ({"faults": []}, "list"),
    ([{"faults": [{"surface": "elevator", "kind": "bias", "start": float(t)}
                  for t in range(5)], "seed": 1, "duration": 9.0, "turbulence": "none"}],
     "too many"),
])
def test_load_suite_rejects_bad_files(tmp_path, bad: object, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=match):
        load_suite(path)
    with pytest.raises(ValueError, match="'test'"):
        load_suite(tmp_path / "missing.json")


# --- recoverability ------------------------------------------------------------------------


def test_nominal_and_small_bias_are_recoverable() -> None:
    assert recoverability(())[0]
    assert make_scenario((Fault("elevator", "bias", 5.0, bias=2 * DEG),), 0).recoverable
    assert make_scenario((Fault("aileron", "bias", 5.0, bias=-2 * DEG),), 0).recoverable


def test_recovered_flight_is_an_equilibrium_of_the_plant() -> None:
    """The steady flight found for a stuck-up elevator zeroes the plant's derivatives."""
    ele = -8.0 * DEG
    sf = steady_flight((-15 * DEG, 15 * DEG), (ele, ele))
    assert sf.found and sf.elevator == ele
    margins = RecoveryMargins()
    assert margins.airspeed[0] <= sf.airspeed <= margins.airspeed[1]
    # Independent check: wings-level trim of the textbook kind at the found airspeed.
    tp = trim(sf.airspeed, TaskParams().altitude)
    assert tp.elevator == pytest.approx(ele, abs=1e-3)
    assert tp.throttle == pytest.approx(sf.throttle, abs=1e-3)


def test_elevator_hard_over_down_is_unrecoverable() -> None:
    """Full nose-down elevator (+25 deg) cannot be trimmed: a physical argument.

    Steady flight needs zero pitch moment about the CG. With q = 0 (wings level) the
    moment coefficient is ``cm0 + cm_alpha alpha + cm_de de`` plus the lift and thrust
    moments about the CG; at de = +25 deg the coefficient stays negative over the whole
    model alpha range, and where it would vanish the lift is negative, so nothing holds
    the weight. A turn only adds ``cm_q q`` with q >= 0, more nose-down moment.
    """
    p = AerosondeParams()
    de = 25.0 * DEG
    alpha_zero_cm = (p.cm0 + p.cm_de * de) / -p.cm_alpha
    assert alpha_zero_cm < p.alpha_range[0]
    lift = p.cl0 + p.cl_alpha * alpha_zero_cm + p.cl_de * de
    assert lift < 0.0
    # The model agrees: wherever in the alpha and airspeed box the aerodynamic pitch moment
    # about the CG (steady: q = 0, alpha-dot = 0) is not nose-down, the aerodynamic force
    # pushes down (body z force >= 0), so nothing holds the weight; thrust, acting above
    # the CG (hub_z < 0), only adds nose-down moment.
    kp = p.kernel()
    assert kp.hub_z < 0.0
    for alpha in np.linspace(*p.alpha_range, 21):
        for va in np.linspace(*p.airspeed_range, 8):
            forces = aero_forces(va * math.cos(alpha), 0.0, va * math.sin(alpha), 0.0, 0.0,
                                 0.0, 0.0, 0.0, de, 1.2, kp)
            fz, pitch = forces[2], forces[4]
            assert pitch < 0.0 or fz >= 0.0, (alpha, va)
    fault = Fault("elevator", "hard_over", 1.0, direction=1)
    assert surface_ranges((fault,))[1] == (de, de)
    ok, note = recoverability((fault,))
    assert not ok and "no steady level flight" in note


def test_effective_aileron_hard_over_unrecoverable_one_side_recoverable() -> None:
    """Without a rudder, 15 deg of aileron cannot be balanced; one side alone can be.

    Physical argument: steady flight needs zero roll and yaw moments. With the roll rate
    of a level turn negligible, ``cl_beta beta + cl_r r_hat = -cl_da da`` and
    ``cn_beta beta + cn_r r_hat = -cn_da da`` (``r_hat = r b / 2V``) fix the sideslip and
    the yaw rate; at 15 deg the yaw rate is several rad/s even at the slowest airspeed of
    the margins, a turn far steeper than the 45 deg bank bound allows (tan(bank) = V r / g).
    """
    p = AerosondeParams()
    da = 15.0 * DEG
    a = np.array([[p.cl_beta, p.cl_r], [p.cn_beta, p.cn_r]])
    _, r_hat = np.linalg.solve(a, -np.array([p.cl_da, p.cn_da]) * da)
    va = RecoveryMargins().airspeed[0]
    r = r_hat * 2.0 * va / p.wing_span
    assert abs(r) > 2.0  # rad/s
    assert math.atan(va * abs(r) / GRAVITY) > RecoveryMargins().bank
    assert not recoverability((Fault("aileron", "hard_over", 1.0),))[0]
    ranges = surface_ranges((Fault("aileron_left", "hard_over", 1.0),))
    assert ranges[0] == pytest.approx((0.0, 15.0 * DEG))
    assert recoverability((Fault("aileron_left", "hard_over", 1.0),))[0]


def test_surface_ranges_follow_the_actuator_model() -> None:
    act = ActuatorParams()
    ail, ele = act.aileron_limit, act.elevator_limit
    assert surface_ranges(()) == ((-ail, ail), (-ele, ele))
    loe = surface_ranges((Fault("elevator", "loss_of_effectiveness", 0.0, effectiveness=0.2),))
    assert loe[1] == pytest.approx((-0.2 * ele, 0.2 * ele))
    bias = surface_ranges((Fault("elevator_right", "bias", 0.0, bias=5 * DEG),))
    assert bias[1] == pytest.approx((-ele + 2.5 * DEG, ele))
    lock = surface_ranges((Fault("aileron_right", "lock_in_place", 0.0, position=4 * DEG),))
    assert lock[0] == pytest.approx(((-ail - 4 * DEG) / 2, (ail - 4 * DEG) / 2))
    assert surface_ranges((Fault("aileron", "floating", 0.0),))[0] == (0.0, 0.0)
    # The latest onset wins on a surface hit twice.
    two = (Fault("elevator", "hard_over", 0.0), Fault("elevator", "bias", 1.0, bias=0.0))
    assert surface_ranges(two)[1] == pytest.approx((-ele, ele))


def test_floating_surface_must_trim_one_sd_either_side() -> None:
    """A floating effective aileron leaves no roll control: +/-2 deg cannot be trimmed.

    With the brief's weaker rule (mean position only, ``floating_sigmas=0``) it would be
    recoverable; one floating side alone is recoverable either way (the other side trims).
    """
    fault = Fault("aileron", "floating", 1.0, amplitude=2 * DEG)
    assert surface_ranges((fault,), floating={fault: 1.0})[0] == pytest.approx(
        (2 * DEG, 2 * DEG))
    assert not recoverability((fault,))[0]
    assert recoverability((fault,), RecoveryMargins(floating_sigmas=0.0))[0]
    assert recoverability((Fault("aileron_left", "floating", 1.0, amplitude=6 * DEG),))[0]


def test_windowed_fault_is_judged_while_active() -> None:
    stuck = Fault("elevator", "hard_over", 2.0, 4.0)
    assert not recoverability((stuck,))[0]
    assert recoverability((Fault("elevator", "bias", 2.0, 4.0),))[0]


def test_standard_labels_mix_both_outcomes(suite: list[Scenario]) -> None:
    labels = [s.recoverable for s in suite]
    assert 0 < sum(labels) < len(labels)
    assert all(s.recoverability for s in suite)
    # Every recoverable note describes a steady flight within the bank margin.
    assert all("steady flight" in s.recoverability for s in suite if s.recoverable)


def test_level_turn_balance_uses_gravity() -> None:
    """Sanity of the turn kinematics: a found turn has bank near atan(V Omega / g)."""
    sf = steady_flight((0.5 * DEG, 0.5 * DEG), (-25 * DEG, 25 * DEG))
    assert sf.found and abs(sf.bank) > 10 * DEG
    coordinated = math.atan(sf.airspeed * sf.turn_rate / GRAVITY)
    assert sf.bank == pytest.approx(coordinated, abs=5 * DEG)


def test_steady_flight_is_the_flight_mechanics_search() -> None:
    """The search lives with the flight mechanics (uasfault_env.steady); suites re-export it."""
    assert SteadyFlight is steady.SteadyFlight
    sf = steady_flight((0.0, 0.0), (-25 * DEG, 25 * DEG))
    assert isinstance(sf, steady.SteadyFlight) and sf.found
    # Ailerons held centred: the wings-level cruise trim, bank and turn exactly zero.
    assert (sf.bank, sf.beta, sf.turn_rate) == (0.0, 0.0, 0.0)
    assert sf.elevator == pytest.approx(trim(sf.airspeed, TaskParams().altitude).elevator,
                                        abs=1e-6)
    with pytest.raises(ValueError, match="empty range"):
        steady_flight((1.0, 0.0), (0.0, 0.0))
