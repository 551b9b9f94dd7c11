"""Speed benchmark: prints a table of medians over repeats and writes the figures as JSON.

Run: ``.venv/bin/python scripts/benchmark.py [--quick] [--json results/benchmark.json]``

Measured in one run (so ratios are free of machine drift):

* ``env_step``: one ``UASFault-v0`` step through ``gym.make`` (all wrappers), no detector,
  paper-floating faults, sensor noise on; steps/s.
* ``simulator N``: the batched simulator kernel (actuators, faults, turbulence, RK4 plant,
  sensors) for N aircraft in one call; aircraft-steps/s.

Targets (issue 2): env_step >= 20,000 steps/s; simulator at N = 1024 >= 1,000,000
aircraft-steps/s. The script prints by how much a target is met or missed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np

import uasfault_env
from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import preset
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorParams
from uasfault_env.simulator import Simulator
from uasfault_env.wind import WindParams

TARGETS = {"env_step": 20_000.0, "simulator_1024": 1_000_000.0}


def _median_rate(run: Callable[[], None], items: int, repeats: int) -> float:
    """Median of ``items / seconds`` over ``repeats`` timed calls of ``run``."""
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        rates.append(items / (time.perf_counter() - start))
    return statistics.median(rates)


def bench_env_step(steps: int, repeats: int) -> float:
    env = gym.make("UASFault-v0", faults="paper-floating")
    obs, _ = env.reset(seed=0)
    action = obs[15:18].copy()

    def run() -> None:
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    run()  # warm-up (compilation)
    return _median_rate(run, steps, repeats)


def bench_simulator(num: int, steps: int, repeats: int, turbulence: str = "moderate") -> float:
    sim = Simulator(num, AerosondeParams(), ActuatorParams(), SensorParams(),
                    WindParams(turbulence=turbulence), dt=0.01)
    tp = uasfault_env.trim(27.5, 200.0)
    surfaces = np.array([0.0, 0.0, tp.elevator, tp.elevator, tp.throttle])
    for i in range(num):
        sim.reset_aircraft(i, tp.state, surfaces, preset("paper-floating"),
                           np.random.default_rng(i))
    sim.cmd[:] = surfaces

    def run() -> None:
        for _ in range(steps):
            sim.step()

    run()
    return _median_rate(run, steps * num, repeats)


def machine() -> dict[str, Any]:
    return {
        "python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__,
        "gymnasium": gym.__version__, "uasfault": uasfault_env.__version__,
        "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke run)")
    parser.add_argument("--json", type=Path, default=Path("results/benchmark.json"))
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    figures: dict[str, float] = {}
    figures["env_step"] = bench_env_step(2_000 if args.quick else 10_000, repeats)
    for num in (1, 1024):
        figures[f"simulator_{num}"] = bench_simulator(num, 50 if num > 1 else 2_000, repeats)

    info = machine()
    print("machine: " + ", ".join(f"{k} {v}" for k, v in info.items()))
    print(f"| figure | median ({repeats} repeats) | target | ratio to target |")
    print("| --- | --- | --- | --- |")
    for name, value in figures.items():
        target = TARGETS.get(name)
        unit = "steps/s" if name == "env_step" else "aircraft-steps/s"
        verdict = f"{value / target:.2f}x {'met' if value >= target else 'MISSED'}" if target \
            else ""
        print(f"| {name} | {value:,.0f} {unit} | {f'{target:,.0f}' if target else ''} "
              f"| {verdict} |")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"machine": info, "figures": figures,
                                     "targets": TARGETS}, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
