"""Fault decision: flags, detection times and fault kinds from the bank's estimates.

The paper leaves fault isolation to future work ("a fault isolation method ... when
occurrence probability exceeds a certain value for a sufficient period of time"). This
module is our design of it, per effective actuator (aileron, elevator), made to hold in
turbulence and with a detector model that is only nominal:

1. **Healthy reference.** A replica of the detector's nominal servos (the first-order lag,
   rate and travel limits of :class:`uasfault_env.actuators.ActuatorParams`, without
   faults) is driven by the commands; its effective deflection ``delta_h`` is where a
   healthy surface would be, and its increments over each step move the bank's surfaces
   (:meth:`detectors.bank.UKFBank.step`), unless the surface is suspect (a step-4
   statistic passed ``suspect_level``, and they are not yet quiet again): then the bank
   tracks it as the paper does, without its commands.
2. **Calibration.** A nominal model is never the aircraft: a pitching moment, a static
   stability or a CG a few per cent off shifts the estimate from the healthy surface by
   up to degrees, depending on the flight condition. The residual ``delta_hat - delta_h``
   is regressed, by recursive least squares with forgetting (``calibration_time``), on
   ``1`` and the angle of attack (the terms by which errors in the moment coefficients
   and the CG enter: the vane's, or the bank's estimate without vanes); the fit's
   prediction is subtracted, leaving the calibrated residual ``c``. It learns from the
   first sample, but only from samples that look healthy: ``|c|`` within ``gate`` spreads
   (step 3) plus the model error's allowance (below), with both CUSUM statistics (step 4)
   at 0 for ``clear_time``; each sample weighs ``calibration_weight``. So a fault is not
   learnt while it lasts, nor one present from power-up that the model's error cannot
   explain. (The healthy deflection as a regressor would learn a loss of effectiveness
   as readily as a control-power error; the control power's uncertainty is an allowance
   instead, step 4.)
   **The model's error.** What the calibration does not explain (the error moves with
   airspeed, thrust and gusts) is measured as the mean square of the calibrated
   residual's slow part (step 3) in healthy flight, once armed: from a prior spread
   (``model_prior_aileron``, ``model_prior_elevator``: a nominal model's error is
   larger in the elevator) weighing ``model_prior_time`` of samples, then over
   ``model_time``. ``model_allowance`` times its root joins the gate and the CUSUM's
   allowance: the tolerance widens where the model is wrong, and only there.
3. **Normalisation.** ``z = c / s``, ``s`` the calibrated residual's running spread
   about its slow part (a first-order low-pass over ``slow_time``, starting at the first
   residual): the root mean square, since the reset, then over ``spread_time``, of ``c``
   less its slow part, clipped at ``gate`` spreads, while the statistics are quiet; floor
   ``spread_floor``. Stronger gusts widen it within seconds; a deviation that builds up,
   as a fault's, does not.
4. **Sequential test.** Armed ``warmup`` seconds after a reset (the filters' first
   transient), a two-sided CUSUM ``g+ = max(0, g+ + z - a)``,
   ``g- = max(0, g- - z - a)``, with the allowance ``a`` (in spreads) of the largest of
   ``drift s``, ``min_fault / 2`` (the test is tuned to deviations of at least
   ``min_fault``, or ``2 drift`` spreads) and the model error's allowance, plus
   ``control_uncertainty`` times the healthy surface's departure from its running mean
   (``trim_time``): a control power a few per cent off shows in proportion to the
   deflection. It raises the flag when
   ``max(g+, g-) > threshold``; the flag clears once both have been 0 for ``clear_time``
   (they saturate at ``cusum_limit``, so that this comes soon after a fault ends). The
   statistics do not depend on the threshold, so one run gives the whole ROC
   (:mod:`detectors.campaign`). The onset estimate is the last time the alarming
   statistic was zero (the CUSUM change-point estimate).
5. **Kind.** While flagged, the last ``window`` seconds (at most) of the estimate since
   the flag, less the calibration's offset at the flag, against ``delta_h`` are
   classified (the first quarter second after the flag, and what remains then of the
   surface's run to its fault, left out of the fits): hard-over (at a travel limit, far
   from the healthy surface); lock-in-place if the estimate holds still over the newest
   half second while the command moves; then, when the reference moves, a fit
   ``a delta_h + b``: floating (motion the fit does not explain), lock-in-place (slope
   below 0.2: the surface ignores the command, or moved against it to its position),
   hard-over of one side (half the command plus half a travel limit), loss of
   effectiveness (slope below 0.8, or near 1 and the proportional fit ``a delta_h`` as
   good as the offset one: a control power some per cent off blurs the slope, but a loss
   of effectiveness scales the command about zero where a bias shifts it) or bias; when
   the reference is still, floating if the estimate's offset from it moves, lock if the
   command rests at a travel limit with the surface far from it (it does not follow),
   else no new verdict (a lock, a bias and a loss of effectiveness cannot be told apart
   while the command is still). Until the fits can leave the run out, only a hard-over or
   a lock is called. A verdict stands until a window that moved the command at least 0.7
   times as much judges again, so the kind is that of the most telling stretch since the
   flag; a flag raised with no verdict at all (neither the command nor the surface moved:
   the surface stepped by itself) is a bias with confidence 0.3. "Moving" is judged
   against the estimate's own noise. The history keeps every second sample. The kind is
   "none" until the first verdict, at most about 0.75 s after a flag is raised. The
   confidence is a margin score in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from numba import get_num_threads, njit, prange

from detectors.layout import INPUT_INCREMENT, INPUT_SUSPECT
from uasfault_env.actuators import CHANNELS, N_CHANNELS, ActuatorParams, servo_gains, servo_step
from uasfault_env.faults import (
    FAULT_KINDS,
    KIND_BIAS,
    KIND_FLOATING,
    KIND_HARD_OVER,
    KIND_LOCK_IN_PLACE,
    KIND_LOSS_OF_EFFECTIVENESS,
    KIND_NONE,
)
from uasfault_env.param_checks import store_floats

KIND_NAMES = ("none", *FAULT_KINDS)
_DEG = math.pi / 180.0
#: The servo replicas' packed table (N, SERVO_WIDTH): per field, one column per channel
#: (:data:`uasfault_env.actuators.CHANNELS`) from ``field * N_CHANNELS``: positions (rad),
#: lag gains per step (:func:`uasfault_env.actuators.servo_gains`), rate limits (rad/s;
#: throttle 1/s), lower and upper travel limits (rad; throttle fraction).
SERVO_FIELDS = ("position", "gain", "rate", "lower", "upper")
S_POSITION, S_GAIN, S_RATE, S_LOWER, S_UPPER = (
    N_CHANNELS * SERVO_FIELDS.index(name) for name in SERVO_FIELDS)
SERVO_WIDTH = N_CHANNELS * len(SERVO_FIELDS)
#: Channels of the surfaces in a command or servo row.
_AIL_L, _AIL_R, _ELE_L, _ELE_R = (CHANNELS.index(name) for name in (
    "aileron_left", "aileron_right", "elevator_left", "elevator_right"))


@dataclass(frozen=True)
class DecisionParams:
    """Decision-logic settings (our design; units in the comments).

    The defaults were chosen on campaigns of the tuning seed
    (:data:`detectors.campaign.TUNING_SEED`; ``scripts/fdi_benchmark.py --seed``), on the
    paper's sensors and the small UAS's; reports fly the reporting seed.
    """

    threshold: float = 30.0  #: CUSUM threshold h, in residual spreads
    #: the statistics saturate here (residual spreads), so that a flag clears soon after a
    #: fault ends; thresholds above it never alarm
    cusum_limit: float = 50.0
    drift: float = 2.0  #: the CUSUM's allowance at least, in residual spreads
    min_fault: float = 1.5 * _DEG  #: rad, deviation the test is tuned to at least
    warmup: float = 0.5  #: s after a reset before any flag (the filters' first transient)
    calibration_time: float = 600.0  #: s, forgetting time of the calibration
    #: weight of a sample in the calibration (which learns only from samples within the
    #: gate, step 2)
    calibration_weight: float = 1.0
    #: angle of attack (rad) about which the calibration regresses
    calibration_alpha: float = 0.055
    spread_time: float = 5.0  #: s, averaging time of the residual's spread
    slow_time: float = 0.5  #: s, time constant of the residual's slow part
    spread_floor: float = 0.05 * _DEG  #: rad, floor on the residual's spread
    #: relative control-power error allowed, times the deflection from the running mean
    control_uncertainty: float = 0.15
    trim_time: float = 20.0  #: s, averaging time of the healthy surface's running mean
    gate: float = 3.0  #: spreads within which a sample teaches the calibration and spread
    clear_time: float = 0.5  #: s of both statistics at 0 before a flag clears
    #: CUSUM statistic (residual spreads) from which the bank tracks the surface without
    #: its commands (until the statistics are quiet again)
    suspect_level: float = 10.0
    window: float = 4.0  #: s of history used to classify the kind
    still_std: float = 0.1 * _DEG  #: rad, below this spread an estimate counts as still
    limit_fraction: float = 0.8  #: of the travel limit, counts as at the limit
    #: s, averaging time of the model error's variance: the mean square of the calibrated
    #: residual's slow part in healthy flight ...
    model_time: float = 60.0
    #: ... which starts at these spreads (rad; the aileron's, the elevator's: a nominal
    #: model's error in the elevator is the larger), weighing as this many seconds of samples
    model_prior_aileron: float = 0.3 * _DEG
    model_prior_elevator: float = 1.5 * _DEG
    model_prior_time: float = 1.0
    #: model-error spreads the CUSUM allows (step 4) and within which a sample teaches
    model_allowance: float = 2.0

    def __post_init__(self) -> None:
        store_floats(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DecisionParams.{f.name} must be a finite number > 0, "
                                 f"got {value!r}")
        if self.threshold >= self.cusum_limit:
            raise ValueError(f"DecisionParams.threshold must be below cusum_limit "
                             f"({self.cusum_limit}), got {self.threshold!r}")
        if self.limit_fraction > 1.0:
            raise ValueError(f"DecisionParams.limit_fraction must be in (0, 1], "
                             f"got {self.limit_fraction!r}")

    def constants(self, actuators: ActuatorParams) -> np.ndarray:
        """The kernel's constants: the fields of :data:`CONSTANTS`, then the aileron and
        elevator travel limits (rad) and the surfaces' rate limit (rad/s)."""
        return np.array([getattr(self, name) for name in CONSTANTS]
                        + [actuators.aileron_limit, actuators.elevator_limit,
                           actuators.rate_surface])


