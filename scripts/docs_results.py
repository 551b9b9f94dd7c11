"""Write the documentation's results pages and README's results tables from measured JSON.

The numbers on ``docs/pages/results/`` and in README's ``<!-- results:NAME -->`` blocks
come only from the JSON files in ``docs/results/``, which hold what a measuring script
wrote and the command that wrote it. Three steps::

    # 1. measure (the commands on each results page), e.g.
    .venv/bin/python scripts/evaluate.py ... --json /tmp/evaluation.json
    # 2. keep the run: its JSON, the command and its wall time, in docs/results/NAME.json
    .venv/bin/python scripts/docs_results.py add controllers /tmp/evaluation.json \\
        --wall 59 --command "python scripts/evaluate.py ..."
    # 3. write the pages, their figures (PNG) and README's tables
    .venv/bin/python scripts/docs_results.py build

``build --check`` writes nothing and exits 1 if a page or README table differs from what
the JSON gives (``tests/test_docs.py`` runs it). Kinds of run (``NAME``): ``controllers``
(``scripts/evaluate.py --json``; the per-flight rows are left out of the copy, the
summaries kept), ``sensors_paper`` and ``sensors_small_uas`` (the same, the PID on each
sensor suite), ``detection`` (``scripts/fdi_benchmark.py``'s ``campaign.json``; the
per-fault records are left out, every condition's figures and ROC points kept),
``speed`` (``scripts/benchmark.py --json``) and ``paper`` (the text that
``./scripts/demo`` prints, kept as it was printed).
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "results"
PAGES = ROOT / "docs" / "pages" / "results"
README = ROOT / "README.md"
KINDS = ("controllers", "sensors_paper", "sensors_small_uas", "detection", "speed", "paper")
#: The sensor-suite comparison's kept runs: (kind, the suite's name).
SENSOR_RUNS = (("sensors_paper", "paper"), ("sensors_small_uas", "small-uas"))
GENERATED = ("<!-- Written by scripts/docs_results.py from docs/results/{name}.json: "
             "do not edit. -->")

#: What each controller is, for the tables (``scripts/evaluate.py``'s controller names).
CONTROLLERS = {
    "pid": "`PIDAutopilot`, fault-blind",
    "ftpid": "`FaultTolerantPID`, reconfigured from the detector",
    "sb3:agents/policies/ppo_aileron_gated_ftpid":
        "`ppo_aileron_gated_ftpid`: PPO residual on the FTPID, acting only while an aileron "
        "hard-over or lock is the only fault flagged (recommended)",
    "sb3:agents/policies/ppo_kind_gated_ftpid":
        "`ppo_kind_gated_ftpid`: PPO residual on the FTPID, acting only on hard-overs and locks",
    "sb3:agents/policies/ppo_gated_ftpid":
        "`ppo_gated_ftpid`: PPO residual on the FTPID, acting while any fault is flagged",
    "sb3:agents/policies/ppo_residual_ftpid":
        "`ppo_residual_ftpid`: PPO residual on the FTPID, always acting",
    "sb3:agents/policies/ppo_residual_pid_blind":
        "`ppo_residual_pid_blind`: PPO residual on the PID, without the detector",
}

#: The speed figures of ``scripts/benchmark.py``, in reading order: (key, what, unit).
SPEED = (
    ("env_step", "one env step through `gym.make`", "steps/s"),
    ("env_bank_batched", "one env with the detector (compiled bank)", "steps/s"),
    ("env_bank_filterpy", "one env with the detector on filterpy's UKF", "steps/s"),
    ("ratio_single_batched_over_filterpy", "compiled bank over filterpy, one env", "x"),
    ("vector_bank_16", "vector env with the detector, N = 16", "env-steps/s"),
    ("vector_bank_256", "vector env with the detector, N = 256", "env-steps/s"),
    ("vector_bank_1024", "vector env with the detector, N = 1024", "env-steps/s"),
    ("vector_bank_4096", "vector env with the detector, N = 4096", "env-steps/s"),
    ("ratio_1024_batched_over_filterpy", "compiled over filterpy per env-step, N = 1024",
     "x"),
    ("ratio_cost_4096_over_256", "cost per env-step, N = 4096 over N = 256", "x"),
    ("simulator_kernel_1024", "simulator kernel, N = 1024", "aircraft-steps/s"),
    ("memory_bytes_per_env", "memory per environment (vector env with the detector)",
     "bytes"),
    ("env_step_small_uas", "one env step on the small UAS's sensors (`UASFault-v1`)",
     "steps/s"),
    ("ratio_cost_small_uas_over_paper", "cost per step, small UAS over the paper's sensors",
     "x"),
    ("vector_small_uas_4096", "vector env on the small UAS's sensors, N = 4096",
     "env-steps/s"),
    ("ratio_small_uas_cost_4096_over_256", "cost per env-step on the small UAS, N = 4096 "
     "over N = 256", "x"),
    ("bank_step_small_uas", "the detector's bank step on the small UAS's sensors, one "
     "aircraft", "us"),
    ("bank_step_paper", "the same on the paper's sensors", "us"),
    ("ratio_bank_cost_small_uas_over_paper", "bank step cost, small UAS over the paper's "
     "sensors", "x"),
    ("vector_bank_small_uas_1024", "vector env with the detector on the small UAS's "
     "sensors, N = 1024", "env-steps/s"),
    ("ratio_1024_small_uas_over_filterpy", "that over the paper's filterpy bank per "
     "env-step", "x"),
)


# --- the kept runs -----------------------------------------------------------------------
def slim(name: str, data: Any) -> Any:
    """What of a run's output is kept in ``docs/results/`` (small files only)."""
    if name == "controllers" or name.startswith("sensors_"):
        flights = len(data.get("results", []))
        return {**{k: v for k, v in data.items() if k != "results"},
                "flights_left_out": flights}
    if name == "detection":
        return {**data, "conditions": [
            {**{k: v for k, v in c.items()
                if k not in ("fault_records", "sensor_fault_records")},
             "fault_records_left_out": len(c.get("fault_records", []))}
            for c in data["conditions"]]}
    return data


