"""The sensor suites simulated: N aircraft's channels sampled in one compiled call.

:class:`SensorModel` holds, for N aircraft flying suites with the same channels
(:mod:`uasfault_env.sensors`), what each channel is (its spec row), its calibration on the
aircraft's realised plant, its state (lag, bias processes, latest sample), the truth
history a delayed channel reads, and the sensor faults (:mod:`uasfault_env.
sensor_faults`). The simulator's step kernel calls :func:`sense_truth` and
:func:`sample_channels` once per simulation step of each aircraft, after integrating it.

Per channel and simulation step, at time ``t`` (step ``n``):

1. the truth (the quantity the channel measures, :func:`sense_truth`) passes the
   channel's first-order lag, exactly discretised: ``y += (1 - exp(-dt / lag)) (x - y)``;
2. a delayed channel stores it in its history (a ring of the last steps);
3. when a sample is due (every step, or the first step at or after each multiple of
   ``1 / rate``), the sample measures the (lagged) truth of ``d`` steps ago, ``d`` the
   realised delay in steps; its bias processes advance over the time since the previous
   sample (random walk: ``+ walk sqrt(T) n``; Gauss-Markov: ``e exp(-T / tau) + markov
   sqrt(1 - exp(-2 T / tau)) n``); the value is ``scale * truth + bias + noise * n`` then
   ``+ turn_on + walk + markov`` and the sensor fault's effect; it arrives now: its
   stamp is ``t``, the instant it measured ``t - d dt``.

The standard normals come from the aircraft's sensor stream (:class:`~uasfault_env.
randomness.NormalStream`), one row per simulation step whether or not a channel samples:
a white-noise slot per channel, then a slot per random walk and per Gauss-Markov process
(:func:`noise_slots`). The ``"paper"`` suite thus reads exactly the 13 numbers a step it
always has, and measures ``scale * truth + bias + std * n``, bit for bit as before suites
existed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

import numpy as np
from numba import njit

from uasfault_env.dynamics import (
    DOWN,
    EAST,
    NORTH,
    OMEGA,
    PHI,
    PSI,
    THETA,
    P,
    Q,
    R,
    U,
    V,
    W,
    plant_derivatives,
)
from uasfault_env.params import KernelParams
from uasfault_env.sensor_faults import (
    SENSOR_FAULT_CAPACITY,
    SENSOR_KIND_CODES,
    SF_BIAS,
    SF_CHANNEL,
    SF_END,
    SF_FACTOR,
    SF_KIND,
    SF_RATE,
    SF_START,
    SF_WIDTH,
)
from uasfault_env.sensors import ALL_CHANNELS, SensorSuite

#: The truth every channel can measure, by :data:`~uasfault_env.sensors.ALL_CHANNELS`
#: position (a channel measures the quantity of its own name).
TRUTH_WIDTH = len(ALL_CHANNELS)
(T_U, T_V, T_W, T_P, T_Q, T_R, T_AX, T_AY, T_AZ, T_PHI, T_THETA, T_PSI, T_VN, T_VE, T_VD,
 T_N, T_E, T_D, T_AIRSPEED, T_ALPHA, T_BETA, T_THRUST, T_ALTITUDE, T_RPM) = range(TRUTH_WIDTH)
assert ALL_CHANNELS[T_AX] == "accel_x" and ALL_CHANNELS[T_RPM] == "rpm"
_RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)

_BIAS, _DRIFT, _STUCK, _DROPOUT, _NOISE = (SENSOR_KIND_CODES[k] for k in (
    "bias", "drift", "stuck", "dropout", "noise"))


class Spec(IntEnum):
    """Columns of a channel's spec row (:attr:`SensorModel.spec`, (N, C, width))."""

    SOURCE = 0  #: index into the truth (:data:`TRUTH_WIDTH`)
    PERIOD = 1  #: s between samples; 0: every simulation step
    NOISE = 2  #: white noise, 1 sigma (vibration included)
    FRACTION = 3  #: white noise per unit reading
    TURN_ON = 4  #: 1 sigma of the bias drawn at reset
    WALK = 5  #: random walk, unit/sqrt(s)
    MARKOV = 6  #: Gauss-Markov stationary 1 sigma
    MARKOV_TAU = 7  #: s
    LAG_GAIN = 8  #: 1 - exp(-dt / lag); 1: no lag
    NOISE_SLOT = 9  #: column of the white noise in the stream's row
    WALK_SLOT = 10  #: column of the walk's normal (-1: none)
    MARKOV_SLOT = 11  #: column of the Gauss-Markov normal (-1: none)
    WRAP = 12  #: 1: an angle kept in [-pi, pi) (heading)


