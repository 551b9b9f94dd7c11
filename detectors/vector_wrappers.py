"""The UKF-bank fault detector on the native vector environment, all N aircraft at once.

:class:`UKFBankVectorObservation` is the vector counterpart of
:class:`detectors.wrappers.UKFBankObservation`: one :class:`~detectors.bank.UKFBank` and
one :class:`~detectors.decision.FaultDecision` with ``num = N`` run every simulation
sub-step for every environment in one call, and environment i's outputs equal those of
the single wrapper on a single env seeded ``s + i``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs
from gymnasium.vector import AutoresetMode, VectorEnv, VectorObservationWrapper
from gymnasium.vector.utils import batch_space

from detectors.bank import BankParams, UKFBank
from detectors.decision import KIND_NAMES, DecisionParams, FaultDecision
from detectors.wrappers import (
    ACTUATORS,
    DETECTOR_OBSERVATION,
    EnvFeed,
    check_wrapper_args,
    detector_observations,
    make_bank,
    step_samples,
)
from uasfault_env.actuators import ActuatorParams
from uasfault_env.params import AerosondeParams
from uasfault_env.vector_env import UASFaultVectorEnv, with_masks

_KIND_NAMES = np.array(KIND_NAMES, dtype=object)


class UKFBankVectorObservation(VectorObservationWrapper[np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray],
                               RecordConstructorArgs):
    """Append the fault detector's outputs to every observation of a ``UASFault-v0`` batch.

    Observation: row i is the single wrapper's observation of environment i (the env's
    entries, then ``DETECTOR_OBSERVATION``; with ``replace_measurements=True`` the UKF's
    ``u v w p q r phi theta`` estimate replaces the first eight).

    The filters of exactly the environments that reset are re-initialised from their reset
    measurement and trim commands: all of them on ``reset()``, those of
    ``options["reset_mask"]``, and, in ``NEXT_STEP`` autoreset, those that ended their
    episode on the previous step. (``SAME_STEP`` is not supported, as with every
    Gymnasium vector observation wrapper.)

    ``info["detector"]`` (with ``_detector`` masks, Gymnasium's vector layout): the single
    wrapper's keys as arrays, row i = environment i: ``delta_hat``, ``delta_std``,
    ``delta_calibrated``, ``residual``, ``kind_confidence``, ``healthy`` (dicts of (N,)
    float, keyed
    ``aileron``, ``elevator``), ``x_hat`` ((N, 8)), ``fault`` (dict of (N,) bool),
    ``fault_kind`` (dict of (N,) object arrays of kind names), ``detection_time`` and
    ``onset_time`` (dicts of (N,) s; NaN where the single wrapper gives None),
    ``covariance_repairs`` ((N,) int: repairs of environment i's filters' covariances since
    the wrapper was built; batched engine, else 0).

    A sample with a non-finite entry (its environment just terminated with reason
    ``"non_finite"``) is replaced, for that environment's filters only, by its previous
    sample (the paper's bank) or left out (the small UAS's, which takes each channel when
    it arrives), so that one diverged aircraft does not stop the batch; the single wrapper
    raises there instead.

    Args:
        env: a :class:`~uasfault_env.vector_env.UASFaultVectorEnv` (possibly wrapped) in
            ``NEXT_STEP`` or ``DISABLED`` autoreset mode.
        engine: ``"batched"`` (compiled) or ``"filterpy"`` (reference).
        replace_measurements: put the UKF state estimate in place of the measurements.
        bank_params: filter tuning. decision_params: decision-logic settings.
        airframe, actuators: the detector's models (default nominal), as for the single
            wrapper.
    """

    def __init__(self, env: VectorEnv[np.ndarray, np.ndarray, np.ndarray],
                 engine: str = "batched", replace_measurements: bool = False,
                 bank_params: BankParams | None = None,
                 decision_params: DecisionParams | None = None,
                 airframe: AerosondeParams | None = None,
                 actuators: ActuatorParams | None = None) -> None:
        check_wrapper_args(engine, replace_measurements, airframe, actuators, bank_params,
                           decision_params)
        RecordConstructorArgs.__init__(self, engine=engine,
                                       replace_measurements=replace_measurements,
                                       bank_params=bank_params,
                                       decision_params=decision_params, airframe=airframe,
                                       actuators=actuators)
        base = env.unwrapped
        if not isinstance(base, UASFaultVectorEnv):
            raise ValueError(
                f"UKFBankVectorObservation needs the native UASFault-v0 vector environment, "
                f"gym.make_vec('UASFault-v0', num_envs=N) (vectorization_mode None or "
                f"'vector_entry_point', the default), got {type(base).__name__}. For "
                f"Gymnasium's sync or async vector env, wrap each environment instead: "
                f"gym.make_vec('UASFault-v0', num_envs=N, vectorization_mode='sync', "
                f"wrappers=[detectors.UKFBankObservation]) (or 'async')")
        VectorObservationWrapper.__init__(self, env)
        n = env.num_envs
        feed = EnvFeed(base, type(self).__name__)
        self._feed = feed
        self.engine = engine
        self.replace_measurements = replace_measurements
        self.bank = make_bank(n, feed, engine, airframe, bank_params)
        self.decision = FaultDecision(n, feed.dt, actuators, decision_params)
        inner = env.single_observation_space
        assert isinstance(inner, spaces.Box)
        self._n_inner = inner.shape[0]
        width = self._n_inner + len(DETECTOR_OBSERVATION)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(width,),
                                                   dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._ended = np.zeros(n, dtype=np.bool_)
        self._last = np.zeros((n, feed.sensor_std.shape[0]))  # last finite sample per env
        # The bank's per-filter repair counts (2N,).
        self._repairs = self.bank.repair_counts

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environments (all, or ``options["reset_mask"]``) and their filters."""
        # The vector env takes a list of seeds too (VectorEnv's annotation says int only).
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        mask = (options or {}).get("reset_mask")
        if mask is None:
            mask = np.ones(self.num_envs, dtype=np.bool_)
        rows = np.flatnonzero(mask)
        self._reset_filters(rows)
        self._ended[rows] = False
        info["detector"] = with_masks(self._detector_info(), mask)
        info["_detector"] = np.array(mask, dtype=np.bool_)
        return self.observations(obs), info

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, dict[str, Any]]:
        """Step the environments, then run every filter over the step's sub-steps."""
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        cmd, samples = self._feed.commands(), self._feed.samples()
        if isinstance(self.bank, UKFBank):
            for k in range(samples.shape[1]):
                sample = self._finite(samples[:, k])
                self.bank.step(sample, self.decision.healthy(cmd))
                self.decision.step(self.bank.angle_of_attack(sample), self.bank.delta_hat,
                                   self.bank.delta_std)
        else:  # it leaves out what did not arrive, or is not finite
            step_samples(samples, cmd, self.bank, self.decision)
        if self.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP and self._ended.any():
            # These environments returned their reset observation this step: the filters
            # start over (their step above, on the reset sample, is discarded).
            self._reset_filters(np.flatnonzero(self._ended))
        self._ended = np.logical_or(terminated, truncated)
        info["detector"] = with_masks(self._detector_info(),
                                      np.ones(self.num_envs, dtype=np.bool_))
        info["_detector"] = np.ones(self.num_envs, dtype=np.bool_)
        return self.observations(obs), rewards, terminated, truncated, info

    def observations(self, observations: np.ndarray) -> np.ndarray:
        """The env's observations (N, 15 + A) with the detector's entries appended."""
        n = self._n_inner
        if np.shape(observations) != (self.num_envs, n):
            raise ValueError(f"observations must have shape ({self.num_envs}, {n}) (the "
                             f"inner env's), got {np.shape(observations)}")
        out = np.empty((self.num_envs, n + len(DETECTOR_OBSERVATION)), dtype=np.float32)
        d = self.decision
        detector_observations(observations, self.bank.delta_hat, self.bank.delta_std, d.z,
                              d.flag, out)
        if self.replace_measurements:
            out[:, :8] = self.bank.x_hat
        return out

    # --- helpers ----------------------------------------------------------------------
    def _reset_filters(self, rows: np.ndarray) -> None:
        """Start the filters and decision logic of ``rows`` from their reset
        (:meth:`EnvFeed.start`)."""
        sample, surfaces, cmd = self._feed.start()
        for i in rows.tolist():
            self.bank.reset(i, sample[i], surfaces[i])
            self.decision.reset(i, cmd[i])
        self._last[rows] = sample[rows]

    def _finite(self, sample: np.ndarray) -> np.ndarray:
        """``sample`` (N, 13) with non-finite rows replaced by their previous sample."""
        ok = np.isfinite(sample).all(axis=1)
        if not ok.all():
            sample = np.where(ok[:, np.newaxis], sample, self._last)
        self._last[:] = sample
        return sample

    def _detector_info(self) -> dict[str, Any]:
        d = self.decision
        hat, std = self.bank.delta_hat, self.bank.delta_std

        def pair(arr: np.ndarray) -> dict[str, np.ndarray]:
            return {a: arr[:, j].copy() for j, a in enumerate(ACTUATORS)}

        def times(arr: np.ndarray) -> dict[str, np.ndarray]:
            return pair(np.where(d.flag, arr, np.nan))

        return {
            "delta_hat": pair(hat),
            "delta_std": pair(std),
            "delta_calibrated": pair(hat - d.offset),
            "x_hat": self.bank.x_hat.copy(),
            "residual": pair(d.z),
            "fault": pair(d.flag),
            "fault_kind": pair(_KIND_NAMES[d.kind]),
            "kind_confidence": pair(d.confidence),
            "detection_time": times(d.detection_time),
            "onset_time": times(d.onset_time),
            "healthy": pair(d.reference),
            "covariance_repairs": self._repairs.reshape(self.num_envs, 2).sum(axis=1),
        }
