"""Fault decision: flags, detection times and fault kinds from the bank's estimates.

The paper leaves fault isolation to future work ("a fault isolation method ... when
occurrence probability exceeds a certain value for a sufficient period of time"). This
module is our design of it, per effective actuator (aileron, elevator):

1. **Healthy reference.** A replica of the nominal servos (:mod:`uasfault_env.actuators`
   with no faults) is driven by the commands; its effective deflection ``delta_h`` is where
   a healthy surface would be.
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
   change-point estimate). The flag clears after ``clear_time`` of ``|z| < 1``.
4. **Kind.** While flagged, the last ``window`` seconds of ``delta_hat`` against
   ``delta_h`` are fitted as ``delta_hat = a delta_h + b`` and classified: hard-over (at a
   travel limit the healthy surface is not at), lock-in-place (estimate still while the
   reference moves, or still and offset), floating (moving, unexplained by the
   reference), bias (slope near 1, offset), loss of effectiveness (slope below 1). The
   confidence is a margin score in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from uasfault_env.actuators import ActuatorParams, actuator_step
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
    clear_time: float = 0.5  #: s of |z| < 1 before a flag clears
    window: float = 1.0  #: s of history used to classify the kind
    still_std: float = 0.1 * _DEG  #: rad, below this spread an estimate counts as still
    limit_fraction: float = 0.9  #: of the travel limit, counts as at the limit

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"DecisionParams.{f.name} must be a finite number > 0, "
                                 f"got {value!r}")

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
              still_std: float, limit_fraction: float) -> tuple[int, float]:
    """Kind code and confidence from the newest ``count`` samples of a ring buffer."""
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
    # Hard-over: at a travel limit that the healthy surface is not at.
    if abs(last) > limit_fraction * limit and abs(last_ref) < limit_fraction * limit:
        return 3, min(1.0, (abs(last) - abs(last_ref)) / (0.1 * limit))
    if sd_hat < still_std:
        # Still: a lock, unless the reference is equally still (then a bias looks the
        # same; call it a lock with low confidence).
        if sd_ref > 2.0 * still_std:
            return 1, min(1.0, sd_ref / (4.0 * still_std))
        return 1, 0.5
    if sd_ref > still_std:
        slope = shr / srr
        resid = math.sqrt(max(shh - slope * shr, 0.0) / n)
        if resid > 0.5 * sd_hat:
            return 2, min(1.0, resid / sd_hat)
        if abs(slope - 1.0) < 0.2:
            return 5, min(1.0, abs(offset) / (5.0 * still_std))
        if slope < 0.8:
            return 4, min(1.0, (1.0 - slope) / 0.4)
        return 2, 0.3
    # The reference is still but the estimate moves: floating.
    return 2, min(1.0, sd_hat / (4.0 * still_std))


@njit(cache=True)
def decide(t: np.ndarray, dt: float, delta_hat: np.ndarray, delta_std: np.ndarray,
           delta_ref: np.ndarray, limits: np.ndarray, model_std: float, drift: float,
           threshold: float, clear_time: float, still_std: float, limit_fraction: float,
           g_pos: np.ndarray, g_neg: np.ndarray, zero_pos: np.ndarray, zero_neg: np.ndarray,
           calm: np.ndarray, flag: np.ndarray, detect_time: np.ndarray,
           onset_time: np.ndarray, hist_hat: np.ndarray, hist_ref: np.ndarray,
           hist_count: np.ndarray, z_out: np.ndarray, kind_out: np.ndarray,
           confidence_out: np.ndarray) -> None:
    """Advance the decision state of N aircraft x 2 actuators by one sample at times ``t``.

    Arrays are (N, 2) except the histories (N, 2, W) and ``limits`` (2,). Detection and
    onset times are NaN until a flag is raised.
    """
    n = delta_hat.shape[0]
    w = hist_hat.shape[2]
    for i in range(n):
        ti = t[i]
        for j in range(2):
            sigma = math.sqrt(delta_std[i, j] ** 2 + model_std**2)
            z = (delta_hat[i, j] - delta_ref[i, j]) / sigma
            z_out[i, j] = z
            g_pos[i, j] = max(0.0, g_pos[i, j] + z - drift)
            g_neg[i, j] = max(0.0, g_neg[i, j] - z - drift)
            if g_pos[i, j] == 0.0:
                zero_pos[i, j] = ti
            if g_neg[i, j] == 0.0:
                zero_neg[i, j] = ti
            k = hist_count[i, j] % w
            hist_hat[i, j, k] = delta_hat[i, j]
            hist_ref[i, j, k] = delta_ref[i, j]
            hist_count[i, j] += 1
            if not flag[i, j]:
                if g_pos[i, j] > threshold or g_neg[i, j] > threshold:
                    flag[i, j] = True
                    calm[i, j] = 0.0
                    detect_time[i, j] = ti
                    onset_time[i, j] = (zero_pos[i, j] if g_pos[i, j] > threshold
                                        else zero_neg[i, j])
                    hist_count[i, j] = 0
            else:
                calm[i, j] = calm[i, j] + dt if abs(z) < 1.0 else 0.0
                if calm[i, j] >= clear_time:
                    flag[i, j] = False
                    g_pos[i, j] = 0.0
                    g_neg[i, j] = 0.0
            if flag[i, j]:
                code, conf = _classify(hist_hat[i, j], hist_ref[i, j], hist_count[i, j],
                                       limits[j], still_std, limit_fraction)
                kind_out[i, j] = code
                confidence_out[i, j] = conf
            else:
                kind_out[i, j] = 0
                confidence_out[i, j] = 0.0


class HealthyActuators:
    """Replica of N aircraft's nominal servos: where healthy surfaces would be (rad)."""

    def __init__(self, num: int, dt: float, actuators: ActuatorParams | None = None) -> None:
        self.dt = float(dt)
        self.tau, self.rate, self.lo, self.hi = (actuators or ActuatorParams()).arrays()
        self.pos = np.zeros((num, 5))
        self.t = np.zeros(num)
        self._table = np.zeros((num, 1, 7))
        self._fstate = np.zeros((num, 1, 4))
        self._noise = np.zeros((num, 1))
        self._kinds = np.zeros((num, 4), dtype=np.int64)

    def reset(self, index: int, positions: np.ndarray) -> None:
        """Start aircraft ``index``'s replica at the given channel positions (5,)."""
        self.pos[index] = positions
        self.t[index] = 0.0

    def step(self, commands: np.ndarray) -> np.ndarray:
        """Advance by one step with commands (N, 5); return effective (aileron, elevator)."""
        actuator_step(self.pos, commands, self.t, self.dt, self.tau, self.rate, self.lo,
                      self.hi, self._table, self._fstate, self._noise, self._kinds)
        self.t += self.dt
        return self.effective()

    def effective(self) -> np.ndarray:
        """(N, 2) effective aileron and elevator of the replica."""
        p = self.pos
        return np.stack([0.5 * (p[:, 0] - p[:, 1]), 0.5 * (p[:, 2] + p[:, 3])], axis=1)


