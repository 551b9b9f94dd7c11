"""Gymnasium wrapper that runs the UKF bank and the decision logic on ``UASFault-v0``."""

from __future__ import annotations

from typing import Any, Protocol, SupportsFloat

import gymnasium as gym
import numba
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs
from numba import njit

from detectors.bank import ENGINES, FROM_UKF1, BankParams, UKFBank, state_estimate
from detectors.bank_kernel import (
    call_compiled,
    compiled_address,
    group_buffers,
    group_step,
    store_views,
)
from detectors.decision import (
    CONFIDENCE,
    DETECT,
    KIND_NAMES,
    OFFSET,
    ONSET,
    REFERENCE,
    DecisionParams,
    FaultDecision,
    Z,
    decide,
    healthy_step,
)
from detectors.inertial_bank import InertialBank, unsupported
from detectors.layout import ALPHA
from uasfault_env._numba_cache import compile_in_child
from uasfault_env._pickling import keep_views
from uasfault_env.actuators import CHANNELS, ActuatorParams
from uasfault_env.env import FlightBatch, UASFaultEnv
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorSuite, suite_name
from uasfault_env.simulator import Simulator
from uasfault_env.validation import check_bool, check_choice, check_optional

# The bank and the decision logic keep named views of packed buffers (their compiled
# kernels' arguments): copies of a wrapper (pickle, deepcopy) must keep them attached.
keep_views(UKFBank, FaultDecision)
#: The banks: the paper's on vanes and a thrust gauge, or the one on a small UAS's sensors.
Bank = UKFBank | InertialBank

#: Channels of the surfaces in a command row (:data:`uasfault_env.actuators.CHANNELS`).
_AIL_L, _AIL_R, _ELE_L, _ELE_R = (CHANNELS.index(name) for name in (
    "aileron_left", "aileron_right", "elevator_left", "elevator_right"))
#: The actuators the detector estimates, in the order of its (N, 2) arrays.
ACTUATORS = ("aileron", "elevator")
#: Entries appended to the observation, in order.
DETECTOR_OBSERVATION = ("aileron_hat", "elevator_hat", "aileron_std", "elevator_std",
                        "aileron_residual", "elevator_residual", "aileron_fault",
                        "elevator_fault")
#: The numbers of ``info["detector"]`` that :func:`_single_outputs` packs into a row,
#: an (aileron, elevator) pair each, in this order: entry ``name`` of actuator j (0
#: aileron, 1 elevator) is at ``INFO_AT[name] + j``.
INFO_ROW = ("delta_hat", "delta_std", "residual", "fault", "detection_time", "onset_time",
            "kind_confidence", "healthy", "fault_kind", "delta_calibrated")
INFO_AT = {name: 2 * k for k, name in enumerate(INFO_ROW)}
(_HAT, _STD, _RESIDUAL, _FAULT, _DETECTION, _ONSET, _CONFIDENCE, _HEALTHY, _KIND,
 _CALIBRATED) = (INFO_AT[name] for name in INFO_ROW)
#: Length of the packed row.
INFO_WIDTH = 2 * len(INFO_ROW)