#: The fields the kernel reads, in the order of :meth:`DecisionParams.constants`.
CONSTANTS = ("threshold", "cusum_limit", "drift", "min_fault", "warmup", "calibration_time",
             "calibration_weight", "calibration_alpha", "spread_time", "slow_time",
             "spread_floor",
             "control_uncertainty", "trim_time", "gate", "clear_time", "suspect_level",
             "still_std", "limit_fraction", "model_time", "model_prior_aileron",
             "model_prior_elevator", "model_prior_time", "model_allowance")
(_THRESHOLD, _LIMIT, _DRIFT, _MIN_FAULT, _WARMUP, _CAL_TIME, _CAL_WEIGHT, _CAL_ALPHA,
 _SPREAD_TIME, _SLOW_TIME, _SPREAD_FLOOR, _CONTROL, _TRIM_TIME, _GATE, _CLEAR_TIME, _SUSPECT_LEVEL,
 _STILL, _LIMIT_FRACTION, _MODEL_TIME, _MODEL_PRIOR_AILERON, _MODEL_PRIOR_ELEVATOR,
 _MODEL_PRIOR_TIME,
 _MODEL_ALLOWANCE) = range(len(CONSTANTS))
_AIL_LIMIT = len(CONSTANTS)  # then the elevator's
_RATE = _AIL_LIMIT + 2
#: A kind verdict replaces the standing one if its window's excitation is at least this
#: share of the largest since the flag.
_EXCITATION_SHARE = 0.7
#: s after a flag's rise that the kind's fits leave out (the surface's run to its fault).
_SETTLE = 0.25

