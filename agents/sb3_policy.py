"""A trained Stable-Baselines3 policy behind the :class:`~agents.base.Controller` protocol.

``scripts/train.py`` writes a policy directory with three files, and
:meth:`SB3Policy.load` reads them together:

===================  ===================================================================
file                 content
===================  ===================================================================
``model.zip``        the SB3 model (PPO or SAC)
``vecnormalize.pkl`` SB3's ``VecNormalize`` observation statistics from training
``config.json``      the training configuration: algorithm, detector, action (direct or
                     residual, and ``residual_scale``), sensor suite (``env.sensors``, a
                     preset name; absent: ``"paper"``), observation size, ...
===================  ===================================================================

The controller rebuilds the observation pipeline of training: the raw observation of
``UASFault-v0`` (wrapped in :class:`detectors.wrappers.UKFBankObservation` when the config
says ``detector``, which the caller does: the detector runs on the environment side) is
normalised with the saved statistics (``training=False``: frozen), the policy acts
deterministically (the mean action, computed by :class:`agents.actor.MLPActor`: SB3's
network in NumPy with an order of operations that does not depend on the batch, so that
:meth:`SB3Policy.batch` flies N environments with one forward pass per step and the same
actions as N single policies) and, with ``action = "residual"``, its action is
composed with the controller's own base autopilot (config ``base``: ``"pid"``, the
fault-blind :class:`~agents.pid.PIDAutopilot`, or ``"ftpid"``, the
:class:`~agents.ftpid.FaultTolerantPID`, which reads ``info["detector"]``) on the raw
observation (:func:`agents.residual.compose`).

Security: ``model.zip`` and ``vecnormalize.pkl`` hold pickled Python objects; load only
policies you trust.

Example (the recommended shipped policy, a residual on the fault-tolerant PID;
``scripts/train.py`` writes such directories)::

    policy = SB3Policy.load("agents/policies/ppo_aileron_gated_ftpid")
    env = gym.make("UASFault-v0")
    if policy.detector:
        env = UKFBankObservation(env)
    obs, info = env.reset(seed=0); policy.reset(seed=0)
    obs, *_ = env.step(policy.act(obs, info))
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from agents.actor import MLPActor
from agents.gate import FaultGate, gate_from_config
from agents.pid import BatchPIDAutopilot, PIDAutopilot
from agents.residual import (
    ACTION_MODE,
    ResidualScale,
    check_residual_scale,
    compose,
    make_base,
)
from uasfault_env.sensors import resolve_sensors

MODEL_FILE = "model.zip"
STATS_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.json"
#: config.json layouts this module reads.
CONFIG_FORMATS = (1,)
_ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}


def _policy_dir(path: str | Path) -> Path:
    """The policy directory of ``path`` (the directory itself, or its ``model.zip``)."""
    p = Path(path)
    if p.is_file() and p.name == MODEL_FILE:
        p = p.parent
    if not p.is_dir():
        raise FileNotFoundError(f"no policy directory at {str(path)!r} (expected a directory "
                                f"with {MODEL_FILE}, {STATS_FILE}, {CONFIG_FILE})")
    missing = [f for f in (MODEL_FILE, STATS_FILE, CONFIG_FILE) if not (p / f).is_file()]
    if missing:
        raise FileNotFoundError(f"policy directory {str(p)!r} lacks {', '.join(missing)}")
    return p


class SB3Policy:
    """A trained SB3 policy as a :class:`~agents.base.Controller` (deterministic actions).

    Build it with :meth:`load`. Attributes from the training config: ``algo``,
    ``detector`` (whether the observation must carry the detector's 8 entries),
    ``action`` (``"direct"`` or ``"residual"``), ``residual_scale`` (None when direct),
    ``base`` (the residual's base autopilot, ``"pid"`` or ``"ftpid"``; None when direct),
    ``gate`` (the :class:`~agents.gate.FaultGate` of the config's ``gate`` entries, so
    that the residual acts only while it is open; None without a gate, and in configs
    without one),
    ``action_mode`` (``"effective"``), ``observation_size``, and ``config`` (the whole
    dict); ``path`` is the policy directory.

    Args:
        model: the SB3 model.
        normalizer: its ``VecNormalize`` statistics (set to ``training=False`` here).
        config: the training config (``config.json``).
        path: where it was loaded from, for messages.
    """

    def __init__(self, model: BaseAlgorithm, normalizer: VecNormalize,
                 config: dict[str, Any], path: Path | None = None) -> None:
        env = config.get("env", {})
        self.config = config
        self.path = path
        self.algo = str(config.get("algo"))
        self.detector = bool(env.get("detector"))
        self.action = str(env.get("action"))
        self.action_mode = str(env.get("action_mode", ACTION_MODE))
        try:
            #: The sensor suite the policy was trained on (a preset name).
            self.sensors = str(env.get("sensors", "paper"))
            resolve_sensors(self.sensors, field="sensors")
        except ValueError as err:
            raise ValueError(f"{path}: config {err}") from None
        self.observation_size = int(config.get("observation_size", -1))
        if self.action not in ("direct", "residual"):
            raise ValueError(f"{path}: config action must be 'direct' or 'residual', "
                             f"got {self.action!r}")
        if self.action_mode != ACTION_MODE:
            raise ValueError(f"{path}: action_mode {self.action_mode!r} is not supported")
        for name, space in (("model", model.observation_space),
                            ("vecnormalize.pkl", normalizer.observation_space)):
            if not (isinstance(space, spaces.Box) and space.shape == (self.observation_size,)):
                raise ValueError(f"{path}: the {name} observation space {space} does not match "
                                 f"config observation_size {self.observation_size}")
        self.residual_scale: ResidualScale | None = None
        self.gate: FaultGate | None = None
        self.base: str | None = None
        self.pilot: PIDAutopilot | None = None
        if self.action == "residual":
            self.residual_scale = check_residual_scale(env.get("residual_scale"))
            self.base = str(env.get("base", "pid"))
            try:
                self.pilot = make_base(self.base, sensors=self.sensors)
            except ValueError as err:
                raise ValueError(f"{path}: config {err}") from None
            if self.base == "ftpid" and not self.detector:
                raise ValueError(f"{path}: a residual on 'ftpid' needs the detector, but "
                                 "the config says detector false")
            self.gate = gate_from_config(env, f"{path}: config")
            if self.gate is not None and not self.detector:
                raise ValueError(f"{path}: config gate true reads the detector's flags, but "
                                 "the config says detector false")
        normalizer.training = False
        normalizer.norm_reward = False
        self.model = model
        self.normalizer = normalizer
        try:
            self.actor = MLPActor(model.policy, model.action_space)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    @classmethod
    def load(cls, path: str | Path) -> SB3Policy:
        """Load a policy directory written by ``scripts/train.py`` (or its ``model.zip``).

        Raises:
            FileNotFoundError: when the directory or one of its three files is missing.
            ValueError: on an unknown config format or algorithm, or files that disagree.
        """
        p = _policy_dir(path)
        config = json.loads((p / CONFIG_FILE).read_text())
        if config.get("format") not in CONFIG_FORMATS:
            raise ValueError(f"{p / CONFIG_FILE}: unknown format {config.get('format')!r}; "
                             f"this version reads {CONFIG_FORMATS}")
        algo = _ALGOS.get(str(config.get("algo")))
        if algo is None:
            raise ValueError(f"{p / CONFIG_FILE}: unknown algo {config.get('algo')!r}; "
                             f"known: {sorted(_ALGOS)}")
        model = algo.load(p / MODEL_FILE, device="cpu")
        with open(p / STATS_FILE, "rb") as f:
            normalizer = pickle.load(f)
        if not isinstance(normalizer, VecNormalize):
            raise ValueError(f"{p / STATS_FILE} does not hold VecNormalize statistics")
        return cls(model, normalizer, config, p)

    # --- Controller protocol ----------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Start an episode (resets the residual's base autopilot; the policy itself is
        stateless)."""
        if self.pilot is not None:
            self.pilot.reset(seed=seed)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The deterministic normalised action (aileron, elevator, throttle), float32 (3,).

        Raises:
            ValueError: if ``observation`` is not of the trained shape (for example a policy
                trained with the detector flown without it, or the reverse).
        """
        obs = self._check(observation)
        action = self.policy_action(obs)
        if self.pilot is None:
            return np.clip(action, -1.0, 1.0).astype(np.float32)
        assert self.residual_scale is not None
        pid = self.pilot.act(obs, info)
        active = bool(self.gate.open(obs, info)) if self.gate is not None else True
        return compose(pid, action, self.residual_scale, active)

    # --- pieces -----------------------------------------------------------------------
    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the policy sees it (frozen training statistics)."""
        obs = self._check(observation)
        out = np.asarray(self.normalizer.normalize_obs(obs[np.newaxis]))
        return out[0]

    def policy_action(self, observation: np.ndarray) -> np.ndarray:
        """The network's deterministic action on a raw observation (before any residual
        composition)."""
        return self.actor(self.normalize(observation)[np.newaxis])[0]

    def batch(self, num: int) -> BatchSB3Policy:
        """This policy's batched form for ``num`` environments: one forward pass per step
        for all of them, row i equal to this policy's action on environment i."""
        return BatchSB3Policy(self, num)

    def _check(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape != (self.observation_size,):
            hint = ("with the detector (detectors.wrappers.UKFBankObservation)"
                    if self.detector else "without the detector")
            raise ValueError(f"SB3Policy {self.path}: observation must have shape "
                             f"({self.observation_size},): the policy was trained {hint} "
                             f"on the sensor suite {self.sensors!r}; got {obs.shape}")
        return obs


class BatchSB3Policy:
    """:class:`SB3Policy` for N environments: one normalisation and one forward pass of
    the network per step for all of them, and the residual's base autopilot batched
    (:meth:`agents.pid.PIDAutopilot.batch`). Row i of :meth:`act` is, bit for bit, the
    single policy's action on environment i.

    Args:
        policy: the loaded policy (shared: its network and statistics are read only).
        num: number of environments N.
    """

    def __init__(self, policy: SB3Policy, num: int) -> None:
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        self.policy = policy
        self.num = num
        self.action_mode = policy.action_mode
        self.detector = policy.detector
        self.pilot: BatchPIDAutopilot | None = (policy.pilot.batch(num)
                                                if policy.pilot is not None else None)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Start new episodes in the rows of ``mask`` (all when None): resets the base."""
        if self.pilot is not None:
            self.pilot.reset(mask)

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """Deterministic normalised actions (N, 3) float32 for observations (N, D)."""
        p = self.policy
        obs = np.asarray(observations, dtype=np.float32)
        if obs.shape != (self.num, p.observation_size):
            raise ValueError(f"BatchSB3Policy {p.path}: observations must have shape "
                             f"({self.num}, {p.observation_size}), got {obs.shape}")
        action = p.actor(np.asarray(p.normalizer.normalize_obs(obs)))
        if self.pilot is None:
            return np.clip(action, -1.0, 1.0).astype(np.float32)
        assert p.residual_scale is not None
        active = p.gate.open(obs, info) if p.gate is not None else True
        return compose(self.pilot.act(obs, info), action, p.residual_scale, active)
