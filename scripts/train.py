"""Train a Stable-Baselines3 PPO or SAC policy to fly ``UASFault-v0`` through faults.

The training environment is the native vector environment
(``gym.make_vec("UASFault-v0", num_envs=N)``), optionally wrapped in the UKF-bank detector
(:class:`detectors.UKFBankVectorObservation`, 8 entries appended to the observation) and in
residual actions on a PID or fault-tolerant PID base (:class:`agents.residual.
ResidualPIDVectorAction`, ``--base``; ``--gate``: the residual acts only while the detector
flags a fault, ``--gate-kinds``: only faults of these kinds or not yet named,
``--gate-surfaces``: only faults of these effective surfaces, ``--gate-exclusive``: none
while another fault is flagged; :mod:`agents.gate`), then adapted to
SB3 (:class:`agents.sb3_vec.SB3VecEnv`), monitored (``VecMonitor``) and normalised
(``VecNormalize``: observations, and rewards for training only). PPO typically runs 8-16
environments; SAC, off-policy with one gradient step per vector step, 1-4.

Training episodes are ``--episode-seconds`` long (``max_episode_steps``); with
``--faults train`` (the training suite's sampler, :func:`agents.suites.train_sampler`:
every target, kind and size of the validation and test suites) or ``--faults random``
(the env's default sampler) the onsets are drawn in ``[1, T - 5]`` s, so that faults
happen inside the episode with at least 5 s left to fly them. ``--wind`` (the env's
``wind``; ``--turbulence``, its old name, is deprecated) takes one turbulence level or a
list cycled over the environments, ``--plant-uncertainty`` a relative spread
of every episode's plant, ``--p-permanent`` the share of faults that last to the
episode's end (the sampler's 0.5 by default), ``--kinds`` the kinds drawn (a kind listed
twice is drawn twice as often), ``--surfaces`` the targets drawn (the same way), ``--task
FIELD=NUMBER`` a field of the training env's :class:`~uasfault_env.task.TaskParams`
(reward shaping: evaluation keeps the default task);
the training suite's conditions are
``--faults train --wind none,moderate --plant-uncertainty 0.1``.

Written to ``--out DIR`` at the end, together: ``model.zip`` (the SB3 model),
``vecnormalize.pkl`` (the ``VecNormalize`` statistics) and ``config.json`` (the exact
configuration: arguments, environment and hyper-parameters, library versions, command
line, wall-clock time, final episode rewards). :meth:`agents.sb3_policy.SB3Policy.load`
reads the three. Logs go to ``--log-dir`` (default ``DIR/logs``): TensorBoard
(``tb/``), ``monitor.csv`` (every training episode's return and length) and
``checkpoints/`` (model and statistics every ``--checkpoint-every`` steps).

Output. On stderr: a one-line warning when the run is too short to finish an episode in
each environment (e.g. 30,000 steps over 16 environments of 30 s episodes: one episode
each needs 48,000) or to reach its first checkpoint; the first finished episode's return
and length as soon as it ends; progress, SB3's bar on a terminal and, on a stream that is
not one (a redirected log), a line at every 10 % of the steps with the recent episodes'
mean return and length (``--no-progress``: none); the final line on stdout. ``-v``
(``--verbose``) adds SB3's table of training figures every rollout, ``-vv`` its debug
messages too.

Reproducibility: ``--seed`` seeds SB3 (Python, NumPy, torch) and the environments
(environment i gets ``seed + i``, continued across resets). torch runs on the CPU with
``--torch-threads`` threads (default 1): with one thread the same command gives the same
model on the same machine and library versions; more threads may change the last bits
of reductions and so the trajectory of training.

Campaigns over seeds: ``--seeds 0-4`` trains each seed with the same command into
``OUT/seed-K`` (each directory as above), sequentially, in ``--workers`` processes, or with
``--backend ray`` as Ray tasks (an embedded local Ray of ``--workers`` CPUs, or the cluster
at ``--address``; the ``cluster`` extra). A seed's model does not depend on the backend.
``OUT/summary.json`` lists the seeds, their wall times and returns; ``--evaluate SUITE``
adds each seed's flights on SUITE (``OUT/seed-K/evaluation-SUITE.json``) and the mean and
95 % bootstrap interval over the seeds of recoverable survival, tracking error and the
paired tracking difference to the ``FaultTolerantPID`` (:mod:`agents.statistics`).

Hyper-parameters live in :class:`PPOHyper` and :class:`SACHyper`, apart from the
environment's parameters; ``--set key=value`` overrides one (repeatable), e.g.
``--set n_steps=128 --set net_arch=32,32``.

Examples. The campaign of the recommended shipped policy,
``agents/policies/ppo_aileron_gated_ftpid`` (recipe GSXUE: five seeds; its gate narrowed
to hard-overs and locks of the aileron, exclusive, by ``scripts/regate.py`` and evaluated
on ``validation``; ``scripts/ship_policy.py runs/GSXUE-KLAX --name NAME`` ships the seed
chosen there; with ``log_std_init=-0.5``, recipe GSXU; that on the ``FaultTolerantPID`` before
its unloading bank, commit 7abf584, was recipe GSXC, of
``agents/policies/ppo_kind_gated_ftpid``, narrowed with ``--gate-kinds
hard_over,lock_in_place`` alone; without ``--surfaces $TARGETS``, recipe GSX, that of
``agents/policies/ppo_gated_ftpid``)::

    KINDS=hard_over,hard_over,hard_over,hard_over,lock_in_place,floating
    KINDS=$KINDS,loss_of_effectiveness,bias  # hard-overs drawn four times as often
    TARGETS=aileron,aileron_left,aileron_left,aileron_right,aileron_right
    TARGETS=$TARGETS,elevator,elevator,elevator,elevator_left,elevator_right
    python scripts/train.py --detector --base ftpid --gate --algo ppo --action residual \\
        --residual-scale 1.0,0.1,1.0 --episode-seconds 30 --faults train \\
        --wind none,moderate --plant-uncertainty 0.1 --p-permanent 1 --kinds $KINDS \\
        --surfaces $TARGETS --set gamma=0.998 --set log_std_init=0.0 \\
        --timesteps 1500000 --num-envs 16 --seeds 0-4 --workers 2 --evaluate validation \\
        --out runs/GSXUE
    python scripts/regate.py runs/GSXUE --gate-kinds hard_over,lock_in_place \\
        --gate-surfaces aileron --gate-exclusive --evaluate validation --out runs/GSXUE-KLAX

The command of the earlier ``agents/policies/ppo_residual_ftpid`` (``--no-detector --base
pid`` trains its detector-free twin ``agents/policies/ppo_residual_pid_blind``)::

    python scripts/train.py --algo ppo --action residual --detector --base ftpid \\
        --residual-scale 0.1 --faults random --wind none --num-envs 16 \\
        --timesteps 3000000 --episode-seconds 100 --set gamma=0.998 \\
        --set log_std_init=-1.5 --checkpoint-every 1000000 --out runs/ftA
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import datetime
import json
import math
import platform
import shlex
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

import uasfault_env
from agents.campaign import BACKENDS, make_executor
from agents.gate import FaultGate, gate_config, gate_from_config, named_gate
from agents.residual import (
    BASES,
    RESIDUAL_SCALE,
    ResidualPIDVectorAction,
    ResidualScale,
    check_residual_scale,
)
from agents.sb3_vec import SB3VecEnv
from agents.suites import TARGETS, TRAIN_PLANT_UNCERTAINTY, TRAIN_TURBULENCE, train_sampler
from agents.vector_evaluation import evaluate_seeds
from detectors import UKFBankVectorObservation
from detectors.wrappers import ACTUATORS
from uasfault_env.config import check_plant_uncertainty
from uasfault_env.faults import FAULT_KINDS, PRESETS, SURFACES, FaultSampler
from uasfault_env.sensors import PRESETS as SENSOR_PRESETS
from uasfault_env.task import TaskParams
from uasfault_env.wind import TURBULENCE_LEVELS

ALGOS = ("ppo", "sac")
ACTIONS = ("direct", "residual")
DT = 0.01  #: the environment's step at its defaults, s
#: Version of the config.json layout (read by agents.sb3_policy).
CONFIG_FORMAT = 1


@dataclasses.dataclass(frozen=True)
class PPOHyper:
    """PPO hyper-parameters (SB3 names). ``n_steps`` is per environment."""

    learning_rate: float = 3e-4
    n_steps: int = 256
    batch_size: int = 512
    n_epochs: int = 10
    gamma: float = 0.995  #: 2 s horizon at 100 Hz
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    #: log std of the Gaussian policy at start: -1 (std 0.37) keeps early residuals small.
    log_std_init: float = -1.0
    #: generalised state-dependent exploration (gSDE): noise that is a function of the
    #: state, held for ``sde_sample_freq`` steps (-1: a rollout), instead of white noise
    #: per step; ``log_std_init`` is then the log std of the noise function's weights.
    use_sde: bool = False
    sde_sample_freq: int = -1


@dataclasses.dataclass(frozen=True)
class SACHyper:
    """SAC hyper-parameters (SB3 names)."""

    learning_rate: float = 3e-4
    buffer_size: int = 300_000
    learning_starts: int = 5_000
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.995
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str = "auto"
    net_arch: tuple[int, ...] = (64, 64)
    log_std_init: float = -3.0


Hyper = PPOHyper | SACHyper
_POLICY_KEYS = ("net_arch", "log_std_init")


def parse_overrides(cls: type[PPOHyper] | type[SACHyper], items: Sequence[str]) -> Hyper:
    """Default hyper-parameters of ``cls`` with ``key=value`` overrides, typed by field."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    defaults = cls()
    values: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE with KEY one of "
                             f"{sorted(fields)} ({cls.__name__})")
        current = getattr(defaults, key)
        try:
            if isinstance(current, tuple):
                values[key] = tuple(int(v) for v in raw.split(",") if v)
            elif isinstance(current, bool):
                values[key] = raw.lower() in ("1", "true", "yes")
            elif isinstance(current, int):
                values[key] = int(raw)
            elif isinstance(current, float):
                values[key] = float(raw)
            else:
                values[key] = raw
        except ValueError:
            raise ValueError(f"--set {item!r}: {raw!r} is not a valid "
                             f"{type(current).__name__}") from None
    return cls(**values)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description="Train PPO or SAC on UASFault-v0 (see the module docstring).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--algo", choices=ALGOS, default="ppo")
    parser.add_argument("--detector", action=argparse.BooleanOptionalAction, default=False,
                        help="append the UKF-bank detector's 8 outputs to the observation")
    parser.add_argument("--action", choices=ACTIONS, default="residual",
                        help="direct: the policy's action is the env's; residual: added to "
                             "the PID autopilot's")
    parser.add_argument("--base", choices=BASES, default="pid",
                        help="the residual's base autopilot: pid (fault-blind) or ftpid "
                             "(fault-tolerant; needs --detector)")
    parser.add_argument("--residual-scale", type=_scale, default=RESIDUAL_SCALE,
                        metavar="S | A,E,T",
                        help="authority of the residual (normalised action units): one "
                             "number, or one per channel (aileron, elevator, throttle)")
    parser.add_argument("--gate", action=argparse.BooleanOptionalAction, default=False,
                        help="the fault gate: the residual acts only while the detector "
                             "flags a fault (needs --detector)")
    parser.add_argument("--gate-kinds", type=_kinds, default=None, metavar="KIND[,KIND...]",
                        help="with --gate: the fault kinds the gate opens for (while the "
                             "detector has not named a kind, it is open); default: any")
    parser.add_argument("--gate-surfaces", type=_gate_surfaces, default=None,
                        metavar="SURFACE[,SURFACE]",
                        help="with --gate: the effective surfaces (aileron, elevator) whose "
                             "faults open the gate; default: both")
    parser.add_argument("--gate-exclusive", action=argparse.BooleanOptionalAction,
                        default=False,
                        help="with --gate-kinds or --gate-surfaces: the gate shuts while the "
                             "detector flags a fault it does not admit, even beside one it "
                             "does")
    parser.add_argument("--faults", default="random",
                        help="train (the training suite's sampler, agents.suites."
                             "train_sampler: every target, kind and size of the suites) | "
                             f"random (the env's default sampler) | none | a preset: "
                             f"{', '.join(sorted(PRESETS))}")
    parser.add_argument("--wind", type=_levels, default=None, metavar="LEVEL[,LEVEL...]",
                        help=f"the env's wind: a turbulence level, one of "
                             f"{', '.join(TURBULENCE_LEVELS)} (default none); a list is "
                             "cycled over the environments (env i flies entry i mod k); "
                             "the training suite's: " + ",".join(TRAIN_TURBULENCE))
    parser.add_argument("--turbulence", dest="turbulence_deprecated", type=_levels,
                        default=None, metavar="LEVEL[,LEVEL...]",
                        help="deprecated (removed in the next release): --wind")
    parser.add_argument("--p-permanent", type=float, default=None,
                        help="with --faults train or random: the probability that a fault "
                             "lasts to the episode's end (default: the sampler's, 0.5; the "
                             "validation and test suites' faults are all permanent)")
    parser.add_argument("--kinds", type=_kinds, default=None, metavar="KIND[,KIND...]",
                        help="with --faults train or random: the fault kinds drawn, uniformly "
                             "over the list, so that a kind listed k times is drawn k times "
                             f"as often (default: the sampler's, {','.join(FAULT_KINDS)})")
    parser.add_argument("--surfaces", type=_surfaces, default=None, metavar="SURFACE[,...]",
                        help="with --faults train or random: the fault targets drawn, "
                             "uniformly over the list, so that a target listed k times is "
                             "drawn k times as often (default: the sampler's; --faults "
                             f"train: {','.join(TARGETS)})")
    parser.add_argument("--sensors", choices=list(SENSOR_PRESETS), default="paper",
                        help="the sensor suite flown (default paper; the detector flies "
                             "only paper yet)")
    parser.add_argument("--plant-uncertainty", type=float, default=0.0,
                        help="relative spread of each episode's plant (0: nominal); the "
                             f"training suite's: {TRAIN_PLANT_UNCERTAINTY}")
    parser.add_argument("--num-envs", type=int, default=None,
                        help="parallel environments (default: 16 for PPO, 2 for SAC)")
    parser.add_argument("--timesteps", type=int, default=300_000,
                        help="environment steps in total (all environments)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episode-seconds", type=float, default=30.0,
                        help="training episode length, s")
    parser.add_argument("--out", type=Path, required=True,
                        help="directory for model.zip, vecnormalize.pkl, config.json")
    parser.add_argument("--log-dir", type=Path, default=None,
                        help="TensorBoard, monitor and checkpoints (default: OUT/logs)")
    parser.add_argument("--checkpoint-every", type=int, default=50_000,
                        help="environment steps between checkpoints (0: none)")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="show progress on stderr: SB3's progress bar on a terminal, a "
                             "line every 10 %% of the steps otherwise (a redirected log)")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more output: -v adds SB3's table of training figures every "
                             "rollout (stdout), -vv SB3's debug messages too; at 0, "
                             "warnings, progress, the first finished episode and the "
                             "final line")
    parser.add_argument("--task", dest="task", action="append", default=[],
                        type=_task_item, metavar="FIELD=NUMBER",
                        help="override a field of the training env's TaskParams (reward "
                             "weights and scales, references, envelope), e.g. s_airspeed=1.5; "
                             "evaluation keeps the default task")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a hyper-parameter")
    parser.add_argument("--seeds", default=None, metavar="0-4",
                        help="a campaign: train each seed into OUT/seed-K (instead of --seed)"
                             " and write OUT/summary.json")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where the seeds of --seeds train: local (--workers processes)"
                             " or ray (an embedded local Ray of --workers CPUs, or "
                             "--address)")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes (local) or CPUs of an embedded Ray, for --seeds")
    parser.add_argument("--address", default=None, help="a Ray cluster to join")
    parser.add_argument("--evaluate", default=None, metavar="SUITE",
                        help="after --seeds: fly every seed and the FaultTolerantPID on "
                             "SUITE (e.g. validation) and add the bootstrap report over the "
                             "seeds to summary.json")
    return parser


