"""Compile time of each numba kernel from an empty cache, and where a warm first step goes.

Run: ``.venv/bin/python scripts/compile_times.py [--json results/compile_times.json]
[--top 15] [--scenario env ...] [--tree CHECKOUT] [--edit detectors/decision.py]
[--no-child]``

Each scenario runs in a fresh process on the packages of ``--tree`` (default: this
checkout) with a private, empty numba cache (``NUMBA_CACHE_DIR`` in a temporary folder),
then once more with that cache filled:

1. ``env``: ``gym.make("UASFault-v0")``, reset, first step;
2. ``env_detector``: ``UKFBankObservation(gym.make("UASFault-v0"))``, reset, first step;
3. ``vector_detector_64``: ``UKFBankVectorObservation(gym.make_vec("UASFault-v0",
   num_envs=64))``, reset, first step;
4. ``vector_detector_256``: the same with 256 environments, the threaded bank and decision
   (from :data:`detectors.bank_kernel.PARALLEL_MIN_AIRCRAFT` on).

Each run reports its phases (imports; construction and reset; first step) and numba's
``numba:compile`` events: per kernel (module and name, over its signatures) the seconds
of its compilations including the kernels compiled on the way (``incl``) and without them
(``own``; the owns add up to the compile total), and whether it was compiled from Python
(an entry point) or only as another kernel's callee, and of the own seconds those spent
in LLVM (optimisation and machine code: numba's ``numba:llvm_lock`` events; the rest is
numba's typing and lowering). The warm run reports the time spent
loading kernels from the cache (``numba.core.caching.Cache.load_overload``). With
``--edit FILE`` the scenarios run on a copy of the tree, and a third run follows a word
added to FILE's first docstring: what an edit costs the next run. Prints the kernels
sorted by their largest own time and the totals, and writes everything as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SCENARIOS = ("env", "env_detector", "vector_detector_64", "vector_detector_256")
PACKAGES = ("uasfault_env", "detectors", "agents")
#: Environments of the vector scenarios.
VECTOR_ENVS = {"vector_detector_64": 64, "vector_detector_256": 256}
ROOT = Path(__file__).resolve().parents[1]


def _kernel_name(py_func: Any) -> str:
    return f"{py_func.__module__}.{py_func.__qualname__}"


def run_scenario(scenario: str) -> dict[str, Any]:
    """Run ``scenario`` in this process (whose numba cache the caller chose) and return
    its phases, compile events and cache loads."""
    start = time.perf_counter()
    import gymnasium as gym
    import numpy as np

    import uasfault_env  # noqa: F401  (registers UASFault-v0)

    if scenario != "env":
        from detectors import UKFBankObservation, UKFBankVectorObservation
    imported = time.perf_counter()
    from numba.core import caching, event

    compiles: list[dict[str, Any]] = []
    # [start, seconds of nested compilations, own seconds holding numba's LLVM lock]
    stack: list[list[float]] = []
    llvm: list[float] = []  # start of the outermost hold of the LLVM lock, if held

    class Recorder(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            stack.append([time.perf_counter(), 0.0, 0.0])

        def on_end(self, ev: event.Event) -> None:
            begun, nested, own_llvm = stack.pop()
            incl = time.perf_counter() - begun
            if stack:
                stack[-1][1] += incl
            compiles.append({"kernel": _kernel_name(ev.data["dispatcher"].py_func),
                             "signature": str(ev.data["args"]), "incl": incl,
                             "own": incl - nested, "llvm": own_llvm, "entry": not stack})

    class LLVMRecorder(event.Listener):
        """Time spent in LLVM (optimisation, machine code), of the compile under way."""

        def on_start(self, ev: event.Event) -> None:
            llvm.append(time.perf_counter())

        def on_end(self, ev: event.Event) -> None:
            begun = llvm.pop()
            if not llvm and stack:  # the outermost hold, within a compile
                stack[-1][2] += time.perf_counter() - begun

    loads: list[dict[str, Any]] = []
    load_overload = caching.Cache.load_overload

    def timed_load(self: Any, sig: Any, target_context: Any) -> Any:
        begun = time.perf_counter()
        result = load_overload(self, sig, target_context)
        loads.append({"kernel": _kernel_name(self._py_func), "hit": result is not None,
                      "seconds": time.perf_counter() - begun})
        return result

    caching.Cache.load_overload = timed_load  # type: ignore[method-assign]
    event.register("numba:compile", Recorder())
    event.register("numba:llvm_lock", LLVMRecorder())

    begun = time.perf_counter()
    if scenario in VECTOR_ENVS:
        num = VECTOR_ENVS[scenario]
        vec = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=num))
        obs, _ = vec.reset(seed=0)
        action = np.tile(obs[0, 15:18], (num, 1))
        reset = time.perf_counter()
        vec.step(action)
    else:
        env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0")
        if scenario == "env_detector":
            env = UKFBankObservation(env)
        obs, _ = env.reset(seed=0)
        reset = time.perf_counter()
        env.step(obs[15:18].copy())
    stepped = time.perf_counter()
    return {
        "phases": {"imports": imported - start, "make_and_reset": reset - begun,
                   "first_step": stepped - reset, "total": stepped - start},
        "compile_total": sum(c["own"] for c in compiles),
        "llvm_total": sum(c["llvm"] for c in compiles),
        "compiles": compiles,
        "cache_load_total": sum(load["seconds"] for load in loads),
        "cache_loads": len(loads),
        "cache_hits": sum(load["hit"] for load in loads),
        "loads": loads,
    }


def _in_subprocess(scenario: str, tree: Path, cache: Path, no_child: bool) -> dict[str, Any]:
    path = os.pathsep.join(filter(None, [str(tree), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": path}
    if no_child:
        env["UASFAULT_COMPILE_CHILD"] = "0"
    done = subprocess.run([sys.executable, __file__, "--child", scenario], env=env,
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"scenario {scenario} failed:\n{done.stderr}")
    result: dict[str, Any] = json.loads(done.stdout)
    result["stderr"] = done.stderr
    return result


def time_scenario(scenario: str, tree: Path, edit: str | None,
                  no_child: bool = False) -> dict[str, dict[str, Any]]:
    """The ``cold`` and ``warm`` runs of ``scenario`` on the packages of ``tree``, in a
    private cache; with ``edit`` (a file of the tree), on a copy of the tree, and then an
    ``edited`` run after a word is added to that file's first docstring; with
    ``no_child``, no kernel compiles in a child process."""
    with tempfile.TemporaryDirectory(prefix="uasfault-compile-times-") as tmp:
        if edit is not None:
            for package in PACKAGES:
                shutil.copytree(tree / package, Path(tmp) / "src" / package,
                                ignore=shutil.ignore_patterns("__pycache__"))
            tree = Path(tmp) / "src"
        cache = Path(tmp) / "cache"
        runs = {"cold": _in_subprocess(scenario, tree, cache, no_child),
                "warm": _in_subprocess(scenario, tree, cache, no_child)}
        if runs["warm"]["compiles"]:
            raise SystemExit(f"scenario {scenario} compiled again with a filled cache: "
                             f"{sorted({c['kernel'] for c in runs['warm']['compiles']})}")
        if edit is not None:
            source = tree / edit
            source.write_text(source.read_text().replace('"""', '"""Edited. ', 1))
            runs["edited"] = _in_subprocess(scenario, tree, cache, no_child)
    return runs


def per_kernel(runs: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per kernel: its own and inclusive compile seconds and signature count in
    each scenario's cold run, sorted by the largest own time."""
    rows: dict[str, dict[str, Any]] = {}
    for scenario, run in runs.items():
        for c in run["cold"]["compiles"]:
            row = rows.setdefault(c["kernel"], {"kernel": c["kernel"], "entry": False,
                                                "scenarios": {}})
            row["entry"] |= c["entry"]
            cell = row["scenarios"].setdefault(scenario, {"own": 0.0, "incl": 0.0,
                                                          "llvm": 0.0, "signatures": 0})
            cell["own"] += c["own"]
            cell["incl"] += c["incl"]
            cell["llvm"] += c["llvm"]
            cell["signatures"] += 1
    for row in rows.values():
        row["max_own"] = max(cell["own"] for cell in row["scenarios"].values())
    return sorted(rows.values(), key=lambda row: -row["max_own"])