SPEC_WIDTH = len(Spec)


class Cal(IntEnum):
    """Columns of a channel's calibration on the aircraft's plant (:attr:`SensorModel.cal`)."""

    SCALE = 0
    BIAS = 1
    DELAY_STEPS = 2  #: the realised delay in simulation steps


CAL_WIDTH = len(Cal)


class State(IntEnum):
    """Columns of a channel's state (:attr:`SensorModel.state`)."""

    LAG = 0  #: the lagged truth
    WALK = 1  #: the random walk's bias
    MARKOV = 2  #: the Gauss-Markov error
    TURN_ON = 3  #: this episode's turn-on bias
    COUNT = 4  #: samples scheduled so far (the next is due at COUNT * PERIOD)
    LAST = 5  #: the time the bias processes were last advanced (s)


STATE_WIDTH = len(State)


def noise_slots(suite: SensorSuite) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The stream columns of each channel's white noise, random walk and Gauss-Markov
    normal (-1: none), and the row width: white slots 0..C-1, then one per walk and one
    per Gauss-Markov process in channel order."""
    n = len(suite.channels)
    walk, markov = suite.channel_values("random_walk"), suite.channel_values("markov")
    white = np.arange(n, dtype=np.float64)
    width = n
    walk_slot = np.full(n, -1.0)
    markov_slot = np.full(n, -1.0)
    for c in range(n):
        if walk[c] > 0.0:
            walk_slot[c], width = width, width + 1
    for c in range(n):
        if markov[c] > 0.0:
            markov_slot[c], width = width, width + 1
    return white, walk_slot, markov_slot, width


def spec_rows(suite: SensorSuite, dt: float) -> np.ndarray:
    """The (C, :data:`SPEC_WIDTH`) spec rows of ``suite`` at simulation step ``dt`` (s)."""
    channels = suite.channels
    rows = np.zeros((len(channels), SPEC_WIDTH))
    rows[:, Spec.SOURCE] = [ALL_CHANNELS.index(c) for c in channels]
    rows[:, Spec.PERIOD] = [0.0 if r is None or r * dt >= 1.0 else 1.0 / r
                            for r in suite.rates()]
    rows[:, Spec.NOISE] = suite.channel_values("noise")
    rows[:, Spec.FRACTION] = suite.channel_values("noise_fraction")
    rows[:, Spec.TURN_ON] = suite.channel_values("turn_on")
    rows[:, Spec.WALK] = suite.channel_values("random_walk")
    rows[:, Spec.MARKOV] = suite.channel_values("markov")
    rows[:, Spec.MARKOV_TAU] = suite.channel_values("markov_tau")
    lag = suite.channel_values("lag")
    rows[:, Spec.LAG_GAIN] = np.where(lag > 0.0, -np.expm1(-dt / np.where(lag > 0, lag, 1.0)),
                                      1.0)
    white, walk_slot, markov_slot, _ = noise_slots(suite)
    rows[:, Spec.NOISE_SLOT] = white
    rows[:, Spec.WALK_SLOT] = walk_slot
    rows[:, Spec.MARKOV_SLOT] = markov_slot
    rows[:, Spec.WRAP] = [1.0 if c == "psi" else 0.0 for c in channels]
    return rows


def delay_steps(delays: Sequence[float] | np.ndarray, dt: float) -> np.ndarray:
    """Delays (s) as whole simulation steps (the nearest)."""
    return np.rint(np.asarray(delays, dtype=np.float64) / dt)


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """``a`` (rad) in [-pi, pi)."""
    two_pi = 2.0 * math.pi
    out = a - two_pi * math.floor((a + math.pi) / two_pi)
    return out if out < math.pi else out - two_pi


@njit(cache=True)
def sense_truth(x: np.ndarray, air: np.ndarray, wind_ned: np.ndarray, gust: np.ndarray,
                aileron: float, elevator: float, throttle: float, accel: bool,
                kp: KernelParams, work: np.ndarray, truth: np.ndarray) -> None:
    """Every quantity a channel can measure (``truth``, :data:`TRUTH_WIDTH`) at one
    aircraft's state ``x``, air data ``air`` (airspeed, alpha, beta, thrust) and wind;
    the specific force only when ``accel`` (one more evaluation of the plant's
    derivatives, into ``work`` (13,), with the surfaces and throttle held as over the
    step)."""
    phi, theta, psi = x[PHI], x[THETA], x[PSI]
    u, v, w, p, q, r = x[U], x[V], x[W], x[P], x[Q], x[R]
    truth[T_U], truth[T_V], truth[T_W] = u, v, w
    truth[T_P], truth[T_Q], truth[T_R] = p, q, r
    truth[T_PHI], truth[T_THETA], truth[T_PSI] = phi, theta, wrap_angle(psi)
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    truth[T_VN] = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    truth[T_VE] = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    truth[T_VD] = -st * u + sf * ct * v + cf * ct * w
    truth[T_N], truth[T_E], truth[T_D] = x[NORTH], x[EAST], x[DOWN]
    truth[T_AIRSPEED], truth[T_ALPHA], truth[T_BETA], truth[T_THRUST] = (
        air[0], air[1], air[2], air[3])
    truth[T_ALTITUDE] = -x[DOWN]
    truth[T_RPM] = x[OMEGA] * _RAD_S_TO_RPM
    if accel:
        # Specific force = (aerodynamic + thrust force) / m = dV/dt + omega x V - g, body axes.
        plant_derivatives(x, aileron, elevator, throttle, wind_ned, gust, kp, work)
        g = kp.g
        truth[T_AX] = work[U] + q * w - r * v + g * st
        truth[T_AY] = work[V] + r * u - p * w - g * sf * ct
        truth[T_AZ] = work[W] + p * v - q * u - g * cf * ct
    else:
        truth[T_AX] = truth[T_AY] = truth[T_AZ] = 0.0


@njit(cache=True)
def active_kinds(t: float, table: np.ndarray, kinds: np.ndarray) -> None:
    """``kinds`` (C,): each channel's sensor-fault kind code active at ``t`` (0: none)."""
    for c in range(kinds.shape[0]):
        kinds[c] = 0
    for k in range(table.shape[0]):
        code = table[k, SF_KIND]
        if code == 0.0:
            break
        if table[k, SF_START] <= t < table[k, SF_END]:
            kinds[int(table[k, SF_CHANNEL])] = int(code)


