"""Fly the fault-detection campaign on a sensor suite and write its figures.

Turbulence none / light / moderate / severe, crossed with plant uncertainty 0 / 5 / 10 %;
per condition fault-free flights with manoeuvres (false alarms, with their 95 % Poisson
upper bounds), surface-fault flights (every kind on every surface, 0.5 to 6 deg, onsets
from t = 0 on) and sensor-fault flights. See :mod:`detectors.campaign` for the
definitions, the seeds and the sizes.

Usage::

    .venv/bin/python scripts/fdi_benchmark.py                       # small-uas, reporting seed
    .venv/bin/python scripts/fdi_benchmark.py --sensors paper       # another suite
    .venv/bin/python scripts/fdi_benchmark.py --quick               # a small one (minutes)
    .venv/bin/python scripts/fdi_benchmark.py --seed 2013 --no-check  # the tuning seed

Writes ``campaign.json``, ``table.md``, ``roc.png``, ``conditions.png`` and
``confusion.png`` into ``results/fdi/<sensors>/``, prints the table, and checks the
targets of :data:`TARGETS` (exit 1 if one is missed, unless ``--no-check``); progress on
stderr.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import uasfault_env  # noqa: F401  (registers the envs)
from detectors.campaign import (
    REPORTING_SEED,
    CampaignSpec,
    markdown_table,
    run_campaign,
    write_report,
)
from uasfault_env.sensors import PRESETS

#: The detector's targets per headline condition: false alarms per hour at most and
#: their 95 % upper bound at most (None: no bound), the detected share of faults of at
#: least 3 deg and of at least 2 deg (None: not set), the median and 95th-percentile
#: delays (s) at most (None: not set).
TARGETS: dict[str, dict[str, float | None]] = {
    "moderate/10%": {"fa": 1.0, "fa_upper": 2.0, "det3": 0.99, "det2": 0.95,
                     "median": 0.3, "p95": 1.0},
    "severe/10%": {"fa": 5.0, "fa_upper": None, "det3": 0.95, "det2": None,
                   "median": 0.5, "p95": None},
    "none/10%": {"fa": 1.0, "fa_upper": 2.0, "det3": None, "det2": 0.99,
                 "median": 0.3, "p95": None},
    "none/0%": {"fa": 0.0, "fa_upper": None, "det3": None, "det2": 1.0,
                "median": 0.05, "p95": None},
}
#: Faults present from t = 0 or starting within the first 5 s: the share of those >= 3
#: deg detected within 2 s of their deviation, of the moving kinds (floating, hard-over,
#: loss of effectiveness) in every headline condition, of the still ones (lock, bias)
#: with the exact model.
EARLY_TARGET = 0.95
#: Sensor faults raising a surface flag, at most (every condition); the kind named right
#: (the effective kind) in moderate turbulence with 10 % uncertainty, at least.
SENSOR_TARGET, KIND_TARGET = 0.05, ("moderate/10%", 0.85)


def check(report: dict[str, Any]) -> list[str]:
    """The targets missed, as lines of text naming each (empty: all met)."""
    by_name = {r["condition"]: r for r in report["conditions"]}
    missed = []

    def above(name: str, what: str, got: float | None, most: float | None) -> None:
        if most is not None and (got is None or got > most):
            missed.append(f"{name}: {what} {_show(got)} (target <= {most})")

    def below(name: str, what: str, got: float | None, least: float | None) -> None:
        if least is not None and (got is None or got < least):
            missed.append(f"{name}: {what} {_show(got)} (target >= {least})")

    for name, t in TARGETS.items():
        r = by_name.get(name)
        if r is None:
            continue
        above(name, "false alarms per hour", r["false_alarms_per_hour"], t["fa"])
        above(name, "their 95 % upper bound", r["false_alarms_upper_95"], t["fa_upper"])
        below(name, "detected of faults >= 3 deg", r["detected_3deg"], t["det3"])
        below(name, "detected of faults >= 2 deg", r["detected_2deg"], t["det2"])
        above(name, "median delay (s)", r["delay_median"], t["median"])
        above(name, "95th-percentile delay (s)", r["delay_p95"], t["p95"])
        below(name, "early moving faults >= 3 deg detected within 2 s",
              r["early"]["moving"]["detected_within_2s"], EARLY_TARGET)
        if r["uncertainty"] == 0.0:
            below(name, "early locks and biases >= 3 deg detected within 2 s",
                  r["early"]["still"]["detected_within_2s"], EARLY_TARGET)
    for r in report["conditions"]:
        above(r["condition"], "sensor faults raising a surface flag",
              r["sensor_surface_flag_fraction"], SENSOR_TARGET)
    name, share = KIND_TARGET
    r = by_name.get(name)
    if r is not None:
        below(name, "kind correct (the effective kind)", r["kind_correct_fraction"], share)
    return missed


def _show(value: float | None) -> str:
    return "none" if value is None else f"{value:.3g}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sensors", choices=sorted(PRESETS), default="small-uas",
                        help="the sensor suite flown (default small-uas)")
    parser.add_argument("--seed", type=int, default=REPORTING_SEED,
                        help=f"the campaign's seed (default {REPORTING_SEED}, the reporting "
                             f"seed, which no tuning flew)")
    parser.add_argument("--quick", action="store_true", help="a small campaign (minutes)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default results/fdi/<sensors>)")
    parser.add_argument("--no-check", action="store_true",
                        help="do not exit 1 when a target is missed")
    args = parser.parse_args(argv)
    spec = CampaignSpec.quick() if args.quick else CampaignSpec()
    spec = replace(spec, sensors=args.sensors, seed=args.seed)
    report = run_campaign(spec)
    paths = write_report(report, args.out or Path("results/fdi") / args.sensors)
    print(markdown_table(report))
    print(f"\n{report['elapsed_s']:.0f} s of flight; wrote " + ", ".join(map(str, paths)))
    missed = check(report)
    for line in missed:
        print("target missed:", line)
    if not missed:
        print("every target met")
    return 1 if missed and not args.no_check else 0


if __name__ == "__main__":
    sys.exit(main())