def _names(text: str, allowed: Sequence[str], what: str) -> tuple[str, ...]:
    """Comma-separated names, each one of ``allowed`` (``what`` names them in the error)."""
    names = tuple(t.strip() for t in text.split(","))
    bad = [t for t in names if t not in allowed]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown {what}(s) {bad}; allowed: "
                                         f"{', '.join(allowed)}")
    return names


def _levels(text: str) -> tuple[str, ...]:
    """``--wind``: comma-separated turbulence levels."""
    return _names(text, TURBULENCE_LEVELS, "level")


def _kinds(text: str) -> tuple[str, ...]:
    """``--kinds``: comma-separated fault kinds (repeats weight a kind)."""
    return _names(text, FAULT_KINDS, "kind")


def _surfaces(text: str) -> tuple[str, ...]:
    """``--surfaces``: comma-separated fault targets (repeats weight a target)."""
    return _names(text, SURFACES, "surface")


def _gate_surfaces(text: str) -> tuple[str, ...]:
    """``--gate-surfaces``: comma-separated effective surfaces."""
    return _names(text, ACTUATORS, "effective surface")


def _task_item(text: str) -> tuple[str, float]:
    """``--task``: FIELD=NUMBER for a field of :class:`uasfault_env.task.TaskParams`."""
    names = [f.name for f in dataclasses.fields(TaskParams)]
    field, sep, value = text.partition("=")
    if not sep or field not in names:
        raise argparse.ArgumentTypeError(f"expected FIELD=NUMBER with FIELD one of "
                                         f"{', '.join(names)}, got {text!r}")
    try:
        return field, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{field}: {value!r} is not a number") from None


