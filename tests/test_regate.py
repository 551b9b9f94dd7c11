"""``scripts/regate.py``: a gated campaign copied with its gate narrowed to some fault
kinds flies as its policies do under that gate, and ships with its selection."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("stable_baselines3")

from agents.evaluation import evaluate, summarise
from agents.gate import FaultGate
from agents.sb3_policy import SB3Policy
from agents.suites import load_suite

ROOT = Path(__file__).resolve().parents[1]
GATED = ROOT / "agents" / "policies" / "ppo_gated_ftpid"
UNGATED = ROOT / "agents" / "policies" / "ppo_residual_ftpid"
#: Two short flights: a hard-over the gate stays open for, and a bias it shuts on.
SUITE = [
    {"name": "hard-over", "faults": [{"surface": "aileron_right", "kind": "hard_over",
                                      "start": 6.0, "direction": -1}],
     "seed": 5, "duration": 12.0, "turbulence": "none"},
    {"name": "bias", "faults": [{"surface": "elevator", "kind": "bias", "start": 6.0,
                                 "bias": 0.05}],
     "seed": 6, "duration": 12.0, "turbulence": "moderate", "plant_uncertainty": 0.1}]


def _script(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(f"{name}_script",
                                                  ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _campaign(tmp_path: Path, policy: Path) -> Path:
    out = tmp_path / "campaign"
    shutil.copytree(policy, out / "seed-0")
    (out / "summary.json").write_text(json.dumps(
        {"seeds": [0], "command_line": "python scripts/train.py --gate --seeds 0"}))
    return out


@pytest.mark.slow
def test_regated_campaign_flies_and_ships_under_the_narrowed_gate(tmp_path: Path) -> None:
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps(SUITE))
    campaign, out = _campaign(tmp_path, GATED), tmp_path / "regated"
    regate = _script("regate")
    assert regate.main([str(campaign), "--gate-kinds", "hard_over,lock_in_place",
                        "--evaluate", str(suite), "--out", str(out), "--workers", "1"]) == 0
    for name in ("model.zip", "vecnormalize.pkl"):
        assert (out / "seed-0" / name).read_bytes() == (GATED / name).read_bytes()
    config = json.loads((out / "seed-0" / "config.json").read_text())
    assert config["env"]["gate_kinds"] == ["hard_over", "lock_in_place"]
    assert config["regate"]["source"] == str(campaign / "seed-0")
    policy = SB3Policy.load(out / "seed-0")
    assert policy.gate is not None and policy.gate.kinds == ("hard_over", "lock_in_place")
    # The report is that of the narrowed policy flown one env per flight.
    alone = evaluate(f"sb3:{out / 'seed-0'}", load_suite(suite))
    flown = json.loads((out / "seed-0" / f"evaluation-{suite.stem}.json").read_text())
    assert [r["reward"] for r in flown] == [r["reward"] for r in alone]
    summary = json.loads((out / "summary.json").read_text())
    (mine,) = summarise(alone).values()
    report = summary["evaluation"]["report"]["all"]
    assert report["tracking_error"]["values"] == [mine["tracking_error"]]
    assert summary["command_line"] == "python scripts/train.py --gate --seeds 0"
    assert summary["regate"]["gate_kinds"] == ["hard_over", "lock_in_place"]
    # Under the plain gate the residual also acts on the bias: another flight.
    plain = evaluate(f"sb3:{GATED}", load_suite(suite))
    assert plain[0]["reward"] == alone[0]["reward"] and plain[1]["reward"] != alone[1]["reward"]
    dest = tmp_path / "shipped"
    assert _script("ship_policy").main([str(out), "--dest", str(dest)]) == 0
    shipped = json.loads((dest / "config.json").read_text())
    assert shipped["env"]["gate_kinds"] == ["hard_over", "lock_in_place"]
    assert shipped["selection"]["regate"]["source"] == str(campaign)


def test_regate_refuses_an_ungated_campaign_bad_kinds_and_an_existing_out(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    regate = _script("regate")

    def rejected(campaign: Path, *args: str) -> str:
        with pytest.raises(SystemExit) as exit_info:
            regate.main([str(campaign), "--evaluate", "validation", *args])
        assert exit_info.value.code == 2
        return capsys.readouterr().err

    ungated = _campaign(tmp_path / "a", UNGATED)
    err = rejected(ungated, "--gate-kinds", "hard_over", "--out", str(tmp_path / "x"))
    assert "--gate" in err and "seed-0" in err
    gated = _campaign(tmp_path / "b", GATED)
    err = rejected(gated, "--gate-kinds", "hard_over,stuck", "--out", str(tmp_path / "x"))
    assert "stuck" in err and "floating" in err
    (tmp_path / "x" / "seed-0").mkdir(parents=True)
    err = rejected(gated, "--gate-kinds", "hard_over", "--out", str(tmp_path / "x"))
    assert "exists" in err
    assert not (tmp_path / "x" / "seed-0" / "config.json").exists()


def test_regate_sets_what_is_given_and_keeps_the_rest(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--gate-surfaces`` alone: the configs get ``gate_surfaces`` and keep their trained
    ``gate_kinds``; ``gate_exclusive`` is set on that; without a flag, or with
    ``--gate-exclusive`` on a gate that narrows nothing, nothing is written."""
    regate = _script("regate")
    gated = _campaign(tmp_path, GATED)
    trained = json.loads((GATED / "config.json").read_text())["env"].get("gate_kinds")
    out = tmp_path / "surfaces"
    assert regate.regate(gated, out, {"gate_surfaces": ["aileron"]}, "cmd") == [0]
    config = json.loads((out / "seed-0" / "config.json").read_text())
    assert config["env"]["gate_surfaces"] == ["aileron"]
    assert config["env"].get("gate_kinds") == trained
    assert config["regate"] == {"source": str(gated / "seed-0"), "gate_surfaces": ["aileron"],
                                "command_line": "cmd"}
    assert SB3Policy.load(out / "seed-0").gate == FaultGate(trained, ("aileron",))
    for args in ([], ["--gate-surfaces", "rudder"]):
        with pytest.raises(SystemExit):
            regate.main([str(gated), "--evaluate", "validation", "--out",
                         str(tmp_path / "y"), *args])
        err = capsys.readouterr().err
        assert "--gate-surfaces" in err
    assert not (tmp_path / "y").exists()
    exclusive = tmp_path / "exclusive"
    shutil.copyfile(gated / "summary.json", out / "summary.json")
    assert regate.regate(out, exclusive, {"gate_exclusive": True}, "cmd") == [0]
    assert SB3Policy.load(exclusive / "seed-0").gate \
        == FaultGate(trained, ("aileron",), exclusive=True)
    with pytest.raises(SystemExit):  # the plain gate admits every fault: nothing to shut
        regate.main([str(gated), "--gate-exclusive", "--evaluate", "validation", "--out",
                     str(tmp_path / "z")])
    assert "gate_exclusive" in capsys.readouterr().err
    assert not (tmp_path / "z").exists()
