"""The fault gate (:mod:`agents.gate`): which flagged faults let a residual act, checked
against a truth table written out by hand, alone and batched, and its config round trip."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from agents.gate import FaultGate, check_gate, gate_config, gate_from_config
from detectors.wrappers import DETECTOR_OBSERVATION

OBS_SIZE = 12 + len(DETECTOR_OBSERVATION)


def _observation(aileron: bool, elevator: bool) -> np.ndarray:
    """An observation whose detector entries flag the given actuators (others arbitrary)."""
    obs = np.full(OBS_SIZE, 0.25, dtype=np.float32)
    base = OBS_SIZE - len(DETECTOR_OBSERVATION)
    obs[base + DETECTOR_OBSERVATION.index("aileron_fault")] = float(aileron)
    obs[base + DETECTOR_OBSERVATION.index("elevator_fault")] = float(elevator)
    return obs


def _info(aileron: str, elevator: str) -> dict[str, Any]:
    return {"detector": {"fault_kind": {"aileron": aileron, "elevator": elevator}}}


KLA = {"kinds": ("hard_over", "lock_in_place"), "surfaces": ("aileron",)}
#: (gate, flagged aileron, flagged elevator, aileron kind, elevator kind, open)
TABLE = [
    ({}, False, False, "none", "none", False),
    ({}, True, False, "bias", "none", True),
    ({}, False, True, "none", "floating", True),
    (KLA, True, False, "none", "none", True),  # flagged, kind not yet named
    (KLA, True, False, "hard_over", "none", True),
    (KLA, True, False, "bias", "none", False),
    (KLA, False, True, "none", "hard_over", False),  # the elevator's is not admitted
    (KLA, True, True, "hard_over", "hard_over", True),  # one admitted fault is enough
    ({**KLA, "exclusive": True}, True, False, "hard_over", "none", True),
    ({**KLA, "exclusive": True}, True, True, "hard_over", "hard_over", False),
    ({**KLA, "exclusive": True}, True, True, "hard_over", "none", False),
    ({**KLA, "exclusive": True}, False, True, "none", "bias", False),
    ({"kinds": ("hard_over",), "exclusive": True}, True, True, "hard_over", "none", True),
    ({"kinds": ("hard_over",), "exclusive": True}, True, True, "hard_over", "bias", False),
    ({"kinds": ("hard_over",)}, True, True, "hard_over", "bias", True),
    ({"surfaces": ("elevator",), "exclusive": True}, False, True, "none", "bias", True),
    ({"surfaces": ("elevator",), "exclusive": True}, True, True, "bias", "bias", False),
]


@pytest.mark.parametrize(("gate", "ail", "ele", "ail_kind", "ele_kind", "opens"), TABLE)
def test_gate_opens_as_the_table_says(gate: dict[str, Any], ail: bool, ele: bool,
                                      ail_kind: str, ele_kind: str, opens: bool) -> None:
    fault_gate = FaultGate(**gate)
    assert bool(fault_gate.open(_observation(ail, ele), _info(ail_kind, ele_kind))) is opens


@pytest.mark.parametrize("gate", [{}, KLA, {**KLA, "exclusive": True},
                                  {"kinds": ("bias",), "exclusive": True}])
def test_batched_gate_is_the_gate_row_by_row(gate: dict[str, Any]) -> None:
    rows = [(a, e, ak, ek) for _, a, e, ak, ek, _ in TABLE]
    obs = np.stack([_observation(a, e) for a, e, _, _ in rows])
    info = {"detector": {"fault_kind": {
        "aileron": np.array([r[2] for r in rows], dtype=object),
        "elevator": np.array([r[3] for r in rows], dtype=object)}}}
    fault_gate = FaultGate(**gate)
    opened = fault_gate.open(obs, info)
    assert opened.shape == (len(rows),) and opened.dtype == np.bool_
    assert opened.tolist() == [bool(fault_gate.open(_observation(a, e), _info(ak, ek)))
                               for a, e, ak, ek in rows]


def test_gate_fields_are_validated_with_what_is_allowed() -> None:
    for kinds in (["stuck"], [], ["bias", "bias"], "bias"):
        with pytest.raises(ValueError, match="kinds") as err:
            FaultGate(kinds=kinds)  # type: ignore[arg-type]
        assert "hard_over" in str(err.value)
    for surfaces in (["rudder"], [], ["aileron", "aileron"], "aileron"):
        with pytest.raises(ValueError, match="surfaces") as err:
            FaultGate(surfaces=surfaces)  # type: ignore[arg-type]
        assert "elevator" in str(err.value)
    with pytest.raises(ValueError, match="exclusive"):
        FaultGate(surfaces=("aileron",), exclusive=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="kinds or surfaces"):
        FaultGate(exclusive=True)
    assert FaultGate(kinds=["bias"]).kinds == ("bias",)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="fault_kind"):
        FaultGate(kinds=("bias",)).open(_observation(True, False), {})
    assert check_gate(True, "who") == FaultGate() and check_gate(False, "who") is None
    assert check_gate(None, "who") is None and check_gate(FaultGate(**KLA), "w").kinds
    with pytest.raises(ValueError, match="who: gate"):
        check_gate(1, "who")


def test_gate_config_round_trip_and_old_configs() -> None:
    for gate in (None, FaultGate(), FaultGate(**KLA), FaultGate(**KLA, exclusive=True)):
        assert gate_from_config(gate_config(gate), "cfg") == gate
    # configs written before the narrowing entries existed
    assert gate_from_config({"gate": True}, "cfg") == FaultGate()
    assert gate_from_config({}, "cfg") is None
    assert gate_from_config({"gate": True, "gate_surfaces": ["aileron"]}, "cfg") \
        == FaultGate(surfaces=("aileron",))
    for env, field in (({"gate": "yes"}, "gate"),
                       ({"gate": False, "gate_kinds": ["bias"]}, "gate_kinds"),
                       ({"gate": False, "gate_exclusive": True}, "gate_exclusive"),
                       ({"gate": True, "gate_surfaces": ["rudder"]}, "gate_surfaces"),
                       ({"gate": True, "gate_kinds": []}, "gate_kinds"),
                       ({"gate": True, "gate_exclusive": True}, "gate_exclusive")):
        with pytest.raises(ValueError, match=field) as err:
            gate_from_config(env, "policy/x: config")
        assert str(err.value).startswith("policy/x: config")