def training_task(items: Sequence[tuple[str, float]]) -> TaskParams:
    """The training env's task: the defaults with ``items`` (``--task``) replaced; raises
    ``ValueError`` (naming the field) when TaskParams refuses a value."""
    return TaskParams(**dict(items))


def _scale(text: str) -> ResidualScale:
    """``--residual-scale``: one number, or three comma-separated (aileron, elevator,
    throttle)."""
    try:
        parts = [float(t) for t in text.split(",")]
        return check_residual_scale(parts[0] if len(parts) == 1 else parts)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _scale_json(scale: ResidualScale) -> float | list[float]:
    """A residual scale as JSON (a number, or a list of three)."""
    return scale if isinstance(scale, float) else list(scale)


def wind_levels(args: argparse.Namespace) -> tuple[str, ...]:
    """The turbulence levels of ``--wind`` (or of the deprecated ``--turbulence``; none
    given: ``("none",)``)."""
    levels = args.wind if args.wind is not None else args.turbulence_deprecated
    return tuple(levels) if levels is not None else ("none",)


def validate(args: argparse.Namespace) -> None:
    """Raise ``ValueError`` on inconsistent arguments (argparse checks the choices); a
    ``DeprecationWarning`` for ``--turbulence`` (``--wind``'s old name)."""
    if args.turbulence_deprecated is not None:
        if args.wind is not None:
            raise ValueError("--turbulence is the old name of --wind: give --wind only")
        warnings.warn("train.py --turbulence is deprecated and will be removed in the next "
                      "release: use --wind (the env's keyword)", DeprecationWarning,
                      stacklevel=2)
    if args.faults not in ("train", "random", "none", *PRESETS):
        raise ValueError(f"--faults must be train, random, none or one of "
                         f"{sorted(PRESETS)}, got {args.faults!r}")
    for flag, value in (("--p-permanent", args.p_permanent), ("--kinds", args.kinds),
                        ("--surfaces", args.surfaces)):
        if value is not None and args.faults not in ("train", "random"):
            raise ValueError(f"{flag} applies to --faults train or random, not "
                             f"{args.faults!r}")
    if args.p_permanent is not None:
        if not 0.0 <= args.p_permanent <= 1.0:
            raise ValueError(f"--p-permanent must be a probability in [0, 1], got "
                             f"{args.p_permanent}")
    training_task(args.task)
    try:  # the env's rule, as a scenario's (agents.suites.Scenario)
        check_plant_uncertainty(args.plant_uncertainty)
    except ValueError as err:
        raise ValueError(f"--plant-uncertainty {args.plant_uncertainty}: {err}") from None
    if args.num_envs is not None and args.num_envs < 1:
        raise ValueError(f"--num-envs must be >= 1, got {args.num_envs}")
    if args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    if not args.episode_seconds > 0.0:
        raise ValueError(f"--episode-seconds must be > 0, got {args.episode_seconds}")
    if args.faults in ("train", "random") and args.episode_seconds <= 6.0:
        raise ValueError(f"--faults {args.faults} needs --episode-seconds > 6 (onsets in "
                         f"[1, T - 5] s)")
    if args.torch_threads < 1:
        raise ValueError(f"--torch-threads must be >= 1, got {args.torch_threads}")
    if args.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    check_residual_scale(args.residual_scale)
    if args.action == "residual" and args.base == "ftpid" and not args.detector:
        raise ValueError("--base ftpid reads the detector's outputs: add --detector")
    if args.gate and not (args.action == "residual" and args.detector):
        raise ValueError("--gate reads the detector's flags for a residual: add --detector "
                         "and --action residual")
    fault_gate(args)