@njit(cache=True)
def _recent_spread(hist: np.ndarray, count: int, recent: int) -> float:
    """Standard deviation of the newest ``recent`` samples of a ring buffer of ``count``."""
    w = hist.shape[0]
    mean = 0.0
    for k in range(recent):
        mean += hist[(count - 1 - k) % w]
    mean /= recent
    acc = 0.0
    for k in range(recent):
        acc += (hist[(count - 1 - k) % w] - mean) ** 2
    return math.sqrt(acc / recent)


@njit(cache=True)
def _classify(hist_hat: np.ndarray, hist_ref: np.ndarray, count: int, limit: float,
              still: float, limit_fraction: float, moving: float, recent: int,
              settle: int, run_step: float) -> tuple[int, float, float]:
    """Kind code, confidence and the window's excitation (the healthy surface's spread,
    rad) from the newest ``count`` samples of a ring buffer, the newest ``recent`` of
    which span the last half second.

    ``still`` is the spread (rad) below which a signal counts as not moving: the larger
    of ``still_std`` and twice the estimate's own standard deviation, so that estimation
    noise is not mistaken for motion; ``moving`` (rad) the spread, beyond what the
    reference explains, above which an estimate moves on its own (a floating surface).
    The fits leave out the first ``settle`` samples after the flag, and then those of the
    next ``settle`` in which the estimate still moves by more than ``run_step`` (rad) a
    sample, while at least ``recent`` remain: the surface's run to its fault (a
    hard-over, a bias, a lock elsewhere) is not motion of its own. Until ``settle +
    recent`` samples are in, only a hard-over or a lock can be called.
    """
    w = hist_hat.shape[0]
    n = min(count, w)
    if n < 5:
        return KIND_NONE, 0.0, 0.0
    last = hist_hat[(count - 1) % w]
    last_ref = hist_ref[(count - 1) % w]
    # Spreads of the newest half second: a lock holds still (moves less than a quarter as
    # much, or within its noise) after its servo has reached the angle while the command
    # goes on moving, even if the window still holds that travel.
    sd_recent = _recent_spread(hist_hat, count, min(n, recent))
    sd_ref_recent = _recent_spread(hist_ref, count, min(n, recent))
    early = count < settle + recent  # the run to the fault may fill the window
    first = count - n if early else count - n + max(0, settle - (count - n))  # oldest fitted
    while (count - n < first < min(2 * settle, count - recent)
           and abs(hist_hat[first % w] - hist_hat[(first - 1) % w]) > run_step):
        first += 1
    m = count - first
    mh = mr = 0.0
    for q in range(first, count):
        mh += hist_hat[q % w]
        mr += hist_ref[q % w]
    mh /= m
    mr /= m
    shh = srr = shr = sdd = hh = rr = hr = 0.0
    for q in range(first, count):
        h, r = hist_hat[q % w], hist_ref[q % w]
        dh = h - mh
        dr = r - mr
        shh += dh * dh
        srr += dr * dr
        shr += dh * dr
        sdd += (dh - dr) ** 2
        hh += h * h
        rr += r * r
        hr += h * r
    sd_hat = math.sqrt(shh / m)
    sd_ref = math.sqrt(srr / m)
    sd_offset = math.sqrt(sdd / m)  # spread of the estimate less the healthy surface
    # Hard-over: at a travel limit, far from where the healthy surface is.
    if abs(last) > limit_fraction * limit and abs(last - last_ref) > 0.2 * limit:
        return KIND_HARD_OVER, min(1.0, abs(last - last_ref) / (0.4 * limit)), sd_ref
    if sd_ref_recent > 2.0 * still and sd_recent < max(still, 0.25 * sd_ref_recent):
        # still while the command is not
        return KIND_LOCK_IN_PLACE, min(1.0, (sd_ref_recent - sd_recent) / sd_ref_recent), sd_ref
    if early:
        return KIND_NONE, 0.0, sd_ref
    if sd_ref > 2.0 * still:
        # The healthy surface moves: regress the estimate on it.
        slope = shr / srr
        resid = math.sqrt(max(shh - slope * shr, 0.0) / m)
        if resid > max(0.25 * sd_hat, moving):
            # unexplained motion: floating
            return KIND_FLOATING, min(1.0, resid / max(sd_hat, 1e-12)), sd_ref
        if slope < 0.2:  # ignores the command, or went against it to its position: lock
            return KIND_LOCK_IN_PLACE, min(1.0, abs(sd_ref - sd_hat) / sd_ref), sd_ref
        if slope < 0.8:
            if (abs(slope - 0.5) < 0.15
                    and abs(abs(mh - slope * mr) - 0.5 * limit) < 0.1 * limit):
                # Half the command plus half a travel limit: one side of the pair is hard
                # over (its effective surface would pass for a loss of effectiveness).
                return KIND_HARD_OVER, min(1.0, 1.0 - abs(abs(mh - slope * mr) - 0.5 * limit)
                              / (0.1 * limit)), sd_ref
            # follows a fraction of it: loss of effectiveness
            return KIND_LOSS_OF_EFFECTIVENESS, min(1.0, (1.0 - slope) / 0.4), sd_ref
        if slope < 1.2:
            # Near 1 (a control power off by some per cent blurs the slope): a loss of
            # effectiveness scales the command about zero, a bias shifts it. The better
            # of the fits a delta_h and delta_h + b decides.
            proportional = max(hh - hr * hr / max(rr, 1e-30), 0.0) / m
            if proportional < sd_offset * sd_offset:
                return (KIND_LOSS_OF_EFFECTIVENESS,
                        min(1.0, 1.0 - math.sqrt(proportional) / max(sd_offset, 1e-12)), sd_ref)
            # follows it, offset: bias
            return KIND_BIAS, min(1.0, abs(mh - mr) / (5.0 * still)), sd_ref
        return KIND_FLOATING, 0.3, sd_ref
    if sd_offset > moving:
        # moves on its own: floating
        return KIND_FLOATING, min(1.0, sd_offset / (2.0 * moving)), sd_ref
    if abs(mr) > limit_fraction * limit and abs(mh - mr) > 0.2 * limit:
        # The command ran to a travel limit and the surface stays far from it: it does not
        # follow its command (a bias would keep it within the bias of the limit).
        return KIND_LOCK_IN_PLACE, min(1.0, abs(mh - mr) / (0.4 * limit)), sd_ref
    # Both still: a lock, a bias and a loss of effectiveness look alike until the
    # command moves. No verdict (the caller keeps its last one, else calls it a bias).
    return KIND_NONE, 0.0, sd_ref


