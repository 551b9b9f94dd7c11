"""``UASFault-v0``: hold the seed paper's cruise while actuators fail.

The environment composes the simulator (plant, actuators, faults, wind, sensors) and the
task (references, reward, termination); it owns no physics of its own. The composition
itself, :class:`FlightBatch`, works on N aircraft at once, so that this single environment
(N = 1) and the vector environment (:mod:`uasfault_env.vector_env`) share every line of it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from uasfault_env import info_layout as layout
from uasfault_env.actuators import CHANNELS, ActuatorParams
from uasfault_env.config import (
    ACTION_MODES,
    EnvConfig,
    FaultSpec,
    WindSpec,
    check_faults,
    per_env_specs,
    resolve_wind,
    split_faults,
)
from uasfault_env.faults import Fault, FaultSampler, preset
from uasfault_env.params import AerosondeParams
from uasfault_env.portable_linalg import lstsq
from uasfault_env.references import (
    REFERENCE_NAMES,
    Manoeuvres,
    ReferenceSchedule,
    follow_schedules,
)
from uasfault_env.sensor_faults import SensorFault
from uasfault_env.sensors import SensorParams, SensorSuite, channel_sigma_fallback
from uasfault_env.simulator import Simulator
from uasfault_env.task import (
    OBSERVATION_NAMES,
    REWARD_TERMS,
    TaskParams,
    evaluate,
    observation_columns,
    observation_names,
    observe,
)
from uasfault_env.trim import TrimPoint, trim
from uasfault_env.uncertainty import PlantUncertainty, RealisedPlant
from uasfault_env.validation import check_actions
from uasfault_env.wind import TURBULENCE_LEVELS, WindParams

#: Episode length in steps at the defaults (``duration`` 100 s, a control step of 0.01 s):
#: the paper's 100 s runs. The environments end an episode at ``duration`` seconds
#: themselves (:func:`episode_steps`), whatever the step; this is only that number at the
#: defaults (the registration has no ``max_episode_steps`` of its own).
MAX_EPISODE_STEPS = 10_000
__all__ = ["ACTION_COMPONENTS", "ACTION_MODES", "MAX_EPISODE_STEPS", "OBSERVATION_NAMES",
           "EnvConfig", "FaultSpec", "FlightBatch", "UASFaultEnv", "UASFaultV1Env", "WindSpec",
           "check_actions", "check_faults", "episode_steps", "info_row", "render_snapshot",
           "resolve_wind", "with_default_sensors"]


#: The components of an action, per action mode (the observation's ``prev_<component>``).
ACTION_COMPONENTS = {"effective": ("aileron", "elevator", "throttle"), "surfaces": CHANNELS}


def action_matrix(mode: str, actuators: ActuatorParams) -> tuple[np.ndarray, np.ndarray]:
    """Affine map ``cmd = M @ action + b`` from normalised actions to the 5 channels."""
    ail, ele = actuators.aileron_limit, actuators.elevator_limit
    lo, hi = actuators.throttle_min, actuators.throttle_max
    if mode == "effective":
        m = np.array([[ail, 0, 0], [-ail, 0, 0], [0, ele, 0], [0, ele, 0],
                      [0, 0, 0.5 * (hi - lo)]], dtype=np.float64)
    elif mode == "surfaces":
        m = np.diag([ail, ail, ele, ele, 0.5 * (hi - lo)]).astype(np.float64)
    else:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {mode!r}")
    offset = np.array([0.0, 0.0, 0.0, 0.0, 0.5 * (hi + lo)])
    return m, offset


@njit(cache=True)
def _apply(actions: np.ndarray, action: np.ndarray, prev_action: np.ndarray, m: np.ndarray,
           offset: np.ndarray, cmd: np.ndarray) -> bool:
    """Unless some entry of ``actions`` (N, A) is NaN or inf (then return False and change
    nothing): keep ``action`` in ``prev_action``, set ``action`` to ``actions`` clipped to
    [-1, 1] and ``cmd[i] = m @ action[i] + offset``, summed in a fixed order (not BLAS, so
    that row i's command does not depend on how many rows there are)."""
    n, a = actions.shape
    for i in range(n):
        for j in range(a):
            if not math.isfinite(actions[i, j]):
                return False
    for i in range(n):
        for j in range(a):
            prev_action[i, j] = action[i, j]
            action[i, j] = min(max(actions[i, j], -1.0), 1.0)
        for c in range(m.shape[0]):
            acc = 0.0
            for j in range(a):
                acc += m[c, j] * action[i, j]
            cmd[i, c] = acc + offset[c]
    return True


@njit(cache=True)
def _pack_rows(start: int, stop: int, t: np.ndarray, x: np.ndarray, air: np.ndarray,
               pos: np.ndarray, cmd: np.ndarray, healthy: np.ndarray, kinds: np.ndarray,
               terms: np.ndarray, refs: np.ndarray, reason: np.ndarray,
               out: np.ndarray) -> None:
    """Rows ``start:stop``'s info numbers into the same rows of ``out`` (N,
    :data:`~uasfault_env.info_layout.ROW_WIDTH`), at the offsets of
    :data:`~uasfault_env.info_layout.INFO_LAYOUT`: time, 12 states, air data, 5 positions,
    5 commands, the effective aileron and elevator and their commands, 4 healthy surfaces
    and the effective healthy aileron and elevator, fault kind codes, reward terms,
    references, the termination code."""
    for i in range(start, stop):
        row = out[i]
        row[layout.TIME] = t[i]
        for j in range(12):
            row[layout.STATE + j] = x[i, j]
        for j in range(3):
            row[layout.AIR + j] = air[i, j]
        for j in range(5):
            row[layout.POSITION + j] = pos[i, j]
            row[layout.COMMAND + j] = cmd[i, j]
        row[layout.EFFECTIVE] = 0.5 * (pos[i, 0] - pos[i, 1])
        row[layout.EFFECTIVE + 1] = 0.5 * (pos[i, 2] + pos[i, 3])
        row[layout.EFFECTIVE + 2] = 0.5 * (cmd[i, 0] - cmd[i, 1])
        row[layout.EFFECTIVE + 3] = 0.5 * (cmd[i, 2] + cmd[i, 3])
        for j in range(4):
            row[layout.HEALTHY + j] = healthy[i, j]
            row[layout.FAULTS + j] = kinds[i, j]
        row[layout.EFFECTIVE_HEALTHY] = 0.5 * (healthy[i, 0] - healthy[i, 1])
        row[layout.EFFECTIVE_HEALTHY + 1] = 0.5 * (healthy[i, 2] + healthy[i, 3])
        for j in range(terms.shape[1]):
            row[layout.TERMS + j] = terms[i, j]
        for j in range(refs.shape[1]):
            row[layout.REFERENCES + j] = refs[i, j]
        row[layout.TERMINATION] = reason[i]


# --- fault specifications ---------------------------------------------------------------
def resolve_faults(spec: FaultSpec, sampler: FaultSampler, duration: float,
                   rng: np.random.Generator, sensors: SensorSuite,
                   ) -> tuple[tuple[Fault, ...], tuple[SensorFault, ...]]:
    """The actuator and sensor faults of one episode: sampled (``"random"``, from ``rng``;
    sensor faults only when the sampler has ``sensor_faults``), a preset or as given."""
    if spec == "random":
        faults = sampler.sample(rng, duration)
        if sampler.sensor_faults is None:
            return faults, ()
        return faults, sampler.sensor_faults.sample(rng, duration, sensors,
                                                    sensor_scales(sensors))
    if spec == "none":
        return (), ()
    if isinstance(spec, str):
        return preset(spec), ()
    return split_faults(spec)


def sensor_scales(sensors: SensorSuite) -> np.ndarray:
    """Each channel's scale of error, its noise-on preset's where the suite has none
    (the unit of sampled sensor faults)."""
    sigma = sensors.sigma()
    out: np.ndarray = np.where(sigma > 0.0, sigma, channel_sigma_fallback(sensors.channels))
    return out


def episode_steps(duration: float, step: float) -> int:
    """Control steps of ``step`` seconds in an episode of ``duration`` seconds: the nearest
    whole number when ``duration`` is one to 1e-6 relative (so that a step given in float32,
    ``np.float32(0.01)``, still makes 10,000 steps of 100 s), else rounded up (at least 1)."""
    n = duration / step
    k = round(n)
    if abs(n - k) <= 1e-6 * max(1.0, n):
        return max(1, k)
    return max(1, math.ceil(n))


# --- the composition ----------------------------------------------------------------------
class Configured:
    """The configuration's fields as read-only attributes, under the names the
    environments have always had: one definition for :class:`FlightBatch` and both
    environments, which set :attr:`config`."""

    config: EnvConfig

    @property
    def action_mode(self) -> str:
        """``"effective"`` or ``"surfaces"``."""
        return self.config.action_mode

    @property
    def airframe(self) -> AerosondeParams:
        """The nominal airframe."""
        return self.config.airframe

    @property
    def actuator_params(self) -> ActuatorParams:
        """The nominal servos and the travel limits."""
        return self.config.actuators

    @property
    def sensor_params(self) -> SensorParams | None:
        """The noise levels of a ``"paper"``-form suite (None for another)."""
        return self.config.sensor_params

    @property
    def sensors(self) -> SensorSuite:
        """The sensor suite flown (environment 0's, for a vector env mixing suites)."""
        return self.config.suites[0]

    @property
    def sensor_channels(self) -> tuple[str, ...]:
        """The suite's channels: the order of ``info["measurement"]`` and of every
        ``info["measurement_*"]`` array's last axis."""
        return self.config.suites[0].channels

    @property
    def wind_params(self) -> WindParams | tuple[WindParams, ...]:
        """The wind as configured: one :class:`~uasfault_env.wind.WindParams`, or a tuple
        of N (one per environment)."""
        return self.config.wind

    @property
    def task(self) -> TaskParams:
        """References, reward weights and the safe envelope."""
        return self.config.task

    @property
    def sampler(self) -> FaultSampler:
        """The sampler of ``faults="random"``."""
        return self.config.sampler

    @property
    def plant_uncertainty(self) -> PlantUncertainty:
        """The spreads of the plant drawn each episode (disabled: the nominal plant)."""
        return self.config.plant_uncertainty

    @property
    def manoeuvres(self) -> Manoeuvres | None:
        """The reference steps, or None."""
        return self.config.manoeuvres

    @property
    def duration(self) -> float:
        """Episode length (s)."""
        return self.config.duration


class FlightBatch(Configured):
    """N aircraft flying the cruise task: the simulator composed with the task kernels.

    Configured by an :class:`~uasfault_env.config.EnvConfig` (``config``, keywords
    replacing its fields, or the keywords alone: those of :class:`UASFaultEnv`), trims the
    plant and holds the per-aircraft arrays (row i = aircraft i). Every method but
    :meth:`reset_aircraft` works on all N rows at once; row i's results do not depend on
    N. ``wind`` may also be a list of N specs (one per aircraft).

    Attributes:
        config: the :class:`~uasfault_env.config.EnvConfig`; its fields are also read as
            attributes (:class:`Configured`).
        sim: the :class:`~uasfault_env.simulator.Simulator`.
        refs: (N, 3) current references. action, prev_action: (N, A) normalised actions.
        terms: (N, 5) reward terms. reason: (N,) termination codes. obs: (N, D) float32,
            D the length of :attr:`observation_names`.
        trim_point, trim_surfaces, trim_action: the nominal plant's trim (the start of
            every episode without plant uncertainty).
        winds: the N aircraft's :class:`~uasfault_env.wind.WindParams`.
        schedules: each aircraft's :class:`~uasfault_env.references.ReferenceSchedule`
            of its current episode (None without manoeuvres).
        control_dt: the control step, ``dt * substeps`` (s). episode_steps: control steps
            in ``duration`` (:func:`episode_steps`).
        suites: the N aircraft's :class:`~uasfault_env.sensors.SensorSuite`.
        observation_names: every entry of an observation (:func:`~uasfault_env.task.
            observation_names`).
    """

    def __init__(self, num: int, config: EnvConfig | None = None, /, **kwargs: Any) -> None:
        self.config = config = EnvConfig.build(config, **kwargs)
        self.num = num
        if isinstance(config.wind, tuple):
            if len(config.wind) != num:
                raise ValueError(f"wind: a per-environment list needs num_envs={num} "
                                 f"entries, got {len(config.wind)}")
            self.winds = config.wind
        else:
            self.winds = (config.wind,) * num
        self.control_dt = config.control_dt
        self.episode_steps = episode_steps(config.duration, self.control_dt)
        self.faults = config.faults
        self.map, self.offset = action_matrix(config.action_mode, self.actuator_params)
        self.n_actions = self.map.shape[1]
        suites = config.suites
        if len(suites) not in (1, num):
            raise ValueError(f"sensors: a per-environment list needs num_envs={num} "
                             f"entries, got {len(suites)}")
        self.suites = suites if len(suites) == num else suites * num
        self.sim = Simulator(num, self.airframe, self.actuator_params, self.suites,
                             self.winds, config.dt, config.substeps)
        channels = self.sim.channels
        self.observation_names = observation_names(channels,
                                                   ACTION_COMPONENTS[config.action_mode])
        self._observed, self._errors = observation_columns(channels)
        self._read_row = layout.row_reader(channels)
        try:
            self.trim_point: TrimPoint = trim(self.task.airspeed, self.task.altitude,
                                              airframe=self.airframe,
                                              actuators=self.actuator_params)
        except RuntimeError as err:  # TrimError: the message names the feasible range
            raise ValueError(f"task: TaskParams.airspeed = {self.task.airspeed} m/s cannot "
                             f"be flown: {err}") from None
        self.trim_surfaces, self.trim_action = self._trim_controls(self.trim_point)
        # As arrays: the task kernel reads them by name (task.Weight, task.Bound).
        self._weights = np.array(self.task.weights())
        self._envelope = np.array(self.task.envelope(self.airframe.airspeed_range,
                                                     self.airframe.alpha_range,
                                                     self.airframe.beta_range))
        self.refs = np.zeros((num, 3))
        self.action = np.zeros((num, self.n_actions))
        self.prev_action = np.zeros((num, self.n_actions))
        self.terms = np.zeros((num, len(REWARD_TERMS)))
        self.reward = np.zeros(num)
        self.reason = np.zeros(num, dtype=np.int64)
        self.obs = np.zeros((num, len(self.observation_names)), dtype=np.float32)
        self._rows = np.zeros((num, layout.ROW_WIDTH))  # packed info rows
        self.schedules: list[ReferenceSchedule | None] = [None] * num
        capacity = 0
        if self.manoeuvres is not None:
            self._check_manoeuvres(self.manoeuvres)
            capacity = self.manoeuvres.capacity(self.duration)
        self._schedule_times = np.full((num, capacity), np.inf)
        self._schedule_values = np.zeros((num, capacity, len(REFERENCE_NAMES)))
        self._schedule_cursor = np.zeros(num, dtype=np.int64)

    def __getstate__(self) -> dict[str, Any]:
        # The info reader is generated code (not picklable): a copy gets its own.
        return {k: v for k, v in self.__dict__.items() if k != "_read_row"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._read_row = layout.row_reader(self.sim.channels)

    @property
    def plants(self) -> tuple[RealisedPlant, ...]:
        """Each aircraft's plant of its current episode."""
        return tuple(self.sim.plants)

    def _trim_controls(self, tp: TrimPoint) -> tuple[np.ndarray, np.ndarray]:
        """The channel positions and the normalised action of a trim point."""
        surfaces = np.array([tp.aileron, -tp.aileron, tp.elevator, tp.elevator, tp.throttle])
        action = lstsq(self.map, surfaces - self.offset)
        return surfaces, action

    def _check_manoeuvres(self, m: Manoeuvres) -> None:
        """``ValueError`` unless the nominal plant trims at both ends of the manoeuvres'
        airspeed range within the elevator's travel, and the lowest altitude reference
        stays above the ground."""
        lowest = self.task.altitude - self.task.altitude_spread - m.altitude_step
        if lowest <= 0.0:
            raise ValueError(f"manoeuvres.altitude_step: the altitude reference could go "
                             f"down to {lowest} m; it must stay above the ground")
        if m.airspeed_range is None:
            return
        limit = self.actuator_params.elevator_limit
        for va in m.airspeed_range:
            try:
                tp = trim(va, self.task.altitude, airframe=self.airframe,
                          actuators=self.actuator_params)
            except (RuntimeError, ValueError) as err:
                raise ValueError(f"manoeuvres.airspeed_range: no trim at {va} m/s ({err})"
                                 ) from None
            if abs(tp.elevator) > limit:
                raise ValueError(f"manoeuvres.airspeed_range: the trim at {va} m/s needs "
                                 f"{math.degrees(tp.elevator):.1f} deg of elevator, beyond "
                                 f"its travel of {math.degrees(limit):.1f} deg")

    def _trim_plant(self, plant: RealisedPlant) -> TrimPoint:
        """The trim of a realised plant at the task's cruise, or ``ValueError``."""
        try:
            tp = trim(self.task.airspeed, self.task.altitude, airframe=plant.airframe,
                      actuators=self.actuator_params)
        except RuntimeError as err:
            raise ValueError(f"plant_uncertainty: the plant drawn for this episode has no "
                             f"trim ({err}); reduce the spreads") from None
        limit = self.actuator_params.elevator_limit
        if abs(tp.elevator) > limit:
            raise ValueError(f"plant_uncertainty: the plant drawn for this episode trims "
                             f"with {math.degrees(tp.elevator):.1f} deg of elevator, beyond "
                             f"its travel of {math.degrees(limit):.1f} deg; reduce the "
                             f"spreads")
        return tp

    def reset_aircraft(self, index: int, spec: FaultSpec, rng: np.random.Generator,
                       ) -> tuple[tuple[Fault, ...], tuple[SensorFault, ...]]:
        """Start aircraft ``index``'s episode at trim; return its scheduled actuator and
        sensor faults.

        ``rng`` is the episode's generator: references (and the manoeuvres), faults and
        the simulator's streams come from its first three spawned children, in that
        order; with plant uncertainty a fourth child draws the realised plant, which the
        episode starts trimmed on. Call :meth:`observe` after.
        """
        uncertain = self.plant_uncertainty.enabled
        children = rng.spawn(4 if uncertain else 3)
        ref_rng, fault_rng, sim_rng = children[:3]
        self.refs[index] = self.task.sample_references(ref_rng)
        if self.manoeuvres is not None:
            self._set_schedule(index, self.manoeuvres.schedule(
                ref_rng, self.refs[index].copy(), self.duration))
        suite = self.suites[index]
        scheduled, sensor_faults = resolve_faults(spec, self.sampler, self.duration,
                                                  fault_rng, suite)
        plant = None
        tp, surfaces, action = self.trim_point, self.trim_surfaces, self.trim_action
        if uncertain:
            plant = self.plant_uncertainty.draw(children[3], self.airframe,
                                                self.actuator_params, suite)
            tp = self._trim_plant(plant)
            surfaces, action = self._trim_controls(tp)
        self.sim.reset_aircraft(index, tp.state, surfaces, scheduled, sim_rng, plant,
                                sensor_faults)
        self.action[index] = action
        self.prev_action[index] = action
        self.terms[index] = 0.0
        self.reward[index] = 0.0
        self.reason[index] = 0
        return scheduled, sensor_faults

    def _set_schedule(self, index: int, schedule: ReferenceSchedule) -> None:
        """Load aircraft ``index``'s reference changes (those at t <= 0 take effect now)."""
        k = len(schedule.times)
        self.schedules[index] = schedule
        self._schedule_times[index] = np.inf
        self._schedule_times[index, :k] = schedule.times
        self._schedule_values[index, :k] = schedule.values
        now = int(np.searchsorted(schedule.times, 0.0, side="right"))
        if now:
            self.refs[index] = schedule.values[now - 1]
        self._schedule_cursor[index] = now

    def apply(self, actions: np.ndarray) -> None:
        """Set the (N, A) normalised actions (clipped to [-1, 1]) and the commands.

        Raises:
            ValueError: if an action is NaN or inf (nothing is changed then).
        """
        if not _apply(actions, self.action, self.prev_action, self.map, self.offset,
                      self.sim.cmd):
            raise ValueError(f"action must be finite, got {actions}")

    def advance(self) -> None:
        """Step every aircraft, move the references on (manoeuvres), evaluate the task
        and observe."""
        sim = self.sim
        sim.step()
        if self.manoeuvres is not None:
            follow_schedules(sim.t, self._schedule_times, self._schedule_values,
                             self._schedule_cursor, self.refs)
        evaluate(sim.x, sim.air, self.refs, self.action, self.prev_action, self._weights,
                 self._envelope, self.terms, self.reward, self.reason)
        self.observe()

    def observe(self) -> None:
        """Fill :attr:`obs` from the latest samples."""
        observe(self.sim.meas, self._observed, self._errors, self.refs, self.action, self.obs)

    def rewards(self) -> np.ndarray:
        """(N,) rewards: the sum of each row's terms."""
        return self.reward.copy()

    def _pack(self, start: int, stop: int) -> None:
        """Pack rows ``start:stop`` of the info numbers into :attr:`_rows`."""
        sim = self.sim
        _pack_rows(start, stop, sim.t, sim.x, sim.air, sim.pos, sim.cmd, sim.healthy,
                   sim.kinds, self.terms, self.refs, self.reason, self._rows)

    def info(self) -> dict[str, Any]:
        """Every aircraft's info as arrays (row i = aircraft i), fresh copies.

        The keys of :class:`UASFaultEnv`'s info; each scalar becomes an (N,) array (names
        an object array of str) and each array gains a leading N axis. Read from the
        packed rows by :func:`~uasfault_env.info_layout.read_batch`.
        """
        sim, sen = self.sim, self.sim.sensing
        self._pack(0, self.num)
        return layout.read_batch(self._rows, {
            "measurement": sen.latest.copy(), "measurement_stamp": sen.stamp.copy(),
            "measurement_time": sen.measured(),
            "measurement_substeps": sim.meas_sub.copy()}, sen.kinds, sim.channels)

    def row_info(self, index: int) -> dict[str, Any]:
        """Aircraft ``index``'s info as one environment's (Python scalars, fresh arrays).

        The same content as ``info_row(self.info(), index)``, built directly (the single
        environment calls this every step): row ``index`` packed, then read by the reader
        :func:`~uasfault_env.info_layout.row_reader` wrote from the same table.
        """
        sim, sen = self.sim, self.sim.sensing
        self._pack(index, index + 1)
        return self._read_row(self._rows[index].tolist(), sen.latest[index].copy(),
                              sen.stamp[index].copy(), sen.measured(index),
                              sim.meas_sub[index].copy(), sen.kinds[index].tolist())


def info_row(info: dict[str, Any], index: int) -> dict[str, Any]:
    """Row ``index`` of a batched info (:meth:`FlightBatch.info`) as one environment's info.

    (N,) arrays become Python scalars (float, bool, str), others keep their trailing shape.
    """
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = info_row(value, index)
        elif isinstance(value, np.ndarray) and value.ndim == 1:
            item = value[index]
            out[key] = item.item() if isinstance(item, np.generic) else item
        elif isinstance(value, np.ndarray):
            out[key] = value[index].copy()
        else:
            out[key] = value[index]
    return out


def _refuse_per_env(wind: object, faults: object, sensors: object) -> None:
    """``ValueError`` for the lists of one spec per environment (for ``gym.make_vec``)."""
    if isinstance(wind, (list, tuple)):
        raise ValueError(f"wind must be a WindParams or one of {TURBULENCE_LEVELS} (a "
                         f"list, one per environment, is for gym.make_vec), got {wind!r}")
    if isinstance(sensors, (list, tuple)):
        raise ValueError(f"sensors must be a preset name, a SensorSuite or a SensorParams "
                         f"(a list, one per environment, is for gym.make_vec), got "
                         f"{sensors!r}")
    if per_env_specs(faults):
        check_faults(faults, "faults")  # raises: a list of specs is not a spec


class FlightEnv(Configured):
    """What both environments read from their :class:`FlightBatch` (``flight``), as
    read-only attributes."""

    flight: FlightBatch

    @property
    def dt(self) -> float:
        """The control step (s): ``dt * substeps`` of the configuration, what one step
        advances (a controller's period)."""
        return self.flight.control_dt

    @property
    def sim(self) -> Simulator:
        """The :class:`~uasfault_env.simulator.Simulator`."""
        return self.flight.sim

    @property
    def trim_point(self) -> TrimPoint:
        """The nominal plant's trim at the task's cruise (the start of every episode
        without plant uncertainty)."""
        return self.flight.trim_point

    @property
    def episode_steps(self) -> int:
        """Control steps in ``duration`` (:func:`episode_steps`)."""
        return self.flight.episode_steps

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Every entry of an observation, in order (the class docstring's table)."""
        return self.flight.observation_names


class UASFaultEnv(FlightEnv, gym.Env[np.ndarray, np.ndarray]):
    """``UASFault-v0``: fly the Aerosonde at the paper's cruise while its ailerons and
    elevators fail (``UASFault-v1``, :class:`UASFaultV1Env`, is the same env flying a
    small UAS's sensors by default).

    The aircraft starts trimmed at the reference cruise (27.5 m/s, 200 m, wings level). Each
    step advances ``substeps`` simulation steps of ``dt`` (default one step of 0.01 s, the
    paper's sampling time): the control step :attr:`dt` is ``dt * substeps`` (s, as
    Gymnasium's MuJoCo environments name it). An episode lasts ``duration`` seconds
    (default 100 s, the paper's runs; :attr:`episode_steps` control steps, 10,000 at the
    defaults), whatever the step: the env truncates it then itself (the registration has no
    ``max_episode_steps``; ``gym.make(..., max_episode_steps=K)`` can only shorten it).
    ``duration`` is also the horizon within which sampled faults start. The reference
    airspeed must trim within the surfaces' travel (:func:`~uasfault_env.trim.trim_range`:
    about 19.9 to 36.6 m/s at 200 m); another raises ``ValueError`` naming the range.

    **Actions** (``Box(-1, 1)``, float32). Values outside [-1, 1] are clipped: they command
    a surface past its travel, which saturates as a real servo does. NaN, inf or a wrong
    shape raise ``ValueError``, an action that is not numbers (strings, bools) ``TypeError``.

    **Configuration**: the keywords below make an :class:`~uasfault_env.config.EnvConfig`
    (:attr:`config`; its fields are also this env's attributes: :attr:`airframe`,
    :attr:`task`, :attr:`duration`, ...). A ready one can be given instead,
    ``UASFaultEnv(config=cfg)`` or ``gym.make("UASFault-v0", config=cfg)``; keywords given
    with it replace its fields (``config=cfg, dt=0.005``).

    **Arguments** are checked on construction: a wrong type (``sensors="noisy"``,
    ``task={...}``, ``actuators={}``, ``noise="no"``) raises ``TypeError`` (also a
    ``ValueError``) naming the field and what it accepts; NumPy numbers are accepted as
    numbers (``dt=np.float32(0.01)``, ``substeps=np.int64(2)``).

    ====================  =================================================================
    ``action_mode``       components
    ====================  =================================================================
    ``"effective"``       0 aileron (x 15 deg; left = +a, right = -a), 1 elevator
                          (x 25 deg, both sides), 2 throttle (-1 -> 0, +1 -> 1)
    ``"surfaces"``        0 aileron_left, 1 aileron_right (x 15 deg), 2 elevator_left,
                          3 elevator_right (x 25 deg), 4 throttle (-1 -> 0, +1 -> 1)
    ====================  =================================================================

    Positive effective aileron ``(left - right)/2`` rolls right; positive effective elevator
    ``(left + right)/2`` (trailing edge down) pitches the nose down.

    **Observation** (``Box(-inf, inf)``, float32): the latest sample of every channel of
    the sensor suite but the barometric altitude (in :attr:`sensor_channels` order), the
    errors to the references, then the previous action; :attr:`observation_names` names
    every entry. With the ``"paper"`` suite (``UASFault-v0``'s default), shape
    ``(15 + A,)``, A actions:

    =====  ===================  ====================================================
    index  name                 meaning (unit)
    =====  ===================  ====================================================
    0-2    u, v, w              body velocity, measured (m/s)
    3-5    p, q, r              body rates, measured (rad/s)
    6-7    phi, theta           roll, pitch, measured (rad)
    8-11   airspeed, alpha,     air data (m/s, rad, rad) and thrust (N), measured
           beta, thrust
    12     airspeed_error       measured airspeed - reference (m/s)
    13     altitude_error       barometric altitude - reference (m)
    14     roll_error           measured roll - reference (rad)
    15-    prev_<component>     the last normalised action applied (after reset: the
                                trim action, so a controller can take over at trim)
    =====  ===================  ====================================================

    With ``"small-uas"`` (``UASFault-v1``'s default), shape ``(20 + A,)``:

    =====  ==============================================  ============================
    index  name                                            meaning (unit)
    =====  ==============================================  ============================
    0-2    p, q, r                                         gyros (rad/s)
    3-5    accel_x, accel_y, accel_z                       specific force (m/s^2)
    6-8    phi, theta, psi                                 the autopilot's attitude
                                                           (rad)
    9-11   gnss_v_north, gnss_v_east, gnss_v_down          GNSS velocity (m/s, 5 Hz,
                                                           0.12 s late)
    12-14  gnss_north, gnss_east, gnss_down                GNSS position (m, idem)
    15     airspeed                                        pitot (m/s)
    16     rpm                                             motor (rev/min)
    17-19  airspeed_error, altitude_error, roll_error      as above (the baro's
                                                           altitude)
    20-    prev_<component>                                the previous action
    =====  ==============================================  ============================

    (``"small-uas-vanes"`` adds ``alpha, beta`` after ``airspeed``: shape ``(22 + A,)``.)
    A channel holds its latest sample between samples (NaN before its first); channels,
    rates, delays, noise and sources: :mod:`uasfault_env.sensors`.

    **Reward**: the terms of :mod:`uasfault_env.task` (alive bonus minus saturated squared
    tracking errors and an action-rate penalty), each in ``info["reward_terms"]``; they sum
    to the reward.

    **Termination** (``terminated``) only for physical failure: ground contact, leaving the
    airframe's validity box (airspeed 15-50 m/s, alpha -0.1..0.3 rad, beta +/-0.5 rad), roll
    beyond 90 deg or pitch beyond 60 deg, or a non-finite state; ``info["termination"]``
    names the reason ("" while flying). **Truncation** (``truncated``) when the episode has
    lasted ``duration`` seconds (a step can be both).

    **Faults** (``faults=`` or ``reset(options={"faults": ...})``): ``"random"`` (drawn by
    ``sampler`` each reset), ``"none"``, a preset name (``"paper-floating"``,
    ``"paper-lock-in-place"``) or a sequence of :class:`~uasfault_env.faults.Fault` (at most
    8 physical-surface rows: an effective-surface fault takes two) and
    :class:`~uasfault_env.sensor_faults.SensorFault` (at most 8, on the suite's channels),
    each starting before the episode's end: one starting at or after ``duration`` would
    never act (and be scored as a missed detection), so it raises ``ValueError`` naming
    the field and the duration. A preset is accepted whatever the duration (the paper's
    100 s windows: a shorter episode flies the faults that start within it).

    **Sensors** (``sensors=``): a preset name (``"paper"``, ``"small-uas"``,
    ``"small-uas-vanes"``), a :class:`~uasfault_env.sensors.SensorSuite`, or a
    :class:`~uasfault_env.sensors.SensorParams` (the paper's suite at those noise levels);
    None: the version's default (``"paper"`` here). ``noise=False`` takes every suite's
    noise and biases out (an explicit ``SensorParams`` keeps its noise, as it always has).
    A rate above the simulation rate ``1 / dt`` raises ``ValueError`` naming the group.

    **Conditions** (all off by default; the default episode is the paper's):

    =====================  ==============================================================
    keyword                effect
    =====================  ==============================================================
    ``wind``               a :class:`~uasfault_env.wind.WindParams` (steady wind and
                           Dryden turbulence) or a level, ``"none"``, ``"light"``,
                           ``"moderate"``, ``"severe"``
    ``plant_uncertainty``  one relative spread (float) or a :class:`~uasfault_env.
                           uncertainty.PlantUncertainty`: each episode flies a plant
                           drawn from its seed (airframe, servos, sensor scale factors
                           and biases) and starts trimmed on it; ``info["plant"]`` and
                           :attr:`plant` say what was drawn. One spread in [0, 1) (a
                           larger one could flip a derivative's sign) and within the
                           airframe's inertia bound (about 0.818): the rule of
                           :func:`~uasfault_env.config.check_plant_uncertainty`, which
                           a suite's scenarios and ``scripts/train.py`` follow too
    ``manoeuvres``         True or a :class:`~uasfault_env.references.Manoeuvres`: the
                           references step (altitude, roll, airspeed) on a seeded
                           schedule (:attr:`reference_schedule`); observation errors,
                           reward and ``info["references"]`` follow the current one
    =====================  ==============================================================

    **Info**, every step: ``true_state`` (dict: north, east, down, u, v, w, phi, theta,
    psi, p, q, r, airspeed, alpha, beta; SI, rad), ``measurement`` (float64 (C,): each
    channel's latest sample, :attr:`sensor_channels` order), ``measurement_stamp`` (C,:
    when that sample reached the autopilot, s: what a log records), ``measurement_time``
    (C,: the instant it measured, s, its stamp less the realised delay: for scoring and
    tests, never for a detector), ``measurement_substeps`` (float64 (substeps, C): what
    every sub-step delivered, NaN where a channel delivered nothing; after a reset the
    reset's samples in every row), ``actuators``
    (dict, rad: aileron, elevator, aileron_cmd, elevator_cmd, each physical surface and
    its ``*_cmd``; throttle, throttle_cmd as fractions; the fault-free ground truth
    ``*_healthy`` for the four surfaces and ``aileron_healthy``, ``elevator_healthy``:
    where the surfaces would be if healthy, the episode's servos driven by the same
    commands), ``faults`` (dict per physical surface: active kind or "none"),
    ``reward_terms`` (zeros after reset), ``references`` (the current ones), ``time`` (s),
    ``termination``, ``sensor_faults`` (dict per channel: active sensor-fault kind or
    "none"); after reset also ``scheduled_faults``, ``scheduled_sensor_faults`` and
    ``plant`` (the episode's plant: ``airframe``, an :class:`~uasfault_env.params.
    AerosondeParams`; ``actuators``, dict of (5,) arrays ``tau`` (s) and ``rate`` (rad/s,
    throttle 1/s) per channel; ``sensor_scale``, ``sensor_bias`` and ``sensor_delay`` (s),
    (C,) arrays in channel order).

    **Seeding**: ``reset(seed=...)`` seeds one generator; references (and manoeuvres),
    faults, and the simulator's streams (turbulence, floating faults, sensor noise, the
    sensors' turn-on biases and initial errors) come from three children spawned from it,
    the realised plant from a fourth when the plant is uncertain (without uncertainty
    nothing is drawn for it). Same seed and actions give bit-identical trajectories.

    Version history: v0 (0.1.0) first release; since then ``plant_uncertainty``,
    ``manoeuvres`` and the ``*_healthy`` info; episodes that end at ``duration`` seconds
    (the env's own truncation instead of the registration's 10,000 steps), :attr:`dt`,
    and checked argument types; with the default episode unchanged (the same trajectories
    bit for bit); ``metadata["render_fps"]`` of ``1 / dt`` (it was 25: videos at a
    quarter of the flight's speed); sensor suites (``sensors=`` a name or a
    ``SensorSuite``) and sensor faults, with ``info["measurement"]`` holding every channel
    (the altitude too: 13 entries on ``"paper"``), ``measurement_stamp``,
    ``measurement_time``, ``sensor_faults``, ``scheduled_sensor_faults`` and
    ``plant["sensor_delay"]``, the paper's flights unchanged bit for bit; faults starting
    at or after the episode's end refused. v1: the same environment with
    ``sensors="small-uas"`` by default.
    """

    #: The suite flown when ``sensors`` is None (``UASFault-v1``: ``"small-uas"``).
    default_sensors: ClassVar[str] = "paper"

    # Gymnasium declares metadata as a plain attribute, so it cannot be a ClassVar here.
    #: ``render_fps`` is each instance's frames per second of flight, ``1 / dt``.
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"],  # noqa: RUF012
                                "render_fps": 100}

    def __init__(self, render_mode: str | None = None, *, config: EnvConfig | None = None,
                 **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        _refuse_per_env(kwargs.get("wind"), kwargs.get("faults"),
                        kwargs.get("sensors"))  # as given
        config = with_default_sensors(EnvConfig.build(config, **kwargs),
                                      self.default_sensors)
        _refuse_per_env(config.wind, config.faults, config.sensors)
        self.render_mode = render_mode
        self.config = config
        self.flight = fl = FlightBatch(1, config)
        # One frame per control step: a video at render_fps plays the flight in real time
        # (as Gymnasium's MuJoCo envs set it from their dt).
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / fl.control_dt)}
        self._limit = fl.episode_steps * fl.sim.substeps  # simulation steps per episode
        n_act = fl.n_actions
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf,
                                            shape=(len(fl.observation_names),),
                                            dtype=np.float32)
        self._scheduled: tuple[Fault, ...] = ()
        self._scheduled_sensors: tuple[SensorFault, ...] = ()
        self._renderer: Any = None
        self._last_info: dict[str, Any] = {}

    @property
    def plant(self) -> RealisedPlant:
        """The plant of the current episode (the nominal one without plant uncertainty)."""
        return self.sim.plants[0]

    @property
    def reference_schedule(self) -> ReferenceSchedule | None:
        """The current episode's reference changes (None without manoeuvres)."""
        return self.flight.schedules[0]

    # --- Gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"faults"}
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; allowed: ['faults']")
        spec = options.get("faults", self.flight.faults)
        check_faults(spec, "options['faults']", self.sensor_channels, self.duration)
        self._scheduled, self._scheduled_sensors = self.flight.reset_aircraft(
            0, spec, self.np_random)
        self.flight.observe()
        info = self._info()
        info["scheduled_faults"] = self._scheduled
        info["scheduled_sensor_faults"] = self._scheduled_sensors
        info["plant"] = self.plant.info()
        return self.flight.obs[0].copy(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                  dict[str, Any]]:
        a = check_actions(action, (self.flight.n_actions,), self.action_mode)
        fl = self.flight
        fl.apply(a[np.newaxis])
        fl.advance()
        info = self._info()
        if self.render_mode == "human":
            self.render()
        truncated = bool(fl.sim.steps[0] >= self._limit)
        return (fl.obs[0].copy(), float(fl.reward[0]), bool(fl.reason[0]), truncated, info)

    def _info(self) -> dict[str, Any]:
        self._last_info = self.flight.row_info(0)
        return self._last_info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make")
            return None
        if self._renderer is None:
            from uasfault_env.render import Renderer

            self._renderer = Renderer()
        snapshot = render_snapshot(self._last_info, self.actuator_params)
        if self.render_mode == "rgb_array":
            frame: np.ndarray = self._renderer.frame(snapshot)
            return frame
        self._renderer.show(snapshot)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class UASFaultV1Env(UASFaultEnv):
    """``UASFault-v1``: :class:`UASFaultEnv` flying the ``"small-uas"`` suite by default
    (no vanes, no thrust gauge; :mod:`uasfault_env.sensors`). Every keyword, suite and
    behaviour is ``UASFault-v0``'s."""

    default_sensors: ClassVar[str] = "small-uas"


def with_default_sensors(config: EnvConfig, name: str) -> EnvConfig:
    """``config`` flying the suite ``name`` when its ``sensors`` is None."""
    if config.sensors is None and name != "paper":
        return EnvConfig.build(config, sensors=name)
    return config


def render_snapshot(info: dict[str, Any], actuators: ActuatorParams) -> dict[str, Any]:
    """The renderer's snapshot of one environment's info (empty before the first reset)."""
    return {
        "time": info.get("time", 0.0),
        "true_state": info.get("true_state", {}),
        "actuators": info.get("actuators", {}),
        "faults": info.get("faults", {}),
        "limits": {"aileron": actuators.aileron_limit, "elevator": actuators.elevator_limit},
        "reference": info.get("references", {}),
    }