def fault_gate(args: argparse.Namespace) -> FaultGate | None:
    """The fault gate of ``--gate``, ``--gate-kinds``, ``--gate-surfaces`` and
    ``--gate-exclusive`` (None without ``--gate``); ``ValueError`` naming the flag when one
    narrows the gate without ``--gate`` or is invalid."""
    narrowing = {"--gate-kinds": args.gate_kinds, "--gate-surfaces": args.gate_surfaces,
                 "--gate-exclusive": args.gate_exclusive or None}
    if not args.gate:
        for flag, value in narrowing.items():
            if value is not None:
                raise ValueError(f"{flag} narrows the fault gate: add --gate")
        return None
    return named_gate(args.gate_kinds, args.gate_surfaces, bool(args.gate_exclusive),
                      {key: f"--gate-{key}" for key in ("kinds", "surfaces", "exclusive")})


def env_config(args: argparse.Namespace, num_envs: int) -> dict[str, Any]:
    """The environment part of the configuration (JSON-serialisable)."""
    steps = max(1, round(args.episode_seconds / DT))
    sampler: dict[str, Any] | None = None
    drawn: FaultSampler | None = None
    if args.faults == "train":
        drawn = train_sampler(args.episode_seconds)
    elif args.faults == "random":
        drawn = FaultSampler(onset_range=(1.0, args.episode_seconds - 5.0))
    if drawn is not None:
        if args.p_permanent is not None:
            drawn = dataclasses.replace(drawn, p_permanent=float(args.p_permanent))
        if args.kinds is not None:
            drawn = dataclasses.replace(drawn, kinds=tuple(args.kinds))
        if args.surfaces is not None:
            drawn = dataclasses.replace(drawn, surfaces=tuple(args.surfaces))
        sampler = dataclasses.asdict(drawn)
    levels = list(wind_levels(args))
    return {
        "id": "UASFault-v0",
        "num_envs": num_envs,
        "action_mode": "effective",
        "faults": "random" if args.faults == "train" else args.faults,
        "fault_sampler": args.faults if sampler is not None else None,
        "wind": levels[0] if len(levels) == 1 else levels,
        "plant_uncertainty": float(args.plant_uncertainty),
        "sensors": args.sensors,
        "duration": float(args.episode_seconds),
        "max_episode_steps": steps,
        "sampler": sampler,
        "detector": bool(args.detector),
        "action": args.action,
        "residual_scale": (_scale_json(args.residual_scale) if args.action == "residual"
                           else None),
        "base": args.base if args.action == "residual" else None,
        **gate_config(fault_gate(args)),
        "task": dict(args.task),
    }


