"""A trained Stable-Baselines3 policy behind the :class:`~agents.base.Controller` protocol.

``scripts/train.py`` writes a policy directory with three files, and
:meth:`SB3Policy.load` reads them together:

===================  ===================================================================
file                 content
===================  ===================================================================
``model.zip``        the SB3 model (PPO or SAC)
``vecnormalize.pkl`` SB3's ``VecNormalize`` observation statistics from training
``config.json``      the training configuration (below)
===================  ===================================================================

``config.json``: what :meth:`SB3Policy.load` reads of it (``scripts/train.py`` writes
more: the command, versions, hyper-parameters, the training env's faults and wind):

=========================  ============================================================
key                        value
=========================  ============================================================
``format``                 1 (:data:`CONFIG_FORMATS`)
``algo``                   ``"ppo"`` or ``"sac"``
``observation_size``       entries of the observation the model takes (18 on the
                           ``paper`` sensors, 26 with the detector)
``env.detector``           whether the observation carries the detector's 8 entries
                           (the env wrapped in :class:`detectors.UKFBankObservation`)
``env.action``             ``"direct"`` (the network's action is the env's) or
                           ``"residual"`` (added to a base autopilot's)
``env.action_mode``        ``"effective"`` (the only one supported)
``env.sensors``            the sensor suite, a preset name (absent: ``"paper"``)
``env.residual_scale``     residual only: the authority, a number or one per channel
``env.base``               residual only: ``"pid"`` (default) or ``"ftpid"``
``env.gate``, ``gate_*``   residual only: the fault gate (:func:`agents.gate.
                           gate_from_config`; absent: none)
=========================  ============================================================

**A model trained with plain stable-baselines3** (``model.save(...)`` on ``UASFault-v0``,
without ``scripts/train.py``) loads too: ``SB3Policy.load("my_model.zip")``, or a
directory holding its ``model.zip`` without ``config.json``. The config is then inferred
and :meth:`SB3Policy.load` says so in one ``UserWarning``: the algorithm from the model's
policy class, direct actions, no detector, ``action_mode`` ``"effective"``, the
``paper`` sensors, and ``observation_size`` from the model's observation space; the
observation is normalised with a ``vecnormalize.pkl`` beside the model (or the file
``vecnormalize=`` names), else not at all. A model trained otherwise (with the detector,
as a residual, on other sensors) needs its ``config.json``, as above.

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
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from agents.actor import MLPActor
from agents.base import BatchSeed, batch_method, check_batch_seed, reset_rows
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


def _policy_files(path: str | Path) -> tuple[Path, Path, Path | None]:
    """The model file, the statistics file and the config file (None: a plain SB3
    model's, none) of ``path``: a policy directory, its ``model.zip``, or a plain model's
    ``.zip``; ``FileNotFoundError`` naming what is missing."""
    p = Path(path)
    if p.is_file() and p.suffix == ".zip":
        folder, model = p.parent, p
        config: Path | None = folder / CONFIG_FILE if p.name == MODEL_FILE else None
    elif p.is_dir():
        folder, model, config = p, p / MODEL_FILE, p / CONFIG_FILE
        if not model.is_file():
            raise FileNotFoundError(f"policy directory {str(p)!r} lacks {MODEL_FILE}")
    else:
        raise FileNotFoundError(f"no policy directory at {str(path)!r} (expected a directory "
                                f"with {MODEL_FILE}, {STATS_FILE}, {CONFIG_FILE}, or a "
                                f"model's .zip)")
    if config is not None and not config.is_file():
        config = None  # a plain SB3 model: the config is inferred
    stats = folder / STATS_FILE
    if config is not None and not stats.is_file():
        raise FileNotFoundError(f"policy directory {str(folder)!r} lacks {STATS_FILE} "
                                f"(scripts/train.py writes it beside {CONFIG_FILE})")
    return model, stats, config


def _algo_of(model_file: Path) -> str:
    """``"ppo"`` or ``"sac"``: the algorithm a plain SB3 model's policy class is for
    (A2C's policy is PPO's, and flies as one); ``ValueError`` for another."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.sac.policies import SACPolicy

    data, _, _ = load_from_zip_file(model_file, device="cpu", load_data=True)
    policy_class = (data or {}).get("policy_class")
    if isinstance(policy_class, type) and issubclass(policy_class, SACPolicy):
        return "sac"
    if isinstance(policy_class, type) and issubclass(policy_class, ActorCriticPolicy):
        return "ppo"
    raise ValueError(f"{model_file}: its policy {policy_class!r} is not one this module "
                     f"flies (PPO's ActorCriticPolicy and SAC's SACPolicy are)")


def paper_observation_size() -> int:
    """Entries of ``UASFault-v0``'s observation on the ``paper`` sensors without the
    detector, in the effective action mode (18)."""
    from uasfault_env.env import ACTION_COMPONENTS
    from uasfault_env.sensors import PRESETS
    from uasfault_env.task import observation_names

    return len(observation_names(PRESETS["paper"].channels, ACTION_COMPONENTS[ACTION_MODE]))


def inferred_config(model: BaseAlgorithm, algo: str) -> dict[str, Any]:
    """The config a plain SB3 model flies with (module docstring): direct actions, no
    detector, the effective action mode, the ``paper`` sensors, the model's observation
    size."""
    space = model.observation_space
    size = int(space.shape[0]) if isinstance(space, spaces.Box) and space.shape else -1
    return {"format": CONFIG_FORMATS[-1], "algo": algo, "observation_size": size,
            "inferred": True,
            "env": {"detector": False, "action": "direct", "action_mode": ACTION_MODE,
                    "sensors": "paper"}}


def _inferred_warning(where: Path, config: dict[str, Any], stats: bool) -> str:
    size = config["observation_size"]
    paper = paper_observation_size()
    mismatch = (f"; the paper's sensors without the detector give {paper} entries, so it "
                f"will refuse their observations" if size != paper else "")
    normalised = ("normalised by its vecnormalize.pkl" if stats
                  else "not normalised (no vecnormalize.pkl)")
    return (f"{where}: no {CONFIG_FILE}: flying it as a plain stable-baselines3 "
            f"{config['algo'].upper()} model with an inferred config: direct actions, no "
            f"detector, action_mode 'effective', the 'paper' sensors, {size} observation "
            f"entries, {normalised}{mismatch}; if it was trained otherwise, write a "
            f"{CONFIG_FILE} beside it (its keys: agents/sb3_policy.py)")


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
        normalizer: its ``VecNormalize`` statistics (set to ``training=False`` here), or
            None: observations go to the network as they are.
        config: the training config (``config.json``, or :func:`inferred_config`).
        path: where it was loaded from, for messages.
    """

    def __init__(self, model: BaseAlgorithm, normalizer: VecNormalize | None,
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
        checked = [("model", model.observation_space)]
        if normalizer is not None:
            checked.append(("vecnormalize.pkl", normalizer.observation_space))
        for name, space in checked:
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
        if normalizer is not None:
            normalizer.training = False
            normalizer.norm_reward = False
        self.model = model
        self.normalizer = normalizer
        try:
            self.actor = MLPActor(model.policy, model.action_space)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    @classmethod
    def load(cls, path: str | Path, vecnormalize: str | Path | None = None) -> SB3Policy:
        """Load a policy directory written by ``scripts/train.py`` (or its ``model.zip``),
        or a model saved by plain stable-baselines3 (its ``.zip``, or a directory with
        ``model.zip`` and no ``config.json``: the config is inferred, with a warning;
        module docstring).

        Args:
            path: the directory or the model's ``.zip``.
            vecnormalize: a plain model's ``VecNormalize`` statistics, when they are not
                in ``vecnormalize.pkl`` beside it.

        Raises:
            FileNotFoundError: when the directory, the model, or the statistics of a
                directory with a ``config.json`` are missing.
            ValueError: on an unknown config format or algorithm, or files that disagree.
        """
        model_file, stats, config_file = _policy_files(path)
        if vecnormalize is not None:
            stats = Path(vecnormalize)
            if not stats.is_file():
                raise FileNotFoundError(f"vecnormalize: no file at {str(stats)!r}")
        if config_file is not None:
            config = json.loads(config_file.read_text())
            if config.get("format") not in CONFIG_FORMATS:
                raise ValueError(f"{config_file}: unknown format {config.get('format')!r}; "
                                 f"this version reads {CONFIG_FORMATS}")
            algo = _ALGOS.get(str(config.get("algo")))
            if algo is None:
                raise ValueError(f"{config_file}: unknown algo {config.get('algo')!r}; "
                                 f"known: {sorted(_ALGOS)}")
            model = algo.load(model_file, device="cpu")
        else:
            name = _algo_of(model_file)
            model = _ALGOS[name].load(model_file, device="cpu")
            config = inferred_config(model, name)
        normalizer: VecNormalize | None = None
        if stats.is_file():
            with open(stats, "rb") as f:
                normalizer = pickle.load(f)
            if not isinstance(normalizer, VecNormalize):
                raise ValueError(f"{stats} does not hold VecNormalize statistics")
        where = model_file.parent if model_file.name == MODEL_FILE else model_file
        if config_file is None:
            warnings.warn(_inferred_warning(where, config, normalizer is not None),
                          UserWarning, stacklevel=2)
        return cls(model, normalizer, config, where)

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
        return self.normalize_batch(obs[np.newaxis])[0]

    def normalize_batch(self, observations: np.ndarray) -> np.ndarray:
        """Observations (N, D) float32 as the policy sees them (unchanged without
        statistics)."""
        if self.normalizer is None:
            return observations
        return np.asarray(self.normalizer.normalize_obs(observations))

    def policy_action(self, observation: np.ndarray) -> np.ndarray:
        """The network's deterministic action on a raw observation (before any residual
        composition)."""
        return self.actor(self.normalize(observation)[np.newaxis])[0]

    def _batch(self, num: int) -> BatchSB3Policy:
        """This policy's batched form for ``num`` environments: one forward pass per step
        for all of them, row i equal to this policy's action on environment i (a loaded
        policy's: ``SB3Policy.load(path).batch(num)``)."""
        return BatchSB3Policy(self, num)

    @staticmethod
    def _batch_from_class(cls: type[Any], num: int, **kwargs: Any) -> BatchSB3Policy:
        raise TypeError(f"SB3Policy.batch({num}) needs a trained policy, which the class "
                        f"does not have: load one first, "
                        f"SB3Policy.load(PATH).batch({num})")

    batch = batch_method(_batch, _batch_from_class)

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

    def reset(self, mask: np.ndarray | None = None, *, seed: BatchSeed = None) -> None:
        """Start new episodes in the rows of ``mask`` (all when None): resets the base.
        ``seed`` as :meth:`SB3Policy.reset` takes it (an int, or one per row; the
        policy is deterministic)."""
        check_batch_seed(seed, self.num, type(self).__name__)
        reset_rows(mask, self.num, type(self).__name__)
        if self.pilot is not None:
            self.pilot.reset(mask, seed=seed)

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """Deterministic normalised actions (N, 3) float32 for observations (N, D)."""
        p = self.policy
        obs = np.asarray(observations, dtype=np.float32)
        if obs.shape != (self.num, p.observation_size):
            raise ValueError(f"BatchSB3Policy {p.path}: observations must have shape "
                             f"({self.num}, {p.observation_size}), got {obs.shape}")
        action = p.actor(p.normalize_batch(obs))
        if self.pilot is None:
            return np.clip(action, -1.0, 1.0).astype(np.float32)
        assert p.residual_scale is not None
        active = p.gate.open(obs, info) if p.gate is not None else True
        return compose(self.pilot.act(obs, info), action, p.residual_scale, active)
