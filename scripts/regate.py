"""Narrow a gated training campaign's fault gate to some fault kinds or surfaces, and
evaluate it.

    python scripts/regate.py runs/GSXC --gate-kinds hard_over,lock_in_place \\
        --gate-surfaces aileron --evaluate validation --out runs/GSXC-KLA

The fault gate's kinds and surfaces (``gate_kinds``, ``gate_surfaces``,
:func:`agents.residual.gate_open`) are read from a policy's config when it flies, not
learned, so they can be chosen after training, on ``validation``, as a checkpoint is. This
copies every trained seed of CAMPAIGN (a ``scripts/train.py --seeds ... --gate`` output) to
``OUT/seed-K``: ``model.zip`` and ``vecnormalize.pkl`` unchanged, ``config.json`` with
``env.gate_kinds`` and/or ``env.gate_surfaces`` set (whichever is given; the other keeps
its trained value) and a ``regate`` entry (the source directory, what was set, this
command); then flies the seeds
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


def _gate_names(flag: str) -> Callable[[str], list[str]]:
    """The argparse type of ``flag`` (``--gate-kinds`` or ``--gate-surfaces``):
    comma-separated names, each once, checked as the policies' configs are."""
    def parse(text: str) -> list[str]:
        from agents import residual

        check = (residual.check_gate_kinds if flag == "--gate-kinds"
                 else residual.check_gate_surfaces)
        try:
            names = check(text.split(","), True, flag)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        assert names is not None
        return list(names)
    return parse


def regate(campaign: Path, out: Path, gate: dict[str, list[str]],
           command_line: str) -> list[int]:
    """Copy the trained seeds of ``campaign`` to ``out`` with the ``gate`` entries
    (``gate_kinds``, ``gate_surfaces``: lists of names) set in their configs; returns the
    seeds.

    Raises:
        ValueError: when the campaign has no summary or trained seed, a seed was trained
            without the fault gate, or ``out`` holds a seed already.
    """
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
    parser.add_argument("--gate-kinds", type=_gate_names("--gate-kinds"),
                        metavar="KIND[,KIND...]", help="the fault kinds the gate opens for")
    parser.add_argument("--gate-surfaces", type=_gate_names("--gate-surfaces"),
                        metavar="SURFACE[,SURFACE]",
                        help="the effective surfaces (aileron, elevator) whose faults open "
                             "the gate")
    parser.add_argument("--evaluate", required=True, metavar="SUITE",
                        help="the suite to fly the seeds on (validation, to choose)")
    parser.add_argument("--out", type=Path, required=True, help="the new campaign directory")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    from agents.campaign import make_executor
    from agents.vector_evaluation import evaluate_seeds

    command = shlex.join(["python", "scripts/regate.py", *argv])
    gate = {key: value for key, value in (("gate_kinds", args.gate_kinds),
                                          ("gate_surfaces", args.gate_surfaces))
            if value is not None}
    if not gate:
        parser.error("give --gate-kinds or --gate-surfaces (or both): what to narrow")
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
    narrowed = "; ".join(f"{key} {','.join(value)}" for key, value in gate.items())
    print(f"regated seeds {seeds} of {args.campaign} ({narrowed}), evaluated on "
          f"{args.evaluate} -> {args.out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
