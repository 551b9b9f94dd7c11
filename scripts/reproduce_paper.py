"""Reproduce (and beat) the seed paper's figures and Table I.

Run: ``.venv/bin/python scripts/reproduce_paper.py [--seed 0] [--out results/paper]
[--integrator heun|euler|rk4] [--engine batched|filterpy]``

Flies the two paper scenarios (``paper-floating``, ``paper-lock-in-place``) for 100 s at the
paper's noise levels under the fault-blind PID autopilot, with the UKF bank running on the
measurements. Writes Figures 3-6 as PNG (true vs estimated surfaces; measured, true and
estimated states), prints Table I beside the paper's values (the spread of the estimation
error and of the estimates, since the paper does not say which it reports), the
detection and estimation delays, and each target of the detector issue with its verdict.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import uasfault_env  # noqa: F401  (registers the env)
from agents import PIDAutopilot
from detectors import BankParams, UKFBankObservation
from detectors.figures import draw_surface, save, subplots
from detectors.metrics import STATES, RunRecorder, evaluate

SCENARIOS = {"paper-floating": ("FL", 3, 4), "paper-lock-in-place": ("LIP", 5, 6)}
#: Table I of Yang et al. (2013): std of the estimated states (floating, lock-in-place).
PAPER_TABLE = {"u": (0.0646, 0.1203), "v": (0.0412, 0.0674), "w": (0.3634, 0.5068),
               "p": (0.6892, 1.1382), "q": (5.0234, 2.8900), "r": (0.7236, 1.1959),
               "phi": (0.9348, 1.0170), "theta": (0.9610, 1.5909)}
PAPER_DELAY = {"paper-floating": 0.6, "paper-lock-in-place": 0.7}
UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "deg/s", "q": "deg/s", "r": "deg/s",
         "phi": "deg", "theta": "deg"}
NOISE = {"u": 0.3, "v": 0.3, "w": 1.2, "p": 0.1, "q": 0.1, "r": 0.1, "phi": 0.1, "theta": 0.1}


def fly(preset: str, seed: int, bank: BankParams, engine: str) -> dict[str, np.ndarray]:
    """Fly one scenario for 100 s; return the recorded arrays."""
    env = UKFBankObservation(gym.make("UASFault-v0", faults=preset), engine=engine,
                             bank_params=bank)
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=seed)
    pilot.reset(seed=seed)
    recorder = RunRecorder()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(pilot.act(obs, info))
        recorder.add(info)
    if terminated:
        print(f"  {preset}: terminated at {info['time']:.2f} s ({info['termination']})")
    return recorder.arrays()


def _to_display(name: str, values: np.ndarray) -> np.ndarray:
    return values if UNITS[name] == "m/s" else np.degrees(values)


def figure_surfaces(data: dict[str, np.ndarray], label: str, number: int, path: Path) -> None:
    """The paper's Fig. 3 or 5: true and estimated surfaces, the detector's flags."""
    fig, axes = subplots(2, 1, figsize=(9, 5.5))
    t = data["time"]
    for j, (ax, name) in enumerate(zip(axes[:, 0], ("Ail. (deg)", "Ele. (deg)"), strict=True)):
        draw_surface(ax, t, data["true"][:, j], data["hat"][:, j], data["flag"][:, j])
        ax.set_ylabel(name)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[1, 0].set_xlabel("Time (s)")
    fig.suptitle(f"Fig. {number}. Actuator fault detection for {label} faults")
    save(fig, path)


def figure_states(data: dict[str, np.ndarray], label: str, number: int, path: Path) -> None:
    """The paper's Fig. 4 or 6: measured, true and estimated states."""
    fig, axes = subplots(4, 2, figsize=(11, 9))
    t = data["time"]
    for k, (ax, name) in enumerate(zip(axes.T.ravel(), STATES, strict=True)):
        ax.plot(t, _to_display(name, data["x_meas"][:, k]), color="0.75", lw=0.5,
                label="measured")
        ax.plot(t, _to_display(name, data["x_true"][:, k]), "k-", lw=1.0, label="true")
        ax.plot(t, _to_display(name, data["x_hat"][:, k]), "r--", lw=0.8, label="UKF")
        ax.set_ylabel(f"{name} ({UNITS[name]})")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("Time (s)")
    fig.suptitle(f"Fig. {number}. Estimate of states, {label} faults")
    save(fig, path)