@njit(cache=True)
def detector_observations(obs: np.ndarray, hat: np.ndarray, std: np.ndarray, z: np.ndarray,
                          flag: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (N, n + 8): each env's observation row (N, n), then the detector's
    entries in the order of :data:`DETECTOR_OBSERVATION` (one compiled call)."""
    n = obs.shape[1]
    for i in range(obs.shape[0]):
        for j in range(n):
            out[i, j] = obs[i, j]
        for k in range(2):
            out[i, n + k] = hat[i, k]
            out[i, n + 2 + k] = std[i, k]
            out[i, n + 4 + k] = z[i, k]
            out[i, n + 6 + k] = flag[i, k]


@njit(cache=True)
def _single_outputs(obs: np.ndarray, hat: np.ndarray, std: np.ndarray, decided: np.ndarray,
                    flag: np.ndarray, kind: np.ndarray, states: np.ndarray, replace: bool,
                    out: np.ndarray, row: np.ndarray, x_hat: np.ndarray) -> None:
    """Aircraft 0's outputs in one compiled call: its observation ``obs`` (n,) with the
    detector's entries into ``out`` (n + 8,) (the state estimate in place of the first 8
    if ``replace``), its state estimate (:attr:`UKFBank.x_hat`) from the filters'
    ``states`` into ``x_hat`` (1, 8), and its info numbers into ``row`` (``INFO_WIDTH``,),
    laid out as :data:`INFO_ROW`: the estimates ``hat``, ``std``, columns of the decision's
    packed state ``decided`` (:attr:`FaultDecision.state`), the flags ``flag``, the kinds
    ``kind`` and the calibrated estimate."""
    state_estimate(states[:2], FROM_UKF1, x_hat)
    detector_observations(obs.reshape((1, obs.shape[0])), hat, std, decided[:, :, Z], flag,
                          out.reshape((1, out.shape[0])))
    if replace:
        for j in range(8):
            out[j] = x_hat[0, j]
    for j in range(2):
        d = decided[0, j]
        row[_HAT + j], row[_STD + j] = hat[0, j], std[0, j]
        row[_RESIDUAL + j], row[_FAULT + j] = d[Z], flag[0, j]
        row[_DETECTION + j], row[_ONSET + j] = d[DETECT], d[ONSET]
        row[_CONFIDENCE + j], row[_HEALTHY + j] = d[CONFIDENCE], d[REFERENCE]
        row[_KIND + j] = kind[0, j]
        row[_CALIBRATED + j] = hat[0, j] - d[OFFSET]


@njit(cache=True)
def _single_step(samples: np.ndarray, commands: np.ndarray, obs: np.ndarray, replace: bool,
                 out: np.ndarray, row: np.ndarray, x_hat: np.ndarray, bank: tuple[Any, ...],
                 decision: tuple[Any, ...], group_step_at: int, group_step_key: int) -> None:
    """One env step of a single aircraft's detector in one compiled call: per sensor sample
    of ``samples`` (sub-steps, 13), the healthy servos with the ``commands`` (1, 5)
    applied over the step, the bank (its one group, the aircraft's ``pair`` of filters)
    and the decision logic; then :func:`_single_outputs`. ``bank`` and ``decision`` are
    :class:`~detectors.bank.BankKernelState` (of one aircraft: ``large`` and ``small`` are
    None) and :class:`~detectors.decision.DecisionKernelState` as plain tuples. The bank's step is
    called at ``group_step_at`` (:func:`~detectors.bank_kernel.compiled_address` of
    :meth:`UKFBankObservation._group_step_args`; ``group_step_key`` names its types).
    """
    order, _, _, pair, kp_record, consts, R, store, repairs = bank  # BankKernelState
    servo, inputs, _, dt, _, decided, flag, kind, _, _ = decision  # DecisionKernelState
    # (sizes not as literals: the overloads compiled from Python)
    states, _, _, _, hat, std = store_views(store, commands.shape[0])
    buffers = group_buffers(2 * commands.shape[0])
    for k in range(samples.shape[0]):
        sample = samples[k:k + 1]
        healthy_step(dt, commands, servo, decided, inputs)
        call_compiled(group_step_at, group_step_key, (
            0, pair, sample, inputs, order, kp_record, consts, R, store, repairs, buffers))
        decide(decision, hat, std, sample[:, ALPHA])
    _single_outputs(obs, hat, std, decided, flag, kind, states, replace, out, row, x_hat)


class FlyingEnv(Protocol):
    """What :class:`EnvFeed` needs of an unwrapped env (both ``UASFault-v0`` envs have it)."""

    @property
    def sim(self) -> Simulator: ...

    @property
    def sensors(self) -> SensorSuite: ...

    @property
    def flight(self) -> FlightBatch: ...


def check_detector_sensors(suite: SensorSuite, who: str) -> None:
    """``ValueError`` unless the detector can fly ``suite``: a suite of the ``"paper"``
    kind (:attr:`~uasfault_env.sensors.SensorSuite.paper_form`), whose samples the paper's
    bank takes, or one that :class:`~detectors.inertial_bank.InertialBank` can fly (gyros,
    attitude, airspeed, barometer, accelerometers or vanes, RPM or thrust, on time). The
    message names what the suite lacks or does that the bank cannot follow
    (:func:`detectors.inertial_bank.unsupported`)."""
    if suite.paper_form:
        return
    why = unsupported(suite)
    if why:
        raise ValueError(f"{who} cannot use the sensor suite {suite_name(suite)!r}: "
                         f"{'; '.join(why)}")


def make_bank(num: int, feed: EnvFeed, engine: str, airframe: AerosondeParams | None,
              params: BankParams | None) -> Bank:
    """The bank for the feed's suite: :class:`~detectors.bank.UKFBank` on a ``"paper"``
    kind of suite (the sensors' noise from its data sheet), else
    :class:`~detectors.inertial_bank.InertialBank`."""
    if feed.suite.paper_form:
        return UKFBank(num, feed.dt, feed.sensor_std, airframe=airframe, params=params,
                       engine=engine)
    return InertialBank(num, feed.dt, feed.suite, airframe=airframe, params=params,
                        engine=engine)


def step_samples(samples: np.ndarray, commands: np.ndarray, bank: Bank,
                 decision: FaultDecision) -> None:
    """Run the ``bank`` and the ``decision`` over an env step's sub-steps from Python:
    per sample of ``samples`` (N, substeps, C), the healthy servos under the ``commands``
    (N, 5) applied over the step, the bank's step, the decision's."""
    for k in range(samples.shape[1]):
        sample = samples[:, k]
        bank.step(sample, decision.healthy(commands))
        decision.step(bank.angle_of_attack(sample), bank.delta_hat, bank.delta_std)


class EnvFeed:
    """What the detector wrappers read from a ``UASFault-v0`` env: the one contract between
    the env (single, :class:`~uasfault_env.env.UASFaultEnv`, or native vector,
    :class:`~uasfault_env.vector_env.UASFaultVectorEnv`) and the detector.

    Row i is environment i (one row for the single env). The numbers are those of the env's
    ``info``, read from its simulator's arrays (views, valid until the env's next step or
    reset), which spares the detector a dict lookup per channel and sub-step:

    * :attr:`dt` (s): the simulation step, the filters' step (the control step, the env's
      ``dt``, spans ``substeps`` of them);
    * :attr:`suite`: the sensor suite (the bank's data sheet);
    * :attr:`sensor_std` (C,): the sensors' standard deviations (the suite's white
      noise: their data sheet, not the episode's realised sensors);
    * :meth:`samples` (N, substeps, C): the sensor samples of the last step's sub-steps
      (``info["measurement_substeps"]``: NaN where a channel delivered none), or the
      reset's;
    * :meth:`commands` (N, 5): the channel commands applied over the last step
      (``info["actuators"]["<channel>_cmd"]``), or the reset's trim commands;
    * :meth:`start` (a reset's): the last sample, the effective aileron and elevator
      commands (``info["actuators"]["aileron_cmd"]``, ``"elevator_cmd"``) and the channel
      commands of each row, from which the filters and the healthy servos start.

    Args:
        base: the unwrapped env (``env.unwrapped``).
        who: the wrapper, for the error of a suite it cannot use
            (:func:`check_detector_sensors`).
    """

    def __init__(self, base: FlyingEnv, who: str = "the detector") -> None:
        suites = set(base.flight.suites)
        if len(suites) > 1:
            raise ValueError(f"{who} needs one sensor suite for every environment; the "
                             f"vector env mixes {len(suites)}")
        check_detector_sensors(base.sensors, who)
        self._sim = base.sim
        self.dt: float = self._sim.dt
        self.suite: SensorSuite = base.sensors
        self.sensor_std: np.ndarray = base.sensors.channel_values("noise")

    def samples(self) -> np.ndarray:
        """(N, substeps, C) sensor samples of the last step's sub-steps (a view)."""
        return self._sim.meas_sub

    def commands(self) -> np.ndarray:
        """(N, 5) channel commands applied over the last step (a view)."""
        return self._sim.cmd

    def start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """After a reset: per row the last sensor sample (N, C), the effective aileron and
        elevator commands (N, 2; rad) and the channel commands (N, 5) (copies)."""
        cmd = self._sim.cmd
        surfaces = np.stack([0.5 * (cmd[:, _AIL_L] - cmd[:, _AIL_R]),
                             0.5 * (cmd[:, _ELE_L] + cmd[:, _ELE_R])], axis=1)
        return self._sim.meas_sub[:, -1].copy(), surfaces, cmd.copy()


def check_wrapper_args(engine: str, replace_measurements: object, airframe: object,
                       actuators: object, bank_params: object = None,
                       decision_params: object = None) -> None:
    """Validate the detector wrappers' shared arguments: an error naming the field
    (:mod:`uasfault_env.validation`; a wrong type is a ``TypeError`` and a ``ValueError``)."""
    check_choice(engine, "engine", ENGINES)
    check_bool(replace_measurements, "replace_measurements")
    check_optional(airframe, AerosondeParams, "airframe", "the nominal Aerosonde")
    check_optional(actuators, ActuatorParams, "actuators", "the nominal servos")
    check_optional(bank_params, BankParams, "bank_params", "the default tuning")
    check_optional(decision_params, DecisionParams, "decision_params", "the defaults")


class UKFBankObservation(gym.ObservationWrapper[np.ndarray, np.ndarray, np.ndarray],
                         RecordConstructorArgs):
    """Append the fault detector's outputs to the observation of ``UASFault-v0``.

    Every simulation sub-step, the bank of two UKFs estimates the effective aileron and
    elevator from the sensor samples, and the decision logic
    (:class:`detectors.decision.FaultDecision`) flags and classifies faults. The bank is
    the paper's (:class:`detectors.bank.UKFBank`, on vanes and a thrust gauge) on a
    ``"paper"`` kind of suite, else the one on a small UAS's sensors
    (:class:`detectors.inertial_bank.InertialBank`: gyros, accelerometers, attitude, pitot,
    barometer, RPM, each channel when it arrives).

    Observation: the env's, then ``DETECTOR_OBSERVATION``: estimated effective aileron and
    elevator (rad), their standard deviations (rad), the normalised residuals against the
    healthy actuator model (dimensionless) and the fault flags (0/1). With
    ``replace_measurements=True`` the UKF's ``u v w p q r phi theta`` estimate replaces the
    first eight (measured) entries.

    ``info["detector"]``: ``delta_hat``, ``delta_std`` (dicts keyed ``aileron``,
    ``elevator``, rad: the bank's estimates), ``delta_calibrated`` (dict, rad: the estimate
    less the decision's calibration of the model's error, the better estimate of the
    true surface when the plant differs from the model), ``x_hat`` (array (8,), ``u v w p
    q r phi theta``, ``u v w`` relative to the air), ``residual`` (dict), ``fault`` (dict
    of bool), ``fault_kind`` (dict of kind names or "none"), ``kind_confidence`` (dict in
    [0, 1]), ``detection_time`` and ``onset_time`` (dicts of s or None), ``healthy``
    (dict: where healthy surfaces would be, rad), ``covariance_repairs`` (int: how many
    times a filter's covariance was repaired to stay positive definite since the wrapper
    was built; the batched engine counts them, the filterpy engine raises instead, 0).

    The detector's model is its own: ``airframe`` and ``actuators`` default to the nominal
    Aerosonde and servos, whatever plant the episode flies (with ``plant_uncertainty``
    the realised plant differs from them, as a real aircraft differs from its model). It
    takes the sensors' noise levels and biases' spreads from the env's suite (their data
    sheet), never the episode's realised sensors, and refuses a suite it cannot fly with an
    error naming what it lacks (:func:`check_detector_sensors`).

    Args:
        env: a ``UASFault-v0`` environment (possibly wrapped).
        engine: ``"batched"`` (compiled) or ``"filterpy"`` (reference).
        replace_measurements: put the UKF state estimate in place of the measurements.
        bank_params: filter tuning. decision_params: decision-logic settings.
        airframe: the detector's airframe model (default the nominal Aerosonde).
        actuators: the detector's servo model, for its healthy replica (default nominal).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], engine: str = "batched",
                 replace_measurements: bool = False, bank_params: BankParams | None = None,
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
        gym.ObservationWrapper.__init__(self, env)
        base = env.unwrapped
        if not isinstance(base, UASFaultEnv):
            raise ValueError("UKFBankObservation needs a UASFault-v0 environment "
                             f"(got {type(base).__name__})")
        feed = EnvFeed(base, type(self).__name__)
        self.engine = engine
        self.replace_measurements = replace_measurements
        self.bank = make_bank(1, feed, engine, airframe, bank_params)
        self.decision = FaultDecision(1, feed.dt, actuators, decision_params)
        inner = env.observation_space
        assert isinstance(inner, spaces.Box)
        n = inner.shape[0] + len(DETECTOR_OBSERVATION)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)
        self._size = n
        self._feed = feed
        self._row = np.zeros(INFO_WIDTH)  # the info's numbers (INFO_ROW)
        # The compiled step's state arguments (the paper's bank, batched engine: bank and
        # decision in one call; plain tuples: see BankKernelState).
        self._kernel_state = ((tuple(self.bank.kernel_state()),
                               tuple(self.decision.kernel_state()))
                              if engine == "batched" and isinstance(self.bank, UKFBank)
                              else None)
        # The bank's per-filter repair counts.
        self._repairs = self.bank.repair_counts
        # Where the bank's step is compiled (an address of this process, found at the
        # first step: see _single_step), and the number that names its argument types.
        self._group_step = (0, 0)
        # From an empty cache, the bank's step (the largest kernel) compiles in a child
        # process while the env's kernels and _single_step compile here
        # (uasfault_env._numba_cache.compile_in_child).
        self._child = (None if self._kernel_state is None else compile_in_child(
            [(group_step, self._group_step_args(feed.samples()))]))

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        sample, surfaces, commands = self._feed.start()
        self.bank.reset(0, sample[0], surfaces[0])
        self.decision.reset(0, commands[0])
        out, info["detector"] = self._outputs(obs)
        return out, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                  dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        samples, commands = self._feed.samples(), self._feed.commands()
        if self._kernel_state is None:
            step_samples(samples, commands, self.bank, self.decision)
            out, info["detector"] = self._outputs(obs)
        else:
            if not self._group_step[0]:
                self._first_step(samples, commands, obs)
            args = self._step_args(samples, commands, obs)
            _single_step(*args)
            out = args[4]
            info["detector"] = self._info(args[6])
        return out, reward, terminated, truncated, info

    def _first_step(self, samples: np.ndarray, commands: np.ndarray, obs: np.ndarray) -> None:
        """Before the first step (of this process): find the bank's step kernel, after the
        child that compiles it, if any (compiling :func:`_single_step` meanwhile)."""
        if self._child is not None:
            args = self._step_args(samples, commands, obs)
            _single_step.compile(tuple(map(numba.typeof, args)))
            self._child.wait()
            self._child = None
        self._group_step = compiled_address(group_step, self._group_step_args(samples))

    def _step_args(self, samples: np.ndarray, commands: np.ndarray,
                   obs: np.ndarray) -> tuple[Any, ...]:
        """The arguments of :func:`_single_step` for the env's ``samples``, ``commands``
        and observation ``obs``, with new output arrays (``out``, then ``x_hat`` 7th)."""
        assert self._kernel_state is not None
        return (samples[0], commands, obs, self.replace_measurements,
                np.empty(self._size, dtype=np.float32), self._row, np.empty((1, 8)),
                *self._kernel_state, *self._group_step)

    def _group_step_args(self, samples: np.ndarray) -> tuple[Any, ...]:
        """Arguments of the types :func:`_single_step` calls the bank's step with."""
        assert self._kernel_state is not None
        order, _, _, pair, kp_record, consts, R, store, repairs = self._kernel_state[0]
        inputs = self._kernel_state[1][1]
        return (0, pair, samples[0, :1], inputs, order, kp_record, consts, R, store, repairs,
                group_buffers(2))

    def __getstate__(self) -> dict[str, Any]:
        # The address of the bank's step is this process's: a copy finds its own.
        return {**self.__dict__, "_group_step": (0, 0)}

    def observation(self, observation: np.ndarray) -> np.ndarray:
        n = self._size - len(DETECTOR_OBSERVATION)
        if np.shape(observation) != (n,):
            raise ValueError(f"observation must have shape ({n},) (the inner env's), got "
                             f"{np.shape(observation)}")
        return self._outputs(observation)[0]

    def _outputs(self, observation: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation with the detector's entries, and ``info["detector"]`` (after
        the bank and decision have stepped)."""
        out = np.empty(self._size, dtype=np.float32)
        x_hat = np.empty((1, 8))
        d = self.decision
        _single_outputs(observation, self.bank.delta_hat, self.bank.delta_std, d.state, d.flag,
                        d.kind, self.bank.states, self.replace_measurements, out, self._row,
                        x_hat)
        return out, self._info(x_hat)

    def _info(self, x_hat: np.ndarray) -> dict[str, Any]:
        """``info["detector"]`` from the numbers :func:`_single_outputs` packed."""
        v = self._row.tolist()
        fa, fe = v[_FAULT] != 0.0, v[_FAULT + 1] != 0.0
        return {
            "delta_hat": {"aileron": v[_HAT], "elevator": v[_HAT + 1]},
            "delta_std": {"aileron": v[_STD], "elevator": v[_STD + 1]},
            "x_hat": x_hat[0],
            "residual": {"aileron": v[_RESIDUAL], "elevator": v[_RESIDUAL + 1]},
            "fault": {"aileron": fa, "elevator": fe},
            "fault_kind": {"aileron": KIND_NAMES[int(v[_KIND])],
                           "elevator": KIND_NAMES[int(v[_KIND + 1])]},
            "kind_confidence": {"aileron": v[_CONFIDENCE], "elevator": v[_CONFIDENCE + 1]},
            "detection_time": {"aileron": v[_DETECTION] if fa else None,
                               "elevator": v[_DETECTION + 1] if fe else None},
            "onset_time": {"aileron": v[_ONSET] if fa else None,
                           "elevator": v[_ONSET + 1] if fe else None},
            "healthy": {"aileron": v[_HEALTHY], "elevator": v[_HEALTHY + 1]},
            "delta_calibrated": {"aileron": v[_CALIBRATED], "elevator": v[_CALIBRATED + 1]},
            "covariance_repairs": int(self._repairs.sum()),
        }
