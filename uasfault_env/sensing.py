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
    SF_CHANNEL,
    SF_END,
    SF_KIND,
    SF_PARAMETER,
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
#: What :func:`sense_truth` computes beyond the paper's channels (bits of ``needs``): the
#: navigation quantities (heading, NED velocity and position, shaft speed), the specific
#: force (one more evaluation of the plant's derivatives).
NEEDS_NAVIGATION, NEEDS_ACCEL = 1, 2
_NAVIGATION = ("psi", "gnss_v_north", "gnss_v_east", "gnss_v_down", "gnss_north",
               "gnss_east", "gnss_down", "rpm")

_BIAS, _DRIFT, _STUCK, _DROPOUT, _NOISE = (SENSOR_KIND_CODES[k] for k in (
    "bias", "drift", "stuck", "dropout", "noise"))


class Spec(IntEnum):
    """Columns of a channel's spec row (:attr:`SensorModel.spec`, (K, C, width))."""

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
    HISTORY_SLOT = 13  #: column of the truth history (-1: never delayed)
    LAG_STATE = 14  #: column of the lagged truth in the aircraft's state (-1: no lag)
    WALK_STATE = 15  #: column of the random walk's bias (-1: none)
    MARKOV_STATE = 16  #: column of the Gauss-Markov error (-1: none)
    TURN_ON_STATE = 17  #: column of this episode's turn-on bias (-1: none)


SPEC_WIDTH = len(Spec)
#: The state columns a channel may hold, in the order :func:`state_slots` numbers them.
STATE_COLUMNS = (Spec.LAG_STATE, Spec.WALK_STATE, Spec.MARKOV_STATE, Spec.TURN_ON_STATE)


class Cal(IntEnum):
    """Columns of a channel's calibration on the aircraft's plant (:attr:`SensorModel.cal`)."""

    SCALE = 0
    BIAS = 1


CAL_WIDTH = len(Cal)




def _slots(masks: Sequence[np.ndarray], first: int = 0) -> tuple[list[np.ndarray], int]:
    """Consecutive columns from ``first`` for the channels of each mask in turn (-1 where
    a mask is False), and the column after the last."""
    out, k = [], first
    for mask in masks:
        slots = np.full(mask.shape[0], -1.0)
        for c in np.flatnonzero(mask):
            slots[c], k = k, k + 1
        out.append(slots)
    return out, k