def make_training_env(env_cfg: dict[str, Any], gamma: float, log_dir: Path) -> VecNormalize:
    """The training pipeline: vector env -> [detector] -> [residual] -> SB3 -> monitor ->
    normalisation."""
    # "turbulence": the key of configs written before it was "wind"
    n, levels = env_cfg["num_envs"], env_cfg.get("wind", env_cfg.get("turbulence", "none"))
    wind = levels if isinstance(levels, str) else [levels[i % len(levels)] for i in range(n)]
    kwargs: dict[str, Any] = {
        "num_envs": n, "faults": env_cfg["faults"], "wind": wind,
        "duration": env_cfg["duration"], "max_episode_steps": env_cfg["max_episode_steps"],
        "action_mode": env_cfg["action_mode"],
        "plant_uncertainty": env_cfg.get("plant_uncertainty") or None,
        "sensors": env_cfg.get("sensors", "paper"),
        "task": training_task(list(env_cfg.get("task", {}).items())),
    }
    if env_cfg["sampler"] is not None:
        sampler: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                   for k, v in env_cfg["sampler"].items()}
        kwargs["sampler"] = FaultSampler(**sampler)
    envs: Any = gym.make_vec(env_cfg["id"], **kwargs)
    if env_cfg["detector"]:
        envs = UKFBankVectorObservation(envs)
    if env_cfg["action"] == "residual":
        envs = ResidualPIDVectorAction(envs, residual_scale=env_cfg["residual_scale"],
                                       base=env_cfg["base"],
                                       gate=gate_from_config(env_cfg, "config"))
    venv: VecEnv = VecMonitor(SB3VecEnv(envs), filename=str(log_dir / "monitor.csv"))
    return VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)