#: The kind's history keeps every HISTORY_STRIDE-th sample (at 0.01 s, 50 Hz: the
#: surfaces' motion is far slower; half the memory of keeping every sample).
HISTORY_STRIDE = 2
#: Rows of an actuator's kind history (N, 2, 2, W): the estimate less the calibration's
#: offset (rad), and the healthy surface (rad).
H_ESTIMATE, H_REFERENCE = 0, 1
#: From this many aircraft on, the decision runs in parallel threads (as the bank,
#: :data:`detectors.bank_kernel.PARALLEL_MIN_AIRCRAFT`: below it, waking the threads costs
#: more than the work).
PARALLEL_MIN_AIRCRAFT = 129
#: Aircraft per work item of :func:`decide_parallel`.
_CHUNK = 32
#: Regressors of the calibration: 1, alpha - alpha0.
N_REGRESSORS = 2
# Columns of the packed per-actuator float state (N, 2, WIDTH): the CUSUM statistics, the
# times they were last zero, how long both have been zero, detection and
# onset times, the normalised residual, the kind confidence, the healthy surface, its
# running mean, the residual's mean square about its slow part, the calibration's offset,
# whether the surface is suspect (1.0), the residual's slow part, the offset held since the
# flag rose, the largest excitation of a kind verdict since then, the model error's
# variance (the slow part's mean square in healthy flight) and the samples it has seen,
# then the calibration's coefficients and covariance.
(G_POS, G_NEG, ZERO_POS, ZERO_NEG, CALM, DETECT, ONSET, Z, CONFIDENCE, REFERENCE, TRIM,
 SPREAD2, OFFSET, SUSPECT, SLOW, HELD, EXCITATION, MODEL2, MODEL_SAMPLES) = range(19)
