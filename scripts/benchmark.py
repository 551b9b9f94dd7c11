"""Speed benchmark: prints a table of medians over repeats and writes the figures as JSON.

Run: ``.venv/bin/python scripts/benchmark.py [--quick] [--json results/benchmark.json]``

Measured in one run, so that ratios are free of machine drift:

1. ``env_step``: one ``UASFault-v0`` step through ``gym.make`` (all wrappers), no detector;
2. ``env_bank_batched`` and ``env_bank_filterpy``: the same with ``UKFBankObservation``,
   with the compiled bank and with filterpy's ``UnscentedKalmanFilter`` objects, timed in
   alternation (their ratio is the median of the per-repeat ratios);
3. ``vector_bank_N``: ``gym.make_vec`` + ``UKFBankVectorObservation`` for N = 1, 16, 256,
   1024, 4096: env-steps/s and microseconds per env-step, each repeat whole blocks of
   the noise streams (their refills included in proportion);
4. ratios: batched bank over filterpy bank per env-step (single and N = 1024; each the
   median of per-repeat ratios, the filterpy bank timed after each repeat of the other),
   cost per env-step at N = 4096 over N = 256;
5. ``simulator_1024``: whole simulator steps for N = 1024 (aircraft-steps/s), and
   ``simulator_kernel_1024``: its compiled kernel alone (without the generators' drawing
   of the normals);
6. memory per environment of the vector env with the bank, at N = 4096;
7. the sensor suites: ``env_step_small_uas`` (``UASFault-v1``'s default suite) timed in
   alternation with the paper's env step, their cost ratio
   ``ratio_cost_small_uas_over_paper`` (the median of per-repeat ratios), and
   ``vector_small_uas_N`` (the vector env on the small UAS, no detector) for N = 256 and
   4096 with their cost ratio per env-step;
8. the detector on the small UAS's sensors: ``bank_step_small_uas`` and
   ``bank_step_paper``, one aircraft's bank step (its two filters, on samples recorded
   from each suite's env) timed in alternation, and their cost ratio
   ``ratio_bank_cost_small_uas_over_paper``; ``vector_bank_small_uas_1024``, the vector env
   with the detector on the small UAS, and its ratio to the paper's filterpy bank per
   env-step ``ratio_1024_small_uas_over_filterpy``.

Every scenario flies paper-floating faults, with the paper's sensor noise but in 7. Targets
(issues 2-4 and the sensor suites') are printed with the ratio to them; a missed target
says by how much.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np

import uasfault_env
from detectors import UKFBankObservation, UKFBankVectorObservation
from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import preset
from uasfault_env.params import AerosondeParams
from uasfault_env.randomness import BLOCK
from uasfault_env.sensors import SensorSuite
from uasfault_env.simulator import Simulator
from uasfault_env.wind import WindParams

VECTOR_SIZES = (1, 16, 256, 1024, 4096)
#: (figure, target, higher is better) from the issues.
TARGETS: list[tuple[str, float, bool]] = [
    ("env_step", 20_000.0, True),
    ("simulator_kernel_1024", 1_000_000.0, True),
    ("ratio_single_batched_over_filterpy", 20.0, True),
    ("ratio_1024_batched_over_filterpy", 200.0, True),
    ("vector_bank_1024", 200_000.0, True),
    ("ratio_cost_4096_over_256", 1.2, False),
    ("memory_bytes_per_env", 20_000.0, False),
    ("ratio_cost_small_uas_over_paper", 1.3, False),
    ("ratio_small_uas_cost_4096_over_256", 1.2, False),
    ("ratio_bank_cost_small_uas_over_paper", 1.5, False),
    ("ratio_1024_small_uas_over_filterpy", 200.0, True),
]


def _timed_rate(run: Callable[[], None], items: int) -> float:
    """``items / seconds`` of one call of ``run``."""
    start = time.perf_counter()
    run()
    return items / (time.perf_counter() - start)


def _median_rate(run: Callable[[], None], items: int, repeats: int) -> float:
    """Median of ``items / seconds`` over ``repeats`` timed calls of ``run``."""
    return statistics.median(_timed_rate(run, items) for _ in range(repeats))


def _trim(env: Any, obs: np.ndarray) -> np.ndarray:
    """The trim action: the previous-action entries of a reset observation."""
    start = env.unwrapped.observation_names.index("prev_aileron")
    out: np.ndarray = obs[start:start + 3].copy()
    return out


def _single_env(engine: str | None, sensors: str = "paper",
                ) -> tuple[gym.Env[np.ndarray, np.ndarray], np.ndarray]:
    """One env, bare (engine None) or with the bank, on the sensor suite ``sensors``,
    reset; and a trim action."""
    env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0", faults="paper-floating",
                                                    sensors=sensors)
    if engine is not None:
        env = UKFBankObservation(env, engine=engine)
    obs, _ = env.reset(seed=0)
    return env, _trim(env, obs)


def _stepper(env: gym.Env[np.ndarray, np.ndarray], action: np.ndarray,
             steps: int) -> Callable[[], None]:
    def run() -> None:
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    run()  # warm-up (compilation)
    return run


def bench_single(steps: int, repeats: int, engine: str | None) -> float:
    """Env steps/s of one env, bare (engine None) or with the bank."""
    env, action = _single_env(engine)
    return _median_rate(_stepper(env, action, steps), steps, repeats)


def bench_single_engines(steps: int, filterpy: tuple[Callable[[], None], int],
                         repeats: int) -> tuple[float, float, float]:
    """Env + bank steps/s with the batched and the ``filterpy`` run (and its step count),
    timed alternately, and the median of the per-repeat ratios (so that a slow spell of
    the machine falls on both engines of a repeat rather than on one engine's figure)."""
    runs = [(_stepper(*_single_env("batched"), steps), steps), filterpy]
    rates: list[list[float]] = [[], []]
    for _ in range(repeats):
        for k, (run, n) in enumerate(runs):
            rates[k].append(_timed_rate(run, n))
    ratio = statistics.median(b / f for b, f in zip(*rates, strict=True))
    return statistics.median(rates[0]), statistics.median(rates[1]), ratio


def bench_suites(steps: int, repeats: int) -> tuple[float, float]:
    """Env steps/s on the small UAS's suite, and the median over repeats of its cost per
    step over the paper suite's, the two timed in alternation."""
    runs = [_stepper(*_single_env(None, sensors), steps) for sensors in ("paper",
                                                                         "small-uas")]
    rates: list[list[float]] = [[], []]
    for _ in range(repeats):
        for k, run in enumerate(runs):
            rates[k].append(_timed_rate(run, steps))
    ratio = statistics.median(p / s for p, s in zip(*rates, strict=True))
    return statistics.median(rates[1]), ratio


def bench_vector(num: int, steps: int, repeats: int,
                 reference: tuple[Callable[[], None], int] | None = None,
                 sensors: str | None = None, detector: bool | None = None
                 ) -> tuple[float, float]:
    """Env-steps/s of the vector env on ``sensors`` (default the paper's), with the bank
    (``detector``; by default only on the paper's); with a ``reference`` run (and its step
    count) timed after each repeat, also the median of the per-repeat ratios of the two
    rates (else NaN)."""
    env: Any = gym.make_vec("UASFault-v0", num_envs=num, faults="paper-floating",
                            sensors=sensors)
    if detector if detector is not None else sensors is None:
        env = UKFBankVectorObservation(env)
    obs, _ = env.reset(seed=0)
    action = np.tile(_trim(env, obs[0]), (num, 1))

    def run() -> None:
        for _ in range(steps):
            env.step(action)

    run()
    rates, ratios = [], []
    for _ in range(repeats):
        rates.append(_timed_rate(run, steps * num))
        if reference is not None:
            ratios.append(rates[-1] / _timed_rate(*reference))
    env.close()
    return statistics.median(rates), statistics.median(ratios) if ratios else math.nan


def bench_bank_steps(steps: int, repeats: int) -> tuple[float, float, float]:
    """One aircraft's bank step (microseconds) on the small UAS's suite and on the
    paper's, each on ``steps`` samples recorded from its env at trim, timed in
    alternation, and the median of the per-repeat cost ratios (small UAS over paper)."""
    from detectors.bank import UKFBank
    from detectors.inertial_bank import InertialBank

    runs = []
    inputs = np.zeros((1, 4))  # the surfaces held: no healthy increments, none suspect
    for sensors in ("small-uas", "paper"):
        env, action = _single_env(None, sensors)
        sim = env.unwrapped.sim  # type: ignore[attr-defined]
        start = sim.meas_sub[0, -1].copy()
        samples = []
        for _ in range(steps):
            env.step(action)
            samples.append(sim.meas_sub[:, 0].copy())
        base = env.unwrapped
        suite = base.sensors  # type: ignore[attr-defined]
        bank: InertialBank | UKFBank = (
            InertialBank(1, sim.dt, suite) if sensors != "paper"
            else UKFBank(1, sim.dt, suite.channel_values("noise")))

        def run(bank: InertialBank | UKFBank = bank, samples: list[np.ndarray] = samples,
                start: np.ndarray = start) -> None:
            bank.reset(0, start, np.zeros(2))
            for sample in samples:
                bank.step(sample, inputs)

        run()
        runs.append(run)
    costs: list[list[float]] = [[], []]
    for _ in range(repeats):
        for k, run in enumerate(runs):
            costs[k].append(1e6 / _timed_rate(run, steps))
    ratio = statistics.median(a / b for a, b in zip(*costs, strict=True))
    return statistics.median(costs[0]), statistics.median(costs[1]), ratio


def bench_simulator(num: int, steps: int, repeats: int) -> tuple[float, float]:
    """Aircraft-steps/s of the simulator: whole steps, and the compiled kernel alone.

    Moderate turbulence, paper-floating faults and sensor noise (26 normals per aircraft
    step). The kernel-alone figure times :meth:`Simulator.advance_reserved` within one
    noise block, so the generators' drawing of the normals is left out.
    """
    sim = Simulator(num, AerosondeParams(), ActuatorParams(), SensorSuite.paper(),
                    WindParams(turbulence="moderate"), dt=0.01)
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
    whole = _median_rate(run, steps * num, repeats)
    block = sim.sensor_noise.block
    kernel_rates = []
    for _ in range(repeats):
        for stream in (sim.fault_noise, sim.wind_noise, sim.sensor_noise):
            stream.reserve(block)  # a full block of rows for every aircraft
        start = time.perf_counter()
        for _ in range(block):
            sim.advance_reserved()
        kernel_rates.append(block * num / (time.perf_counter() - start))
    return whole, statistics.median(kernel_rates)


def memory_per_env(num: int) -> float:
    """Bytes allocated per environment by building and stepping the vector env + bank."""
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    env = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=num,
                                                faults="paper-floating"))
    obs, _ = env.reset(seed=0)
    env.step(np.tile(obs[0, 15:18], (num, 1)))
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    total = sum(s.size_diff for s in after.compare_to(before, "filename"))
    env.close()
    return total / num


