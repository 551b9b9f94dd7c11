"""Fly the fault-detection campaign and write its figures to ``results/fdi/``.

Turbulence none / light / moderate / severe, crossed with plant uncertainty 0 / 5 / 10 %;
per condition fault-free flights with manoeuvres (false alarms) and fault flights (every
kind on every surface). See :mod:`detectors.campaign` for the definitions.

Usage::

    .venv/bin/python scripts/fdi_benchmark.py            # the campaign (under 15 min)
    .venv/bin/python scripts/fdi_benchmark.py --quick    # a small one, for development

Writes ``campaign.json``, ``table.md``, ``roc.png``, ``conditions.png`` and
``confusion.png``, prints the table, and checks the issue's targets (exit 1 if one is
missed, unless ``--no-check``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from detectors.campaign import CampaignSpec, markdown_table, run_campaign, write_report

#: The issue's targets per condition: false alarms per hour at most, detected fraction at
#: least, median delay (s) at most.
TARGETS = {"none/0%": (0.0, 1.0, 0.05), "moderate/10%": (1.0, 0.99, 0.3),
           "severe/10%": (5.0, 0.95, 0.5)}
KIND_TARGET = ("moderate/10%", 0.9)


def check(report: dict[str, Any]) -> list[str]:
    """The targets missed, as lines of text (empty: all met)."""
    by_name = {r["condition"]: r for r in report["conditions"]}
    missed = []
    for name, (fa, det, delay) in TARGETS.items():
        r = by_name.get(name)
        if r is None:
            continue
        got = (r["false_alarms_per_hour"], r["detected_fraction"], r["delay_median"])
        if got[0] > fa:
            missed.append(f"{name}: {got[0]:.2f} false alarms per hour (target <= {fa})")
        if got[1] is None or got[1] < det:
            missed.append(f"{name}: detected {got[1]} (target >= {det})")
        if got[2] is None or got[2] > delay:
            missed.append(f"{name}: median delay {got[2]} s (target <= {delay} s)")
    name, share = KIND_TARGET
    r = by_name.get(name)
    if r is not None and r["kind_correct_fraction"] < share:
        missed.append(f"{name}: kind correct {r['kind_correct_fraction']:.2f} "
                      f"(target >= {share})")
    return missed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small campaign (minutes)")
    parser.add_argument("--out", type=Path, default=Path("results/fdi"),
                        help="output folder (default results/fdi)")
    parser.add_argument("--no-check", action="store_true",
                        help="do not exit 1 when a target is missed")
    args = parser.parse_args(argv)
    spec = CampaignSpec.quick() if args.quick else CampaignSpec()
    report = run_campaign(spec)
    paths = write_report(report, args.out)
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
