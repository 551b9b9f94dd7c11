"""The batched flight simulator: plant, actuators, faults, wind and sensors, no task.

:class:`Simulator` owns the state of N aircraft as arrays and advances them all in one
compiled call, so a single environment (N = 1) and a vector environment share one code
path. It knows nothing of rewards, references or Gymnasium.

Per simulation step of ``dt`` starting at time ``t``, for every aircraft:

1. actuators and faults advance over the step (:func:`uasfault_env.actuators.actuator_step`);
2. the Dryden turbulence advances one step (when on);
3. the plant is integrated with RK4, surfaces, throttle and wind held over the step;
4. the sensors sample the new state (every sub-step, so a detector can run at the
   simulation rate).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import get_num_threads, njit, prange

from uasfault_env.actuators import (
    FSTATE_WIDTH,
    N_CHANNELS,
    N_SURFACES,
    ActuatorParams,
    actuator_step,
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
from uasfault_env.params import AerosondeParams, kernel_record
from uasfault_env.randomness import NormalStream
from uasfault_env.sensors import NOISE_WIDTH, SensorParams
from uasfault_env.wind import (
    STATE_DIM,
    DrydenTurbulence,
    WindParams,
    dryden_step_kernel,
    vertical_intensity,
)

#: Fault table rows per aircraft.
FAULT_CAPACITY = 8
#: From this many aircraft on, the step runs in parallel chunks (one per thread).
PARALLEL_THRESHOLD = 128


@njit(cache=True)
def _advance(x: np.ndarray, pos: np.ndarray, cmd: np.ndarray, t: np.ndarray,
             steps: np.ndarray, dt: float,
             substeps: int, tau: np.ndarray, rate: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, table: np.ndarray, fstate: np.ndarray, kinds: np.ndarray,
             fault_buf: np.ndarray, fault_cursor: np.ndarray, turb: np.ndarray,
             gust: np.ndarray, turbulence_on: bool, sigma_w: float, wind_buf: np.ndarray,
             wind_cursor: np.ndarray, wind_ned: np.ndarray, kp_record: np.ndarray,
             std: np.ndarray, sensor_buf: np.ndarray,
             sensor_cursor: np.ndarray, meas: np.ndarray, air: np.ndarray) -> None:
    kp = kp_record[0]  # see params.kernel_record
    n = x.shape[0]
    m = table.shape[1]
    fault_noise = np.empty((n, m))
    wind_noise = np.empty((n, STATE_DIM))
    speed = np.empty(n)
    height = np.empty(n)
    work = np.empty((5, PLANT_STATES))
    for sub in range(substeps):
        for i in range(n):
            row = fault_buf[i, fault_cursor[i]]
            for j in range(m):
                fault_noise[i, j] = row[j]
            fault_cursor[i] += 1
        actuator_step(pos, cmd, t, dt, tau, rate, lo, hi, table, fstate, fault_noise, kinds)
        if turbulence_on:
            for i in range(n):
                row = wind_buf[i, wind_cursor[i]]
                for j in range(STATE_DIM):
                    wind_noise[i, j] = row[j]
                wind_cursor[i] += 1
                speed[i] = air[i, 0]
                height[i] = -x[i, DOWN]
            dryden_step_kernel(turb, wind_noise, speed, height, sigma_w, dt, gust)
        for i in range(n):
            aileron = 0.5 * (pos[i, 0] - pos[i, 1])
            elevator = 0.5 * (pos[i, 2] + pos[i, 3])
            rk4_step(x[i], aileron, elevator, pos[i, 4], wind_ned[i], gust[i], dt, kp, work)
            steps[i] += 1
            t[i] = steps[i] * dt  # no drift from repeated addition
            va, alpha, beta, thrust = air_outputs(x[i], wind_ned[i], gust[i], kp)
            air[i, 0] = va
            air[i, 1] = alpha
            air[i, 2] = beta
            air[i, 3] = thrust
            row = sensor_buf[i, sensor_cursor[i]]
            sensor_cursor[i] += 1
            out = meas[i, sub]
            for j in range(3):
                out[j] = x[i, 3 + j] + std[j] * row[j]  # u v w
                out[3 + j] = x[i, 9 + j] + std[3 + j] * row[3 + j]  # p q r
            out[6] = x[i, 6] + std[6] * row[6]  # phi
            out[7] = x[i, 7] + std[7] * row[7]  # theta
            for j in range(4):
                out[8 + j] = air[i, j] + std[8 + j] * row[8 + j]  # Va alpha beta thrust
            out[12] = -x[i, DOWN] + std[12] * row[12]  # altitude


@njit(cache=True, parallel=True)
def _advance_chunks(chunks: int, x: np.ndarray, pos: np.ndarray, cmd: np.ndarray,
                    t: np.ndarray, steps: np.ndarray, dt: float, substeps: int,
                    tau: np.ndarray,
                    rate: np.ndarray, lo: np.ndarray, hi: np.ndarray, table: np.ndarray,
                    fstate: np.ndarray, kinds: np.ndarray, fault_buf: np.ndarray,
                    fault_cursor: np.ndarray, turb: np.ndarray, gust: np.ndarray,
                    turbulence_on: bool, sigma_w: float, wind_buf: np.ndarray,
                    wind_cursor: np.ndarray, wind_ned: np.ndarray, kp_record: np.ndarray,
                    std: np.ndarray, sensor_buf: np.ndarray, sensor_cursor: np.ndarray,
                    meas: np.ndarray, air: np.ndarray) -> None:
    """:func:`_advance` over contiguous chunks of aircraft in parallel threads.

    Aircraft are independent, so the result is identical to the serial call.
    """
    n = x.shape[0]
    for c in prange(chunks):
        a = c * n // chunks
        b = (c + 1) * n // chunks
        _advance(x[a:b], pos[a:b], cmd[a:b], t[a:b], steps[a:b], dt, substeps, tau, rate,
                 lo, hi,
                 table[a:b], fstate[a:b], kinds[a:b], fault_buf[a:b], fault_cursor[a:b],
                 turb[a:b], gust[a:b], turbulence_on, sigma_w, wind_buf[a:b],
                 wind_cursor[a:b], wind_ned[a:b], kp_record, std, sensor_buf[a:b],
                 sensor_cursor[a:b], meas[a:b], air[a:b])


class Simulator:
    """N aircraft with actuators, faults, wind and sensors, advanced in one compiled call.

    Args:
        num: number of aircraft N.
        airframe, actuators, sensors, wind: component parameters.
        dt: simulation step (s).
        substeps: simulation steps per :meth:`step`.

    Attributes (arrays, row i = aircraft i):
        x: (N, 13) plant states (see :mod:`uasfault_env.dynamics`).
        pos, cmd: (N, 5) actuator positions and commands (rad; throttle fraction).
        t: (N,) time (s), ``steps * dt``; steps: (N,) simulation steps since reset.
        kinds: (N, 4) active fault kind code per physical surface.
        meas_sub: (N, substeps, 13) measurements of the last step's sub-steps,
            ``MEASUREMENT_NAMES`` order then barometric altitude (m); ``meas`` is the last.
        air: (N, 4) true airspeed (m/s), alpha, beta (rad), thrust (N).
        gust: (N, 3) turbulence velocity, body axes (m/s); wind_ned: (N, 3) steady wind.
    """

    def __init__(self, num: int, airframe: AerosondeParams, actuators: ActuatorParams,
                 sensors: SensorParams, wind: WindParams, dt: float, substeps: int = 1) -> None:
        self.num = num
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.kernel_params = airframe.kernel()
        self._kernel_record = kernel_record(self.kernel_params)
        self.tau, self.rate, self.lo, self.hi = actuators.arrays()
        self.std = sensors.std()
        self.turbulence = DrydenTurbulence(wind, self.dt)
        self._sigma_w = vertical_intensity(wind.turbulence)
        self.x = np.zeros((num, PLANT_STATES))
        self.pos = np.zeros((num, N_CHANNELS))
        self.cmd = np.zeros((num, N_CHANNELS))
        self.t = np.zeros(num)
        self.steps = np.zeros(num, dtype=np.int64)
        self.table = np.zeros((num, FAULT_CAPACITY, TABLE_WIDTH))
        self.fstate = np.zeros((num, FAULT_CAPACITY, FSTATE_WIDTH))
        self.kinds = np.zeros((num, N_SURFACES), dtype=np.int64)
        self.turb = np.zeros((num, STATE_DIM))
        self.gust = np.zeros((num, 3))
        self.wind_ned = np.tile(np.asarray(wind.steady_ned, dtype=np.float64), (num, 1))
        self.meas_sub = np.zeros((num, self.substeps, NOISE_WIDTH))
        self.meas = self.meas_sub[:, -1, :]
        self.air = np.zeros((num, 4))
        self.fault_noise = NormalStream(num, FAULT_CAPACITY)
        self.wind_noise = NormalStream(num, self.turbulence.noise_dim)
        self.sensor_noise = NormalStream(num, NOISE_WIDTH)
        # The step kernel's arguments, built once (the arrays are updated in place, never
        # rebound): 29 attribute reads a step cost a microsecond for one aircraft.
        self._kernel_args = (
            self.x, self.pos, self.cmd, self.t, self.steps, self.dt, self.substeps, self.tau,
            self.rate, self.lo, self.hi, self.table, self.fstate, self.kinds,
            self.fault_noise.buffer, self.fault_noise.cursor, self.turb, self.gust,
            self.turbulence.enabled, self._sigma_w, self.wind_noise.buffer,
            self.wind_noise.cursor, self.wind_ned, self._kernel_record, self.std,
            self.sensor_noise.buffer, self.sensor_noise.cursor, self.meas_sub, self.air)

    def reset_aircraft(self, index: int, state: np.ndarray, surfaces: np.ndarray,
                       faults: Sequence[Fault], rng: np.random.Generator) -> None:
        """Put aircraft ``index`` at ``state`` with actuators at ``surfaces`` and new faults.

        The velocity of ``state`` is taken relative to the air (a trim state); the local
        steady wind and gust are added to make the ground velocity.

        ``rng`` seeds this aircraft's fault, wind and sensor streams (spawned children, so
        each stream is independent of how much the others draw) and the turbulence state.
        """
        fault_rng, wind_rng, sensor_rng = rng.spawn(3)
        self.x[index] = state
        self.pos[index] = surfaces
        self.cmd[index] = surfaces
        self.t[index] = 0.0
        self.steps[index] = 0
        self.table[index] = compile_faults(faults, FAULT_CAPACITY)
        self.fstate[index] = 0.0
        self.kinds[index] = 0
        self.fault_noise.seed(index, fault_rng)
        self.wind_noise.seed(index, wind_rng)
        self.sensor_noise.seed(index, sensor_rng)
        if self.turbulence.enabled:
            init = wind_rng.standard_normal((1, self.turbulence.init_noise_dim))
            self.turb[index] = self.turbulence.initial_state(init)[0]
        else:
            self.turb[index] = 0.0
        self.gust[index] = self.turbulence.gust(self.turb[index:index + 1],
                                                -state[DOWN])[0]
        # The aircraft starts trimmed relative to the air it flies in: its ground velocity
        # is the state's (air-relative) velocity plus the local wind, so a reset in wind or
        # turbulence does not start off trim (a gust could put alpha out of the model).
        x = self.x[index]
        wind_body = np.array(wind_in_body(x[PHI], x[THETA], x[PSI], self.wind_ned[index]))
        x[U:W + 1] += wind_body + self.gust[index]
        self.air[index] = air_outputs(self.x[index], self.wind_ned[index], self.gust[index],
                                      self.kernel_params)
        self._sample_sensors(index)

    def _sample_sensors(self, index: int) -> None:
        """Measure aircraft ``index`` without advancing it (the reset observation)."""
        row = self.sensor_noise.take(index)
        x = self.x[index]
        truth = np.concatenate([x[3:6], x[9:12], x[6:8], self.air[index], [-x[DOWN]]])
        self.meas_sub[index] = truth + self.std * row

    def step(self) -> None:
        """Advance every aircraft by ``substeps`` steps with the commands in ``cmd``."""
        k = self.substeps
        self.fault_noise.reserve(k)
        self.wind_noise.reserve(k)
        self.sensor_noise.reserve(k)
        self.advance_reserved()

    def advance_reserved(self) -> None:
        """The compiled part of :meth:`step`: advance with noise rows already reserved.

        :meth:`step` is this after making sure every stream holds ``substeps`` unread rows
        (drawing new blocks from the generators when needed). Benchmarks call it alone to
        time the kernel apart from the random-number generation.
        """
        if self.num >= PARALLEL_THRESHOLD:
            _advance_chunks(get_num_threads(), *self._kernel_args)
        else:
            _advance(*self._kernel_args)