def add(name: str, source: Path, command: str, wall: float | None, note: str) -> Path:
    """Keep one run: ``docs/results/NAME.json`` with the command and the script's output."""
    text = source.read_text()
    data: Any = text if name == "paper" else slim(name, json.loads(text))
    run = {"command": command, "wall_time_s": wall, "note": note,
           "machine": {"cpus": _cpus(), "system": platform.platform(),
                       "python": platform.python_version()},
           "data": data}
    DATA.mkdir(parents=True, exist_ok=True)
    path = DATA / f"{name}.json"
    path.write_text(json.dumps(run, indent=1) + "\n")
    return path


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 0


def load(name: str) -> dict[str, Any]:
    """A kept run (``add``'s file)."""
    return dict(json.loads((DATA / f"{name}.json").read_text()))


# --- formatting --------------------------------------------------------------------------
def pct(x: float | None, digits: int = 1) -> str:
    """A fraction as a percentage (``-`` for None)."""
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def num(x: float | None, spec: str = ".3f") -> str:
    """A number by a format spec (``-`` for None)."""
    return "-" if x is None else format(x, spec)


def table(head: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def how_made(run: dict[str, Any]) -> str:
    """The sentence that says which command made a kept run, and how long it took."""
    wall = run.get("wall_time_s")
    took = f" ({wall:.0f} s on {run['machine']['cpus']} cores)" if wall else ""
    note = f"\n{run['note']}\n" if run.get("note") else ""
    return f"Made by{took}:\n\n```bash\n{run['command']}\n```\n{note}"


# --- controllers ---------------------------------------------------------------------------
def conditions(names: Any) -> list[str]:
    """Condition names (``turbulence/uncertainty``) from still air to severe turbulence."""
    levels = ("none", "light", "moderate", "severe")
    return sorted(names, key=lambda c: (levels.index(c.split("/")[0]), c))


def controllers_table(data: dict[str, Any]) -> str:
    """Recoverable survival per condition and tracking on the common scenarios."""
    conds = data["by_condition"]
    common = data["common"]
    rows = []
    for name, s in data["summaries"].items():
        row = [CONTROLLERS.get(name, f"`{name}`"),
               f"{pct(s['survival_rate_recoverable'])} of {s['recoverable']}"]
        for cond in conditions(conds):
            c = conds[cond][name]
            row.append(pct(c["survival_rate_recoverable"]))
        f = common["controllers"][name] if common else {}
        row += [num(f.get("tracking_error")), num(f.get("effort"), ".4f")]
        rows.append(row)
    head = (["controller", "survival, recoverable"]
            + [f"{c}, recoverable" for c in conditions(conds)]
            + [f"tracking error, {common['scenarios'] if common else 0} common",
               "effort, common"])
    return table(head, rows)


def controllers_page(run: dict[str, Any]) -> str:
    """The controllers' results page."""
    from agents.evaluation import common_table, markdown_table

    data = run["data"]
    parts = [
        "# Controllers on the `test` suite", "",
        f"The frozen `{data['suite']}` suite: {next(iter(data['summaries'].values()))['scenarios']}"
        " fault scenarios of 100 s, flown in two conditions (`none/0%`: still air, nominal "
        "plant; `moderate/10%`: moderate turbulence, plant 10 % off), every controller with "
        f"the detector on board ({data['mode']}). " + how_made(run),
        "Survival counts the scenarios labelled recoverable (a steady level flight exists "
        "with the failed surfaces held where the faults hold them). Tracking errors are "
        "normalised mean absolute errors (airspeed / 3 m/s, altitude / 20 m, roll / 20 deg) "
        "and their sum, compared on the scenarios that every controller survives.", "",
        controllers_table(data), "",
        "![Survival of each controller by condition and by fault kind](img/controllers.png)", "",
        "## Every figure", "", "The whole suite:", "", markdown_table(data["summaries"]), "",
    ]
    for cond in conditions(data["by_condition"]):
        summaries = data["by_condition"][cond]
        parts += [f"Condition `{cond}`:", "", markdown_table(summaries), ""]
    if data["common"]:
        parts += [common_table(data["common"]), ""]
    parts += [f"The per-flight rows ({data['flights_left_out']} flights) are in the JSON "
              "that the command writes; the copy in `docs/results/controllers.json` keeps "
              "its summaries.", ""]
    return "\n".join(parts)


def controllers_figure(run: dict[str, Any], path: Path) -> None:
    """Recoverable survival per condition and survival per fault kind, per controller."""
    import matplotlib.pyplot as plt
    import numpy as np

    data = run["data"]
    names = list(data["summaries"])
    short = [n.split("/")[-1] for n in names]
    conds = conditions(data["by_condition"])
    kinds = sorted({k for s in data["summaries"].values() for k in s["survival_by_kind"]})
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        values = [data["by_condition"][c][name]["survival_rate_recoverable"] or 0.0
                  for c in conds]
        axes[0].bar(np.arange(len(conds)) + i * width, values, width, label=short[i])
        by_kind = data["summaries"][name]["survival_by_kind"]
        axes[1].bar(np.arange(len(kinds)) + i * width, [by_kind.get(k) or 0.0 for k in kinds],
                    width, label=short[i])
    axes[0].set_xticks(np.arange(len(conds)) + width * (len(names) - 1) / 2, conds)
    axes[0].set_title("survival of the recoverable scenarios, by condition")
    axes[0].set_ylim(0.7, 1.01)
    axes[1].set_xticks(np.arange(len(kinds)) + width * (len(names) - 1) / 2,
                       [k.replace("_", "\n") for k in kinds], fontsize=8)
    axes[1].set_title("survival of every scenario, by fault kind")
    axes[1].set_ylim(0, 1.05)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- detection -----------------------------------------------------------------------------
#: The conditions README's detection table shows (the page shows every one).
README_CONDITIONS = ("none/0%", "none/10%", "moderate/10%", "severe/10%")


def detection_table(data: dict[str, Any], only: tuple[str, ...] | None = None) -> str:
    """The campaign's headline figures per condition (those of ``only``, if given)."""
    rows = [[f"`{r['condition']}`",
             f"{r['false_alarms_per_hour']:.2f} ({num(r['false_alarms_upper_95'], '.2f')})",
             f"{pct(r['detected_3deg'])} / {pct(r['detected_2deg'])}",
             num(r["delay_median"], ".2f"), num(r["delay_p95"], ".2f"),
             pct(r["kind_correct_fraction"], 0)]
            for r in data["conditions"] if only is None or r["condition"] in only]
    return table(["turbulence / plant error", "false alarms per hour (95 % upper bound)",
                  "detected, faults >= 3 / >= 2 deg", "median delay (s)",
                  "95th percentile delay (s)", "kind correct"], rows)


def detection_page(run: dict[str, Any], paper: dict[str, Any] | None) -> str:
    """The fault-detection results page."""
    from detectors.campaign import markdown_table

    data = run["data"]
    spec = data["spec"]
    parts = [
        "# Fault detection", "",
        "## The campaign", "",
        f"On the `{spec['sensors']}` sensors, per condition (turbulence x plant "
        f"uncertainty): fault-free flights of {spec['headline_hours']:g} armed hours in "
        f"the headline conditions and {spec['other_hours']:g} in the others (a "
        f"{spec['long_share']:.0%} share of them in flights of "
        f"{spec['long_duration'] / 60:.0f} min), {spec['fault_flights']} surface-fault "
        f"and {spec['sensor_fault_flights']} sensor-fault flights of "
        f"{spec['duration']:.0f} s, on the reporting seed ({spec['seed']}; the detector's "
        "defaults were chosen on campaigns of another), with the detector's nominal model "
        "on board and the PID autopilot flying seeded manoeuvres (`detectors.campaign`). "
        "A fault's size is the largest deviation of its surface from the healthy one that "
        "it holds for 0.5 s; the delay runs from the first moment the deviation reaches "
        "1 deg (or half the size); faults from t = 0 and in the first 5 s are scored "
        "apart. " + how_made(run),
        detection_table(data), "",
        "![False alarms and delays over the conditions](img/detection-conditions.png)", "",
        "![ROC as the CUSUM threshold moves, and detectability against the fault's "
        "size](img/detection-roc.png)", "",
        "### Every figure", "",
        "False alarms per armed hour of fault-free flight (their count; the 95 % Poisson "
        "upper bound), spurious flags per hour in fault flights, detection by size, "
        "delays, early faults detected within 2 s, sensor faults blamed on a surface, the "
        "kind named (against the effective surface's kind; the physical fault's beside "
        "it), and the surface estimate's RMS error over fault-free flight, raw and less "
        "the decision's online calibration:", "",
        markdown_table(data), "",
    ]
    if paper is not None:
        parts += [
            "## The seed paper's experiments", "",
            "`./scripts/demo` flies the paper's two fault scenarios (`paper-floating`, "
            "`paper-lock-in-place`) for 100 s and prints Table I and the delays beside the "
            "paper's values, and every detector target with its verdict. " + how_made(paper),
            "What it printed:", "", "```text", paper["data"].rstrip(), "```", ""]
    return "\n".join(parts)


def detection_figures(run: dict[str, Any], folder: Path) -> None:
    """The conditions' grid (false alarms, median delay), the ROC and the size curves."""
    import matplotlib.pyplot as plt

    from detectors.campaign import draw_conditions, draw_roc_and_sizes

    conds = run["data"]["conditions"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    draw_conditions(conds, axes, fig)
    fig.tight_layout()
    fig.savefig(folder / "detection-conditions.png", dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    draw_roc_and_sizes(conds, axes)
    fig.tight_layout()
    fig.savefig(folder / "detection-roc.png", dpi=100)
    plt.close(fig)


# --- speed ---------------------------------------------------------------------------------
#: The speed figures README shows (the page shows every one).
README_SPEED = ("env_step", "env_bank_batched", "ratio_single_batched_over_filterpy",
                "vector_bank_1024", "ratio_1024_batched_over_filterpy",
                "memory_bytes_per_env")


def speed_table(data: dict[str, Any], keys: tuple[str, ...] | None = None) -> str:
    """The benchmark's figures with their targets (only ``keys``, if given)."""
    figures, targets = data["figures"], data["targets"]
    rows = []
    for key, what, unit in SPEED:
        if key not in figures or (keys is not None and key not in keys):
            continue
        value = figures[key]
        shown = f"{value:,.{2 if value < 10 else 1}f}" if unit == "x" else f"{value:,.0f}"
        target = targets.get(key)
        bound = "<=" if key in data.get("at_most", ()) else ">="
        goal = "-" if target is None else f"{bound} {target:,.{0 if target >= 100 else 1}f}"
        rows.append([what, f"{shown} {unit}", goal])
    return table(["figure", "measured", "target"], rows)


def speed_page(run: dict[str, Any]) -> str:
    """The speed results page."""
    data = run["data"]
    machine = ", ".join(f"{k} {v}" for k, v in data["machine"].items())
    return "\n".join([
        "# Speed", "",
        "`scripts/benchmark.py` times, in one run, one env step, the env with the detector "
        "(its compiled bank and filterpy's UKF in alternation), the vector env with the "
        "detector for N = 1 to 4096 and the simulator, every scenario with the "
        "`paper-floating` faults and the paper's sensors; then the same on the small UAS's "
        "sensors, and the two banks' steps in alternation. Medians over repeats. "
        + how_made(run),
        f"Machine: {machine}.", "",
        speed_table(data), "",
        "![Vector env throughput against the number of environments](img/speed.png)", "",
        "Every figure the script wrote:", "",
        table(["figure", "value"], [[f"`{k}`", f"{v:,.4g}"]
                                    for k, v in data["figures"].items()]), ""])


def speed_figure(run: dict[str, Any], path: Path) -> None:
    """Env-steps per second of the vector env with the detector, against N."""
    import matplotlib.pyplot as plt

    figures = run["data"]["figures"]
    sizes = sorted(int(k.rsplit("_", 1)[1]) for k in figures
                   if k.startswith("vector_bank_") and k.rsplit("_", 1)[1].isdigit()
                   and k.count("_") == 2)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(sizes, [figures[f"vector_bank_{n}"] for n in sizes], marker="o")
    ax.axhline(figures["env_bank_batched"], color="gray", ls="--",
               label="one env with the detector")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("environments N")
    ax.set_ylabel("env-steps per second")
    ax.set_title("vector env with the detector")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- sensor suites -------------------------------------------------------------------------
def sensors_table(kept: dict[str, dict[str, Any]]) -> str:
    """The PID's recoverable survival and tracking per condition, on each suite."""
    runs = [(suite, kept[kind]["data"]) for kind, suite in SENSOR_RUNS if kind in kept]
    conds = conditions(runs[0][1]["by_condition"])
    rows = []
    for cond in [*conds, "all"]:
        row = [f"`{cond}`" if cond != "all" else "the whole suite"]
        for _, data in runs:
            s = (data["summaries"] if cond == "all" else data["by_condition"][cond])["pid"]
            survived = round(s["survival_rate_recoverable"] * s["recoverable"])
            row += [f"{pct(s['survival_rate_recoverable'])} ({survived} of "
                    f"{s['recoverable']})", num(s["tracking_error"])]
        rows.append(row)
    head = ["condition"] + [f"{label} on `{suite}`" for suite, _ in runs
                            for label in ("survival, recoverable", "tracking error")]
    return table(head, rows)


def one_flight(kept: dict[str, dict[str, Any]]) -> str:
    """How many points of survival one flight is, per condition."""
    data = kept[SENSOR_RUNS[0][0]]["data"]["by_condition"]
    parts = [f"{100 / data[c]['pid']['recoverable']:.1f} points in `{c}` "
             f"({data[c]['pid']['recoverable']} recoverable scenarios)"
             for c in conditions(data)]
    return "One flight is " + " and ".join(parts) + "."


def sensors_page(kept: dict[str, dict[str, Any]]) -> str:
    """The page comparing the PID on the paper's sensors and a small UAS's."""
    made = "\n".join(f"On `{suite}`: " + how_made(kept[kind]) for kind, suite in SENSOR_RUNS
                     if kind in kept)
    return "\n".join([
        "# The PID on the sensors a small UAS has", "",
        "The fault-blind `PIDAutopilot` on the frozen `test` suite (105 fault scenarios of "
        "100 s, still air on the nominal plant and moderate turbulence on a plant 10 % off), "
        "flown on the seed paper's sensors (`paper`: the measured states and air data, "
        "vanes at 0.1 deg and a thrust gauge, every channel at 100 Hz) and on a "
        "Pixhawk-class small UAS's (`small-uas`: IMU, the autopilot's attitude, GNSS at 5 Hz "
        "0.12 s late, pitot, barometer, motor RPM; no vanes, no thrust gauge), without the "
        "detector. The PID reads the same loops from "
        "either: airspeed from the pitot, altitude from the barometer, attitude and rates.",
        "", made,
        "Survival counts the scenarios labelled recoverable; the tracking error is the sum "
        "of the normalised mean absolute errors (airspeed / 3 m/s, altitude / 20 m, roll / "
        "20 deg) over the flights each suite survives. " + one_flight(kept), "",
        sensors_table(kept), ""])


# --- build ---------------------------------------------------------------------------------
def index_page(kept: dict[str, dict[str, Any]]) -> str:
    """The results index: which page, from which run."""
    rows = [[f"[{title}]({page})", f"`docs/results/{name}.json`",
             f"`{kept[name]['command'].split()[1] if name != 'paper' else './scripts/demo'}`"]
            for name, title, page in (("controllers", "Controllers", "controllers.md"),
                                      ("detection", "Fault detection", "detection.md"),
                                      ("paper", "The seed paper's experiments",
                                       "detection.md#the-seed-papers-experiments"),
                                      ("sensors_small_uas", "The PID on a small UAS's sensors",
                                       "sensors.md"),
                                      ("speed", "Speed", "speed.md"))
            if name in kept]
    return "\n".join([
        "# Results", "",
        "Every number on these pages was measured by the command printed beside its table; "
        "`scripts/docs_results.py build` writes the pages from the JSON those commands "
        "wrote, kept in `docs/results/` with the command and its wall time. To measure "
        "again, run the command, keep its output with `scripts/docs_results.py add`, and "
        "build (the script's docstring has the steps).", "",
        table(["page", "kept run", "measured by"], rows), "",
        "How the figures were reached, round by round, is in the [history](../history/index.md).",
        ""])


def pages(kept: dict[str, dict[str, Any]]) -> dict[str, str]:
    """Every generated Markdown page, by file name."""
    out = {"index.md": index_page(kept)}
    if "controllers" in kept:
        out["controllers.md"] = controllers_page(kept["controllers"])
    if "detection" in kept:
        out["detection.md"] = detection_page(kept["detection"], kept.get("paper"))
    if "speed" in kept:
        out["speed.md"] = speed_page(kept["speed"])
    if all(kind in kept for kind, _ in SENSOR_RUNS):
        out["sensors.md"] = sensors_page(kept)
    return {name: GENERATED.format(name=_source(name)) + "\n\n" + text
            for name, text in out.items()}


def _source(page: str) -> str:
    return {"controllers.md": "controllers", "detection.md": "detection",
            "speed.md": "speed", "sensors.md": "sensors_*"}.get(page, "*")


def readme_blocks(kept: dict[str, dict[str, Any]]) -> dict[str, str]:
    """README's results tables, each with the command that made it: one headline table
    for the controllers, the detection and the speed (the PID on the sensor suites is on
    its page only, as is every other figure)."""
    makers: dict[str, Callable[[dict[str, Any]], str]] = {
        "controllers": controllers_table,
        "detection": lambda data: detection_table(data, README_CONDITIONS),
        "speed": lambda data: speed_table(data, README_SPEED)}
    out = {}
    for name, maker in makers.items():
        if name in kept:
            run = kept[name]
            out[name] = (f"```bash\n{run['command']}\n```\n\n{maker(run['data'])}")
    return out


BLOCK = re.compile(r"(<!-- results:(\w+) -->\n)(.*?)(<!-- /results -->)", re.S)


def readme(text: str, blocks: dict[str, str]) -> str:
    """README with its ``<!-- results:NAME -->`` blocks replaced."""
    def put(m: re.Match[str]) -> str:
        name = m.group(2)
        if name not in blocks:
            return m.group(0)
        return f"{m.group(1)}{blocks[name]}\n{m.group(4)}"

    return BLOCK.sub(put, text)


def build(check: bool) -> list[str]:
    """Write (or, with ``check``, compare) the pages, README's tables and the figures.

    Returns the files that differ (with ``check``) or were written."""
    kept = {name: load(name) for name in KINDS if (DATA / f"{name}.json").exists()}
    wanted = {PAGES / name: text for name, text in pages(kept).items()}
    wanted[README] = readme(README.read_text(), readme_blocks(kept))
    changed = [str(p.relative_to(ROOT)) for p, text in wanted.items()
               if not p.exists() or p.read_text() != text]
    if check:
        return changed
    (PAGES / "img").mkdir(parents=True, exist_ok=True)
    for path, text in wanted.items():
        path.write_text(text)
    import matplotlib

    matplotlib.use("Agg")
    if "controllers" in kept:
        controllers_figure(kept["controllers"], PAGES / "img" / "controllers.png")
    if "detection" in kept:
        detection_figures(kept["detection"], PAGES / "img")
    if "speed" in kept:
        speed_figure(kept["speed"], PAGES / "img" / "speed.png")
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="step", required=True)
    keep = sub.add_parser("add", help="keep a run's JSON (or the demo's text) in docs/results")
    keep.add_argument("name", choices=KINDS)
    keep.add_argument("source", type=Path)
    keep.add_argument("--command", required=True, help="the command that wrote SOURCE")
    keep.add_argument("--wall", type=float, default=None, help="its wall time, s")
    keep.add_argument("--note", default="", help="a sentence for the page (e.g. reduced)")
    make = sub.add_parser("build", help="write the pages, figures and README's tables")
    make.add_argument("--check", action="store_true",
                      help="write nothing; exit 1 if a page or README table is stale")
    args = parser.parse_args(argv)
    if args.step == "add":
        print(f"kept {add(args.name, args.source, args.command, args.wall, args.note)}")
        return 0
    changed = build(args.check)
    if args.check and changed:
        print("stale (run scripts/docs_results.py build): " + ", ".join(changed))
        return 1
    print("up to date" if not changed else "wrote " + ", ".join(changed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