def make_model(algo: str, hyper: Hyper, venv: VecEnv, seed: int,
               tensorboard_log: str, verbose: int = 0) -> BaseAlgorithm:
    """The SB3 model; ``verbose`` is SB3's (0 quiet, 1 its training tables, 2 debug)."""
    params = dataclasses.asdict(hyper)
    policy_kwargs = {"net_arch": list(params.pop("net_arch")),
                     "log_std_init": params.pop("log_std_init")}
    level = min(max(verbose, 0), 2)
    if algo == "ppo":
        return PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=level,
                   tensorboard_log=tensorboard_log, policy_kwargs=policy_kwargs, **params)
    return SAC("MlpPolicy", venv, seed=seed, device="cpu", verbose=level,
               tensorboard_log=tensorboard_log, policy_kwargs=policy_kwargs, **params)


def steps_per_env(algo: str, hyper: Hyper, timesteps: int, num_envs: int) -> int:
    """Steps each environment takes in a run of ``timesteps``: SB3 goes on to the end of
    a PPO rollout (``n_steps`` per environment) or of SAC's ``train_freq`` steps."""
    chunk = hyper.n_steps if isinstance(hyper, PPOHyper) else max(1, hyper.train_freq)
    return math.ceil(timesteps / (chunk * num_envs)) * chunk