def print_table(results: dict[str, dict[str, Any]]) -> None:
    print("\nTable I. Standard deviations of the estimated states (paper) beside ours:")
    print("spread of the estimation error (err) and of the estimates themselves (est).")
    print("| state | unit | paper FL | ours FL err | ours FL est | paper LIP | ours LIP err "
          "| ours LIP est | sensor noise |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for s in STATES:
        scale = 1.0 if UNITS[s] == "m/s" else 180.0 / math.pi
        fl, lip = (results[p]["states"][s] for p in SCENARIOS)
        print(f"| {s} | {UNITS[s]} | {PAPER_TABLE[s][0]:.4f} | {fl['error_std'] * scale:.4f} "
              f"| {fl['estimate_std'] * scale:.4f} | {PAPER_TABLE[s][1]:.4f} "
              f"| {lip['error_std'] * scale:.4f} | {lip['estimate_std'] * scale:.4f} "
              f"| {NOISE[s]} |")


def print_delays(results: dict[str, dict[str, Any]]) -> None:
    print("\nDelays and detection (per scenario and actuator):")
    print("| scenario | actuator | estimation delay (s) | paper (s) | detection delays (s) "
          "| missed | false alarms | kind accuracy | RMS error in fault (deg) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for preset, m in results.items():
        for a in ("aileron", "elevator"):
            d = m[a]
            delays = ", ".join(f"{x:.2f}" for x in d["detection_delays"])
            print(f"| {preset} | {a} | {d['estimation_delay']:.2f} | {PAPER_DELAY[preset]} "
                  f"| {delays} | {d['missed']} | {d['false_alarms']} "
                  f"| {d['kind_accuracy']:.2f} | {math.degrees(d['rms_error_faulty']):.3f} |")
    for preset, m in results.items():
        print(f"initial transient, {preset}: {m['initial_transient']:.2f} s (paper: about 5 s)")


def print_targets(results: dict[str, dict[str, Any]]) -> bool:
    checks = []
    for preset, m in results.items():
        checks.append((f"{preset}: initial transient < 1 s", m["initial_transient"] < 1.0))
        for a in ("aileron", "elevator"):
            d = m[a]
            checks += [
                (f"{preset} {a}: estimation delay < 0.1 s", d["estimation_delay"] < 0.1),
                (f"{preset} {a}: detection delay < 0.2 s, none missed",
                 d["missed"] == 0 and d["max_detection_delay"] < 0.2),
                (f"{preset} {a}: no false alarm", d["false_alarms"] == 0),
                (f"{preset} {a}: RMS error in fault < 0.3 deg",
                 math.degrees(d["rms_error_faulty"]) < 0.3),
            ]
        for s in STATES:
            scale = 1.0 if UNITS[s] == "m/s" else 180.0 / math.pi
            checks.append((f"{preset} {s}: error below its sensor noise",
                           m["states"][s]["error_std"] * scale < NOISE[s]))
    print("\nTargets:")
    for name, ok in checks:
        print(f"  [{'met' if ok else 'MISSED'}] {name}")
    return all(ok for _, ok in checks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/paper"))
    parser.add_argument("--integrator", default="heun", choices=("heun", "euler", "rk4"),
                        help="process-model discretisation (the paper uses euler)")
    parser.add_argument("--engine", default="batched", choices=("batched", "filterpy"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    bank = BankParams(integrator=args.integrator)
    results = {}
    for preset, (label, fig_surface, fig_states) in SCENARIOS.items():
        data = fly(preset, args.seed, bank, args.engine)
        results[preset] = evaluate(data)
        name = preset.removeprefix("paper-")
        figure_surfaces(data, label, fig_surface, args.out / f"fig{fig_surface}_{name}.png")
        figure_states(data, label, fig_states, args.out / f"fig{fig_states}_{name}_states.png")
    print(f"Seed {args.seed}, integrator {args.integrator}, engine {args.engine}; "
          f"figures in {args.out}/")
    print_table(results)
    print_delays(results)
    all_met = print_targets(results)
    print(f"\nall targets met: {all_met}")


if __name__ == "__main__":
    main()