def machine() -> dict[str, Any]:
    return {
        "python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__,
        "gymnasium": gym.__version__, "uasfault": uasfault_env.__version__,
        "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
        "numba_threads": numba.get_num_threads(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    parser.add_argument("--json", type=Path, default=Path("results/benchmark.json"))
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    # The two ratios to filterpy: three times the repeats, each a third as long for the
    # filterpy bank, so that their medians outlast a slow spell of a few seconds.
    paired = 3 * repeats
    scale = 0.2 if args.quick else 1.0
    f: dict[str, float] = {}
    f["env_step"] = bench_single(int(5000 * scale), repeats, None)
    filterpy_steps = int(100 * scale)
    filterpy = (_stepper(*_single_env("filterpy"), filterpy_steps), filterpy_steps)
    (f["env_bank_batched"], f["env_bank_filterpy"],
     f["ratio_single_batched_over_filterpy"]) = bench_single_engines(
        int(2000 * scale), filterpy, paired)
    for num in VECTOR_SIZES:
        # Whole blocks of the noise streams per repeat: every environment draws its next
        # block on the same step, so a shorter repeat would include that step or not.
        blocks = max(1, round(scale * 20_000 / num / BLOCK)) if num > 1 else 1
        steps = BLOCK * blocks if num > 1 else int(2000 * scale)
        f[f"vector_bank_{num}"], ratio = bench_vector(
            num, min(steps, 2000), paired if num == 1024 else repeats,
            filterpy if num == 1024 else None)
        f[f"us_per_env_step_{num}"] = 1e6 / f[f"vector_bank_{num}"]
        if num == 1024:
            f["ratio_1024_batched_over_filterpy"] = ratio
    f["simulator_1024"], f["simulator_kernel_1024"] = bench_simulator(
        1024, max(10, int(50 * scale)), repeats)
    f["ratio_cost_4096_over_256"] = f["us_per_env_step_4096"] / f["us_per_env_step_256"]
    f["memory_bytes_per_env"] = memory_per_env(4096)
    f["env_step_small_uas"], f["ratio_cost_small_uas_over_paper"] = bench_suites(
        int(5000 * scale), paired)
    for num in (256, 4096):
        steps = BLOCK * max(1, round(scale * 20_000 / num / BLOCK))
        f[f"vector_small_uas_{num}"], _ = bench_vector(num, steps, repeats,
                                                        sensors="small-uas")
    f["ratio_small_uas_cost_4096_over_256"] = (f["vector_small_uas_256"]
                                               / f["vector_small_uas_4096"])
    (f["bank_step_small_uas"], f["bank_step_paper"],
     f["ratio_bank_cost_small_uas_over_paper"]) = bench_bank_steps(int(2000 * scale), paired)
    blocks = max(1, round(scale * 20_000 / 1024 / BLOCK))
    f["vector_bank_small_uas_1024"], f["ratio_1024_small_uas_over_filterpy"] = bench_vector(
        1024, min(BLOCK * blocks, 2000), paired, filterpy, sensors="small-uas", detector=True)

    info = machine()
    print("machine: " + ", ".join(f"{k} {v}" for k, v in info.items()))
    print(f"| figure | median of {repeats} ({paired} for env_bank_*, vector_bank_1024 and "
          "their ratios) | target | verdict |")
    print("| --- | --- | --- | --- |")
    targets = {name: (value, higher) for name, value, higher in TARGETS}
    for name, value in f.items():
        verdict, goal = "", ""
        if name in targets:
            target, higher = targets[name]
            goal = f"{'>=' if higher else '<='} {target:,.4g}"
            met = value >= target if higher else value <= target
            ratio = value / target if higher else target / value
            verdict = "met" if met else f"MISSED by {1 / ratio:.2f}x"
        print(f"| {name} | {value:,.4g} | {goal} | {verdict} |")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"machine": info, "figures": f,
                                     "targets": {n: t for n, t, _ in TARGETS},
                                     "at_most": [n for n, _, higher in TARGETS if not higher]},
                                    indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