def shortfalls(algo: str, hyper: Hyper, timesteps: int, num_envs: int, episode_steps: int,
               episode_seconds: float, checkpoint_every: int) -> list[str]:
    """One-line warnings for a run too short to finish an episode of ``episode_steps``
    steps (``episode_seconds`` s) in each environment, or to reach its first checkpoint
    (``checkpoint_every`` steps, 0: none); empty when it does both."""
    each = steps_per_env(algo, hyper, timesteps, num_envs)
    rounded = (f" ({algo.upper()} goes on to the end of its rollout)"
               if each * num_envs != timesteps else "")
    out = []
    if each < episode_steps:
        out.append(f"train.py: warning: no episode may finish: --timesteps {timesteps} over "
                   f"{num_envs} environments is {each:,} steps each{rounded}, fewer than an "
                   f"episode's {episode_steps:,} (--episode-seconds {episode_seconds:g}), so "
                   f"only a crash ends one and no episode statistics may be logged; one "
                   f"episode each needs --timesteps {num_envs * episode_steps}")
    every = max(1, checkpoint_every // num_envs)  # CheckpointCallback's save_freq
    if checkpoint_every and each < every:
        out.append(f"train.py: warning: no checkpoint will be written: --checkpoint-every "
                   f"{checkpoint_every} is every {every:,} steps of each of the {num_envs} "
                   f"environments, beyond this run's {each:,}; the first needs --timesteps "
                   f"{every * num_envs}")
    return out


class TrainingLog(BaseCallback):
    """Training progress and episode statistics on ``stream`` (stderr).

    Every finished episode (``VecMonitor``'s ``info["episode"]``) is counted; the first
    is reported at once (return, length, at which step). With ``lines`` (progress on a
    stream that is not a terminal, where a bar would write hundreds of ``\\r`` updates), one
    line at each tenth of ``total`` steps with the episodes' recent statistics.
    """

    def __init__(self, total: int, stream: TextIO, lines: bool, dt: float) -> None:
        super().__init__(verbose=0)
        self.total = total
        self.stream = stream
        self.lines = lines
        self.dt = dt
        self.episodes = 0
        self.recent: collections.deque[tuple[float, int]] = collections.deque(maxlen=100)
        self.next_tenth = 1
        self.t0 = time.perf_counter()

    def say(self, text: str) -> None:
        print(f"train.py: {text}", file=self.stream, flush=True)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            episode = info.get("episode") if hasattr(info, "get") else None
            if episode is None:
                continue
            self.episodes += 1
            reward, length = float(episode["r"]), int(episode["l"])
            self.recent.append((reward, length))
            if self.episodes == 1:
                self.say(f"first episode finished at step {self.num_timesteps:,}: return "
                         f"{reward:.1f} over {length:,} steps ({length * self.dt:g} s)")
        done = self.num_timesteps
        while self.lines and self.next_tenth <= 10 and done >= self.next_tenth * self.total / 10:
            elapsed = time.perf_counter() - self.t0
            stats = "no episode finished yet"
            if self.recent:
                rewards, lengths = zip(*self.recent, strict=True)
                stats = (f"{self.episodes:,} episodes, the last {len(rewards)}: mean return "
                         f"{float(np.mean(rewards)):.1f}, mean length "
                         f"{float(np.mean(lengths)):,.0f} steps")
            self.say(f"{10 * self.next_tenth}% ({min(done, self.total):,} of {self.total:,} "
                     f"steps, {elapsed:.0f} s); {stats}")
            self.next_tenth += 1
        return True


def versions() -> dict[str, str]:
    import numba

    return {"python": platform.python_version(), "uasfault_env": uasfault_env.__version__,
            "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gym.__version__, "numpy": np.__version__, "numba": numba.__version__}


def train(args: argparse.Namespace, argv: Sequence[str]) -> dict[str, Any]:
    """Train as ``args`` say; write the three files to ``args.out``; return the config."""
    validate(args)
    algo = args.algo
    num_envs = args.num_envs or (16 if algo == "ppo" else 2)
    hyper = parse_overrides(PPOHyper if algo == "ppo" else SACHyper, args.overrides)
    if isinstance(hyper, PPOHyper):  # a minibatch cannot exceed the rollout
        hyper = dataclasses.replace(hyper, batch_size=min(hyper.batch_size,
                                                          hyper.n_steps * num_envs))
    out: Path = args.out
    log_dir: Path = args.log_dir or out / "logs"
    out.mkdir(parents=True, exist_ok=True)
    log_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(args.torch_threads)
    env_cfg = env_config(args, num_envs)
    for line in shortfalls(algo, hyper, args.timesteps, num_envs, env_cfg["max_episode_steps"],
                           args.episode_seconds, args.checkpoint_every):
        print(line, file=sys.stderr, flush=True)
    venv = make_training_env(env_cfg, hyper.gamma, log_dir)
    model = make_model(algo, hyper, venv, args.seed, str(log_dir / "tb"), args.verbose)
    bar = bool(args.progress) and sys.stderr.isatty()
    log = TrainingLog(args.timesteps, sys.stderr, bool(args.progress) and not bar, DT)
    callbacks: list[BaseCallback] = [log]
    if args.checkpoint_every:
        callbacks.append(CheckpointCallback(
            save_freq=max(1, args.checkpoint_every // num_envs),
            save_path=str(log_dir / "checkpoints"), name_prefix="model",
            save_vecnormalize=True))
    started = datetime.datetime.now(datetime.timezone.utc)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, callback=callbacks, progress_bar=bar,
                tb_log_name=algo)
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    episodes = [float(e["r"]) for e in model.ep_info_buffer or []]
    obs_space = venv.observation_space
    assert obs_space.shape is not None
    config: dict[str, Any] = {
        "format": CONFIG_FORMAT,
        "algo": algo,
        "seed": args.seed,
        "timesteps": args.timesteps,
        "timesteps_done": int(model.num_timesteps),
        "env": env_cfg,
        "observation_size": int(obs_space.shape[0]),
        "action_size": 3,
        "hyperparameters": dataclasses.asdict(hyper),
        "vecnormalize": {"norm_obs": True, "norm_reward": True, "clip_obs": venv.clip_obs,
                         "clip_reward": venv.clip_reward, "gamma": venv.gamma,
                         "epsilon": venv.epsilon},
        "torch_threads": args.torch_threads,
        "versions": versions(),
        "platform": platform.platform(),
        "command": [sys.executable, *argv],
        "command_line": shlex.join(["python", "scripts/train.py", *argv[1:]]),
        "started_utc": started.isoformat(timespec="seconds"),
        "wall_time_s": round(wall, 2),
        "episode_reward_recent_mean": (float(np.mean(episodes)) if episodes else None),
        "episodes_recent": len(episodes),
        "episodes": log.episodes,
        "log_dir": str(log_dir),
    }
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    venv.close()
    return config


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: ``"0-4"`` (inclusive), ``"0,3,7"`` or a mix, each >= 0."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, sep, hi = part.strip().partition("-")
            seeds += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    except ValueError:
        raise ValueError(f"--seeds must be like 0-4 or 0,3,7, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must name distinct seeds >= 0, got {text!r}")
    return seeds


def _seed_argv(argv: Sequence[str], seed: int, out: Path) -> list[str]:
    """The single-seed command of one seed of a ``--seeds`` campaign: the campaign's
    arguments without its own options, with ``--seed K --out OUT/seed-K``."""
    campaign = {"--seeds", "--backend", "--address", "--workers", "--seed", "--out",
                "--evaluate"}
    rest: list[str] = []
    skip = False
    for item in argv[1:]:
        if skip:
            skip = False
            continue
        key, eq, _ = item.partition("=")
        if key in campaign:
            skip = not eq  # "--key value": drop the value too
            continue
        rest.append(item)
    return [argv[0], *rest, "--seed", str(seed), "--out", str(out / f"seed-{seed}")]


def train_one(argv: Sequence[str]) -> dict[str, Any]:
    """Train one seed from its command line (a campaign task; picklable)."""
    args = build_parser().parse_args(list(argv[1:]))
    return train(args, argv)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv[1:])
    if args.seeds is None:
        if args.backend != "local" or args.evaluate is not None:
            parser.error("--backend and --evaluate go with --seeds")
        try:
            config = train(args, argv)
        except ValueError as err:
            parser.error(str(err))
        mean = config["episode_reward_recent_mean"]
        episodes = (f"{config['episodes']} episodes, recent mean return {mean:.1f}"
                    if mean is not None else "no episode finished")
        print(f"trained {config['algo']} for {config['timesteps_done']} steps in "
              f"{config['wall_time_s']:.0f} s ({episodes}) -> {args.out}")
        return 0
    try:
        seeds = parse_seeds(args.seeds)
        validate(args)
        executor = make_executor(args.backend, args.workers, args.address)
    except ValueError as err:
        parser.error(str(err))
    tasks = [_seed_argv(argv, k, args.out) for k in seeds]
    t0 = time.perf_counter()
    configs = executor(train_one, tasks)
    summary: dict[str, Any] = {
        "seeds": seeds, "backend": args.backend, "command_line": shlex.join(
            ["python", "scripts/train.py", *argv[1:]]),
        "wall_time_s": round(time.perf_counter() - t0, 2),
        "per_seed": {str(k): {"out": str(args.out / f"seed-{k}"),
                              "wall_time_s": c["wall_time_s"],
                              "episode_reward_recent_mean": c["episode_reward_recent_mean"]}
                     for k, c in zip(seeds, configs, strict=True)}}
    if args.evaluate is not None:
        summary["evaluation"] = {"suite": args.evaluate,
                                 "report": evaluate_seeds(args.out, seeds, args.evaluate,
                                                          executor, args.workers)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"trained seeds {seeds} ({args.backend}) in {summary['wall_time_s']:.0f} s -> "
          f"{args.out}/seed-K, {args.out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