THETA = 19
COVARIANCE = THETA + N_REGRESSORS
WIDTH = COVARIANCE + N_REGRESSORS * N_REGRESSORS
#: Initial calibration covariance (diagonal) and the bound on its trace (against wind-up
#: while a regressor does not move).
_COV0, _COV_MAX = 50.0, 100.0


@njit(cache=True)
def healthy_step(dt: float, commands: np.ndarray, servo: np.ndarray, state: np.ndarray,
                 inputs: np.ndarray) -> None:
    """Advance N healthy servo replicas over one step of ``dt`` (s) with the commands (N, 5)
    applied over it; write each aircraft's effective aileron and elevator into ``state``'s
    ``REFERENCE`` column and the bank's surface inputs (N, 4) into ``inputs``: the
    increments (rad), 0 for a suspect surface, then whether each is suspect (1.0).

    A surface is suspect from the moment a CUSUM statistic passes ``suspect_level`` until
    both have been 0 for ``clear_time``: it may not follow its commands, so the bank's
    filter tracks it without them.
    ``servo`` (N, SERVO_WIDTH): the replicas' table (:data:`SERVO_FIELDS`); ``inputs``:
    :data:`detectors.layout.SURFACE_INPUTS`.
    """
    for i in range(commands.shape[0]):
        for c in range(N_CHANNELS):
            gain, rate = servo[i, S_GAIN + c], servo[i, S_RATE + c]
            lo, hi = servo[i, S_LOWER + c], servo[i, S_UPPER + c]
            servo[i, S_POSITION + c] = servo_step(servo[i, S_POSITION + c],
                                                  min(max(commands[i, c], lo), hi), gain,
                                                  rate * dt, lo, hi)
        aileron = 0.5 * (servo[i, S_POSITION + _AIL_L] - servo[i, S_POSITION + _AIL_R])
        elevator = 0.5 * (servo[i, S_POSITION + _ELE_L] + servo[i, S_POSITION + _ELE_R])
        for j, value in ((0, aileron), (1, elevator)):
            st = state[i, j]
            suspect = st[SUSPECT] != 0.0
            inputs[i, INPUT_INCREMENT + j] = 0.0 if suspect else value - st[REFERENCE]
            inputs[i, INPUT_SUSPECT + j] = 1.0 if suspect else 0.0
            st[REFERENCE] = value


@njit(cache=True)
def _learn(st: np.ndarray, phi: np.ndarray, residual: float, forget: float,
           weight: float) -> None:
    """One weighted recursive-least-squares step of the calibration in ``st`` (coefficients
    at ``THETA``, covariance at ``COVARIANCE``) towards ``residual`` at regressors
    ``phi``: the sample counts ``weight`` times (its noise variance is the others' over
    ``weight``)."""
    n = N_REGRESSORS
    px = np.empty(n)
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += st[COVARIANCE + a * n + b] * phi[b]
        px[a] = acc
    den = forget
    pred = 0.0
    for a in range(n):
        den += weight * phi[a] * px[a]
        pred += st[THETA + a] * phi[a]
    err = residual - pred
    trace = 0.0
    for a in range(n):
        st[THETA + a] += weight * px[a] / den * err
        for b in range(n):
            k = COVARIANCE + a * n + b
            st[k] = (st[k] - weight * px[a] * px[b] / den) / forget
        trace += st[COVARIANCE + a * n + a]
    if trace > _COV_MAX:
        for k in range(COVARIANCE, WIDTH):
            st[k] *= _COV_MAX / trace


@njit(cache=True, inline="always")
def model_gain(samples: float, dt: float, const: np.ndarray) -> float:
    """The model-error variance's gain at its ``samples``-th sample: a mean with the prior
    weighing ``model_prior_time`` of samples, then an exponential average over
    ``model_time``."""
    return max(dt / const[_MODEL_TIME], 1.0 / (samples + const[_MODEL_PRIOR_TIME] / dt))


