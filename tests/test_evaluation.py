"""The evaluation harness: flights, summaries, the table and the script."""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agents.evaluation import (
    RESULT_FIELDS,
    ControllerUnavailableError,
    common_table,
    compare_on_common,
    evaluate,
    make_factory,
    markdown_table,
    summarise,
)
from agents.pid import PIDAutopilot
from agents.suites import Scenario, make_scenario
from detectors import DecisionParams
from uasfault_env.faults import Fault

DEG = math.pi / 180.0
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def scenarios() -> list[Scenario]:
    # Faults after the detector's warm-up (it raises no flag before it arms).
    on = DecisionParams().warmup
    return [
        make_scenario((), 11, 10.0, "moderate", name="nominal"),
        make_scenario((Fault("elevator", "bias", on + 1.0, bias=3 * DEG),), 12, on + 5.0,
                      "none", name="elevator-bias"),
        make_scenario((Fault("elevator", "hard_over", on + 1.0, direction=1),), 13, on + 5.0,
                      "none", name="elevator-hard-over"),
    ]


@pytest.fixture(scope="module")
def results(scenarios: list[Scenario]) -> list[dict]:
    return evaluate(PIDAutopilot, scenarios, detector=True, name="pid")


def test_results_are_deterministic(scenarios: list[Scenario], results: list[dict]) -> None:
    again = evaluate("pid", scenarios, detector=True)
    assert again == results


@pytest.mark.slow
def test_parallel_equals_sequential(scenarios: list[Scenario], results: list[dict]) -> None:
    """Worker processes (spawned) give the same numbers, in scenario order."""
    assert evaluate(PIDAutopilot, scenarios, workers=2, name="pid") == results


def test_results_carry_the_documented_fields(results: list[dict]) -> None:
    assert [r["scenario"] for r in results] == ["nominal", "elevator-bias",
                                                "elevator-hard-over"]
    for r in results:
        assert set(r) == set(RESULT_FIELDS)
        assert r["controller"] == "pid" and r["detector"] is True
        for key in ("airspeed_error", "altitude_error", "roll_error", "effort"):
            assert math.isfinite(r[key]) and r[key] >= 0.0
        assert 0.0 < r["time_flown"] <= r["duration"] + 1e-9
        assert isinstance(r["false_alarms"], int)
    json.dumps(results)  # JSON-friendly


def test_nominal_and_bias_survive_hard_over_crashes(results: list[dict]) -> None:
    nominal, bias, hard_over = results
    assert nominal["survived"] and nominal["termination"] == ""
    assert nominal["time_flown"] == pytest.approx(10.0)
    assert nominal["detection_delay"] is None and nominal["detected"] is None
    assert bias["survived"] and bias["detected"]
    assert 0.0 <= bias["detection_delay"] < 2.0
    # Full nose-down elevator 1 s after the warm-up: it leaves the envelope within seconds.
    on = DecisionParams().warmup
    assert not hard_over["survived"]
    assert hard_over["termination"] in ("ground", "airspeed", "alpha", "pitch", "roll")
    assert on + 1.0 < hard_over["time_flown"] < on + 5.0
    assert not hard_over["recoverable"]


def test_errors_are_normalised_means(results: list[dict]) -> None:
    # PID holds the calm, biased cruise within a fraction of the normalisers.
    bias = results[1]
    assert bias["airspeed_error"] < 0.5 and bias["altitude_error"] < 0.5
    assert bias["roll_error"] < 0.1


def test_summary_and_table(results: list[dict]) -> None:
    summary = summarise(results)
    s = summary["pid"]
    assert s["scenarios"] == 3
    assert s["survival_rate"] == pytest.approx(2 / 3)
    assert s["recoverable"] == 2 and s["survival_rate_recoverable"] == 1.0
    assert s["survival_rate_unrecoverable"] == 0.0
    assert s["airspeed_error"] == pytest.approx(
        (results[0]["airspeed_error"] + results[1]["airspeed_error"]) / 2)
    hours = sum(r["hours"] for r in results)
    assert s["false_alarms_per_hour"] == pytest.approx(
        sum(r["false_alarms"] for r in results) / hours)
    assert s["survival_by_kind"] == {"bias": 1.0, "hard_over": 0.0, "nominal": 1.0}
    table = markdown_table(summary).splitlines()
    assert len(table) == 3 and table[2].startswith("| pid | 3 | 66.7% | 100.0% (2) |")


