"""Narrow a gated training campaign's fault gate to some fault kinds or surfaces, or make
it exclusive, and evaluate it.

    python scripts/regate.py runs/GSXUE --gate-kinds hard_over,lock_in_place \\
        --gate-surfaces aileron --gate-exclusive --evaluate validation --out runs/GSXUE-KLAX

The fault gate's kinds, surfaces and exclusivity (``gate_kinds``, ``gate_surfaces``,
``gate_exclusive``: :class:`agents.gate.FaultGate`) are read from a policy's config when it
flies, not learned, so they can be chosen after training, on ``validation``, as a
checkpoint is. This copies every trained seed of CAMPAIGN (a ``scripts/train.py --seeds
... --gate`` output) to ``OUT/seed-K``: ``model.zip`` and ``vecnormalize.pkl`` unchanged,
``config.json`` with ``env.gate_kinds``, ``env.gate_surfaces`` and/or
``env.gate_exclusive`` set (whichever is given; the others keep their trained values) and
a ``regate`` entry (the source directory, what was set, this command); then flies the seeds
and the ``FaultTolerantPID`` on SUITE (:func:`agents.vector_evaluation.evaluate_seeds`) and
writes ``OUT/summary.json`` as ``train.py`` does, with the source campaign's training
command and a ``regate`` entry, so that ``scripts/ship_policy.py OUT`` ships from it.
``--workers`` processes fly the suite (default 2).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

COPIED = ("model.zip", "vecnormalize.pkl")


def _gate_names(field: str) -> Callable[[str], list[str]]:
    """The argparse type of ``--gate-kinds`` (``field`` ``"kinds"``) or ``--gate-surfaces``
    (``"surfaces"``): comma-separated names, each once, checked as the policies' configs
    are."""
    def parse(text: str) -> list[str]:
        from agents.gate import FaultGate

        try:
            FaultGate(**{field: tuple(text.split(","))})
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        return text.split(",")
    return parse


def regate(campaign: Path, out: Path, gate: dict[str, Any], command_line: str) -> list[int]:
    """Copy the trained seeds of ``campaign`` to ``out`` with the ``gate`` entries
    (``gate_kinds``, ``gate_surfaces``: lists of names; ``gate_exclusive``: a bool) set in
    their configs; returns the seeds.

    Raises:
        ValueError: when the campaign has no summary or trained seed, a seed was trained
            without the fault gate, its gate with these entries is invalid, or ``out``
            holds a seed already.
    """
    from agents.gate import gate_from_config

    if not (campaign / "summary.json").is_file():
        raise ValueError(f"campaign: {campaign / 'summary.json'} not found (scripts/train.py "
                         f"--seeds writes it)")
    seeds = sorted(int(p.name.removeprefix("seed-")) for p in campaign.glob("seed-*")
                   if all((p / name).is_file() for name in (*COPIED, "config.json")))
    if not seeds:
        raise ValueError(f"campaign: no trained seed-K directory in {campaign}")
    configs = {k: json.loads((campaign / f"seed-{k}" / "config.json").read_text())
               for k in seeds}
    for k, config in configs.items():  # every seed checked before any is written
        if config.get("env", {}).get("gate") is not True:
            raise ValueError(f"campaign: {campaign / f'seed-{k}'} was trained without the "
                             f"fault gate (train.py --gate): there is no gate to narrow")
        gate_from_config({**config["env"], **gate}, str(campaign / f"seed-{k}"))
        if (out / f"seed-{k}").exists():
            raise ValueError(f"out: {out / f'seed-{k}'} exists; give a new --out")
    for k, config in configs.items():
        target = out / f"seed-{k}"
        target.mkdir(parents=True)
        for name in COPIED:
            shutil.copyfile(campaign / f"seed-{k}" / name, target / name)
        config["env"].update(gate)
        config["regate"] = {"source": str(campaign / f"seed-{k}"), **gate,
                            "command_line": command_line}
        (target / "config.json").write_text(json.dumps(config, indent=1) + "\n")
    return seeds


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("campaign", type=Path, help="OUT of scripts/train.py --seeds --gate")
    parser.add_argument("--gate-kinds", type=_gate_names("kinds"),
                        metavar="KIND[,KIND...]", help="the fault kinds the gate opens for")
    parser.add_argument("--gate-surfaces", type=_gate_names("surfaces"),
                        metavar="SURFACE[,SURFACE]",
                        help="the effective surfaces (aileron, elevator) whose faults open "
                             "the gate")
    parser.add_argument("--gate-exclusive", action=argparse.BooleanOptionalAction,
                        default=None,
                        help="whether the gate shuts while the detector flags a fault it "
                             "does not admit, even beside one it does")
    parser.add_argument("--evaluate", required=True, metavar="SUITE",
                        help="the suite to fly the seeds on (validation, to choose)")
    parser.add_argument("--out", type=Path, required=True, help="the new campaign directory")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    from agents.campaign import make_executor
    from agents.vector_evaluation import evaluate_seeds

    command = shlex.join(["python", "scripts/regate.py", *argv])
    gate = {key: value for key, value in (("gate_kinds", args.gate_kinds),
                                          ("gate_surfaces", args.gate_surfaces),
                                          ("gate_exclusive", args.gate_exclusive))
            if value is not None}
    if not gate:
        parser.error("give --gate-kinds, --gate-surfaces or --gate-exclusive (or more): "
                     "what to change")
    try:
        executor = make_executor("local", args.workers, None)
        source = json.loads((args.campaign / "summary.json").read_text()) \
            if (args.campaign / "summary.json").is_file() else {}
        seeds = regate(args.campaign, args.out, gate, command)
    except ValueError as err:
        parser.error(str(err))
    t0 = time.perf_counter()
    report = evaluate_seeds(args.out, seeds, args.evaluate, executor, args.workers)
    summary: dict[str, Any] = {
        "seeds": seeds, "backend": "local", "command_line": source.get("command_line"),
        "regate": {"source": str(args.campaign), **gate, "command_line": command},
        "wall_time_s": round(time.perf_counter() - t0, 2),
        "evaluation": {"suite": args.evaluate, "report": report}}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    narrowed = "; ".join(f"{key} {value if isinstance(value, bool) else ','.join(value)}"
                         for key, value in gate.items())
    print(f"regated seeds {seeds} of {args.campaign} ({narrowed}), evaluated on "
          f"{args.evaluate} -> {args.out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