def _print_report(rows: list[dict[str, Any]], runs: dict[str, dict[str, dict[str, Any]]],
                  top: int) -> None:
    names = list(runs)
    print(f"Own compile seconds per kernel (incl. callees in brackets; of the own, in "
          f"LLVM after the slash), top {top} of {len(rows)}:")
    print(f"{'kernel':58s} {'entry':>5s}" + "".join(f" {n[:24]:>24s}" for n in names))
    for row in rows[:top]:
        cells = ""
        for name in names:
            cell = row["scenarios"].get(name)
            cells += (f" {cell['own']:6.2f} / {cell['llvm']:5.2f} ({cell['incl']:6.2f})"
                      if cell else f" {'-':>24s}")
        print(f"{row['kernel'][:58]:58s} {'yes' if row['entry'] else 'no':>5s}{cells}")
    print()
    edited = all("edited" in run for run in runs.values())
    print(f"{'scenario':20s} {'cold':>7s} {'compile':>8s} {'llvm':>6s}"
          + (f" {'edited':>7s} {'compile':>8s}" if edited else "")
          + f" {'warm':>6s} {'imports':>8s} {'make+reset':>10s} {'step':>6s} {'loads':>6s}"
          f" {'load s':>7s}")
    for name, run in runs.items():
        cold, warm = run["cold"], run["warm"]
        phases = warm["phases"]
        print(f"{name:20s} {cold['phases']['total']:7.2f} {cold['compile_total']:8.2f} "
              f"{cold['llvm_total']:6.2f}"
              + (f" {run['edited']['phases']['total']:7.2f} "
                 f"{run['edited']['compile_total']:8.2f}" if edited else "")
              + f" {phases['total']:6.2f} {phases['imports']:8.2f} "
              f"{phases['make_and_reset']:10.2f} {phases['first_step']:6.2f} "
              f"{warm['cache_loads']:6d} {warm['cache_load_total']:7.2f}")
    print("(seconds from the start of the process to the end of the first step; cold: an "
          "empty cache;" + (" edited: after the edit;" if edited else "")
          + " warm: the cache filled, and its phases; compile, llvm: of this process, not "
          "of a child that compiled a kernel, see --no-child)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=ROOT / "results" / "compile_times.json")
    parser.add_argument("--top", type=int, default=15, help="kernels in the printed table")
    parser.add_argument("--scenario", choices=SCENARIOS, action="append",
                        help="run only these (repeatable; default all)")
    parser.add_argument("--tree", type=Path, default=ROOT,
                        help="the checkout whose packages run (default: this one)")
    parser.add_argument("--edit", metavar="FILE",
                        help="also run after an edit of FILE's first docstring (a path in "
                        "the tree, e.g. detectors/decision.py), on a copy of the tree")
    parser.add_argument("--no-child", action="store_true",
                        help="compile every kernel in the scenario's process (no child "
                        "compile: uasfault_env._numba_cache.compile_in_child), so that "
                        "every kernel is in the table")
    parser.add_argument("--child", choices=SCENARIOS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(run_scenario(args.child)))
        return
    if args.edit is not None and not (args.tree / args.edit).is_file():
        parser.error(f"--edit: no file {args.edit} in {args.tree}")
    runs = {scenario: time_scenario(scenario, args.tree.resolve(), args.edit, args.no_child)
            for scenario in args.scenario or SCENARIOS}
    rows = per_kernel(runs)
    _print_report(rows, runs, args.top)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    import numba

    commit = subprocess.run(["git", "-C", str(args.tree), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True, check=False).stdout.strip()
    args.json.write_text(json.dumps({
        "date": time.strftime("%Y-%m-%d %H:%M"), "tree": str(args.tree),
        "commit": commit or "unknown", "edit": args.edit, "machine": platform.machine(),
        "cpus": os.cpu_count(), "python": platform.python_version(),
        "numba": numba.__version__, "kernels": rows, "runs": runs,
    }, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