@njit(cache=True, inline="always")
def _decide_one(i: int, steps: np.ndarray, dt: float, delta_hat: np.ndarray,
                delta_std: np.ndarray, alpha: np.ndarray, const: np.ndarray,
                state: np.ndarray, flag: np.ndarray, kind: np.ndarray, hist: np.ndarray,
                hist_count: np.ndarray) -> None:
    """:func:`decide` for aircraft ``i``, the fields of its record unpacked."""
    w = hist.shape[3]
    recent = max(5, round(0.5 / (dt * HISTORY_STRIDE)))  # samples in half a second
    settle = round(_SETTLE / (dt * HISTORY_STRIDE))
    # a quarter of the servos' rate limit, per history sample
    run_step = 0.25 * const[_RATE] * dt * HISTORY_STRIDE
    steps[i] += 1
    ti = steps[i] * dt
    armed = ti >= const[_WARMUP]
    forget = 1.0 - min(dt / const[_CAL_TIME], 1.0)
    # The running means start as plain means of the samples since the reset.
    spread_gain = max(dt / const[_SPREAD_TIME], 1.0 / steps[i])
    slow_gain = min(dt / const[_SLOW_TIME], 1.0)
    phi = np.empty(N_REGRESSORS)
    for j in range(2):
        st = state[i, j]
        ref = st[REFERENCE]
        st[TRIM] += min(dt / const[_TRIM_TIME], 1.0) * (ref - st[TRIM])
        phi[0], phi[1] = 1.0, alpha[i] - const[_CAL_ALPHA]
        offset = 0.0
        for a in range(N_REGRESSORS):
            offset += st[THETA + a] * phi[a]
        st[OFFSET] = offset
        residual = delta_hat[i, j] - ref
        c = residual - offset
        spread2 = max(st[SPREAD2], const[_SPREAD_FLOOR] ** 2)
        s = math.sqrt(spread2)
        z = c / s
        st[Z] = z
        quiet = st[CALM] >= const[_CLEAR_TIME]
        model = const[_MODEL_ALLOWANCE] * math.sqrt(st[MODEL2])
        # Only small residuals teach: within the gate's spreads of noise and the model
        # error's allowance (a deflection the calibration has not seen is tolerated by the
        # control-power term, not learnt).
        bound2 = const[_GATE] ** 2 * spread2
        teach2 = (const[_GATE] * s + model) ** 2
        if quiet and c * c < teach2:
            _learn(st, phi, residual, forget, const[_CAL_WEIGHT])
        # The spread is that of the residual about its slow part: noise, not a deviation
        # that builds up (a fault's, which must not widen its own tolerance).
        if steps[i] == 1:  # the slow part starts at the first residual: a deviation
            st[SLOW] = c   # present from the start is no noise
        fast = c - st[SLOW]
        st[SLOW] += slow_gain * fast
        if not armed or quiet:  # each sample's share bounded: the spread can grow, slowly
            st[SPREAD2] += spread_gain * (min(fast * fast, bound2) - st[SPREAD2])
            if armed and c * c < teach2:  # the model error's variance: the slow part's
                st[MODEL_SAMPLES] += 1.0
                st[MODEL2] += model_gain(st[MODEL_SAMPLES], dt, const) * (
                    st[SLOW] * st[SLOW] - st[MODEL2])
        if armed:
            # What a residual may reach before it counts, in spreads: the CUSUM's drift
            # (or half the smallest fault the test is tuned to, or the model error's
            # allowance), plus the control power's uncertainty times the deflection from
            # the running mean.
            allowance = (max(const[_DRIFT] * s, 0.5 * const[_MIN_FAULT], model)
                         + const[_CONTROL] * abs(ref - st[TRIM])) / s
            st[G_POS] = min(max(0.0, st[G_POS] + z - allowance), const[_LIMIT])
            st[G_NEG] = min(max(0.0, st[G_NEG] - z - allowance), const[_LIMIT])
        if st[G_POS] == 0.0:
            st[ZERO_POS] = ti
        if st[G_NEG] == 0.0:
            st[ZERO_NEG] = ti
        st[CALM] = st[CALM] + dt if st[G_POS] == 0.0 and st[G_NEG] == 0.0 else 0.0
        if max(st[G_POS], st[G_NEG]) > const[_SUSPECT_LEVEL]:
            st[SUSPECT] = 1.0
        elif st[CALM] >= const[_CLEAR_TIME]:
            st[SUSPECT] = 0.0
        if steps[i] % HISTORY_STRIDE == 0:
            k = hist_count[i, j] % w
            # The kind is judged on the estimate less the offset held at the flag's rise:
            # the calibration's alpha term would move with a faulty surface's consequences.
            hist[i, j, H_ESTIMATE, k] = delta_hat[i, j] - (st[HELD] if flag[i, j] else offset)
            hist[i, j, H_REFERENCE, k] = ref
            hist_count[i, j] += 1
        threshold = const[_THRESHOLD]
        if not flag[i, j]:
            if st[G_POS] > threshold or st[G_NEG] > threshold:
                flag[i, j] = True
                st[DETECT] = ti
                st[ONSET] = st[ZERO_POS] if st[G_POS] > threshold else st[ZERO_NEG]
                st[HELD] = offset
                st[EXCITATION] = 0.0
                hist_count[i, j] = 0
        elif st[CALM] >= const[_CLEAR_TIME]:
            flag[i, j] = False
        if flag[i, j]:
            still = max(const[_STILL], 2.0 * delta_std[i, j])
            code, conf, excitation = _classify(
                hist[i, j, H_ESTIMATE], hist[i, j, H_REFERENCE], hist_count[i, j],
                const[_AIL_LIMIT + j], still, const[_LIMIT_FRACTION],
                max(still, const[_MIN_FAULT] / 6.0), recent, settle, run_step)
            # A verdict stands until a window that moved the command at least about as
            # much (or a hard-over) judges again: the kind is that of the most telling
            # stretch since the flag, not of the last seconds of cruise.
            if code != KIND_NONE and (code == KIND_HARD_OVER or kind[i, j] == KIND_NONE
                              or excitation >= _EXCITATION_SHARE * st[EXCITATION]):
                kind[i, j] = code
                st[CONFIDENCE] = conf
                st[EXCITATION] = max(st[EXCITATION], excitation)
            elif (code == KIND_NONE and hist_count[i, j] >= settle + recent
                  and kind[i, j] == KIND_NONE):
                # Uninformative from the start: flagged while neither the command nor the
                # surface moved, the surface stepped by itself: a bias.
                kind[i, j], st[CONFIDENCE] = KIND_BIAS, 0.3
        else:
            kind[i, j] = KIND_NONE
            st[CONFIDENCE] = 0.0


