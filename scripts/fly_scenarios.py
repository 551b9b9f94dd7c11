"""Fly the seed paper's two fault scenarios under the fault-blind PID autopilot.

Run: ``.venv/bin/python scripts/fly_scenarios.py [--seed 0] [--no-noise]
[--scenario NAME ...] [--duration 100] [--plot DIR]``

For each preset (``paper-floating``, ``paper-lock-in-place``, or those named by
``--scenario``, repeatable) it flies ``--duration`` seconds (default 100, the paper's runs)
at the paper's cruise and noise levels and prints, per fault window, what the surface did
against its command and how far the aircraft strayed from the cruise (a window that
starts after the flight's end is listed as not reached). ``--plot DIR`` also runs the UKF
bank on the measurements (it only watches: the flight is the same) and writes
``DIR/<scenario>.png`` per scenario, like the paper's Figs. 3 and 5: per surface the true,
healthy and commanded deflection, the detector's estimate with its +/-2 sigma band, the
true fault windows and the detector's flags shaded; then airspeed, altitude, roll and pitch.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import uasfault_env
from agents import PIDAutopilot
from detectors import UKFBankObservation
from detectors.figures import draw_surface, save, shade, subplots
from detectors.metrics import RunRecorder

SCENARIOS = ("paper-floating", "paper-lock-in-place")

EFFECTIVE = {"aileron": ("aileron_left", "aileron_right"),
             "elevator": ("elevator_left", "elevator_right")}


def fly(preset: str, seed: int, noise: bool, duration: float = 100.0,
        detector: bool = False) -> dict[str, np.ndarray]:
    """Fly one preset for ``duration`` seconds; return per-step time series (with
    ``detector``, also :class:`~detectors.metrics.RunRecorder`'s arrays of the UKF bank
    watching the flight)."""
    env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0", faults=preset,
                                                    noise=noise, duration=duration)
    if detector:
        env = UKFBankObservation(env)
    recorder = RunRecorder()
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=seed)
    pilot.reset(seed=seed)
    rows: dict[str, list[float]] = {k: [] for k in (
        "time", "aileron", "aileron_cmd", "elevator", "elevator_cmd", "airspeed", "altitude",
        "roll", "pitch", "aileron_fault", "elevator_fault")}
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
        rows["pitch"].append(ts["theta"])
        for surface, sides in EFFECTIVE.items():
            rows[f"{surface}_fault"].append(float(info["faults"][sides[0]] != "none"))
        if detector:
            recorder.add(info)
    env.close()
    if terminated:
        print(f"  terminated at t = {rows['time'][-1]:.2f} s: {info['termination']}")
    data = recorder.arrays() if detector else {}
    data.update({k: np.asarray(v) for k, v in rows.items()})
    return data


def figure(data: dict[str, np.ndarray], title: str, path: Path) -> None:
    """One scenario's figure (needs the detector's arrays, :func:`fly` with ``detector``)."""
    fig, axes = subplots(3, 2, figsize=(12, 8.5))
    t = data["time"]
    for j, (ax, s) in enumerate(zip(axes[0], EFFECTIVE, strict=True)):
        draw_surface(ax, t, data[s], data["hat"][:, j], data["flag"][:, j],
                     std=data["std"][:, j], healthy=data["healthy"][:, j],
                     command=data[f"{s}_cmd"], fault=data[f"{s}_fault"])
        ax.set_ylabel(f"{s} (deg)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    ref = uasfault_env.TaskParams()
    fault = (data["aileron_fault"] > 0) | (data["elevator_fault"] > 0)
    states = (("airspeed", "airspeed (m/s)", 1.0, ref.airspeed),
              ("altitude", "altitude (m)", 1.0, ref.altitude),
              ("roll", "roll (deg)", math.degrees(1.0), 0.0),
              ("pitch", "pitch (deg)", math.degrees(1.0), None))
    for ax, (name, label, scale, reference) in zip(axes[1:].ravel(), states, strict=True):
        shade(ax, t, fault, "0.6", 0.25, "Fault active")
        ax.plot(t, data[name] * scale, "k-", lw=1.0, label="True")
        if reference is not None:
            ax.axhline(reference, color="tab:green", ls="--", lw=0.8, label="Reference")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1, 0].legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("Time (s)")
    fig.suptitle(title)
    save(fig, path, rect=(0.0, 0.035, 1.0, 1.0))


def report(preset: str, seed: int, noise: bool, duration: float = 100.0,
           plot: Path | None = None) -> None:
    """Fly one preset, print its table and (with ``plot``, a folder) write its figure."""
    title = f"{preset} (seed {seed}, noise {'on' if noise else 'off'})"
    print(f"\n## {title}")
    data = fly(preset, seed, noise, duration, detector=plot is not None)
    t = data["time"]
    ref = uasfault_env.TaskParams()
    print("| surface | fault | window (s) | mean abs(true - cmd) (deg) | true range (deg) "
          "| max abs airspeed err (m/s) | max abs altitude err (m) | max abs roll (deg) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for fault in uasfault_env.preset(preset):
        inside = (t > fault.start) & (t <= (fault.end or math.inf))
        s = fault.surface
        if not inside.any():
            print(f"| {s} | {fault.kind} | [{fault.start:g}, {fault.end:g}] | not reached "
                  f"| | | | |")
            continue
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
    if plot is not None:
        path = plot / f"{preset}.png"
        figure(data, f"{title}: PID autopilot, UKF-bank detector watching", path)
        print(f"figure: {path}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; bad values exit with status 2 and a message naming the option."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-noise", action="store_true", help="switch sensor noise off")
    parser.add_argument("--scenario", action="append", choices=SCENARIOS, default=None,
                        help="fly only this preset (repeatable; default both)")
    parser.add_argument("--duration", type=float, default=100.0,
                        help="seconds of flight per scenario (default 100, the paper's)")
    parser.add_argument("--plot", type=Path, default=None, metavar="DIR",
                        help="also write DIR/<scenario>.png per scenario (created if missing)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0.0):
        parser.error(f"--duration must be a finite number of seconds > 0, got {args.duration}")
    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        parser.error(f"--plot must be a directory (one PNG per scenario is written in it); "
                     f"{str(args.plot)!r} is a file")
    return args


def main(argv: list[str] | None = None) -> None:
    """Fly the scenarios the command line asks for (see the module docstring)."""
    args = parse_args(argv)
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)
    for preset in args.scenario or SCENARIOS:
        report(preset, args.seed, not args.no_noise, args.duration, args.plot)


if __name__ == "__main__":
    main()