@njit(cache=True)
def sample_channels(step: int, dt: float, truth: np.ndarray, spec: np.ndarray,
                    cal: np.ndarray, state: np.ndarray, history: np.ndarray,
                    table: np.ndarray, noise: np.ndarray, latest: np.ndarray,
                    stamp: np.ndarray, measured: np.ndarray, out: np.ndarray) -> None:
    """One aircraft's channels at simulation step ``step`` (time ``step * dt``): lag,
    history, and a sample of each channel due (module docstring) into ``out`` (C,) and
    ``latest``, ``stamp`` (s) and ``measured`` (the instant measured, s); NaN in ``out``
    where no sample arrives. ``noise`` is the step's row of standard normals."""
    t = step * dt
    depth = history.shape[0]
    for c in range(spec.shape[0]):
        sp, cl, st = spec[c], cal[c], state[c]
        x = truth[int(sp[Spec.SOURCE])]
        if sp[Spec.LAG_GAIN] < 1.0:
            st[State.LAG] += sp[Spec.LAG_GAIN] * (x - st[State.LAG])
            x = st[State.LAG]
        d = int(cl[Cal.DELAY_STEPS])
        if d > 0:
            history[step % depth, c] = x
        period = sp[Spec.PERIOD]
        if period > 0.0:
            if t < st[State.COUNT] * period - 1e-9 * dt:
                out[c] = math.nan
                continue
            while st[State.COUNT] * period <= t + 1e-9 * dt:
                st[State.COUNT] += 1.0
        if d > 0:
            x = history[(step - d) % depth, c]
        tm = t - d * dt
        row, code = -1, 0  # the sensor fault acting on what this sample measures
        for k in range(table.shape[0]):
            if table[k, SF_KIND] == 0.0:
                break
            if int(table[k, SF_CHANNEL]) == c and table[k, SF_START] <= tm < table[k, SF_END]:
                row, code = k, int(table[k, SF_KIND])
                break
        if code == _DROPOUT:
            out[c] = math.nan
            continue
        gap = t - st[State.LAST]
        st[State.LAST] = t
        walk_slot, markov_slot = int(sp[Spec.WALK_SLOT]), int(sp[Spec.MARKOV_SLOT])
        if walk_slot >= 0 and gap > 0.0:
            st[State.WALK] += sp[Spec.WALK] * math.sqrt(gap) * noise[walk_slot]
        if markov_slot >= 0 and gap > 0.0:
            a = math.exp(-gap / sp[Spec.MARKOV_TAU])
            st[State.MARKOV] = (a * st[State.MARKOV]
                                + sp[Spec.MARKOV] * math.sqrt(1.0 - a * a) * noise[markov_slot])
        std = sp[Spec.NOISE]
        if sp[Spec.FRACTION] > 0.0:
            std += sp[Spec.FRACTION] * abs(x)
        if code == _NOISE:
            std *= table[row, SF_FACTOR]
        y = cl[Cal.SCALE] * x + cl[Cal.BIAS] + std * noise[int(sp[Spec.NOISE_SLOT])]
        if st[State.TURN_ON] != 0.0 or walk_slot >= 0 or markov_slot >= 0:
            y += st[State.TURN_ON] + st[State.WALK] + st[State.MARKOV]
        if code == _BIAS:
            y += table[row, SF_BIAS]
        elif code == _DRIFT:
            y += table[row, SF_RATE] * (tm - table[row, SF_START])
        elif code == _STUCK and not math.isnan(stamp[c]):
            y = latest[c]  # held (a channel stuck before its first sample delivers it)
        if sp[Spec.WRAP] != 0.0:
            y = wrap_angle(y)
        out[c] = y
        latest[c] = y
        stamp[c] = t
        measured[c] = tm