@njit(cache=True)
def decide(decision: tuple[Any, ...], delta_hat: np.ndarray, delta_std: np.ndarray,
           alpha: np.ndarray) -> None:
    """Advance the decision state of N aircraft by one sample, after :func:`healthy_step`
    and the bank.

    Args:
        decision: :class:`DecisionKernelState` as a plain tuple: its ``steps`` (samples
            since reset, time = steps * dt), ``state`` (columns ``G_POS`` ..), ``flag``,
            ``kind``, ``hist`` (calibrated estimate and reference histories, ring buffers;
            rows ``H_ESTIMATE``, ``H_REFERENCE``) and ``hist_count`` are advanced in place.
        delta_hat, delta_std: (N, 2) estimates and their standard deviations (rad).
        alpha: (N,) the angles of attack (rad; the calibration's regressor): measured by
            vanes, or the bank's estimate.
    """
    _, _, steps, dt, const, state, flag, kind, hist, hist_count = decision
    for i in range(delta_hat.shape[0]):  # (_decide_one inlined: one function to compile)
        _decide_one(i, steps, dt, delta_hat, delta_std, alpha, const, state, flag, kind,
                    hist, hist_count)


@njit(cache=True, parallel=True)
def decide_parallel(decision: tuple[Any, ...], delta_hat: np.ndarray, delta_std: np.ndarray,
                    alpha: np.ndarray) -> None:
    """:func:`decide` with chunks of :data:`_CHUNK` aircraft in parallel threads (same
    results)."""
    num = delta_hat.shape[0]
    for c in prange((num + _CHUNK - 1) // _CHUNK):
        _decide_range(c * _CHUNK, min(num, (c + 1) * _CHUNK), decision, delta_hat, delta_std,
                      alpha)


@njit(cache=True)
def _decide_range(lo: int, hi: int, decision: tuple[Any, ...], delta_hat: np.ndarray,
                  delta_std: np.ndarray, alpha: np.ndarray) -> None:
    """:func:`decide` for aircraft ``lo..hi-1``, called (not inlined) by
    :func:`decide_parallel`: numba 0.68.1 loses the writes to arrays unpacked from a tuple
    argument within a ``prange`` loop, inlined code's included, and keeps those of a call."""
    _, _, steps, dt, const, state, flag, kind, hist, hist_count = decision
    for i in range(lo, hi):
        _decide_one(i, steps, dt, delta_hat, delta_std, alpha, const, state, flag, kind,
                    hist, hist_count)


class DecisionKernelState(NamedTuple):
    """A decision's state: the record :func:`decide` takes, and the state arguments of
    :func:`healthy_step` (:meth:`FaultDecision.kernel_state`; the arrays are updated in
    place). Kernels take it as a plain tuple (``tuple(state)``: numba types a NamedTuple
    argument in Python, a tuple's arrays in C) and unpack it by these names."""

    servo: np.ndarray  #: (N, SERVO_WIDTH) the healthy servo replicas (:data:`SERVO_FIELDS`)
    inputs: np.ndarray  #: (N, 4) the bank's surface inputs
    steps: np.ndarray  #: (N,) samples since reset
    dt: float  #: s, the sample interval
    const: np.ndarray  #: :meth:`DecisionParams.constants`
    state: np.ndarray  #: (N, 2, WIDTH) the packed float state
    flag: np.ndarray  #: (N, 2) bool
    kind: np.ndarray  #: (N, 2) int64 kind codes
    hist: np.ndarray  #: (N, 2, 2, W) kind histories
    hist_count: np.ndarray  #: (N, 2) int64 samples in them


class FaultDecision:
    """Per-actuator flags, detection/onset times and kinds for N aircraft.

    Each sample: :meth:`healthy` with the commands applied over the step (its increments
    go to :meth:`detectors.bank.UKFBank.step`), then :meth:`step` with the bank's
    estimates.

    Args:
        num: number of aircraft. dt: sample interval (s).
        actuators: the detector's nominal actuator model (limits and servo dynamics) of
            the replica (default: :class:`ActuatorParams`, never the episode's realised
            servos).
        params: :class:`DecisionParams`.

    Attributes (row i = aircraft i, column 0 aileron, 1 elevator):
        flag: (N, 2) bool fault flags. kind: (N, 2) kind codes (``KIND_NAMES``).
        confidence: (N, 2) kind confidence in [0, 1]. z: (N, 2) normalised residuals.
        detection_time, onset_time: (N, 2) s of the latest detection and its onset
            estimate (NaN before the first). reference: (N, 2) healthy deflections (rad).
        offset: (N, 2) the calibration's predicted residual (rad).
        g_pos, g_neg: (N, 2) the CUSUM statistics.
        state: (N, 2, WIDTH) the packed float state these are views of, for compiled
            read-outs.
        inputs: (N, 4) the bank's surface inputs of the last step (:func:`healthy_step`).
    """

    def __init__(self, num: int, dt: float, actuators: ActuatorParams | None = None,
                 params: DecisionParams | None = None) -> None:
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number of seconds > 0, got {dt!r}")
        self.params = params or DecisionParams()
        act = actuators or ActuatorParams()
        self.actuators = act
        self.dt = float(dt)
        p = self.params
        self._const = p.constants(act)
        self._servo = np.zeros((num, SERVO_WIDTH))
        tau, rate, lo, hi = act.arrays()
        for start, column in ((S_GAIN, servo_gains(tau, self.dt)), (S_RATE, rate),
                              (S_LOWER, lo), (S_UPPER, hi)):
            self._servo[:, start:start + N_CHANNELS] = column
        parallel = num >= PARALLEL_MIN_AIRCRAFT and get_num_threads() > 1
        self._decide = decide_parallel if parallel else decide
        w = max(5, round(p.window / (self.dt * HISTORY_STRIDE)))
        self._steps = np.zeros(num, dtype=np.int64)
        self.state = np.zeros((num, 2, WIDTH))
        self.flag = np.zeros((num, 2), dtype=np.bool_)
        self.kind = np.zeros((num, 2), dtype=np.int64)
        self._hist = np.zeros((num, 2, 2, w), dtype=np.float32)  # float32: memory
        self._hist_count = np.zeros((num, 2), dtype=np.int64)
        self.inputs = np.zeros((num, 4))
        self.z = self.state[:, :, Z]
        self.confidence = self.state[:, :, CONFIDENCE]
        self.detection_time = self.state[:, :, DETECT]
        self.onset_time = self.state[:, :, ONSET]
        self.reference = self.state[:, :, REFERENCE]
        self.offset = self.state[:, :, OFFSET]
        self.g_pos = self.state[:, :, G_POS]
        self.g_neg = self.state[:, :, G_NEG]
        # decide's record, built once (plain: see DecisionKernelState).
        self._kernel_args = tuple(self.kernel_state())
        for i in range(num):
            self.reset(i, np.zeros(5))

    def reset(self, index: int, positions: np.ndarray) -> None:
        """Clear aircraft ``index``'s state; its servo replica starts at ``positions`` (5,)."""
        pos = np.asarray(positions, dtype=np.float64)
        self._servo[index, S_POSITION:S_POSITION + N_CHANNELS] = pos
        self._steps[index] = 0
        st = self.state[index]
        st[:] = 0.0
        st[:, DETECT] = np.nan
        st[:, ONSET] = np.nan
        st[0, REFERENCE] = 0.5 * (pos[_AIL_L] - pos[_AIL_R])
        st[1, REFERENCE] = 0.5 * (pos[_ELE_L] + pos[_ELE_R])
        st[:, TRIM] = st[:, REFERENCE]
        st[:, SPREAD2] = self.params.spread_floor**2
        st[0, MODEL2] = self.params.model_prior_aileron**2
        st[1, MODEL2] = self.params.model_prior_elevator**2
        for a in range(N_REGRESSORS):
            st[:, COVARIANCE + a * (N_REGRESSORS + 1)] = _COV0
        self.flag[index] = False
        self.kind[index] = KIND_NONE
        self._hist_count[index] = 0
        self.inputs[index] = 0.0
        st[:, CALM] = self.params.clear_time  # quiet: trusted from the start

    def healthy(self, commands: np.ndarray) -> np.ndarray:
        """Advance the healthy servos over a step with the commands (N, 5) applied over it;
        returns the bank's surface inputs (N, 4) (:func:`healthy_step`; a view, valid until
        the next call)."""
        healthy_step(self.dt, commands, self._servo, self.state, self.inputs)
        return self.inputs

    def step(self, alpha: np.ndarray, delta_hat: np.ndarray, delta_std: np.ndarray) -> None:
        """One sample: the angles of attack (N,; rad: the bank's
        :meth:`~detectors.bank.UKFBank.angle_of_attack`) and the bank's estimates after
        it."""
        self._decide(self._kernel_args, delta_hat, delta_std, alpha)

    def kernel_state(self) -> DecisionKernelState:
        """The record :func:`decide` takes (as a plain tuple), and the state arguments of
        :func:`healthy_step`, for compiled callers that run them among other work."""
        return DecisionKernelState(self._servo, self.inputs, self._steps, self.dt,
                                   self._const, self.state, self.flag, self.kind, self._hist,
                                   self._hist_count)

    def kind_names(self, index: int) -> tuple[str, str]:
        """Kind names of aircraft ``index``'s aileron and elevator."""
        return KIND_NAMES[self.kind[index, 0]], KIND_NAMES[self.kind[index, 1]]
