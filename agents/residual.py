"""Residual actions: a learned correction added to a classical autopilot's.

The policy's action ``a_rl`` in ``[-1, 1]^3`` is a correction to the normalised action of a
*base* controller that flies from the same observation: the fault-blind
:class:`~agents.pid.PIDAutopilot` (``base="pid"``) or the
:class:`~agents.ftpid.FaultTolerantPID` (``base="ftpid"``, which reads the detector's
``info["detector"]``, so the environment must be wrapped in the detector)::

    action = clip(a_pid + residual_scale * clip(a_rl, -1, 1), -1, 1)

so ``a_rl = 0`` flies the base controller exactly, and ``residual_scale`` bounds the
policy's authority: at the default 0.3 it moves the effective aileron by at most
0.3 x 15 deg = 4.5 deg, the elevator by 7.5 deg and the throttle by 0.15 about the base's
command. Three numbers give each channel (aileron, elevator, throttle) its own: ``(0.1,
0.1, 1.0)`` keeps the surfaces' residual small and lets the policy set any throttle.
With ``gate=True`` (the fault gate) the residual acts only while the detector flags a
fault: in healthy flight the base flies alone, exactly. A :class:`agents.gate.FaultGate`
as ``gate`` admits fewer faults: of some kinds, of some surfaces, and with
``exclusive=True`` none while another fault is flagged (:mod:`agents.gate`).
The base reads the environment's own entries of the observation by index from the front,
so it flies equally behind a detector wrapper (:class:`detectors.wrappers.
UKFBankObservation` appends 8 entries at the end; with ``replace_measurements=True`` it
reads the UKF's estimates).

:class:`ResidualPIDAction` wraps one environment; :class:`ResidualPIDVectorAction` wraps a
native vector environment (``gym.make_vec("UASFault-v0")``, possibly wrapped) with the
base's batched form (:meth:`agents.pid.PIDAutopilot.batch`,
:meth:`agents.ftpid.FaultTolerantPID.batch`: one call for all environments, row i bit for
bit the single controller's), whose rows are reset whenever their environment resets (on
``reset``, ``reset_mask`` resets and autoresets), so that environment i of the vector
wrapper flies the single wrapper's trajectory on a single env seeded ``s + i``.

Only the ``"effective"`` action mode is supported (the autopilot's default).

Example:
    >>> import gymnasium as gym, numpy as np, uasfault_env
    >>> env = ResidualPIDAction(gym.make("UASFault-v0", faults="none"), residual_scale=0.3)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    >>> bool(np.array_equal(info["residual"]["action"], info["residual"]["pid"]))
    True
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from agents.ftpid import FaultTolerantPID
from agents.gate import FaultGate, check_gate
from agents.pid import BatchPIDAutopilot, PIDAutopilot
from detectors.wrappers import DETECTOR_OBSERVATION
from uasfault_env.env import UASFaultEnv
from uasfault_env.sensors import SensorSpec
from uasfault_env.vector_env import UASFaultVectorEnv

#: Default authority of the residual, in normalised action units.
RESIDUAL_SCALE = 0.3
#: The action mode the residual composition supports.
ACTION_MODE = "effective"
#: Base controllers a residual can be added to (:func:`make_base`).
BASES = ("pid", "ftpid")


def make_base(base: str, dt: float | None = None, sensors: SensorSpec = None) -> PIDAutopilot:
    """A fresh base controller: ``"pid"`` (fault-blind) or ``"ftpid"`` (fault-tolerant),
    running at period ``dt`` (s; None: 0.01 s, the default env's step) on the observation
    of the suite ``sensors`` (None: ``"paper"``)."""
    if base == "pid":
        return PIDAutopilot(dt=dt, sensors=sensors)
    if base == "ftpid":
        return FaultTolerantPID(dt=dt, sensors=sensors)
    raise ValueError(f"base must be one of {BASES}, got {base!r}")


#: A residual's authority: one number for all three channels, or one per channel
#: (aileron, elevator, throttle).
ResidualScale = float | tuple[float, float, float]
#: The channels of a per-channel ``residual_scale``, in the action's order.
CHANNELS = ("aileron", "elevator", "throttle")


def _scale_number(value: object) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and 0.0 < value <= 2.0)


def check_residual_scale(residual_scale: object) -> ResidualScale:
    """``residual_scale`` as a float, or as a tuple of three floats (aileron, elevator,
    throttle) when given a sequence of three; ``ValueError`` unless every number is finite
    and in (0, 2]."""
    if isinstance(residual_scale, (list, tuple)):
        if len(residual_scale) == len(CHANNELS) and all(map(_scale_number, residual_scale)):
            a, e, t = (float(v) for v in residual_scale)
            return (a, e, t)
    elif _scale_number(residual_scale):
        return float(residual_scale)  # type: ignore[arg-type]
    raise ValueError(f"residual_scale must be a finite number in (0, 2], or three of them "
                     f"(aileron, elevator, throttle), got {residual_scale!r}")


def compose(pid_action: np.ndarray, residual: np.ndarray, residual_scale: ResidualScale,
            active: np.ndarray | bool = True) -> np.ndarray:
    """``clip(pid_action + residual_scale * clip(residual, -1, 1), -1, 1)`` as float32
    (a per-channel scale multiplies each channel by its own).

    Works on one action (A,) or a batch (N, A). ``active`` (bool, or (N,) bools for a
    batch): where False the residual is left out and the base's action passes unchanged
    (the fault gate, :meth:`agents.gate.FaultGate.open`).
    """
    scale = residual_scale if isinstance(residual_scale, float) else np.asarray(residual_scale)
    res = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    if active is not True:
        gate = np.asarray(active, dtype=np.bool_)
        res = np.where(gate[:, np.newaxis] if res.ndim == 2 else gate, res, 0.0)
    out = np.asarray(pid_action, dtype=np.float64) + scale * res
    return np.clip(out, -1.0, 1.0).astype(np.float32)


def _check_action_space(space: spaces.Space[Any], action_mode: str, who: str) -> None:
    if action_mode != ACTION_MODE:
        raise ValueError(f"{who} supports action_mode={ACTION_MODE!r} only, got "
                         f"{action_mode!r}")
    if not (isinstance(space, spaces.Box) and space.shape == (3,)):
        raise ValueError(f"{who} needs a Box action space of shape (3,), got {space}")


def _check_gate(gate: object, env: Any, who: str) -> FaultGate | None:
    """``gate`` as a :class:`~agents.gate.FaultGate` or None (:func:`agents.gate.
    check_gate`); ``ValueError`` when it is none of them, or when the environment's
    observation does not end with the detector's entries that the gate reads."""
    checked = check_gate(gate, who)
    if checked is not None:
        own = env.unwrapped.single_observation_space if isinstance(env, VectorEnv) \
            else env.unwrapped.observation_space
        seen = env.single_observation_space if isinstance(env, VectorEnv) \
            else env.observation_space
        seen_size: tuple[int, ...] = tuple(seen.shape or ())[-1:]
        own_size: tuple[int, ...] = tuple(own.shape or ())[-1:]
        if not (seen_size and own_size
                and seen_size[0] == own_size[0] + len(DETECTOR_OBSERVATION)):
            raise ValueError(f"{who}: gate reads the detector's fault flags: wrap the "
                             f"environment in the detector's observation wrapper first")
    return checked


class ResidualPIDAction(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                        RecordConstructorArgs):
    """Make the action a residual on a base autopilot (one environment).

    The action space is the environment's (``Box(-1, 1, (3,))``); the applied action is
    :func:`compose` of the autopilot's action on the latest observation (the one this
    wrapper returned last) and the given residual.

    ``info["residual"]`` after every step: ``pid`` (the autopilot's action), ``policy`` (the
    residual, clipped to [-1, 1]) and ``action`` (the applied action), float32 (3,).

    Args:
        env: a ``UASFault-v0`` environment in ``"effective"`` action mode, possibly wrapped
            (for example by the detector's observation wrapper).
        residual_scale: authority of the residual, in (0, 2] (module docstring); one
            number, or three (aileron, elevator, throttle).
        base: the base controller, one of :data:`BASES` (``"ftpid"`` needs the detector),
            built at the environment's control step (``env.unwrapped.dt``).
        gate: the fault gate: the residual acts only while it is open on the observation
            the base acts on (True: while the detector flags a fault; a
            :class:`~agents.gate.FaultGate`: while it admits one); otherwise the base
            flies alone. Needs the detector's observation wrapper. ``self.gate`` is the
            :class:`~agents.gate.FaultGate`, or None without a gate.
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray],
                 residual_scale: ResidualScale = RESIDUAL_SCALE, base: str = "pid",
                 gate: bool | FaultGate | None = False) -> None:
        scale = check_residual_scale(residual_scale)
        fault_gate = _check_gate(gate, env, "ResidualPIDAction")
        make_base(base)  # validates the name first
        inner = env.unwrapped
        if not isinstance(inner, UASFaultEnv):
            raise ValueError(f"ResidualPIDAction needs a UASFault-v0 environment, got "
                             f"{type(inner).__name__}")
        pilot = make_base(base, inner.dt, inner.sensors)
        _check_action_space(env.action_space, inner.action_mode, "ResidualPIDAction")
        RecordConstructorArgs.__init__(self, residual_scale=scale, base=base,
                                       gate=fault_gate)
        gym.Wrapper.__init__(self, env)
        self.residual_scale = scale
        self.base = base
        self.gate = fault_gate
        self.pilot = pilot
        self._obs: np.ndarray | None = None
        self._info: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.pilot.reset(seed=seed)
        self._obs, self._info = obs, info
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                  dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("step() before reset(): call reset() first")
        residual = np.asarray(action, dtype=np.float64)
        if residual.shape != (3,) or not np.isfinite(residual).all():
            raise ValueError(f"residual action must be finite with shape (3,), got {action!r}")
        pid = np.asarray(self.pilot.act(self._obs, self._info), dtype=np.float32)
        active = bool(self.gate.open(self._obs, self._info)) if self.gate is not None else True
        applied = compose(pid, residual, self.residual_scale, active)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info["residual"] = {"pid": pid, "policy": np.clip(residual, -1, 1).astype(np.float32),
                            "action": applied}
        self._obs, self._info = obs, info
        return obs, reward, terminated, truncated, info


class ResidualPIDVectorAction(VectorWrapper, RecordConstructorArgs):
    """:class:`ResidualPIDAction` for a native ``UASFault-v0`` vector environment.

    The base controller's batched form (``pilot``, :class:`agents.pid.BatchPIDAutopilot`
    or :class:`agents.ftpid.BatchFaultTolerantPID`) flies every environment in one call
    from the latest observations and the latest vector ``info`` (its ``"detector"`` for
    ``base="ftpid"``, its ``"time"`` for the period check); row i equals, bit for bit, a
    single base controller's action on environment i. A row is reset when its
    environment starts a new episode: every row on ``reset()``, those of
    ``options["reset_mask"]``, and after an autoreset (in ``NEXT_STEP`` mode the step
    after the episode ended, in ``SAME_STEP`` the step that ended it).

    ``info["residual"]`` (with ``_residual``, Gymnasium's vector layout): the autopilots'
    actions ``pid`` and the applied ``action``, float32 (N, 3).

    Args:
        env: ``gym.make_vec("UASFault-v0", ...)`` in ``"effective"`` action mode, possibly
            wrapped (e.g. by :class:`detectors.UKFBankVectorObservation`).
        residual_scale: authority of the residual, in (0, 2]; one number, or three
            (aileron, elevator, throttle).
        base: the base controller, one of :data:`BASES` (``"ftpid"`` needs the detector),
            built at the environment's control step (``env.unwrapped.dt``).
        gate: the fault gate, per environment (:class:`ResidualPIDAction`).
    """

    def __init__(self, env: VectorEnv[np.ndarray, np.ndarray, np.ndarray],
                 residual_scale: ResidualScale = RESIDUAL_SCALE, base: str = "pid",
                 gate: bool | FaultGate | None = False) -> None:
        scale = check_residual_scale(residual_scale)
        fault_gate = _check_gate(gate, env, "ResidualPIDVectorAction")
        make_base(base)  # validates the name first
        inner = env.unwrapped
        if not isinstance(inner, UASFaultVectorEnv):
            raise ValueError(f"ResidualPIDVectorAction needs a UASFault-v0 vector environment "
                             f"(gym.make_vec), got {type(inner).__name__}")
        pilot = make_base(base, inner.dt, inner.sensors).batch(env.num_envs)
        _check_action_space(env.single_action_space, inner.action_mode,
                            "ResidualPIDVectorAction")
        RecordConstructorArgs.__init__(self, residual_scale=scale, base=base,
                                       gate=fault_gate)
        VectorWrapper.__init__(self, env)
        n = env.num_envs
        self.residual_scale = scale
        self.base = base
        self.gate = fault_gate
        self.pilot: BatchPIDAutopilot = pilot
        self._obs: np.ndarray | None = None
        self._info: dict[str, Any] = {}
        self._ended = np.zeros(n, dtype=np.bool_)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environments (all, or ``options["reset_mask"]``) and their autopilots."""
        # The vector env takes a list of seeds too (VectorEnv's annotation says int only).
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        mask = (options or {}).get("reset_mask")
        rows = (np.arange(self.num_envs) if mask is None else np.flatnonzero(mask))
        if self._obs is None:
            self._obs = np.array(obs, dtype=np.float32)
        else:
            self._obs[rows] = obs[rows]
        self._info = info
        self.pilot.reset(None if mask is None else np.asarray(mask, dtype=np.bool_))
        self._ended[rows] = False
        return obs, info

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, dict[str, Any]]:
        """Compose each environment's action with its autopilot's, then step them all."""
        if self._obs is None:
            raise RuntimeError("step() before reset(): call reset() first")
        residual = np.asarray(actions, dtype=np.float64)
        if residual.shape != (self.num_envs, 3) or not np.isfinite(residual).all():
            raise ValueError(f"residual actions must be finite with shape "
                             f"({self.num_envs}, 3), got {residual.shape}")
        pid = self.pilot.act(self._obs, self._info)
        active = self.gate.open(self._obs, self._info) if self.gate is not None else True
        applied = compose(pid, residual, self.residual_scale, active)
        obs, rewards, terminated, truncated, info = self.env.step(applied)
        ended = np.logical_or(terminated, truncated)
        mode = self.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode is AutoresetMode.NEXT_STEP:
            restarted, self._ended = self._ended, ended
        elif mode is AutoresetMode.SAME_STEP:
            restarted = ended
        else:
            restarted = np.zeros(self.num_envs, dtype=np.bool_)
        if restarted.any():
            self.pilot.reset(restarted)
        self._obs = np.array(obs, dtype=np.float32)
        self._info = info
        info["residual"] = {"pid": pid, "action": applied,
                            "_pid": np.ones(self.num_envs, dtype=np.bool_),
                            "_action": np.ones(self.num_envs, dtype=np.bool_)}
        info["_residual"] = np.ones(self.num_envs, dtype=np.bool_)
        return obs, rewards, terminated, truncated, info