class SensorModel:
    """N aircraft's sensors: the arrays :func:`sample_channels` reads and writes.

    Args:
        suites: the suite of each aircraft (their ``channels`` equal).
        dt: simulation step (s).
        max_delay_spread: the largest relative spread the realised delays may have (the
            history is sized for ``delay * (1 + spread)``).

    Attributes (row i = aircraft i; C channels):
        channels: the channel names.
        spec: (N, C, :data:`SPEC_WIDTH`) what each channel is.
        cal: (N, C, :data:`CAL_WIDTH`) scale, bias and realised delay on the plant.
        state: (N, C, :data:`STATE_WIDTH`) lag, bias processes, schedule.
        history: (N, H, C) the last H steps of the (lagged) truth of delayed channels.
        table: (N, :data:`~uasfault_env.sensor_faults.SENSOR_FAULT_CAPACITY`, SF_WIDTH)
            compiled sensor faults. kinds: (N, C) int64 active fault kind per channel.
        latest, stamp, measured: (N, C) each channel's latest sample, the time it arrived
            and the instant it measured (s).
        width: standard normals a simulation step draws (the stream's row).
        accel: whether some aircraft carries accelerometers (the truth then includes the
            specific force).
    """

    def __init__(self, suites: Sequence[SensorSuite], dt: float,
                 max_delay_spread: float = 1.0) -> None:
        num = len(suites)
        self.suites = tuple(suites)
        self.channels = suites[0].channels
        for k, s in enumerate(suites):
            if s.channels != self.channels:
                raise ValueError(f"sensors[{k}]: a vector env mixes suites only with equal "
                                 f"channels; {list(s.channels)} differs from "
                                 f"{list(self.channels)}")
        n = len(self.channels)
        self.dt = float(dt)
        self.spec = np.stack([spec_rows(s, self.dt) for s in suites])
        self.width = max(noise_slots(s)[3] for s in suites)
        delays = np.stack([s.channel_values("delay") for s in suites])
        self.nominal_delay = delays  # (N, C) the data sheet's delays (s)
        depth = int(np.max(delay_steps(delays * (1.0 + max_delay_spread), self.dt))) + 2
        self.cal = np.zeros((num, n, CAL_WIDTH))
        self.cal[:, :, Cal.SCALE] = 1.0
        self.cal[:, :, Cal.DELAY_STEPS] = delay_steps(delays, self.dt)
        self.state = np.zeros((num, n, STATE_WIDTH))
        self.history = np.zeros((num, depth, n))
        self.table = np.zeros((num, SENSOR_FAULT_CAPACITY, SF_WIDTH))
        self.kinds = np.zeros((num, n), dtype=np.int64)
        self.latest = np.zeros((num, n))
        self.stamp = np.zeros((num, n))
        self.measured = np.zeros((num, n))
        self.accel = any(s.accel is not None for s in suites)
        self.turn_on_index = [np.flatnonzero(self.spec[i, :, Spec.TURN_ON] > 0.0)
                              for i in range(num)]
        self.markov_index = [np.flatnonzero(self.spec[i, :, Spec.MARKOV] > 0.0)
                             for i in range(num)]

    def calibrate(self, index: int, scale: Sequence[float], bias: Sequence[float],
                  delay: Sequence[float]) -> None:
        """Aircraft ``index``'s scale factors, biases and realised delays (s), per channel."""
        self.cal[index, :, Cal.SCALE] = scale
        self.cal[index, :, Cal.BIAS] = bias
        steps = delay_steps(delay, self.dt)
        if steps.max(initial=0.0) >= self.history.shape[1]:
            raise ValueError(f"a realised sensor delay of {max(delay):g} s exceeds the "
                             f"history kept ({self.history.shape[1] - 1} steps)")
        self.cal[index, :, Cal.DELAY_STEPS] = steps

    def init_draws(self, index: int) -> int:
        """Standard normals a reset of aircraft ``index`` draws (turn-on biases, then the
        Gauss-Markov errors' initial values)."""
        return len(self.turn_on_index[index]) + len(self.markov_index[index])

    def reset(self, index: int, truth: np.ndarray, init: np.ndarray, table: np.ndarray,
              noise: np.ndarray, out: np.ndarray) -> None:
        """Start aircraft ``index``'s sensors at ``truth`` (the lag and the history hold
        it, as if flown there for ever) with the normals ``init`` (:meth:`init_draws`) and
        the sensor faults ``table``, and deliver the reset sample of every channel at
        t = 0 into ``out`` (C,), reading the stream's row ``noise``."""
        spec, state = self.spec[index], self.state[index]
        state[:] = 0.0
        state[:, State.LAG] = truth[spec[:, Spec.SOURCE].astype(np.int64)]
        self.history[index] = state[:, State.LAG]
        k = len(self.turn_on_index[index])
        on, markov = self.turn_on_index[index], self.markov_index[index]
        state[on, State.TURN_ON] = spec[on, Spec.TURN_ON] * init[:k]
        state[markov, State.MARKOV] = spec[markov, Spec.MARKOV] * init[k:]
        self.table[index] = table
        self.latest[index] = math.nan  # until a channel's first sample
        self.stamp[index] = math.nan
        self.measured[index] = math.nan
        sample_channels(0, self.dt, truth, spec, self.cal[index], state, self.history[index],
                        self.table[index], noise, self.latest[index], self.stamp[index],
                        self.measured[index], out)
        active_kinds(0.0, self.table[index], self.kinds[index])