class FaultDecision:
    """Per-actuator flags, detection/onset times and kinds for N aircraft.

    Args:
        num: number of aircraft. dt: sample interval (s).
        actuators: the nominal actuator model (limits and servo dynamics).
        params: :class:`DecisionParams`.
    """

    def __init__(self, num: int, dt: float, actuators: ActuatorParams | None = None,
                 params: DecisionParams | None = None) -> None:
        self.params = params or DecisionParams()
        act = actuators or ActuatorParams()
        self.dt = float(dt)
        self.threshold = self.params.threshold()
        self.healthy = HealthyActuators(num, dt, act)
        self.limits = np.array([act.aileron_limit, act.elevator_limit])
        w = max(5, round(self.params.window / self.dt))
        self.t = np.zeros(num)
        shape = (num, 2)
        self.g_pos, self.g_neg = np.zeros(shape), np.zeros(shape)
        self.zero_pos, self.zero_neg = np.zeros(shape), np.zeros(shape)
        self.calm = np.zeros(shape)
        self.flag = np.zeros(shape, dtype=np.bool_)
        self.detection_time = np.full(shape, np.nan)
        self.onset_time = np.full(shape, np.nan)
        self.hist_hat, self.hist_ref = np.zeros((num, 2, w)), np.zeros((num, 2, w))
        self.hist_count = np.zeros(shape, dtype=np.int64)
        self.z = np.zeros(shape)
        self.kind = np.zeros(shape, dtype=np.int64)
        self.confidence = np.zeros(shape)
        self.reference = np.zeros(shape)

    def reset(self, index: int, positions: np.ndarray) -> None:
        """Clear aircraft ``index``'s state; its servos start at ``positions`` (5,)."""
        self.healthy.reset(index, positions)
        self.t[index] = 0.0
        for arr in (self.g_pos, self.g_neg, self.zero_pos, self.zero_neg, self.calm,
                    self.z, self.confidence):
            arr[index] = 0.0
        self.flag[index] = False
        self.detection_time[index] = np.nan
        self.onset_time[index] = np.nan
        self.hist_count[index] = 0
        self.kind[index] = 0
        self.reference[index] = self.healthy.effective()[index]

    def step(self, commands: np.ndarray, delta_hat: np.ndarray, delta_std: np.ndarray) -> None:
        """One sample: commands (N, 5) applied over the step, estimates after it."""
        p = self.params
        self.reference = self.healthy.step(commands)
        self.t += self.dt
        decide(self.t, self.dt, np.ascontiguousarray(delta_hat),
               np.ascontiguousarray(delta_std), self.reference, self.limits, p.model_std,
               p.drift, self.threshold, p.clear_time, p.still_std, p.limit_fraction,
               self.g_pos, self.g_neg, self.zero_pos, self.zero_neg, self.calm, self.flag,
               self.detection_time, self.onset_time, self.hist_hat, self.hist_ref,
               self.hist_count, self.z, self.kind, self.confidence)

    def kind_names(self, index: int) -> tuple[str, str]:
        """Kind names of aircraft ``index``'s aileron and elevator."""
        return KIND_NAMES[self.kind[index, 0]], KIND_NAMES[self.kind[index, 1]]
