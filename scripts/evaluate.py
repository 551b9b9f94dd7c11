"""Fly controllers through a benchmark suite; print markdown tables, write JSON and a plot.

Run, for example::

    .venv/bin/python scripts/evaluate.py --controller pid --controller ftpid \\
        --suite test --json results/evaluation.json --plot results/evaluation.png

``--controller`` (repeatable): ``pid`` (:class:`agents.pid.PIDAutopilot`), ``ftpid``
(:class:`agents.ftpid.FaultTolerantPID`) or ``sb3:PATH`` (``agents.sb3_policy.SB3Policy``).
``--suite``: ``test`` (default), ``validation``, ``standard`` (the suite before issue 14),
``nominal`` or a JSON file of scenarios (see :func:`agents.suites.load_suite`).
``--limit K`` flies only the first K scenarios; ``--no-detector`` flies without the
UKF-bank wrapper (fault-tolerant controllers need it). ``--sensors SUITE`` flies every
scenario on that sensor suite (a preset: ``paper``, ``small-uas``, ``small-uas-vanes``;
default each scenario's, ``paper`` for the named suites); the detector flies only the
``paper`` suite yet, so other suites need ``--no-detector``.

By default every controller flies the suite in its batched form on the native vector env,
all controllers together, at most ``--batch`` flights per vector env
(:func:`agents.vector_evaluation.evaluate_batched`); ``--per-env`` flies one env per
flight instead, ``--workers`` processes in parallel (:func:`agents.evaluation.evaluate`):
the same numbers, bit for bit. ``--workers N`` flies the vector envs in N processes (spawned);
``--backend ray`` flies them as Ray tasks (:mod:`agents.campaign`; an embedded local Ray
of ``--workers`` CPUs unless ``--address`` names a cluster). numba runs ``--threads``
threads here (default 1) and one in each worker. The wall time of the flights goes to
stderr and the JSON.

``--merge FILE`` adds the results of an earlier ``--json`` run on the same suite (flights
are deterministic, so they need not be flown again). The tables: every controller on the
whole suite, then each condition of the suite apart (``none/0%``: still air, nominal plant;
``moderate/10%``: moderate turbulence, plant 10 % off); with two or more controllers a
last table compares their tracking errors on the scenarios all of them survive
(:func:`agents.evaluation.compare_on_common`). ``--plot FILE.png`` draws, for the whole
suite and for each condition apart, each controller's survival of the recoverable
scenarios and that paired comparison of the tracking errors (:func:`figure_data`). The
JSON holds the command's settings, the summaries (overall and by condition), that
comparison and every per-scenario result
(fields in :mod:`agents.evaluation`). Exit status 2 when a controller cannot be built,
needs the detector under ``--no-detector``, or a merged file does not match.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numba

from agents.campaign import BACKENDS, WORKER_THREADS, make_executor
from agents.evaluation import (
    ControllerUnavailableError,
    check_detector,
    common_table,
    compare_on_common,
    condition_of,
    evaluate,
    make_factory,
    markdown_table,
    summarise,
    summarise_by_condition,
)
from agents.suites import SUITES, Scenario, load_suite
from agents.vector_evaluation import DEFAULT_BATCH, evaluate_batched
from uasfault_env.sensors import PRESETS as SENSOR_PRESETS
from uasfault_env.wind import TURBULENCE_LEVELS


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--controller", action="append", required=True,
                        help="pid | ftpid | sb3:PATH (repeat to compare)")
    parser.add_argument("--suite", default="test",
                        help=f"{' | '.join(SUITES)} | FILE.json (default test)")
    parser.add_argument("--json", type=Path, default=None, help="write results here")
    parser.add_argument("--plot", type=Path, default=None, help="write a comparison plot")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes (default 1: this one), or CPUs of a local Ray")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="local (this machine's processes) or ray (batched only)")
    parser.add_argument("--address", default=None,
                        help="a Ray cluster to join (--backend ray; default: start a local "
                             "Ray)")
    parser.add_argument("--threads", type=int, default=WORKER_THREADS,
                        help="numba threads of this process (default %(default)s)")
    parser.add_argument("--per-env", action="store_true",
                        help="fly one env per flight (default: batched on the vector env)")
    parser.add_argument("--batch", type=int, default=DEFAULT_BATCH,
                        help=f"most flights per vector env (default {DEFAULT_BATCH})")
    parser.add_argument("--limit", type=int, default=None, help="first K scenarios only")
    parser.add_argument("--no-detector", action="store_true",
                        help="fly without the UKF-bank detector wrapper")
    parser.add_argument("--sensors", choices=list(SENSOR_PRESETS), default=None,
                        help="the sensor suite of every scenario (default: each "
                             "scenario's, paper for the named suites)")
    parser.add_argument("--merge", type=Path, action="append", default=[],
                        help="also report the results of an earlier --json run on the same "
                             "suite (repeatable; its controllers are not flown again)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.batch < 1:
        parser.error("--batch must be >= 1")
    if args.threads < 1:
        parser.error("--threads must be >= 1")
    if args.per_env and args.backend != "local":
        parser.error("--backend ray flies the batched form: drop --per-env")
    if args.address is not None and args.backend != "ray":
        parser.error("--address names a Ray cluster: add --backend ray")
    if args.limit is not None and args.limit < 1:
        parser.error("--limit must be >= 1")
    return args


def suite_sensors(suite: list[Scenario]) -> str:
    """The one sensor suite the scenarios fly; ``ValueError`` when they mix suites."""
    names = sorted({s.sensors for s in suite})
    if len(names) != 1:
        raise ValueError(f"the scenarios fly {len(names)} sensor suites {names}: evaluate "
                         f"each apart (--sensors)")
    return names[0]


WHOLE_SUITE = "the whole suite"
"""The scope of :func:`figure_data` that holds every condition."""
ERROR_PARTS = (("airspeed_error", "airspeed / 3 m/s"), ("altitude_error", "altitude / 20 m"),
               ("roll_error", "roll / 20 deg"))
"""The tracking errors of the figure, stacked, with their labels."""


def figure_data(results: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """What :func:`plot` draws, per scope (:data:`WHOLE_SUITE`, then each condition):
    ``survival``, each controller's recoverable survival as ``(rate, survived,
    recoverable)``, and ``common``, :func:`agents.evaluation.compare_on_common` of the
    scope's flights: every controller's tracking errors on the same scenarios, those that
    all of them survive (not each controller's mean over its own survivors, which
    differ)."""
    groups: dict[str, list[dict[str, Any]]] = {WHOLE_SUITE: list(results)}
    for r in results:
        groups.setdefault(condition_of(r), []).append(r)
    out: dict[str, dict[str, Any]] = {}
    def still_air_first(condition: str) -> tuple[int, str]:
        level = condition.split("/")[0]
        return (TURBULENCE_LEVELS.index(level) if level in TURBULENCE_LEVELS else 99,
                condition)

    for scope in [WHOLE_SUITE, *sorted((k for k in groups if k != WHOLE_SUITE),
                                       key=still_air_first)]:
        rows = groups[scope]
        survival: dict[str, tuple[float | None, int, int]] = {}
        for name, s in summarise(rows).items():
            survived = sum(bool(r["survived"]) for r in rows
                           if r["controller"] == name and r["recoverable"])
            survival[name] = (s["survival_rate_recoverable"], survived, s["recoverable"])
        out[scope] = {"survival": survival, "common": compare_on_common(rows)}
    return out


def plot(results: list[dict[str, Any]], path: Path) -> list[str]:
    """The comparison figure: one column per scope of :func:`figure_data` (the whole
    suite, then each condition), the recoverable survival of each controller above and
    the paired tracking errors below (stacked airspeed, altitude and roll parts, on the
    scenarios every controller survives in that scope). Returns the panels' titles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    data = figure_data(results)
    scopes = list(data)
    names = list(data[WHOLE_SUITE]["survival"])
    short = [n.split("/")[-1] if n.startswith("sb3:") else n for n in names]
    x = np.arange(len(names))
    fig, axes = plt.subplots(2, len(scopes), figsize=(3.2 + 2.6 * len(scopes), 7.5),
                             squeeze=False, sharey="row")
    titles = []
    for col, scope in enumerate(scopes):
        top, bottom = axes[0, col], axes[1, col]
        survival = data[scope]["survival"]
        rates = [survival[n][0] for n in names]
        bars = top.bar(x, [r or 0.0 for r in rates], color="tab:blue")
        for bar, n in zip(bars, names, strict=True):
            rate, alive, total = survival[n]
            top.annotate("-" if rate is None else f"{alive}/{total}",
                         (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                         ha="center", va="bottom", fontsize=8)
        if all(r is None for r in rates):
            top.text(0.5, 0.5, "no recoverable scenario", transform=top.transAxes,
                     ha="center", va="center", color="grey")
        top.set_title(f"{scope}: survival, recoverable")
        top.set_ylim(0.0, 1.12)
        common = data[scope]["common"]
        base = np.zeros(len(names))
        for key, label in ERROR_PARTS:
            part = np.array([common["controllers"][n][key] or 0.0 for n in names])
            bottom.bar(x, part, bottom=base, label=label)
            base += part
        if not common["scenarios"]:
            bottom.text(0.5, 0.5, "no scenario survived by all", transform=bottom.transAxes,
                        ha="center", va="center", color="grey")
        bottom.set_title(f"{scope}: tracking error on the {common['scenarios']}\n"
                         f"scenarios every controller survives")
        titles += [top.get_title(), bottom.get_title()]
        for ax in (top, bottom):
            ax.set_xticks(x, short, rotation=30, ha="right", fontsize=8)
    axes[0, 0].set_ylabel("share of the recoverable scenarios")
    axes[1, 0].set_ylabel("mean normalised error (sum of the parts)")
    axes[1, -1].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return titles


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    try:
        suite = load_suite(args.suite, args.sensors)
    except ValueError as err:
        print(f"evaluate.py: {err}", file=sys.stderr)
        return 2
    if args.limit is not None:
        suite = suite[:args.limit]
    detector = not args.no_detector
    try:
        sensors = suite_sensors(suite)
        factories = {spec: make_factory(spec, sensors) for spec in args.controller}
        for spec, factory in factories.items():
            check_detector(factory, detector, spec)
    except (ControllerUnavailableError, ValueError) as err:
        print(f"evaluate.py: {err}", file=sys.stderr)
        return 2
    results: list[dict[str, Any]] = []
    timings: dict[str, float] = {}
    names = [s.name for s in suite]
    for path in args.merge:
        try:
            earlier = json.loads(path.read_text())
            merged = [r for r in earlier["results"] if r["controller"] not in factories]
        except (OSError, ValueError, KeyError, TypeError) as err:
            print(f"evaluate.py: --merge {path}: cannot read results: {err}", file=sys.stderr)
            return 2
        for spec in dict.fromkeys(r["controller"] for r in merged):
            flown = [r["scenario"] for r in merged if r["controller"] == spec]
            if flown != names:
                print(f"evaluate.py: --merge {path}: {spec} flew other scenarios than "
                      f"--suite {args.suite}", file=sys.stderr)
                return 2
        results += merged
    start = time.perf_counter()
    if args.per_env:
        for spec, factory in factories.items():
            t0 = time.perf_counter()
            results += evaluate(factory, suite, detector=detector, workers=args.workers,
                                name=spec)
            timings[spec] = time.perf_counter() - t0
            print(f"{spec}: {len(suite)} scenarios in {timings[spec]:.1f} s", file=sys.stderr)
    else:
        try:
            executor = make_executor(args.backend, args.workers, args.address)
            results += evaluate_batched(factories, suite, detector=detector,
                                        batch=args.batch, executor=executor,
                                        parallel=args.workers)
        except ValueError as err:
            print(f"evaluate.py: {err}", file=sys.stderr)
            return 2
    wall = time.perf_counter() - start
    print(f"{len(factories)} controller(s) x {len(suite)} scenarios "
          f"({'per env' if args.per_env else 'batched'}): {wall:.1f} s", file=sys.stderr)
    summaries = summarise(results)
    by_condition = summarise_by_condition(results)
    print(markdown_table(summaries))
    for condition, table in by_condition.items():
        print()
        print(f"Condition {condition}:")
        print()
        print(markdown_table(table))
    common = compare_on_common(results) if len(summaries) > 1 else None
    if common is not None:
        print()
        print(common_table(common))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {"suite": str(args.suite), "limit": args.limit, "detector": detector,
                   "sensors": sensors,
                   "controllers": args.controller,
                   "mode": "per-env" if args.per_env else "batched",
                   "batch": None if args.per_env else args.batch,
                   "wall_time_s": round(wall, 2), "seconds": timings,
                   "merged": [str(p) for p in args.merge], "summaries": summaries,
                   "by_condition": by_condition, "common": common, "results": results}
        args.json.write_text(json.dumps(payload, indent=1))
        print(f"results: {args.json}", file=sys.stderr)
    if args.plot is not None:
        plot(results, args.plot)
        print(f"plot: {args.plot}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