def _row(controller: str, scenario: str, survived: bool, errors: tuple[float, float, float],
         recoverable: bool = True) -> dict:
    return {"controller": controller, "scenario": scenario, "survived": survived,
            "recoverable": recoverable, "airspeed_error": errors[0],
            "altitude_error": errors[1], "roll_error": errors[2], "effort": 0.01,
            "detector": False, "false_alarms": None, "faults": [], "kinds": [],
            "detection_delay": None, "detected": None, "hours": 0.01}


def test_compare_on_common_pairs_the_scenarios_all_survive() -> None:
    rows = [_row("a", "s1", True, (0.1, 0.2, 0.3)), _row("b", "s1", True, (0.4, 0.1, 0.1)),
            _row("a", "s2", True, (0.3, 0.0, 0.1)), _row("b", "s2", False, (9.0, 9.0, 9.0)),
            _row("a", "s3", True, (0.5, 0.4, 0.3), recoverable=False),
            _row("b", "s3", True, (0.1, 0.2, 0.1), recoverable=False)]
    both = compare_on_common(rows)
    assert both["scenarios"] == 2  # s1 and s3; b crashed in s2
    assert both["controllers"]["a"]["airspeed_error"] == pytest.approx(0.3)
    assert both["controllers"]["a"]["tracking_error"] == pytest.approx((0.6 + 1.2) / 2)
    assert both["controllers"]["b"]["tracking_error"] == pytest.approx((0.6 + 0.4) / 2)
    rec = compare_on_common(rows, recoverable_only=True)
    assert rec["scenarios"] == 1
    assert rec["controllers"]["b"]["roll_error"] == pytest.approx(0.1)
    table = common_table(both).splitlines()
    assert table[0].startswith("Tracking on the 2 scenarios") and table[4].startswith("| a |")
    # Each controller's own summary averages over its own survived flights instead.
    assert summarise(rows)["a"]["tracking_error"] == pytest.approx((0.6 + 0.4 + 1.2) / 3)


def test_without_detector(scenarios: list[Scenario]) -> None:
    (r,) = evaluate("pid", scenarios[1:2], detector=False)
    assert r["detector"] is False and r["false_alarms"] is None
    assert r["detection_delay"] is None


class BlindPID(PIDAutopilot):
    """A PID that declares it was built without the detector (as a blind policy does)."""

    detector = False

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        assert observation.shape == (18,) and "detector" not in info
        return super().act(observation, info)


def test_blind_controller_flies_with_the_detector_as_observer(
        scenarios: list[Scenario]) -> None:
    (watched,) = evaluate(BlindPID, scenarios[1:2], detector=True, name="pid")
    (alone,) = evaluate(BlindPID, scenarios[1:2], detector=False, name="pid")
    flight = ("survived", "time_flown", "airspeed_error", "altitude_error", "roll_error",
              "effort", "reward")
    assert {k: watched[k] for k in flight} == {k: alone[k] for k in flight}
    assert watched["detected"] is True and alone["detected"] is None


def test_factory_errors() -> None:
    with pytest.raises(ValueError, match="unknown controller"):
        make_factory("lqr")
    with pytest.raises(ControllerUnavailableError, match="sb3"):
        make_factory("sb3:/nonexistent/policy.zip")
    with pytest.raises(ValueError, match="workers"):
        evaluate("pid", [], workers=0)


def _evaluate_script(cwd: Path, *args: str,
                     timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), *args],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          check=False)


