"""``scripts/ship_policy.py``: the seed a campaign's validation figures choose is shipped
with its selection in its config, and a choice on a reported-only suite is refused."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest

from agents.statistics import over_seeds

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "policies" / "ppo_residual_ftpid"


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("ship_policy_script",
                                                  ROOT / "scripts" / "ship_policy.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _figures(survival: list[float], paired: list[float]) -> dict[str, Any]:
    return {"survival_rate_recoverable": over_seeds(survival).as_dict(),
            "tracking_error": over_seeds([0.7] * len(survival)).as_dict(),
            "paired_tracking_difference": over_seeds(paired).as_dict()}


def _campaign(tmp_path: Path, survival: list[float], paired: list[float],
              suite: str = "validation") -> Path:
    """A campaign of three seeds (each a copy of the shipped policy) whose summary holds a
    report with the given per-seed figures (still air: the same; moderate: a constant)."""
    out = tmp_path / "campaign"
    for k in range(3):
        shutil.copytree(SHIPPED, out / f"seed-{k}")
    report = {"seeds": [0, 1, 2], "all": _figures(survival, paired),
              "conditions": {"none/0%": _figures(survival, paired),
                             "moderate/10%": _figures([0.5] * 3, [0.0] * 3)}}
    (out / "summary.json").write_text(json.dumps({
        "seeds": [0, 1, 2], "command_line": "python scripts/train.py --seeds 0-2",
        "evaluation": {"suite": suite, "report": report}}))
    return out


def test_the_best_validation_seed_is_shipped_with_its_selection(tmp_path: Path) -> None:
    ship = _script()
    # Seeds 1 and 2 tie on survival; seed 2 tracks better against the FTPID.
    campaign = _campaign(tmp_path, [0.90, 0.95, 0.95], [0.05, 0.04, -0.01])
    dest = tmp_path / "policy"
    assert ship.main([str(campaign), "--dest", str(dest)]) == 0
    for name in ("model.zip", "vecnormalize.pkl"):
        assert (dest / name).read_bytes() == (campaign / "seed-2" / name).read_bytes()
    config = json.loads((dest / "config.json").read_text())
    selection = config["selection"]
    assert selection["seed"] == 2 and selection["suite"] == "validation"
    assert selection["rule"].startswith("highest recoverable survival")
    assert selection["figures"]["all"] == {"survival_rate_recoverable": 0.95,
                                           "tracking_error": 0.7,
                                           "paired_tracking_difference": -0.01}
    assert selection["figures"]["conditions"]["moderate/10%"][
        "survival_rate_recoverable"] == 0.5
    assert selection["campaign_command_line"] == "python scripts/train.py --seeds 0-2"
    assert config["command"] == json.loads(
        (campaign / "seed-2" / "config.json").read_text())["command"]


def test_a_seed_given_by_hand_is_recorded_as_such(tmp_path: Path) -> None:
    ship = _script()
    campaign = _campaign(tmp_path, [0.90, 0.95, 0.95], [0.05, 0.04, -0.01])
    assert ship.ship(campaign, tmp_path / "policy", seed=0) == 0
    selection = json.loads((tmp_path / "policy" / "config.json").read_text())["selection"]
    assert selection["rule"] == "by hand" and selection["figures"]["all"][
        "survival_rate_recoverable"] == 0.90


@pytest.mark.parametrize(("suite", "seed", "exists", "message"), [
    ("test", None, False, "only reported; choose on validation"),
    ("standard", None, False, "only reported"),
    ("validation", 7, False, "seed: 7 is not one of the campaign's seeds"),
    ("validation", None, True, "exists"),
])
def test_bad_choices_are_refused(tmp_path: Path, suite: str, seed: int | None, exists: bool,
                                 message: str) -> None:
    ship = _script()
    campaign = _campaign(tmp_path, [0.9, 0.9, 0.9], [0.0, 0.0, 0.0], suite=suite)
    dest = tmp_path / "policy"
    if exists:
        dest.mkdir()
    with pytest.raises(ValueError, match=message):
        ship.ship(campaign, dest, seed=seed)
    assert not (dest / "model.zip").exists()


def test_a_campaign_without_evaluation_is_refused(tmp_path: Path) -> None:
    ship = _script()
    campaign = _campaign(tmp_path, [0.9, 0.9, 0.9], [0.0, 0.0, 0.0])
    (campaign / "summary.json").write_text(json.dumps({"seeds": [0, 1, 2]}))
    with pytest.raises(ValueError, match="has no evaluation"):
        ship.ship(campaign, tmp_path / "policy")
    with pytest.raises(SystemExit) as exit_info:
        ship.main([str(campaign)])
    assert exit_info.value.code == 2