def noise_slots(suite: SensorSuite) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The stream columns of each channel's white noise, random walk and Gauss-Markov
    normal (-1: none), and the row width: white slots 0..C-1, then one per walk and one
    per Gauss-Markov process in channel order."""
    n = len(suite.channels)
    (walk, markov), width = _slots([suite.channel_values("random_walk") > 0.0,
                                   suite.channel_values("markov") > 0.0], n)
    return np.arange(n, dtype=np.float64), walk, markov, width


def state_slots(suite: SensorSuite) -> tuple[list[np.ndarray], int]:
    """The state columns of each channel's lag, random walk, Gauss-Markov error and
    turn-on bias (:data:`STATE_COLUMNS` order; -1: none), and the state's width: only the
    processes a suite has hold state."""
    return _slots([suite.channel_values(name) > 0.0
                   for name in ("lag", "random_walk", "markov", "turn_on")])


def spec_rows(suite: SensorSuite, dt: float, delayed: Sequence[str]) -> np.ndarray:
    """The (C, :data:`SPEC_WIDTH`) spec rows of ``suite`` at simulation step ``dt`` (s),
    the channels ``delayed`` (in any suite of the model) holding history slots in order."""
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
    rows[:, Spec.HISTORY_SLOT] = [delayed.index(c) if c in delayed else -1 for c in channels]
    for column, slots in zip(STATE_COLUMNS, state_slots(suite)[0], strict=True):
        rows[:, column] = slots
    return rows


def delay_steps(delays: Sequence[float] | np.ndarray, dt: float) -> np.ndarray:
    """Delays (s) as whole simulation steps (the nearest), int32."""
    return np.rint(np.asarray(delays, dtype=np.float64) / dt).astype(np.int32)


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """``a`` (rad) in [-pi, pi)."""
    two_pi = 2.0 * math.pi
    out = a - two_pi * math.floor((a + math.pi) / two_pi)
    return out if out < math.pi else out - two_pi


@njit(cache=True)
def sense_truth(x: np.ndarray, air: np.ndarray, wind_ned: np.ndarray, gust: np.ndarray,
                aileron: float, elevator: float, throttle: float, needs: int,
                kp: KernelParams, work: np.ndarray, truth: np.ndarray) -> None:
    """The quantities the channels measure (``truth``, :data:`TRUTH_WIDTH`) at one
    aircraft's state ``x``, air data ``air`` (airspeed, alpha, beta, thrust) and wind:
    the paper's channels always, the navigation quantities and the specific force as the
    bits of ``needs`` say (:data:`NEEDS_NAVIGATION`, :data:`NEEDS_ACCEL`; the others are
    left as they were). The specific force takes one more evaluation of the plant's
    derivatives, into ``work`` (13,), with the surfaces and throttle held as over the
    step."""
    phi, theta = x[PHI], x[THETA]
    u, v, w, p, q, r = x[U], x[V], x[W], x[P], x[Q], x[R]
    truth[T_U], truth[T_V], truth[T_W] = u, v, w
    truth[T_P], truth[T_Q], truth[T_R] = p, q, r
    truth[T_PHI], truth[T_THETA] = phi, theta
    truth[T_AIRSPEED], truth[T_ALPHA], truth[T_BETA], truth[T_THRUST] = (
        air[0], air[1], air[2], air[3])
    truth[T_ALTITUDE] = -x[DOWN]
    if needs == 0:
        return
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    if needs & NEEDS_NAVIGATION:
        psi = x[PSI]
        truth[T_PSI] = wrap_angle(psi)
        cp, sp = math.cos(psi), math.sin(psi)
        truth[T_VN] = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
        truth[T_VE] = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
        truth[T_VD] = -st * u + sf * ct * v + cf * ct * w
        truth[T_N], truth[T_E], truth[T_D] = x[NORTH], x[EAST], x[DOWN]
        truth[T_RPM] = x[OMEGA] * _RAD_S_TO_RPM
    if needs & NEEDS_ACCEL:
        # Specific force = (aerodynamic + thrust force) / m = dV/dt + omega x V - g, body axes.
        plant_derivatives(x, aileron, elevator, throttle, wind_ned, gust, kp, work)
        g = kp.g
        truth[T_AX] = work[U] + q * w - r * v + g * st
        truth[T_AY] = work[V] + r * u - p * w - g * sf * ct
        truth[T_AZ] = work[W] + p * v - q * u - g * cf * ct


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
def sample_due(step: int, dt: float, period: float) -> bool:
    """Whether a channel sampled every ``period`` s from t = 0 (0: every step) samples at
    simulation step ``step``: the first step at or after each multiple of the period."""
    if period == 0.0 or step == 0:
        return True
    eps = 1e-9
    return math.floor(step * dt / period + eps) != math.floor((step - 1) * dt / period + eps)


@njit(cache=True)
def sample_channels(step: int, dt: float, truth: np.ndarray, spec: np.ndarray,
                    cal: np.ndarray, delay: np.ndarray, state: np.ndarray,
                    history: np.ndarray, table: np.ndarray, noise: np.ndarray,
                    latest: np.ndarray, stamp: np.ndarray, out: np.ndarray) -> None:
    """One aircraft's channels at simulation step ``step`` (time ``step * dt``): lag,
    history, and a sample of each channel due (module docstring) into ``out`` (C,),
    ``latest`` and ``stamp`` (the time it arrives, s); NaN in ``out`` where no sample
    arrives. ``cal`` and ``delay`` are the channels' calibration and realised delays (steps)
    on the aircraft's plant; ``noise`` is the step's row of standard normals."""
    t = step * dt
    depth = history.shape[0]
    faulted = table.shape[0] > 0 and table[0, SF_KIND] != 0.0  # rows fill from the top
    for c in range(spec.shape[0]):
        x = truth[int(spec[c, Spec.SOURCE])]
        lag = int(spec[c, Spec.LAG_STATE])
        if lag >= 0:
            state[lag] += spec[c, Spec.LAG_GAIN] * (x - state[lag])
            x = state[lag]
        d = int(delay[c])
        slot = int(spec[c, Spec.HISTORY_SLOT])
        if slot >= 0:
            history[step % depth, slot] = x
        if not sample_due(step, dt, spec[c, Spec.PERIOD]):
            out[c] = math.nan
            continue
        if d > 0:
            x = history[(step - d) % depth, slot]
        tm = t - d * dt
        row, code = -1, 0  # the sensor fault acting on what this sample measures
        if faulted:
            for k in range(table.shape[0]):
                if table[k, SF_KIND] == 0.0:
                    break
                if (int(table[k, SF_CHANNEL]) == c
                        and table[k, SF_START] <= tm < table[k, SF_END]):
                    row, code = k, int(table[k, SF_KIND])
                    break
        if code == _DROPOUT:
            out[c] = math.nan
            continue
        walk, markov = int(spec[c, Spec.WALK_STATE]), int(spec[c, Spec.MARKOV_STATE])
        turn_on = int(spec[c, Spec.TURN_ON_STATE])
        if walk >= 0 or markov >= 0:
            gap = t - stamp[c]  # since the previous sample (NaN before the first)
            if walk >= 0 and gap > 0.0:
                state[walk] += (spec[c, Spec.WALK] * math.sqrt(gap)
                                * noise[int(spec[c, Spec.WALK_SLOT])])
            if markov >= 0 and gap > 0.0:
                a = math.exp(-gap / spec[c, Spec.MARKOV_TAU])
                state[markov] = (a * state[markov]
                                 + spec[c, Spec.MARKOV] * math.sqrt(1.0 - a * a)
                                 * noise[int(spec[c, Spec.MARKOV_SLOT])])
        std = spec[c, Spec.NOISE]
        if spec[c, Spec.FRACTION] > 0.0:
            std += spec[c, Spec.FRACTION] * abs(x)
        if code == _NOISE:
            std *= table[row, SF_PARAMETER]
        y = cal[c, Cal.SCALE] * x + cal[c, Cal.BIAS] + std * noise[int(spec[c, Spec.NOISE_SLOT])]
        if turn_on >= 0 or walk >= 0 or markov >= 0:
            y += ((state[turn_on] if turn_on >= 0 else 0.0)
                  + (state[walk] if walk >= 0 else 0.0)
                  + (state[markov] if markov >= 0 else 0.0))
        if code == _BIAS:
            y += table[row, SF_PARAMETER]
        elif code == _DRIFT:
            y += table[row, SF_PARAMETER] * (tm - table[row, SF_START])
        elif code == _STUCK and not math.isnan(stamp[c]):
            y = latest[c]  # held (a channel stuck before its first sample delivers it)
        if spec[c, Spec.WRAP] != 0.0:
            y = wrap_angle(y)
        out[c] = y
        latest[c] = y
        stamp[c] = t


@njit(cache=True)
def measurement_times(stamp: np.ndarray, delay: np.ndarray, dt: float) -> np.ndarray:
    """The instants samples measured: their ``stamp`` (s) less their ``delay`` (steps of
    ``dt`` s), a new array."""
    return stamp - delay * dt


class SensorModel:
    """N aircraft's sensors: the arrays :func:`sample_channels` reads and writes.

    Args:
        suites: the suite of each aircraft (their ``channels`` equal).
        dt: simulation step (s).
        max_delay_spread: the largest relative spread the realised delays may have (the
            history is sized for ``delay * (1 + spread)``).

    Attributes (row i = aircraft i; C channels):
        channels: the channel names.
        spec: (K, C, :data:`SPEC_WIDTH`) what each channel is, for each of the K distinct
            suites; suite: (N,) int64, the row of ``spec`` aircraft i flies.
        cal: (N, C, :data:`CAL_WIDTH`) scale and bias on the plant; delay: (N, C) int32
            the realised delays, in simulation steps.
        state: (N, S) the lags, bias processes and turn-on biases the suites have
            (:func:`state_slots`; the ``"paper"`` suite has none: S = 0).
        history: (N, H, D) the last H steps of the (lagged) truth of the D channels some
            suite delays (none: D = 0).
        table: (N, :data:`~uasfault_env.sensor_faults.SENSOR_FAULT_CAPACITY`, SF_WIDTH)
            compiled sensor faults. kinds: (N, C) int8 active fault kind per channel.
        latest, stamp: (N, C) each channel's latest sample and the time it arrived (s; NaN
            before its first); :meth:`measured` the instants they measured.
        width: standard normals a simulation step draws (the stream's row).
        needs: what :func:`sense_truth` computes beyond the paper's channels (the bits
            :data:`NEEDS_NAVIGATION`, :data:`NEEDS_ACCEL`).
    """

    def __init__(self, suites: Sequence[SensorSuite], dt: float,
                 max_delay_spread: float = 1.0) -> None:
        num = len(suites)
        self.channels = suites[0].channels
        for k, s in enumerate(suites):
            if s.channels != self.channels:
                raise ValueError(f"sensors[{k}]: a vector env mixes suites only with equal "
                                 f"channels; {list(s.channels)} differs from "
                                 f"{list(self.channels)}")
        n = len(self.channels)
        self.dt = float(dt)
        distinct = list(dict.fromkeys(suites))
        delays = np.stack([s.channel_values("delay") for s in distinct])
        delayed = [c for k, c in enumerate(self.channels) if delays[:, k].max() > 0.0]
        self.spec = np.stack([spec_rows(s, self.dt, delayed) for s in distinct])
        self.suite = np.array([distinct.index(s) for s in suites], dtype=np.int64)
        self.width = max(noise_slots(s)[3] for s in distinct)
        depth = int(np.max(delay_steps(delays * (1.0 + max_delay_spread), self.dt))) + 1
        self.cal = np.zeros((num, n, CAL_WIDTH))
        self.cal[:, :, Cal.SCALE] = 1.0
        self.delay = delay_steps(delays, self.dt)[self.suite]
        self._delayed = [bool(row.any()) for row in self.delay]  # per aircraft
        self.state = np.zeros((num, max(state_slots(s)[1] for s in distinct)))
        self.history = np.zeros((num, depth, len(delayed)))
        self.table = np.zeros((num, SENSOR_FAULT_CAPACITY, SF_WIDTH))
        self.kinds = np.zeros((num, n), dtype=np.int8)
        self.latest = np.zeros((num, n))
        self.stamp = np.zeros((num, n))
        carried = set(self.channels)
        self.needs = ((NEEDS_NAVIGATION if carried & set(_NAVIGATION) else 0)
                      | (NEEDS_ACCEL if "accel_x" in carried else 0))
        self._turn_on = [np.flatnonzero(spec[:, Spec.TURN_ON] > 0.0) for spec in self.spec]
        self._markov = [np.flatnonzero(spec[:, Spec.MARKOV] > 0.0) for spec in self.spec]

    def measured(self, rows: slice | int = slice(None)) -> np.ndarray:
        """The instants the latest samples of aircraft ``rows`` measured (s): their stamps
        less the realised delays (NaN before a channel's first sample), a new array."""
        if isinstance(rows, int) and not self._delayed[rows]:
            return self.stamp[rows].copy()  # no delay: the stamps (the single env's step)
        out: np.ndarray = measurement_times(self.stamp[rows], self.delay[rows], self.dt)
        return out

    def calibrate(self, index: int, scale: Sequence[float], bias: Sequence[float],
                  delay: Sequence[float]) -> None:
        """Aircraft ``index``'s scale factors, biases and realised delays (s), per channel."""
        self.cal[index, :, Cal.SCALE] = scale
        self.cal[index, :, Cal.BIAS] = bias
        steps = delay_steps(delay, self.dt)
        self._delayed[index] = bool(steps.any())
        if steps.max(initial=0.0) >= self.history.shape[1]:
            raise ValueError(f"a realised sensor delay of {max(delay):g} s exceeds the "
                             f"history kept ({self.history.shape[1] - 1} steps)")
        self.delay[index] = steps

    def init_draws(self, index: int) -> int:
        """Standard normals a reset of aircraft ``index`` draws (turn-on biases, then the
        Gauss-Markov errors' initial values)."""
        k = self.suite[index]
        return len(self._turn_on[k]) + len(self._markov[k])

    def reset(self, index: int, truth: np.ndarray, init: np.ndarray, table: np.ndarray,
              noise: np.ndarray, out: np.ndarray) -> None:
        """Start aircraft ``index``'s sensors at ``truth`` (the lag and the history hold
        it, as if flown there for ever) with the normals ``init`` (:meth:`init_draws`) and
        the sensor faults ``table``, and deliver the reset sample of every channel at
        t = 0 into ``out`` (C,), reading the stream's row ``noise``."""
        k = self.suite[index]
        spec, state = self.spec[k], self.state[index]
        state[:] = 0.0
        x = truth[spec[:, Spec.SOURCE].astype(np.int64)]

        def put(column: Spec, values: np.ndarray, into: np.ndarray) -> None:
            slots = spec[:, column].astype(np.int64)
            into[..., slots[slots >= 0]] = values[slots >= 0]

        put(Spec.LAG_STATE, x, state)
        put(Spec.HISTORY_SLOT, x, self.history[index])
        drawn = np.zeros(len(x))
        on, markov = self._turn_on[k], self._markov[k]
        drawn[on] = spec[on, Spec.TURN_ON] * init[:len(on)]
        put(Spec.TURN_ON_STATE, drawn, state)
        drawn[markov] = spec[markov, Spec.MARKOV] * init[len(on):]
        put(Spec.MARKOV_STATE, drawn, state)
        self.table[index] = table
        self.latest[index] = math.nan  # until a channel's first sample
        self.stamp[index] = math.nan
        sample_channels(0, self.dt, truth, spec, self.cal[index], self.delay[index], state,
                        self.history[index], self.table[index], noise, self.latest[index],
                        self.stamp[index], out)
        active_kinds(0.0, self.table[index], self.kinds[index])