@pytest.mark.slow
def test_script_runs_and_writes_json(tmp_path: Path) -> None:
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([
        {"faults": [], "seed": 1, "duration": 2.0, "turbulence": "none"},
        {"faults": [{"surface": "aileron_left", "kind": "bias", "start": 0.5,
                     "bias": 0.03}], "seed": 2, "duration": 2.0, "turbulence": "moderate"},
        {"faults": [], "seed": 3, "duration": 2.0, "turbulence": "none"},
    ]))
    out = tmp_path / "results.json"
    plot = tmp_path / "plot.png"
    proc = _evaluate_script(tmp_path, "--controller", "pid", "--suite", str(suite), "--limit",
                            "2", "--json", str(out), "--plot", str(plot))
    assert proc.returncode == 0, proc.stderr
    assert "| pid | 2 |" in proc.stdout
    data = json.loads(out.read_text())
    assert [r["scenario"] for r in data["results"]] == ["scenario-0", "scenario-1"]
    assert data["summaries"]["pid"]["scenarios"] == 2
    assert plot.stat().st_size > 0
    # Each condition apart: scenario-0 in still air, scenario-1 in moderate turbulence.
    assert "Condition none/0%:" in proc.stdout and "Condition moderate/0%:" in proc.stdout
    assert {c: t["pid"]["scenarios"] for c, t in data["by_condition"].items()} == {
        "none/0%": 1, "moderate/0%": 1}
    assert data["mode"] == "batched" and data["wall_time_s"] > 0
    # One env per flight: the same results.
    per_env = tmp_path / "per_env.json"
    proc = _evaluate_script(tmp_path, "--controller", "pid", "--suite", str(suite), "--limit",
                            "2", "--per-env", "--json", str(per_env))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(per_env.read_text())["results"] == data["results"]
    # A second run merges the first one's results instead of flying the PID again.
    both = tmp_path / "both.json"
    proc = _evaluate_script(tmp_path, "--controller", "ftpid", "--suite", str(suite),
                            "--limit", "2", "--merge", str(out), "--json", str(both))
    assert proc.returncode == 0, proc.stderr
    assert "| pid | 2 |" in proc.stdout and "| ftpid | 2 |" in proc.stdout
    assert "Tracking on the 2 scenarios every controller survives" in proc.stdout
    merged = json.loads(both.read_text())
    assert merged["results"][:2] == data["results"]
    assert merged["common"]["scenarios"] == 2
    proc = _evaluate_script(tmp_path, "--controller", "ftpid", "--suite", str(suite),
                            "--merge", str(out))
    assert proc.returncode == 2 and "flew other scenarios" in proc.stderr


@pytest.mark.slow
def test_script_reports_unavailable_controller(tmp_path: Path) -> None:
    proc = _evaluate_script(tmp_path, "--controller", "sb3:/nonexistent.zip", "--suite",
                            "nominal", "--limit", "1", timeout=60)
    assert proc.returncode == 2
    assert "sb3" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_script_flies_a_sensor_suite(tmp_path: Path) -> None:
    """``--sensors``, or the suite file's ``"sensors"``: every scenario on that suite (the
    PID built for it), reported in the results; the detector flies it too."""
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps({"sensors": "small-uas", "scenarios": [
        {"faults": [{"channel": "airspeed", "kind": "bias", "start": 0.5, "bias": 2.0}],
         "seed": 1, "duration": 2.0, "turbulence": "light"}]}))
    out = tmp_path / "results.json"
    proc = _evaluate_script(tmp_path, "--controller", "pid", "--suite", str(suite),
                            "--no-detector", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["sensors"] == "small-uas" and data["results"][0]["sensors"] == "small-uas"
    proc = _evaluate_script(tmp_path, "--controller", "pid", "--suite", "nominal",
                            "--limit", "1", "--sensors", "small-uas-vanes", "--no-detector",
                            "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())["results"][0]["sensors"] == "small-uas-vanes"
    proc = _evaluate_script(tmp_path, "--controller", "ftpid", "--suite", str(suite),
                            "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())["results"][0]["sensors"] == "small-uas"


def test_a_flight_on_a_sensor_suite_needs_a_controller_built_for_it() -> None:
    scenario = make_scenario([], seed=1, duration=1.0, sensors="small-uas")
    with pytest.raises(ValueError, match=r"reads the sensor suite 'paper', but the flight "
                                         r"flies 'small-uas'"):
        evaluate("pid", [scenario], detector=False)
    (r,) = evaluate(functools.partial(PIDAutopilot, sensors="small-uas"), [scenario],
                    detector=False, name="pid")
    assert r["survived"] and r["sensors"] == "small-uas"
