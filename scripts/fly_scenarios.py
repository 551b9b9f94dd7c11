"""Fly the seed paper's two fault scenarios under the fault-blind PID autopilot.

Run: ``.venv/bin/python scripts/fly_scenarios.py [--seed 0] [--no-noise]``

For each preset (``paper-floating``, ``paper-lock-in-place``) it flies 100 s at the
paper's cruise and noise levels and prints, per fault window, what the surface did
against its command and how far the aircraft strayed from the cruise.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import uasfault_env
from agents import PIDAutopilot

EFFECTIVE = {"aileron": ("aileron_left", "aileron_right"),
             "elevator": ("elevator_left", "elevator_right")}


def fly(preset: str, seed: int, noise: bool) -> dict[str, np.ndarray]:
    """Fly one preset for 100 s; return per-step time series."""
    env = gym.make("UASFault-v0", faults=preset, noise=noise)
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=seed)
    pilot.reset(seed=seed)
    rows: dict[str, list[float]] = {k: [] for k in (
        "time", "aileron", "aileron_cmd", "elevator", "elevator_cmd", "airspeed", "altitude",
        "roll", "aileron_fault", "elevator_fault")}
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(pilot.act(obs, info))
        act, ts = info["actuators"], info["true_state"]
        rows["time"].append(info["time"])
        for name in ("aileron", "aileron_cmd", "elevator", "elevator_cmd"):
            rows[name].append(act[name])
        rows["airspeed"].append(ts["airspeed"])
        rows["altitude"].append(-ts["down"])
        rows["roll"].append(ts["phi"])
        for surface, sides in EFFECTIVE.items():
            rows[f"{surface}_fault"].append(float(info["faults"][sides[0]] != "none"))
    env.close()
    if terminated:
        print(f"  terminated at t = {rows['time'][-1]:.2f} s: {info['termination']}")
    return {k: np.asarray(v) for k, v in rows.items()}


def report(preset: str, seed: int, noise: bool) -> None:
    print(f"\n## {preset} (seed {seed}, noise {'on' if noise else 'off'})")
    data = fly(preset, seed, noise)
    t = data["time"]
    ref = uasfault_env.TaskParams()
    print("| surface | fault | window (s) | mean abs(true - cmd) (deg) | true range (deg) "
          "| max abs airspeed err (m/s) | max abs altitude err (m) | max abs roll (deg) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for fault in uasfault_env.preset(preset):
        inside = (t > fault.start) & (t <= (fault.end or math.inf))
        s = fault.surface
        gap = np.degrees(np.abs(data[s][inside] - data[f"{s}_cmd"][inside]))
        true = np.degrees(data[s][inside])
        print(f"| {s} | {fault.kind} | [{fault.start:g}, {fault.end:g}] | {gap.mean():.2f} | "
              f"{true.min():+.1f} .. {true.max():+.1f} "
              f"| {np.abs(data['airspeed'][inside] - ref.airspeed).max():.2f} "
              f"| {np.abs(data['altitude'][inside] - ref.altitude).max():.1f} "
              f"| {np.degrees(np.abs(data['roll'][inside])).max():.1f} |")
    healthy = (data["aileron_fault"] == 0) & (data["elevator_fault"] == 0)
    print(f"flew {t[-1]:.1f} s; outside fault windows: max abs airspeed error "
          f"{np.abs(data['airspeed'][healthy] - ref.airspeed).max():.2f} m/s, "
          f"max abs altitude error "
          f"{np.abs(data['altitude'][healthy] - ref.altitude).max():.1f} m")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-noise", action="store_true", help="switch sensor noise off")
    args = parser.parse_args()
    for preset in ("paper-floating", "paper-lock-in-place"):
        report(preset, args.seed, not args.no_noise)


if __name__ == "__main__":
    main()
