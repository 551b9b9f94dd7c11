"""Time a suite flown batched on the vector env against the same suite one env per flight.

Run, for example (the four controllers of README's evaluation, the test suite)::

    .venv/bin/python scripts/bench_evaluation.py --workers 2 --json results/bench_eval.json

In one run: the batched path (:func:`agents.vector_evaluation.evaluate_batched`, the
vector envs in ``--workers`` processes), then the per-env path
(:func:`agents.evaluation.evaluate`, ``--workers`` processes), each timed; prints both
wall times, their ratio and whether every result dict is equal, and writes them with the
command, the date and the commit to ``--json``. Exit status 1 when the results differ.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

import numba

from agents.campaign import WORKER_THREADS, make_executor
from agents.evaluation import evaluate, make_factory
from agents.suites import SUITES, load_suite
from agents.vector_evaluation import DEFAULT_BATCH, evaluate_batched

CONTROLLERS = ("pid", "ftpid", "sb3:agents/policies/ppo_residual_ftpid",
               "sb3:agents/policies/ppo_residual_pid_blind")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--controller", action="append", default=None,
                        help=f"repeatable (default: {' '.join(CONTROLLERS)})")
    parser.add_argument("--suite", default="test", help=f"{' | '.join(SUITES)} | FILE.json")
    parser.add_argument("--limit", type=int, default=None, help="first K scenarios only")
    parser.add_argument("--workers", type=int, default=2, help="processes of both paths")
    parser.add_argument("--batch", type=int, default=DEFAULT_BATCH)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    numba.set_num_threads(WORKER_THREADS)
    specs = args.controller or list(CONTROLLERS)
    suite = load_suite(args.suite)[:args.limit]
    factories = {spec: make_factory(spec) for spec in specs}
    t0 = time.perf_counter()
    batched = evaluate_batched(factories, suite, batch=args.batch,
                               executor=make_executor("local", args.workers))
    t1 = time.perf_counter()
    per_env = [r for spec, f in factories.items()
               for r in evaluate(f, suite, workers=args.workers, name=spec)]
    t2 = time.perf_counter()
    same = batched == per_env
    figures = {"batched_s": round(t1 - t0, 1), "per_env_s": round(t2 - t1, 1),
               "ratio": round((t2 - t1) / (t1 - t0), 1), "identical": same,
               "flights": len(per_env)}
    print(f"{len(specs)} controllers x {len(suite)} scenarios ({args.suite}), "
          f"{args.workers} workers: batched {figures['batched_s']} s, per env "
          f"{figures['per_env_s']} s ({figures['ratio']}x); results identical: {same}")
    if args.json is not None:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=False).stdout.strip()
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            **figures, "command": " ".join(["scripts/bench_evaluation.py", *(argv or
                                                                             sys.argv[1:])]),
            "date": datetime.date.today().isoformat(), "commit": commit,
            "controllers": specs, "suite": args.suite}, indent=1))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
