"""Ship one seed of a training campaign as a policy of ``agents/policies``.

    python scripts/ship_policy.py runs/GSXUE-KLAX --name ppo_aileron_gated_ftpid

Reads ``CAMPAIGN/summary.json``, written by ``scripts/train.py --seeds ... --evaluate
SUITE``, and chooses the seed with the highest recoverable survival on SUITE over the
whole suite, ties broken by the lower paired tracking difference to the
``FaultTolerantPID``, then by the lower seed (``--seed K`` chooses by hand). SUITE must not
be ``test`` or ``standard``: choices are made on ``validation``, and the test suite is
only reported. Copies the seed's ``model.zip``, ``vecnormalize.pkl`` and ``config.json``
to ``agents/policies/NAME`` (``--dest``), and adds to the config a ``selection`` entry:
the suite, the rule, the campaign's command line, its report over the seeds
(:func:`agents.statistics.seed_report`) and the chosen seed's own figures on the suite,
overall and per condition (and, for a campaign of ``scripts/regate.py``, its ``regate``
entry: the source campaign, the gate's settings and the command).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
POLICY_FILES = ("model.zip", "vecnormalize.pkl", "config.json")
REPORTED_ONLY = ("test", "standard")
RULE = ("highest recoverable survival on the suite, then lowest paired tracking "
        "difference to the FaultTolerantPID, then lowest seed")


def seed_figures(report: dict[str, Any], seed: int) -> dict[str, Any]:
    """One seed's figures (recoverable survival, tracking error, paired tracking
    difference) from a campaign's :func:`agents.statistics.seed_report`, overall and per
    condition."""
    i = report["seeds"].index(seed)

    def pick(figures: dict[str, Any]) -> dict[str, float]:
        return {name: figures[name]["values"][i] for name in (
            "survival_rate_recoverable", "tracking_error", "paired_tracking_difference")
            if name in figures}

    return {"all": pick(report["all"]),
            "conditions": {c: pick(f) for c, f in report["conditions"].items()}}


def choose_seed(report: dict[str, Any]) -> int:
    """The seed that :data:`RULE` picks from a campaign's report."""
    def rank(seed: int) -> tuple[float, float, int]:
        f = seed_figures(report, seed)["all"]
        return (-f["survival_rate_recoverable"],
                f.get("paired_tracking_difference", 0.0), seed)

    return min(report["seeds"], key=rank)


def ship(campaign: Path, dest: Path, seed: int | None = None, replace: bool = False) -> int:
    """Copy the chosen seed of ``campaign`` to ``dest`` with its ``selection`` entry;
    returns the seed.

    Raises:
        ValueError: when the campaign has no evaluation, was evaluated on a reported-only
            suite, lacks the seed or its files, or ``dest`` exists and not ``replace``.
    """
    summary_path = campaign / "summary.json"
    if not summary_path.is_file():
        raise ValueError(f"campaign: {summary_path} not found (scripts/train.py --seeds "
                         f"writes it)")
    summary = json.loads(summary_path.read_text())
    evaluation = summary.get("evaluation")
    if evaluation is None:
        raise ValueError(f"campaign: {summary_path} has no evaluation (train with "
                         f"--evaluate validation)")
    suite = Path(str(evaluation["suite"])).stem
    if suite in REPORTED_ONLY:
        raise ValueError(f"campaign: evaluated on {suite!r}, a suite that is only "
                         f"reported; choose on validation")
    report = evaluation["report"]
    by_rule = seed is None
    if seed is None:
        seed = choose_seed(report)
    elif seed not in report["seeds"]:
        raise ValueError(f"seed: {seed} is not one of the campaign's seeds "
                         f"{report['seeds']}")
    source = campaign / f"seed-{seed}"
    missing = [name for name in POLICY_FILES if not (source / name).is_file()]
    if missing:
        raise ValueError(f"campaign: {source} lacks {', '.join(missing)}")
    if dest.exists() and not replace:
        raise ValueError(f"dest: {dest} exists (--replace to overwrite it)")
    dest.mkdir(parents=True, exist_ok=True)
    for name in POLICY_FILES[:2]:
        shutil.copyfile(source / name, dest / name)
    config = json.loads((source / "config.json").read_text())
    config["selection"] = {
        "suite": suite, "rule": RULE if by_rule else "by hand",
        "campaign_command_line": summary.get("command_line"), "seed": seed,
        "figures": seed_figures(report, seed), "campaign_report": report}
    if "regate" in summary:  # scripts/regate.py narrowed the campaign's gate
        config["selection"]["regate"] = summary["regate"]
    (dest / "config.json").write_text(json.dumps(config, indent=1) + "\n")
    return seed


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("campaign", type=Path, help="OUT of scripts/train.py --seeds")
    parser.add_argument("--name", help="agents/policies/NAME (or give --dest)")
    parser.add_argument("--dest", type=Path, default=None, help="where to write the policy")
    parser.add_argument("--seed", type=int, default=None, help="ship this seed instead")
    parser.add_argument("--replace", action="store_true", help="overwrite DEST")
    args = parser.parse_args(argv)
    if (args.name is None) == (args.dest is None):
        parser.error("give one of --name and --dest")
    dest = args.dest if args.dest is not None else ROOT / "agents" / "policies" / args.name
    try:
        seed = ship(args.campaign, dest, args.seed, args.replace)
    except ValueError as err:
        parser.error(str(err))
    print(f"shipped seed {seed} of {args.campaign} -> {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
