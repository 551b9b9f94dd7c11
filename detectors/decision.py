"""Fault decision: flags, detection times and fault kinds from the bank's estimates.

The paper leaves fault isolation to future work ("a fault isolation method ... when
occurrence probability exceeds a certain value for a sufficient period of time"). This
module is our design of it, per effective actuator (aileron, elevator):

1. **Healthy reference.** A replica of the nominal servos (the first-order lag, rate and
   travel limits of :class:`uasfault_env.actuators.ActuatorParams`, without faults) is
   driven by the commands; its effective deflection ``delta_h`` is where a healthy surface
   would be.
2. **Residual.** ``z = (delta_hat - delta_h) / sqrt(sigma_hat^2 + sigma_m^2)``: the UKF
   estimate against the healthy reference, normalised by the estimate's predicted standard
   deviation and a model-error floor ``sigma_m``.
3. **Sequential test.** A two-sided CUSUM ``g+ = max(0, g+ + z - nu)``,
   ``g- = max(0, g- - z - nu)`` raises the flag when ``max(g+, g-) > h``. The threshold
   ``h`` is set from a stated false-alarm rate (per flight hour) with Siegmund's
   approximation of the in-control average run length,
   ``ARL0(h) = (exp(2 nu b) - 2 nu b - 1) / (2 nu^2)``, ``b = h + 1.166``, counting one
   independent sample per ``correlation_time`` (the filter's residual is not white).
   The onset estimate is the last time the alarming statistic was zero (the CUSUM
   change-point estimate). The flag clears after ``clear_time`` of
   ``|z| < clear_level``. The bank's residual is smoother than white noise (its spread in
   nominal flight is about 0.1-0.3 of a standard deviation), so the real false-alarm rate
   lies well below the stated one.
4. **Kind.** While flagged, the last ``window`` seconds (at most) of ``delta_hat`` since
   the flag against ``delta_h`` are fitted as ``delta_hat = a delta_h + b`` and
   classified: hard-over (at a travel limit, far from the healthy surface), then, when
   the reference moves,
   lock-in-place (slope near 0), bias (slope near 1, offset), loss of effectiveness
   (slope below 1) or floating (motion the fit does not explain); when the reference is
   still, floating if the estimate moves, else no new verdict: the kind found while the
   reference moved is kept (a lock, a bias and a loss of effectiveness cannot be told
   apart while the command is still), or lock-in-place with confidence 0.3 if none was.
   "Moving" is judged against the estimate's own noise. The kind is "none" for the first
   five samples after a flag is raised (too little history). The confidence is a margin
   score in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import get_num_threads, njit, prange

from uasfault_env.actuators import ActuatorParams, servo_gains, servo_step
from uasfault_env.faults import FAULT_KINDS

KIND_NAMES = ("none", *FAULT_KINDS)
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class DecisionParams:
    """Decision-logic settings (our design; units in the comments)."""

    drift: float = 1.0  #: CUSUM reference value nu, in residual standard deviations
    false_alarm_rate: float = 0.01  #: per flight hour and actuator, stated target
    correlation_time: float = 0.1  #: s, residual decorrelation time used for the threshold
    model_std: float = 0.35 * _DEG  #: rad, model-error floor sigma_m in the normalisation
    clear_time: float = 0.5  #: s of |z| < clear_level before a flag clears
    clear_level: float = 2.0  #: residual level (standard deviations) that counts as healthy
    window: float = 2.0  #: s of history used to classify the kind
    still_std: float = 0.1 * _DEG  #: rad, below this spread an estimate counts as still
    limit_fraction: float = 0.9  #: of the travel limit, counts as at the limit

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value <= 0):
                raise ValueError(f"DecisionParams.{f.name} must be a finite number > 0, "
                                 f"got {value!r}")
        if self.limit_fraction > 1.0:
            raise ValueError(f"DecisionParams.limit_fraction must be in (0, 1], "
                             f"got {self.limit_fraction!r}")

    def threshold(self) -> float:
        """CUSUM threshold h meeting ``false_alarm_rate`` (Siegmund's approximation)."""
        # Two one-sided tests per actuator: each needs twice the run length.
        samples_per_alarm = 2.0 * 3600.0 / (self.false_alarm_rate * self.correlation_time)
        nu = self.drift

        def arl(h: float) -> float:
            b = h + 1.166
            return (math.exp(2 * nu * b) - 2 * nu * b - 1) / (2 * nu * nu)

        lo, hi = 0.0, 1.0
        while arl(hi) < samples_per_alarm:
            hi *= 2.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if arl(mid) < samples_per_alarm else (lo, mid)
        return hi


@njit(cache=True)
def _classify(hist_hat: np.ndarray, hist_ref: np.ndarray, count: int, limit: float,
              still: float, limit_fraction: float) -> tuple[int, float]:
    """Kind code and confidence from the newest ``count`` samples of a ring buffer.

    ``still`` is the spread (rad) below which a signal counts as not moving: the larger
    of ``still_std`` and twice the estimate's own standard deviation, so that estimation
    noise is not mistaken for motion.
    """
    n = min(count, hist_hat.shape[0])
    if n < 5:
        return 0, 0.0
    mh = mr = 0.0
    for k in range(n):
        mh += hist_hat[k]
        mr += hist_ref[k]
    mh /= n
    mr /= n
    shh = srr = shr = 0.0
    for k in range(n):
        dh = hist_hat[k] - mh
        dr = hist_ref[k] - mr
        shh += dh * dh
        srr += dr * dr
        shr += dh * dr
    sd_hat = math.sqrt(shh / n)
    sd_ref = math.sqrt(srr / n)
    offset = mh - mr
    last = hist_hat[(count - 1) % hist_hat.shape[0]]
    last_ref = hist_ref[(count - 1) % hist_ref.shape[0]]
    # Hard-over: at a travel limit, far from where the healthy surface is.
    if abs(last) > limit_fraction * limit and abs(last - last_ref) > 0.2 * limit:
        return 3, min(1.0, abs(last - last_ref) / (0.4 * limit))
    # Spread of the newest half second of the estimate: a lock holds still after its
    # servo has reached the angle, even if the window still holds that travel.
    recent = min(n, 50)
    w = hist_hat.shape[0]
    mr_hat = 0.0
    for k in range(recent):
        mr_hat += hist_hat[(count - 1 - k) % w]
    mr_hat /= recent
    s_recent = 0.0
    for k in range(recent):
        s_recent += (hist_hat[(count - 1 - k) % w] - mr_hat) ** 2
    sd_recent = math.sqrt(s_recent / recent)
    if sd_ref > 2.0 * still and sd_recent < still:
        return 1, min(1.0, (sd_ref - sd_recent) / sd_ref)  # still while the command moves
    if sd_ref > 2.0 * still:
        # The healthy surface moves: regress the estimate on it.
        slope = shr / srr
        resid = math.sqrt(max(shh - slope * shr, 0.0) / n)
        if resid > max(0.5 * sd_hat, still):
            return 2, min(1.0, resid / max(sd_hat, 1e-12))  # unexplained motion: floating
        if abs(slope) < 0.2:
            return 1, min(1.0, (sd_ref - sd_hat) / sd_ref)  # ignores the command: lock
        if abs(slope - 1.0) < 0.2:
            return 5, min(1.0, abs(offset) / (5.0 * still))  # follows it, offset: bias
        if slope < 0.8:
            return 4, min(1.0, (1.0 - slope) / 0.4)  # follows a fraction of it: LoE
        return 2, 0.3
    if sd_recent > 2.0 * still:
        return 2, min(1.0, sd_recent / (4.0 * still))  # moves on its own: floating
    # Both still: a lock, a bias and a loss of effectiveness look alike until the
    # command moves. No verdict (the caller keeps its last one, else calls it a lock).
    return 0, 0.0


#: From this many aircraft on, the decision runs in parallel threads.
PARALLEL_MIN_AIRCRAFT = 64
# Columns of the packed per-actuator float state (N, 2, _WIDTH).
G_POS, G_NEG, ZERO_POS, ZERO_NEG, CALM, DETECT, ONSET, Z, CONFIDENCE, REFERENCE = range(10)
_WIDTH = 10


@njit(cache=True, inline="always")
def _decide_one(i: int, steps: np.ndarray, dt: float, commands: np.ndarray,
                delta_hat: np.ndarray, delta_std: np.ndarray, servo: np.ndarray,
                const: np.ndarray, state: np.ndarray, flag: np.ndarray, kind: np.ndarray,
                hist: np.ndarray, hist_count: np.ndarray) -> None:
    """:func:`decide` for aircraft ``i``."""
    model_std, drift, threshold = const[0], const[1], const[2]
    clear_time, still_std, limit_fraction = const[3], const[4], const[5]
    clear_level = const[8]
    w = hist.shape[3]
    # Healthy servo replica: the same first-order lag and limits as the plant's.
    for c in range(5):
        gain, rate, lo, hi = servo[i, 5 + c], servo[i, 10 + c], servo[i, 15 + c], \
            servo[i, 20 + c]
        servo[i, c] = servo_step(servo[i, c], min(max(commands[i, c], lo), hi), gain,
                                 rate * dt, lo, hi)
    state[i, 0, REFERENCE] = 0.5 * (servo[i, 0] - servo[i, 1])
    state[i, 1, REFERENCE] = 0.5 * (servo[i, 2] + servo[i, 3])
    steps[i] += 1
    ti = steps[i] * dt
    for j in range(2):
        st = state[i, j]
        ref = st[REFERENCE]
        sigma = math.sqrt(delta_std[i, j] ** 2 + model_std**2)
        z = (delta_hat[i, j] - ref) / sigma
        st[Z] = z
        st[G_POS] = max(0.0, st[G_POS] + z - drift)
        st[G_NEG] = max(0.0, st[G_NEG] - z - drift)
        if st[G_POS] == 0.0:
            st[ZERO_POS] = ti
        if st[G_NEG] == 0.0:
            st[ZERO_NEG] = ti
        k = hist_count[i, j] % w
        hist[i, j, 0, k] = delta_hat[i, j]
        hist[i, j, 1, k] = ref
        hist_count[i, j] += 1
        if not flag[i, j]:
            if st[G_POS] > threshold or st[G_NEG] > threshold:
                flag[i, j] = True
                st[CALM] = 0.0
                st[DETECT] = ti
                st[ONSET] = st[ZERO_POS] if st[G_POS] > threshold else st[ZERO_NEG]
                hist_count[i, j] = 0
        else:
            st[CALM] = st[CALM] + dt if abs(z) < clear_level else 0.0
            if st[CALM] >= clear_time:
                flag[i, j] = False
                st[G_POS] = 0.0
                st[G_NEG] = 0.0
        if flag[i, j]:
            still = max(still_std, 2.0 * delta_std[i, j])
            code, conf = _classify(hist[i, j, 0], hist[i, j, 1], hist_count[i, j],
                                   const[6 + j], still, limit_fraction)
            if code == 0 and hist_count[i, j] >= 5:
                if kind[i, j] == 0:  # uninformative from the start: most common kind
                    kind[i, j], st[CONFIDENCE] = 1, 0.3
            else:
                kind[i, j] = code
                st[CONFIDENCE] = conf
        else:
            kind[i, j] = 0
            st[CONFIDENCE] = 0.0


@njit(cache=True)
def decide(steps: np.ndarray, dt: float, commands: np.ndarray, delta_hat: np.ndarray,
           delta_std: np.ndarray, servo: np.ndarray, const: np.ndarray, state: np.ndarray,
           flag: np.ndarray, kind: np.ndarray, hist: np.ndarray,
           hist_count: np.ndarray) -> None:
    """Advance the healthy servos and the decision state of N aircraft by one sample.

    Args:
        steps: (N,) samples since reset (incremented; time = steps * dt).
        commands: (N, 5) actuator commands applied over the step.
        delta_hat, delta_std: (N, 2) estimates and their standard deviations (rad).
        servo: (N, 5 + 4 * 5) healthy servo positions, then lag gains per sample
            (:func:`uasfault_env.actuators.servo_gains`), rate limits (rad/s), lo, hi (5 each).
        const: model_std, drift, threshold, clear_time, still_std, limit_fraction,
            aileron limit, elevator limit, clear_level.
        state: (N, 2, 10) packed float state (columns G_POS .. REFERENCE).
        flag: (N, 2) bool. kind: (N, 2) int64. hist: (N, 2, 2, W) estimate and reference
            histories (ring buffers). hist_count: (N, 2) int64 samples in them.
    """
    for i in range(delta_hat.shape[0]):
        _decide_one(i, steps, dt, commands, delta_hat, delta_std, servo, const, state, flag,
                    kind, hist, hist_count)


@njit(cache=True, parallel=True)
def decide_parallel(steps: np.ndarray, dt: float, commands: np.ndarray,
                    delta_hat: np.ndarray, delta_std: np.ndarray, servo: np.ndarray,
                    const: np.ndarray, state: np.ndarray, flag: np.ndarray, kind: np.ndarray,
                    hist: np.ndarray, hist_count: np.ndarray) -> None:
    """:func:`decide` with the aircraft in parallel threads (same results)."""
    for i in prange(delta_hat.shape[0]):
        _decide_one(i, steps, dt, commands, delta_hat, delta_std, servo, const, state, flag,
                    kind, hist, hist_count)


class FaultDecision:
    """Per-actuator flags, detection/onset times and kinds for N aircraft.

    Args:
        num: number of aircraft. dt: sample interval (s).
        actuators: the nominal actuator model (limits and servo dynamics) of the replica.
        params: :class:`DecisionParams`.

    Attributes (row i = aircraft i, column 0 aileron, 1 elevator):
        flag: (N, 2) bool fault flags. kind: (N, 2) kind codes (``KIND_NAMES``).
        confidence: (N, 2) kind confidence in [0, 1]. z: (N, 2) normalised residuals.
        detection_time, onset_time: (N, 2) s of the latest detection and its onset
            estimate (NaN before the first). reference: (N, 2) healthy deflections (rad).
        state: (N, 2, 10) the packed float state these are views of (columns ``G_POS`` ..
            ``REFERENCE``), for compiled read-outs.
        threshold: the CUSUM threshold h.
    """

    def __init__(self, num: int, dt: float, actuators: ActuatorParams | None = None,
                 params: DecisionParams | None = None) -> None:
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number of seconds > 0, got {dt!r}")
        self.params = params or DecisionParams()
        act = actuators or ActuatorParams()
        self.dt = float(dt)
        self.threshold = self.params.threshold()
        p = self.params
        self._const = np.array([p.model_std, p.drift, self.threshold, p.clear_time,
                                p.still_std, p.limit_fraction, act.aileron_limit,
                                act.elevator_limit, p.clear_level])
        self._servo = np.zeros((num, 25))
        tau, rate, lo, hi = act.arrays()
        self._servo[:, 5:] = np.concatenate((servo_gains(tau, self.dt), rate, lo, hi))
        self._decide = (decide_parallel if num >= PARALLEL_MIN_AIRCRAFT
                        and get_num_threads() > 1 else decide)
        w = max(5, round(p.window / self.dt))
        self._steps = np.zeros(num, dtype=np.int64)
        self.state = np.zeros((num, 2, _WIDTH))
        self.state[:, :, DETECT] = np.nan
        self.state[:, :, ONSET] = np.nan
        self.flag = np.zeros((num, 2), dtype=np.bool_)
        self.kind = np.zeros((num, 2), dtype=np.int64)
        self._hist = np.zeros((num, 2, 2, w), dtype=np.float32)  # float32: memory
        self._hist_count = np.zeros((num, 2), dtype=np.int64)
        self.z = self.state[:, :, Z]
        self.confidence = self.state[:, :, CONFIDENCE]
        self.detection_time = self.state[:, :, DETECT]
        self.onset_time = self.state[:, :, ONSET]
        self.reference = self.state[:, :, REFERENCE]

    def reset(self, index: int, positions: np.ndarray) -> None:
        """Clear aircraft ``index``'s state; its servo replica starts at ``positions`` (5,)."""
        pos = np.asarray(positions, dtype=np.float64)
        self._servo[index, :5] = pos
        self._steps[index] = 0
        self.state[index] = 0.0
        self.state[index, :, DETECT] = np.nan
        self.state[index, :, ONSET] = np.nan
        self.state[index, 0, REFERENCE] = 0.5 * (pos[0] - pos[1])
        self.state[index, 1, REFERENCE] = 0.5 * (pos[2] + pos[3])
        self.flag[index] = False
        self.kind[index] = 0
        self._hist_count[index] = 0

    def step(self, commands: np.ndarray, delta_hat: np.ndarray, delta_std: np.ndarray) -> None:
        """One sample: commands (N, 5) applied over the step, estimates after it."""
        self._decide(self._steps, self.dt, commands, delta_hat, delta_std, self._servo,
                     self._const, self.state, self.flag, self.kind, self._hist,
                     self._hist_count)

    def kernel_state(self) -> tuple[Any, ...]:
        """The arguments of :func:`decide` but the commands and estimates (in the order
        ``steps, dt, servo, const, state, flag, kind, hist, hist_count``), for compiled
        callers that run the decision among other work (the arrays are updated in place)."""
        return (self._steps, self.dt, self._servo, self._const, self.state, self.flag,
                self.kind, self._hist, self._hist_count)

    def kind_names(self, index: int) -> tuple[str, str]:
        """Kind names of aircraft ``index``'s aileron and elevator."""
        return KIND_NAMES[self.kind[index, 0]], KIND_NAMES[self.kind[index, 1]]
