"""The batched flight simulator: plant, actuators, faults, wind and sensors, no task.

:class:`Simulator` owns the state of N aircraft as arrays and advances them all in one
compiled call, so a single environment (N = 1) and a vector environment share one code
path. It knows nothing of rewards, references or Gymnasium.

Per simulation step of ``dt`` starting at time ``t``, for every aircraft:

1. actuators and faults advance over the step (:func:`uasfault_env.actuators.
   aircraft_actuator_step`), and so does the healthy-servo replica of the surfaces (the
   same servos driven by the same commands, without faults: fault-detection ground truth);
2. the Dryden turbulence advances one step (when on for that aircraft);
3. the plant is integrated with RK4, surfaces, throttle and wind held over the step;
4. the sensors of the aircraft's suite sample the new state (:mod:`uasfault_env.sensing`:
   each channel at its rate, delay and lag; the ``"paper"`` suite's every sub-step, so a
   detector can run at the simulation rate: ``scale * truth + bias + std * noise``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import get_num_threads, njit, prange

from uasfault_env.actuators import (
    FSTATE_WIDTH,
    N_CHANNELS,
    N_SURFACES,
    ActuatorParams,
    aircraft_actuator_step,
    healthy_servo_step,
    servo_gains,
)
from uasfault_env.dynamics import (
    DOWN,
    PHI,
    PLANT_STATES,
    PSI,
    THETA,
    U,
    W,
    air_outputs,
    rk4_step,
    wind_in_body,
)
from uasfault_env.faults import TABLE_WIDTH, Fault, compile_faults
from uasfault_env.params import KERNEL_DTYPE, AerosondeParams
from uasfault_env.randomness import NormalStream
from uasfault_env.sensing import (
    TRUTH_WIDTH,
    SensorModel,
    active_kinds,
    sample_channels,
    sense_truth,
)
from uasfault_env.sensor_faults import SensorFault, compile_sensor_faults
from uasfault_env.sensors import SensorSuite
from uasfault_env.uncertainty import RealisedPlant
from uasfault_env.wind import (
    STATE_DIM,
    DrydenTurbulence,
    WindParams,
    dryden_step_one,
    vertical_intensity,
)

#: Fault table rows per aircraft.
FAULT_CAPACITY = 8
#: From this many aircraft on, the step runs in parallel chunks (one per thread).
PARALLEL_THRESHOLD = 128


@njit(cache=True)
def _advance(x: np.ndarray, pos: np.ndarray, healthy: np.ndarray, cmd: np.ndarray,
             t: np.ndarray, steps: np.ndarray, dt: float, substeps: int, gain: np.ndarray,
             max_step: np.ndarray, lo: np.ndarray, hi: np.ndarray, table: np.ndarray,
             fstate: np.ndarray, kinds: np.ndarray, fault_buf: np.ndarray,
             fault_cursor: np.ndarray, turb: np.ndarray, gust: np.ndarray,
             sigma_w: np.ndarray, wind_buf: np.ndarray, wind_cursor: np.ndarray,
             wind_ned: np.ndarray, kp_record: np.ndarray, spec: np.ndarray, suite: np.ndarray,
             cal: np.ndarray, delay: np.ndarray, sensor_state: np.ndarray, history: np.ndarray,
             sensor_table: np.ndarray, sensor_kinds: np.ndarray, latest: np.ndarray,
             stamp: np.ndarray, needs: int, sensor_buf: np.ndarray,
             sensor_cursor: np.ndarray, meas: np.ndarray, air: np.ndarray) -> None:
    work = np.empty((5, PLANT_STATES))
    truth = np.zeros(TRUTH_WIDTH)
    for i in range(x.shape[0]):
        kp = kp_record[i]  # this aircraft's airframe (see params.kernel_record)
        # This aircraft's rows, sliced once (a view per call, not per sub-step).
        xi, pi, cmd_i, gain_i, step_i = x[i], pos[i], cmd[i], gain[i], max_step[i]
        healthy_i, turb_i, gust_i, wind_i = healthy[i], turb[i], gust[i], wind_ned[i]
        air_i = air[i]
        turbulent = sigma_w[i] > 0.0
        for sub in range(substeps):
            aircraft_actuator_step(i, pos, cmd, t[i], dt, gain_i, step_i, lo, hi, table,
                                   fstate, fault_buf[i, fault_cursor[i]], kinds)
            fault_cursor[i] += 1
            healthy_servo_step(healthy_i, cmd_i, gain_i, step_i, lo, hi)
            if turbulent:
                dryden_step_one(turb_i, wind_buf[i, wind_cursor[i]], air_i[0], -xi[DOWN],
                                sigma_w[i], dt, gust_i)
                wind_cursor[i] += 1
            aileron = 0.5 * (pi[0] - pi[1])
            elevator = 0.5 * (pi[2] + pi[3])
            rk4_step(xi, aileron, elevator, pi[4], wind_i, gust_i, dt, kp, work)
            steps[i] += 1
            t[i] = steps[i] * dt  # no drift from repeated addition
            va, alpha, beta, thrust = air_outputs(xi, wind_i, gust_i, kp)
            air_i[0] = va
            air_i[1] = alpha
            air_i[2] = beta
            air_i[3] = thrust
            sense_truth(xi, air_i, wind_i, gust_i, aileron, elevator, pi[4], needs, kp,
                        work[0], truth)
            sample_channels(steps[i], dt, truth, spec[suite[i]], cal[i], delay[i],
                            sensor_state[i], history[i], sensor_table[i],
                            sensor_buf[i, sensor_cursor[i]], latest[i], stamp[i],
                            meas[i, sub])
            sensor_cursor[i] += 1
        active_kinds(t[i], sensor_table[i], sensor_kinds[i])


@njit(cache=True, parallel=True)
def _advance_chunks(chunks: int, x: np.ndarray, pos: np.ndarray, healthy: np.ndarray,
                    cmd: np.ndarray, t: np.ndarray, steps: np.ndarray, dt: float,
                    substeps: int, gain: np.ndarray, max_step: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray, table: np.ndarray, fstate: np.ndarray, kinds: np.ndarray,
                    fault_buf: np.ndarray, fault_cursor: np.ndarray, turb: np.ndarray,
                    gust: np.ndarray, sigma_w: np.ndarray, wind_buf: np.ndarray,
                    wind_cursor: np.ndarray, wind_ned: np.ndarray, kp_record: np.ndarray,
                    spec: np.ndarray, suite: np.ndarray, cal: np.ndarray, delay: np.ndarray,
                    sensor_state: np.ndarray, history: np.ndarray, sensor_table: np.ndarray,
                    sensor_kinds: np.ndarray, latest: np.ndarray, stamp: np.ndarray,
                    needs: int,
                    sensor_buf: np.ndarray, sensor_cursor: np.ndarray, meas: np.ndarray,
                    air: np.ndarray) -> None:
    """:func:`_advance` over contiguous chunks of aircraft in parallel threads.

    Aircraft are independent, so the result is identical to the serial call.
    """
    n = x.shape[0]
    for c in prange(chunks):
        a = c * n // chunks
        b = (c + 1) * n // chunks
        _advance(x[a:b], pos[a:b], healthy[a:b], cmd[a:b], t[a:b], steps[a:b], dt, substeps,
                 gain[a:b], max_step[a:b], lo, hi, table[a:b], fstate[a:b], kinds[a:b],
                 fault_buf[a:b], fault_cursor[a:b], turb[a:b], gust[a:b], sigma_w[a:b],
                 wind_buf[a:b], wind_cursor[a:b], wind_ned[a:b], kp_record[a:b], spec,
                 suite[a:b], cal[a:b], delay[a:b], sensor_state[a:b], history[a:b],
                 sensor_table[a:b],
                 sensor_kinds[a:b], latest[a:b], stamp[a:b], needs,
                 sensor_buf[a:b], sensor_cursor[a:b], meas[a:b], air[a:b])


class StepArgs(NamedTuple):
    """The arguments of :func:`_advance` (and of :func:`_advance_chunks` after ``chunks``)
    by name: :attr:`Simulator.step_args`, the simulator's own arrays (row i = aircraft i,
    updated in place). The kernels take them positionally (numba types a NamedTuple
    argument in Python, a plain tuple's arrays in C), from ``tuple(step_args)``."""

    x: np.ndarray  #: (N, 13) plant states
    pos: np.ndarray  #: (N, 5) actuator positions (rad; throttle fraction)
    healthy: np.ndarray  #: (N, 4) the healthy-servo replica's surfaces (rad)
    cmd: np.ndarray  #: (N, 5) actuator commands (rad; throttle fraction)
    t: np.ndarray  #: (N,) time (s)
    steps: np.ndarray  #: (N,) int64 simulation steps since reset
    dt: float  #: simulation step (s)
    substeps: int  #: simulation steps per call
    gain: np.ndarray  #: (N, 5) servo gains per step (:func:`~uasfault_env.actuators.servo_gains`)
    max_step: np.ndarray  #: (N, 5) rate limits times dt (rad; throttle fraction)
    lo: np.ndarray  #: (5,) lower travel limits, shared (rad; throttle fraction)
    hi: np.ndarray  #: (5,) upper travel limits, shared
    table: np.ndarray  #: (N, FAULT_CAPACITY, TABLE_WIDTH) compiled fault tables
    fstate: np.ndarray  #: (N, FAULT_CAPACITY, FSTATE_WIDTH) the faults' states
    kinds: np.ndarray  #: (N, 4) int64 active fault kind per surface
    fault_buf: np.ndarray  #: the fault noise block (:class:`~uasfault_env.randomness.NormalStream`)
    fault_cursor: np.ndarray  #: (N,) int64 next unread row of ``fault_buf``
    turb: np.ndarray  #: (N, STATE_DIM) Dryden filter states
    gust: np.ndarray  #: (N, 3) turbulence velocity, body axes (m/s)
    sigma_w: np.ndarray  #: (N,) vertical turbulence intensity (m/s; 0 = off)
    wind_buf: np.ndarray  #: the turbulence noise block
    wind_cursor: np.ndarray  #: (N,) int64 next unread row of ``wind_buf``
    wind_ned: np.ndarray  #: (N, 3) steady wind, NED (m/s)
    kp_record: np.ndarray  #: (N,) airframes (:data:`~uasfault_env.params.KERNEL_DTYPE`)
    spec: np.ndarray  #: (K, C, SPEC_WIDTH) the K suites' channels (sensing.Spec columns)
    suite: np.ndarray  #: (N,) int64 the row of ``spec`` each aircraft flies
    cal: np.ndarray  #: (N, C, CAL_WIDTH) the channels' scale and bias on each plant
    delay: np.ndarray  #: (N, C) int32 their realised delays (simulation steps)
    sensor_state: np.ndarray  #: (N, S) their lags and bias processes (sensing.state_slots)
    history: np.ndarray  #: (N, H, D) the delayed channels' truth
    sensor_table: np.ndarray  #: (N, capacity, SF_WIDTH) compiled sensor faults
    sensor_kinds: np.ndarray  #: (N, C) int8 active sensor-fault kind per channel
    latest: np.ndarray  #: (N, C) each channel's latest sample
    stamp: np.ndarray  #: (N, C) when it arrived (s)
    needs: int  #: what the truth includes beyond the paper's (sensing.NEEDS_* bits)
    sensor_buf: np.ndarray  #: the sensor noise block
    sensor_cursor: np.ndarray  #: (N,) int64 next unread row of ``sensor_buf``
    meas: np.ndarray  #: (N, substeps, C) the step's samples (``meas_sub``, NaN: none)
    air: np.ndarray  #: (N, 4) airspeed (m/s), alpha, beta (rad), thrust (N)


class Simulator:
    """N aircraft with actuators, faults, wind and sensors, advanced in one compiled call.

    Every aircraft flies its own plant (:class:`~uasfault_env.uncertainty.RealisedPlant`:
    airframe, servo constants, sensor scale factors, biases and delays), the nominal one
    built from the arguments until :meth:`reset_aircraft` gives it another, and its own
    wind.

    Args:
        num: number of aircraft N.
        airframe, actuators: nominal component parameters (travel limits are shared by
            every aircraft).
        sensors: one :class:`~uasfault_env.sensors.SensorSuite` for all, or a sequence of
            N with equal channels.
        wind: one :class:`~uasfault_env.wind.WindParams` for all, or a sequence of N.
        dt: simulation step (s).
        substeps: simulation steps per :meth:`step`.

    Attributes (arrays, row i = aircraft i; C the suite's channels):
        x: (N, 13) plant states (see :mod:`uasfault_env.dynamics`).
        pos, cmd: (N, 5) actuator positions and commands (rad; throttle fraction).
        healthy: (N, 4) where each control surface would be if healthy: the aircraft's
            servo model driven by ``cmd``, without faults (rad).
        t: (N,) time (s), ``steps * dt``; steps: (N,) simulation steps since reset.
        kinds: (N, 4) active fault kind code per physical surface.
        sensing: the :class:`~uasfault_env.sensing.SensorModel` (channels, their states,
            the latest samples and their stamps, the sensor faults).
        meas_sub: (N, substeps, C) the samples each sub-step of the last step delivered
            (NaN where a channel delivered none; after a reset, the reset's samples in
            every row); ``meas`` (N, C): each channel's latest sample.
        air: (N, 4) true airspeed (m/s), alpha, beta (rad), thrust (N).
        gust: (N, 3) turbulence velocity, body axes (m/s); wind_ned: (N, 3) steady wind.
        sigma_w: (N,) vertical turbulence intensity (m/s; 0 = turbulence off).
        tau, rate: (N, 5) servo time constants (s) and rate limits (rad/s, throttle 1/s).
        plants: the N aircraft's :class:`~uasfault_env.uncertainty.RealisedPlant`.
        step_args: :class:`StepArgs`, the step kernel's arguments by name.
        winds: the N aircraft's :class:`~uasfault_env.wind.WindParams`.
    """

    def __init__(self, num: int, airframe: AerosondeParams, actuators: ActuatorParams,
                 sensors: SensorSuite | Sequence[SensorSuite],
                 wind: WindParams | Sequence[WindParams], dt: float,
                 substeps: int = 1) -> None:
        self.num = num
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.winds = (wind,) * num if isinstance(wind, WindParams) else tuple(wind)
        if len(self.winds) != num or not all(isinstance(w, WindParams) for w in self.winds):
            raise ValueError(f"wind must be a WindParams or a sequence of {num}, got {wind!r}")
        suites = (sensors,) * num if isinstance(sensors, SensorSuite) else tuple(sensors)
        if len(suites) != num or not all(isinstance(s, SensorSuite) for s in suites):
            raise ValueError(f"sensors must be a SensorSuite or a sequence of {num}, "
                             f"got {sensors!r}")
        self.sensing = SensorModel(suites, self.dt)
        self._turbulence = {w.turbulence: DrydenTurbulence(w, self.dt) for w in self.winds}
        self.sigma_w = np.array([vertical_intensity(w.turbulence) for w in self.winds])
        self.wind_ned = np.array([w.steady_ned for w in self.winds], dtype=np.float64)
        nominal = {s: RealisedPlant.nominal(airframe, actuators, s) for s in set(suites)}
        self._nominal = [nominal[s] for s in suites]
        self.plants: list[RealisedPlant] = list(self._nominal)
        kp = airframe.kernel()
        self._kernel_params = [kp] * num
        self._kernel_record = np.array([tuple(kp)] * num, dtype=KERNEL_DTYPE)
        tau, rate, self.lo, self.hi = actuators.arrays()
        self.tau = np.tile(tau, (num, 1))
        self.rate = np.tile(rate, (num, 1))
        self.gain = np.tile(servo_gains(tau, self.dt), (num, 1))
        self.max_step = np.tile(rate * self.dt, (num, 1))
        self.x = np.zeros((num, PLANT_STATES))
        self.pos = np.zeros((num, N_CHANNELS))
        self.healthy = np.zeros((num, N_SURFACES))
        self.cmd = np.zeros((num, N_CHANNELS))
        self.t = np.zeros(num)
        self.steps = np.zeros(num, dtype=np.int64)
        self.table = np.zeros((num, FAULT_CAPACITY, TABLE_WIDTH))
        self.fstate = np.zeros((num, FAULT_CAPACITY, FSTATE_WIDTH))
        self.kinds = np.zeros((num, N_SURFACES), dtype=np.int64)
        self.turb = np.zeros((num, STATE_DIM))
        self.gust = np.zeros((num, 3))
        self.meas_sub = np.zeros((num, self.substeps, len(self.sensing.channels)))
        self.air = np.zeros((num, 4))
        self.fault_noise = NormalStream(num, FAULT_CAPACITY)
        turbulent = bool((self.sigma_w > 0.0).any())
        self.wind_noise = NormalStream(num, STATE_DIM if turbulent else 0)
        self.sensor_noise = NormalStream(num, self.sensing.width)
        self._truth = np.zeros(TRUTH_WIDTH)
        self._work = np.zeros(PLANT_STATES)
        # The step kernel's arguments, built once (the arrays are updated in place, never
        # rebound): 31 attribute reads a step cost a microsecond for one aircraft. The
        # kernel is called with a plain tuple of the record (star-unpacking a NamedTuple
        # copies it into a tuple first: 0.35 us a call).
        sen = self.sensing
        self.step_args = StepArgs(
            x=self.x, pos=self.pos, healthy=self.healthy, cmd=self.cmd, t=self.t,
            steps=self.steps, dt=self.dt, substeps=self.substeps, gain=self.gain,
            max_step=self.max_step, lo=self.lo, hi=self.hi, table=self.table,
            fstate=self.fstate, kinds=self.kinds, fault_buf=self.fault_noise.buffer,
            fault_cursor=self.fault_noise.cursor, turb=self.turb, gust=self.gust,
            sigma_w=self.sigma_w, wind_buf=self.wind_noise.buffer,
            wind_cursor=self.wind_noise.cursor, wind_ned=self.wind_ned,
            kp_record=self._kernel_record, spec=sen.spec, suite=sen.suite, cal=sen.cal,
            delay=sen.delay,
            sensor_state=sen.state, history=sen.history, sensor_table=sen.table,
            sensor_kinds=sen.kinds, latest=sen.latest, stamp=sen.stamp, needs=sen.needs,
            sensor_buf=self.sensor_noise.buffer,
            sensor_cursor=self.sensor_noise.cursor, meas=self.meas_sub, air=self.air)
        self._kernel_args: tuple[Any, ...] = tuple(self.step_args)

    @property
    def meas(self) -> np.ndarray:
        """(N, C) each channel's latest sample (:attr:`sensing`'s ``latest``)."""
        return self.sensing.latest

    @property
    def channels(self) -> tuple[str, ...]:
        """The sensor channels (C), in the order of :attr:`meas` and :attr:`meas_sub`."""
        return self.sensing.channels

    def set_plant(self, index: int, plant: RealisedPlant) -> None:
        """Give aircraft ``index`` the airframe, servo constants and sensor calibration of
        ``plant`` (the travel limits stay the shared ones)."""
        if plant is self.plants[index]:
            return
        self.plants[index] = plant
        kp = plant.airframe.kernel()
        self._kernel_params[index] = kp
        self._kernel_record[index] = tuple(kp)
        tau, rate = np.array(plant.tau), np.array(plant.rate)
        self.tau[index] = tau
        self.rate[index] = rate
        self.gain[index] = servo_gains(tau, self.dt)
        self.max_step[index] = rate * self.dt
        self.sensing.calibrate(index, plant.sensor_scale, plant.sensor_bias,
                               plant.sensor_delay)

    def reset_aircraft(self, index: int, state: np.ndarray, surfaces: np.ndarray,
                       faults: Sequence[Fault], rng: np.random.Generator,
                       plant: RealisedPlant | None = None,
                       sensor_faults: Sequence[SensorFault] = ()) -> None:
        """Put aircraft ``index`` at ``state`` with actuators at ``surfaces`` and new faults.

        The velocity of ``state`` is taken relative to the air (a trim state); the local
        steady wind and gust are added to make the ground velocity. ``plant`` is the
        aircraft's plant from now on (None: the nominal one).

        ``rng`` seeds this aircraft's fault, wind and sensor streams (spawned children, so
        each stream is independent of how much the others draw), the turbulence state and
        the sensors' turn-on biases and initial errors.
        """
        sensor_table = compile_sensor_faults(sensor_faults, self.channels)
        self.set_plant(index, plant or self._nominal[index])
        fault_rng, wind_rng, sensor_rng = rng.spawn(3)
        self.x[index] = state
        self.pos[index] = surfaces
        self.healthy[index] = surfaces[:N_SURFACES]
        self.cmd[index] = surfaces
        self.t[index] = 0.0
        self.steps[index] = 0
        self.table[index] = compile_faults(faults, FAULT_CAPACITY)
        self.fstate[index] = 0.0
        self.kinds[index] = 0
        self.fault_noise.seed(index, fault_rng)
        self.wind_noise.seed(index, wind_rng)
        self.sensor_noise.seed(index, sensor_rng)
        turbulence = self._turbulence[self.winds[index].turbulence]
        if turbulence.enabled:
            init = wind_rng.standard_normal((1, turbulence.init_noise_dim))
            self.turb[index] = turbulence.initial_state(init)[0]
        else:
            self.turb[index] = 0.0
        self.gust[index] = turbulence.gust(self.turb[index:index + 1], -state[DOWN])[0]
        # The aircraft starts trimmed relative to the air it flies in: its ground velocity
        # is the state's (air-relative) velocity plus the local wind, so a reset in wind or
        # turbulence does not start off trim (a gust could put alpha out of the model).
        x = self.x[index]
        wind_body = np.array(wind_in_body(x[PHI], x[THETA], x[PSI], self.wind_ned[index]))
        x[U:W + 1] += wind_body + self.gust[index]
        self.air[index] = air_outputs(self.x[index], self.wind_ned[index], self.gust[index],
                                      self._kernel_params[index])
        # Turn-on biases and initial errors before the stream takes the generator over.
        sen = self.sensing
        init = sensor_rng.standard_normal(sen.init_draws(index))
        pos = self.pos[index]
        sense_truth(x, self.air[index], self.wind_ned[index], self.gust[index],
                    0.5 * (pos[0] - pos[1]), 0.5 * (pos[2] + pos[3]), pos[4], sen.needs,
                    self._kernel_record[index], self._work, self._truth)
        sen.reset(index, self._truth, init, sensor_table, self.sensor_noise.take(index),
                  self.meas_sub[index, -1])
        self.meas_sub[index] = self.meas_sub[index, -1]

    def step(self) -> None:
        """Advance every aircraft by ``substeps`` steps with the commands in ``cmd``."""
        k = self.substeps
        self.fault_noise.reserve(k)
        self.wind_noise.reserve(k)
        self.sensor_noise.reserve(k)
        self._run_kernel()

    def advance_reserved(self) -> None:
        """The compiled part of :meth:`step`: advance with noise rows already reserved.

        :meth:`step` is this after making sure every stream holds ``substeps`` unread rows
        (drawing new blocks from the generators when needed). Benchmarks call it alone to
        time the kernel apart from the random-number generation. Raises ``RuntimeError``
        when a stream holds fewer rows for some aircraft (the kernel would read past its
        buffer): call the streams' ``reserve`` first.
        """
        k = self.substeps
        for name in ("fault_noise", "wind_noise", "sensor_noise"):
            stream = getattr(self, name)
            if stream.width and int(stream.cursor.max()) + k > stream.block:
                raise RuntimeError(f"advance_reserved: {name} holds fewer than substeps={k} "
                                   f"unread rows for some aircraft; call {name}.reserve({k}) "
                                   f"first (step does)")
        self._run_kernel()

    def _run_kernel(self) -> None:
        if self.num >= PARALLEL_THRESHOLD:
            _advance_chunks(get_num_threads(), *self._kernel_args)
        else:
            _advance(*self._kernel_args)
