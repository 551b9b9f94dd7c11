"""Tests of the declarative fault layer: validation, serialisation, presets, sampler, table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uasfault_env.faults import (
    COL_END,
    COL_FAULT,
    COL_KIND,
    COL_P0,
    COL_P1,
    COL_START,
    COL_SURFACE,
    EFFECTIVE_SURFACES,
    FAULT_KINDS,
    KIND_BIAS,
    KIND_CODES,
    KIND_FLOATING,
    KIND_HARD_OVER,
    KIND_LOCK_IN_PLACE,
    KIND_LOSS_OF_EFFECTIVENESS,
    KIND_NONE,
    PHYSICAL_SURFACES,
    PRESETS,
    SURFACES,
    TABLE_WIDTH,
    Fault,
    FaultSampler,
    compile_fault_batch,
    compile_faults,
    preset,
)

DEG = math.pi / 180.0

# ------------------------------------------------------------------------------------------
# Constants
# ------------------------------------------------------------------------------------------


def test_codes_and_surfaces() -> None:
    assert PHYSICAL_SURFACES == ("aileron_left", "aileron_right", "elevator_left", "elevator_right")
    assert FAULT_KINDS == (
        "lock_in_place",
        "floating",
        "hard_over",
        "loss_of_effectiveness",
        "bias",
    )
    assert (KIND_NONE, KIND_LOCK_IN_PLACE, KIND_FLOATING, KIND_HARD_OVER) == (0, 1, 2, 3)
    assert (KIND_LOSS_OF_EFFECTIVENESS, KIND_BIAS) == (4, 5)
    for i, kind in enumerate(FAULT_KINDS):
        assert KIND_CODES[kind] == i + 1
    # Remark 1 of Yang et al. 2013: effective aileron (L - R)/2, elevator (L + R)/2.
    assert dict(EFFECTIVE_SURFACES["aileron"]) == {0: 1.0, 1: -1.0}
    assert dict(EFFECTIVE_SURFACES["elevator"]) == {2: 1.0, 3: 1.0}


# ------------------------------------------------------------------------------------------
# Fault validation
# ------------------------------------------------------------------------------------------

BAD_FAULTS = [
    ({"surface": "rudder", "kind": "bias", "start": 0.0}, "surface"),
    ({"surface": 3, "kind": "bias", "start": 0.0}, "surface"),
    ({"surface": "aileron", "kind": "stuck", "start": 0.0}, "kind"),
    ({"surface": "aileron", "kind": "bias", "start": -1.0}, "start"),
    ({"surface": "aileron", "kind": "bias", "start": math.nan}, "start"),
    ({"surface": "aileron", "kind": "bias", "start": math.inf}, "start"),
    ({"surface": "aileron", "kind": "bias", "start": "1"}, "start"),
    ({"surface": "aileron", "kind": "bias", "start": True}, "start"),
    ({"surface": "aileron", "kind": "bias", "start": 5.0, "end": 5.0}, "end"),
    ({"surface": "aileron", "kind": "bias", "start": 5.0, "end": 4.0}, "end"),
    ({"surface": "aileron", "kind": "bias", "start": 5.0, "end": math.nan}, "end"),
    ({"surface": "aileron", "kind": "bias", "start": 5.0, "end": "6"}, "end"),
    ({"surface": "aileron", "kind": "bias", "start": 0.0, "amplitude": 0.1}, "amplitude"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "bias": 0.1}, "bias"),
    ({"surface": "aileron", "kind": "lock_in_place", "start": 0.0, "position": 2.0}, "position"),
    (
        {"surface": "aileron", "kind": "lock_in_place", "start": 0.0, "position": math.nan},
        "position",
    ),
    ({"surface": "aileron", "kind": "lock_in_place", "start": 0.0, "position": "0"}, "position"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "amplitude": 0.0}, "amplitude"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "amplitude": -0.1}, "amplitude"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "amplitude": 5.0}, "amplitude"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "bandwidth": 0.0}, "bandwidth"),
    ({"surface": "aileron", "kind": "floating", "start": 0.0, "bandwidth": math.inf}, "bandwidth"),
    ({"surface": "aileron", "kind": "hard_over", "start": 0.0, "direction": 0}, "direction"),
    ({"surface": "aileron", "kind": "hard_over", "start": 0.0, "direction": 2}, "direction"),
    ({"surface": "aileron", "kind": "hard_over", "start": 0.0, "direction": True}, "direction"),
    (
        {"surface": "aileron", "kind": "loss_of_effectiveness", "start": 0.0, "effectiveness": 1.5},
        "effectiveness",
    ),
    (
        {
            "surface": "aileron",
            "kind": "loss_of_effectiveness",
            "start": 0.0,
            "effectiveness": -0.1,
        },
        "effectiveness",
    ),
    (
        {
            "surface": "aileron",
            "kind": "loss_of_effectiveness",
            "start": 0.0,
            "effectiveness": math.nan,
        },
        "effectiveness",
    ),
    ({"surface": "aileron", "kind": "bias", "start": 0.0, "bias": math.nan}, "bias"),
    ({"surface": "aileron", "kind": "bias", "start": 0.0, "bias": 3.0}, "bias"),
    ({"surface": "aileron", "kind": "bias", "start": 0.0, "bias": None}, "bias"),
]


@pytest.mark.parametrize(("kwargs", "field"), BAD_FAULTS)
def test_invalid_fault_names_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Fault(**kwargs)  # type: ignore[arg-type]


def test_error_lists_allowed_values() -> None:
    with pytest.raises(ValueError, match="aileron_left"):
        Fault("rudder", "bias", 0.0)
    with pytest.raises(ValueError, match="loss_of_effectiveness"):
        Fault("aileron", "stuck", 0.0)
    with pytest.raises(ValueError, match=r"allowed parameters: \('effectiveness',\)"):
        Fault("aileron", "loss_of_effectiveness", 0.0, bias=0.1)


def test_defaults() -> None:
    assert Fault("aileron", "lock_in_place", 0.0).parameters == {"position": None}
    fl = Fault("aileron", "floating", 0.0).parameters
    assert fl["amplitude"] == pytest.approx(5 * DEG)
    assert fl["bandwidth"] == 0.5
    assert Fault("aileron", "hard_over", 0.0).parameters == {"direction": 1}
    assert Fault("aileron", "loss_of_effectiveness", 0.0).parameters == {"effectiveness": 0.5}
    assert Fault("aileron", "bias", 0.0).parameters["bias"] == pytest.approx(5 * DEG)
    assert Fault("aileron", "bias", 0.0) == Fault("aileron", "bias", 0.0, bias=math.radians(5))


def test_immutable_hashable_repr() -> None:
    f = Fault("elevator_left", "bias", 1.0, 2.0, bias=0.02)
    with pytest.raises(AttributeError):
        f.start = 3.0  # type: ignore[misc]
    g = Fault("elevator_left", "bias", 1, 2, bias=0.02)
    assert f == g and hash(f) == hash(g)
    assert len({f, g, Fault("elevator_left", "bias", 1.0, 2.5, bias=0.02)}) == 2
    assert eval(repr(f), {"Fault": Fault}) == f


def test_active_window() -> None:
    f = Fault("aileron", "bias", 10.0, 20.0)
    assert not f.active(9.999)
    assert f.active(10.0)
    assert f.active(19.999)
    assert not f.active(20.0)
    p = Fault("aileron", "bias", 10.0)
    assert p.permanent and p.active(1e9) and not p.active(9.0)
    assert Fault("aileron", "bias", 10.0, math.inf) == p


def test_physical() -> None:
    assert Fault("aileron", "bias", 0.0).physical() == ((0, 1.0), (1, -1.0))
    assert Fault("elevator", "bias", 0.0).physical() == ((2, 1.0), (3, 1.0))
    for i, name in enumerate(PHYSICAL_SURFACES):
        assert Fault(name, "bias", 0.0).physical() == ((i, 1.0),)


# ------------------------------------------------------------------------------------------
# Serialisation
# ------------------------------------------------------------------------------------------

angles = st.floats(-math.pi / 2, math.pi / 2, allow_nan=False)


@st.composite
def faults(draw: st.DrawFn) -> Fault:
    surface = draw(st.sampled_from(SURFACES))
    kind = draw(st.sampled_from(FAULT_KINDS))
    start = draw(st.floats(0.0, 1e4, allow_nan=False))
    end = draw(st.none() | st.floats(1e-3, 1e3).map(lambda d: start + d))
    if end is not None and end <= start:
        end = None
    params: dict[str, object] = {}
    if kind == "lock_in_place":
        params["position"] = draw(st.none() | angles)
    elif kind == "floating":
        params["amplitude"] = draw(st.floats(1e-6, math.pi / 2))
        params["bandwidth"] = draw(st.floats(1e-3, 100.0))
    elif kind == "hard_over":
        params["direction"] = draw(st.sampled_from([1, -1]))
    elif kind == "loss_of_effectiveness":
        params["effectiveness"] = draw(st.floats(0.0, 1.0))
    else:
        params["bias"] = draw(angles)
    return Fault(surface, kind, start, end, **params)  # type: ignore[arg-type]


@given(faults())
def test_dict_round_trip(fault: Fault) -> None:
    d = fault.to_dict()
    assert Fault.from_dict(d) == fault
    assert Fault(**d) == fault
    # JSON-friendly: survives a text round trip unchanged.
    assert Fault.from_dict(json.loads(json.dumps(d))) == fault


def test_from_dict_errors() -> None:
    with pytest.raises(ValueError, match="start"):
        Fault.from_dict({"surface": "aileron", "kind": "bias"})
    with pytest.raises(ValueError, match="mapping"):
        Fault.from_dict([("surface", "aileron")])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="colour"):
        Fault.from_dict({"surface": "aileron", "kind": "bias", "start": 0.0, "colour": 1})


# ------------------------------------------------------------------------------------------
# Presets
# ------------------------------------------------------------------------------------------


def _windows(faults: tuple[Fault, ...], surface: str) -> list[tuple[float, float | None]]:
    return sorted((f.start, f.end) for f in faults if f.surface == surface)


def test_paper_floating_windows() -> None:
    # Yang et al. 2013, Section IV / Fig. 3.
    faults = preset("paper-floating")
    assert all(f.kind == "floating" for f in faults)
    assert _windows(faults, "aileron") == [(20.0, 30.0), (40.0, 50.0)]
    assert _windows(faults, "elevator") == [(40.0, 50.0), (70.0, 80.0)]
    for f in faults:
        assert f.parameters["amplitude"] == pytest.approx(4 * DEG)
        assert f.parameters["bandwidth"] == pytest.approx(0.5)


def test_paper_lock_windows() -> None:
    # Yang et al. 2013, Section IV / Fig. 5.
    faults = preset("paper-lock-in-place")
    assert all(f.kind == "lock_in_place" for f in faults)
    assert _windows(faults, "aileron") == [(15.0, 25.0), (50.0, 60.0)]
    assert _windows(faults, "elevator") == [(22.0, 29.0), (58.0, 63.0)]
    for f in faults:
        position = f.parameters["position"]
        assert position is not None and 0.0 < abs(position) <= 5 * DEG


def test_presets_fit_default_table() -> None:
    for faults in PRESETS.values():
        compile_faults(faults)


def test_unknown_preset_lists_names() -> None:
    with pytest.raises(ValueError, match="paper-floating"):
        preset("paper-hard-over")


# ------------------------------------------------------------------------------------------
# Sampler
# ------------------------------------------------------------------------------------------

HORIZON = 100.0


def _overlap(a: Fault, b: Fault) -> bool:
    a_end = math.inf if a.end is None else a.end
    b_end = math.inf if b.end is None else b.end
    return a.start < b_end and b.start < a_end


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**63 - 1))
def test_sampler_deterministic_and_in_range(seed: int) -> None:
    sampler = FaultSampler()
    first = sampler.sample(np.random.default_rng(seed), HORIZON)
    assert first == sampler.sample(np.random.default_rng(seed), HORIZON)
    assert len(first) <= sampler.max_faults
    for f in first:
        assert sampler.onset_range[0] <= f.start <= sampler.onset_range[1]
        assert f.start < HORIZON
        if f.end is not None:
            lo, hi = sampler.duration_range
            assert lo - 1e-9 <= f.end - f.start <= hi + 1e-9
        p = f.parameters
        if f.kind == "lock_in_place":
            assert p["position"] is None or abs(p["position"]) <= 5 * DEG
        elif f.kind == "floating":
            assert 1 * DEG <= p["amplitude"] <= 6 * DEG  # type: ignore[operator]
            assert 0.2 <= p["bandwidth"] <= 2.0  # type: ignore[operator]
        elif f.kind == "hard_over":
            assert p["direction"] in (1, -1)
        elif f.kind == "loss_of_effectiveness":
            assert 0.0 <= p["effectiveness"] <= 0.8  # type: ignore[operator]
        else:
            assert 1 * DEG <= abs(p["bias"]) <= 6 * DEG  # type: ignore[arg-type]
    for i, a in enumerate(first):
        for b in first[i + 1 :]:
            shared = {s for s, _ in a.physical()} & {s for s, _ in b.physical()}
            assert not (shared and _overlap(a, b))
    compile_faults(first)  # always fits the default table


def test_sampler_short_horizon_cuts_onsets() -> None:
    sampler = FaultSampler(p_nominal=0.0, onset_range=(1.0, 60.0))
    rng = np.random.default_rng(3)
    for _ in range(200):
        for f in sampler.sample(rng, 2.0):
            assert 1.0 <= f.start < 2.0
    with pytest.raises(ValueError, match="horizon"):
        sampler.sample(rng, 0.5)


def test_sampler_frequencies() -> None:
    # Statistical: 4000 episodes, 5-sigma tolerances on binomial proportions.
    sampler = FaultSampler()
    rng = np.random.default_rng(12345)
    episodes = [sampler.sample(rng, HORIZON) for _ in range(4000)]
    nominal = sum(len(e) == 0 for e in episodes) / len(episodes)
    assert abs(nominal - 0.2) < 5 * math.sqrt(0.2 * 0.8 / 4000)
    all_faults = [f for e in episodes for f in e]
    kinds = {k: sum(f.kind == k for f in all_faults) / len(all_faults) for k in FAULT_KINDS}
    for share in kinds.values():
        assert abs(share - 0.2) < 5 * math.sqrt(0.2 * 0.8 / len(all_faults))
    assert {f.surface for f in all_faults} == set(SURFACES)
    permanent = sum(f.permanent for f in all_faults) / len(all_faults)
    assert abs(permanent - 0.5) < 5 * math.sqrt(0.25 / len(all_faults))


def test_sampler_many_faults_never_overlap() -> None:
    sampler = FaultSampler(p_nominal=0.0, max_faults=6, p_permanent=0.3)
    rng = np.random.default_rng(7)
    for _ in range(300):
        faults = sampler.sample(rng, HORIZON)
        for i, a in enumerate(faults):
            for b in faults[i + 1 :]:
                shared = {s for s, _ in a.physical()} & {s for s, _ in b.physical()}
                assert not (shared and _overlap(a, b))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"p_nominal": 1.5}, "p_nominal"),
        ({"p_permanent": -0.1}, "p_permanent"),
        ({"p_lock_at_onset": math.nan}, "p_lock_at_onset"),
        ({"max_faults": 0}, "max_faults"),
        ({"max_faults": 2.0}, "max_faults"),
        ({"onset_range": (60.0, 5.0)}, "onset_range"),
        ({"onset_range": (-1.0, 5.0)}, "onset_range"),
        ({"duration_range": (0.0, 5.0)}, "duration_range"),
        ({"floating_amplitude_range": (0.0, 0.1)}, "floating_amplitude_range"),
        ({"floating_bandwidth_range": (1.0, math.inf)}, "floating_bandwidth_range"),
        ({"effectiveness_range": (0.5, 1.2)}, "effectiveness_range"),
        ({"bias_range": (1.0, 6.0)}, "bias_range"),
        ({"lock_position_max": -0.1}, "lock_position_max"),
        ({"surfaces": ("rudder",)}, "surfaces"),
        ({"surfaces": ()}, "surfaces"),
        ({"kinds": ("stuck",)}, "kinds"),
    ],
)
def test_sampler_validation(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        FaultSampler(**kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# Compiled table
# ------------------------------------------------------------------------------------------


def test_compile_effective_aileron_signs() -> None:
    faults = [
        Fault("aileron", "lock_in_place", 1.0, 2.0, position=0.03),
        Fault("aileron", "floating", 3.0, None, amplitude=0.04, bandwidth=0.7),
        Fault("aileron", "hard_over", 4.0, 5.0, direction=-1),
        Fault("aileron", "loss_of_effectiveness", 5.0, 6.0, effectiveness=0.3),
        Fault("aileron", "bias", 6.0, 7.0, bias=-0.02),
    ]
    table = compile_faults(faults, capacity=12)
    assert table.shape == (12, TABLE_WIDTH) and table.dtype == np.float64
    expected_p0 = [0.03, 0.04, -1.0, 0.3, -0.02]
    signed = [True, True, True, False, True]
    for i, fault in enumerate(faults):
        left, right = table[2 * i], table[2 * i + 1]
        assert (left[COL_SURFACE], right[COL_SURFACE]) == (0, 1)
        assert left[COL_KIND] == right[COL_KIND] == KIND_CODES[fault.kind]
        assert left[COL_START] == right[COL_START] == fault.start
        end = math.inf if fault.end is None else fault.end
        assert left[COL_END] == right[COL_END] == end
        assert left[COL_FAULT] == right[COL_FAULT] == i
        assert left[COL_P0] == pytest.approx(expected_p0[i])
        assert right[COL_P0] == pytest.approx(-expected_p0[i] if signed[i] else expected_p0[i])
    assert table[2, COL_P1] == table[3, COL_P1] == 0.7
    assert np.all(table[10:] == 0.0)


def test_compile_elevator_and_physical() -> None:
    table = compile_faults(
        [
            Fault("elevator", "bias", 0.0, bias=0.05),
            Fault("aileron_right", "lock_in_place", 2.0),
        ]
    )
    assert table.shape == (8, TABLE_WIDTH)
    assert list(table[:2, COL_SURFACE]) == [2, 3]
    assert list(table[:2, COL_P0]) == [0.05, 0.05]
    assert table[2, COL_SURFACE] == 1 and table[2, COL_FAULT] == 1
    assert math.isnan(table[2, COL_P0])
    assert np.all(table[3:, COL_KIND] == KIND_NONE)


def test_compile_capacity() -> None:
    faults = [Fault("aileron", "bias", float(i)) for i in range(3)]
    assert compile_faults(faults, capacity=6).shape == (6, TABLE_WIDTH)
    with pytest.raises(ValueError, match="capacity"):
        compile_faults(faults, capacity=5)
    assert compile_faults([], capacity=0).shape == (0, TABLE_WIDTH)


def test_compile_batch() -> None:
    batch = [[], [Fault("elevator_left", "bias", 1.0)]]
    out = compile_fault_batch(batch, capacity=4)
    assert out.shape == (2, 4, TABLE_WIDTH)
    assert np.all(out[0] == 0.0)
    np.testing.assert_array_equal(out[1], compile_faults(batch[1], capacity=4))
