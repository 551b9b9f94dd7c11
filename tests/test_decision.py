"""Tests of :mod:`detectors.decision`: CUSUM flags, onset times, calibration, kinds, replica.

References, all independent of the code under test:

* Siegmund's approximation of a one-sided CUSUM's in-control average run length (ARL),
  ``ARL0(h) = (exp(2 nu b) - 2 nu b - 1) / (2 nu^2)`` with ``b = h + 1.166``, and for the
  two-sided test ``1/ARL = 1/ARL+ + 1/ARL-`` (the two sides alarm independently);
* hand-computed CUSUM crossings of noise-free offsets;
* least squares (numpy) on the documented regressors, for the calibration;
* the exact first-order servo step response ``A (1 - exp(-t / tau))`` (zero-order hold),
  and a servo replica written here from the documented model (lag, rate and travel limits);
* synthetic estimate histories whose kind is known by construction.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numba import get_num_threads

from detectors import decision as decision_module
from detectors.decision import KIND_NAMES, DecisionParams, FaultDecision
from detectors.layout import ALPHA
from uasfault_env.actuators import ActuatorParams

DEG = math.pi / 180.0
DT = 0.01
#: A sensor sample at the cruise airspeed and the calibration's reference angle of attack.
SAMPLE = np.zeros(13)
SAMPLE[8], SAMPLE[9] = 27.5, DecisionParams().calibration_alpha
#: A detector that expects no model error (the model-error term's prior at ~0), for the
#: tests of the other steps' arithmetic.
EXACT_MODEL = {"model_prior_aileron": 1e-12, "model_prior_elevator": 1e-12}


def siegmund_arl(h: float, nu: float) -> float:
    """In-control ARL (samples) of ``g = max(0, g + z - nu) > h`` on iid N(0, 1)."""
    b = h + 1.166
    return (math.exp(2.0 * nu * b) - 2.0 * nu * b - 1.0) / (2.0 * nu**2)


def channels(aileron: np.ndarray, elevator: np.ndarray, throttle: float = 0.5) -> np.ndarray:
    """Per-channel servo commands (..., 5) from effective ones: [a, -a, e, e, throttle]."""
    aileron, elevator = np.broadcast_arrays(np.asarray(aileron), np.asarray(elevator))
    return np.stack([aileron, -aileron, elevator, elevator,
                     np.full(aileron.shape, throttle)], axis=-1)


class ServoReplica:
    """Nominal servos written from :mod:`uasfault_env.actuators`' documented model: the
    command saturated to the travel, a first-order lag discretised exactly, the step limited
    to ``rate * dt``, the position clipped to the travel."""

    def __init__(self, positions: np.ndarray, act: ActuatorParams) -> None:
        self.pos = np.array(positions, dtype=np.float64)
        travel = np.array([act.aileron_limit] * 2 + [act.elevator_limit] * 2)
        self.lo = np.r_[-travel, act.throttle_min]
        self.hi = np.r_[travel, act.throttle_max]
        tau = np.array([act.tau_surface] * 4 + [act.tau_throttle])
        self.gain = 1.0 - np.exp(-DT / tau)
        self.max_step = np.array([act.rate_surface] * 4 + [act.rate_throttle]) * DT

    def step(self, cmd: np.ndarray) -> np.ndarray:
        target = np.clip(cmd, self.lo, self.hi)
        move = np.clip(self.gain * (target - self.pos), -self.max_step, self.max_step)
        self.pos = np.clip(self.pos + move, self.lo, self.hi)
        p = self.pos
        return np.stack([0.5 * (p[..., 0] - p[..., 1]), 0.5 * (p[..., 2] + p[..., 3])], -1)


def fly(fd: FaultDecision, cmd: np.ndarray, estimate: Any, steps: int,
        samples: np.ndarray | None = None, std: float = 0.1 * DEG) -> dict[str, np.ndarray]:
    """Step ``fd`` ``steps`` times: the healthy servos under ``cmd`` (N, 5), then the
    estimates ``estimate(k, reference)`` (N, 2) at 1-based sample k. Records per sample."""
    num = cmd.shape[0]
    samples = np.tile(SAMPLE, (num, 1)) if samples is None else samples
    out: dict[str, list[Any]] = {"flag": [], "detection": [], "onset": [], "kind": [],
                                 "z": [], "g": [], "reference": [], "inputs": []}
    for k in range(1, steps + 1):
        out["inputs"].append(fd.healthy(cmd).copy())
        out["reference"].append(fd.reference.copy())
        fd.step(samples[:, ALPHA], estimate(k, fd.reference.copy()), np.full((num, 2), std))
        out["flag"].append(fd.flag.copy())
        out["detection"].append(fd.detection_time.copy())
        out["onset"].append(fd.onset_time.copy())
        out["kind"].append([fd.kind_names(i) for i in range(num)])
        out["z"].append(fd.z.copy())
        out["g"].append(np.maximum(fd.g_pos, fd.g_neg))
    return {k: np.array(v) for k, v in out.items()}


def started(num: int, aileron: float, elevator: float,
            params: DecisionParams | None = None) -> tuple[FaultDecision, np.ndarray]:
    """A decision whose servos start at, and are commanded to, the given deflections."""
    fd = FaultDecision(num, DT, params=params)
    cmd = channels(np.full(num, aileron), np.full(num, elevator))
    for i in range(num):
        fd.reset(i, cmd[i])
    return fd, cmd


# ------------------------------------------------------------------ 1. flags and times
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_step_offset_is_flagged_at_the_hand_computed_cusum_crossing(sign: float):
    """Noise-free, a still reference: the residual is 0 until a step of 1.1 deg after the
    warm-up. The calibration has learnt nothing (zero residuals), the spread sits at its
    floor, so z = 1.1 deg / floor and nu = max(drift, min_fault / (2 floor)); the CUSUM climbs
    by z - nu a sample and must cross h on the sample the arithmetic says."""
    p = DecisionParams()
    on = round(p.warmup / DT) + 100
    fd, cmd = started(1, 0.5 * DEG, -3.0 * DEG)
    offset = sign * 1.1 * DEG  # no tie of g with h at any sample

    def estimate(k: int, ref: np.ndarray) -> np.ndarray:
        hat = ref.copy()
        if k >= on:
            hat[0, 0] += offset
        return hat

    res = fly(fd, cmd, estimate, on + 50)
    z = 1.1 * DEG / p.spread_floor
    nu = max(p.drift, p.min_fault / (2.0 * p.spread_floor))
    samples = math.floor(p.threshold / (z - nu)) + 1  # first g > h
    flag = res["flag"][:, 0, 0]
    first = int(np.argmax(flag)) + 1  # 1-based sample
    assert first == on + samples - 1
    assert samples <= 6  # "within a few samples" at the defaults
    assert not res["flag"][:, 0, 1].any(), "the elevator was never faulty"
    assert res["detection"][first - 1, 0, 0] == pytest.approx(first * DT, abs=1e-9)
    # The CUSUM change-point estimate: the last sample before the step.
    assert res["onset"][first - 1, 0, 0] == pytest.approx((on - 1) * DT, abs=1e-9)
    np.testing.assert_allclose(res["z"][on - 1:, 0, 0], sign * z, rtol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_noisy_step_offset_raises_then_clears(seed: int):
    p = DecisionParams()
    on = round(p.warmup / DT) + 500
    off = on + 200
    fd, cmd = started(1, 0.5 * DEG, -3.0 * DEG)
    rng = np.random.default_rng(seed)

    def estimate(k: int, ref: np.ndarray) -> np.ndarray:
        hat = ref + 0.05 * DEG * rng.standard_normal((1, 2))
        if on <= k < off:
            hat[0, 0] += 2.0 * DEG
        return hat

    res = fly(fd, cmd, estimate, off + 200)
    flag = res["flag"][:, 0, 0]
    assert not flag[:on - 1].any(), "false alarm before the step"
    first = int(np.argmax(flag)) + 1
    assert on <= first <= on + 10
    assert flag[first - 1:off - 1].all(), "flag dropped while the offset persisted"
    onset = res["onset"][first - 1, 0, 0]
    assert on * DT - 0.05 <= onset <= on * DT
    # Cleared once both statistics have been 0 for clear_time, and stays cleared.
    g = res["g"][:, 0, 0]
    zero_from = off - 1 + int(np.argmax(g[off - 1:] == 0.0))
    assert (g[zero_from:] == 0.0).all()
    cleared = int(np.argmax(~flag[off - 1:])) + off - 1  # 0-based index
    assert (cleared - zero_from) * DT == pytest.approx(p.clear_time, abs=1.5 * DT)
    assert not flag[cleared:].any()
    assert all(kinds[0][0] == "none" for kinds in res["kind"][cleared:])
    # The bank's inputs: the aileron is suspect (no increment, flag 1.0) from the sample
    # after its statistic left 0 until clear_time after it returned there; the elevator
    # never is.
    suspect = res["inputs"][:, 0, 2] == 1.0
    left = int(np.argmax(g > 0.0))  # 0-based sample whose statistic first left 0
    assert not suspect[:left + 1].any() and suspect[left + 1:first].all()
    assert suspect[first:cleared].all() and not suspect[cleared + 1:].any()
    assert (res["inputs"][suspect, 0, 0] == 0.0).all()
    assert not (res["inputs"][:, 0, 3] == 1.0).any()


def test_statistics_do_not_depend_on_the_threshold():
    """The CUSUM statistics of two decisions that differ only in their threshold are the
    same, sample for sample (so one run gives every threshold's alarms: the ROC)."""
    p = DecisionParams()
    on = round(p.warmup / DT) + 100
    runs = []
    for h in (5.0, 45.0):
        fd, cmd = started(1, 0.5 * DEG, -3.0 * DEG, DecisionParams(threshold=h))
        rng = np.random.default_rng(1)

        def estimate(k: int, ref: np.ndarray, rng: np.random.Generator = rng) -> np.ndarray:
            pulse = 1.5 * DEG if on <= k < on + 3 else 0.0  # a brief glitch
            return ref + pulse + 0.1 * DEG * rng.standard_normal((1, 2))

        runs.append(fly(fd, cmd, estimate, on + 300))
    assert runs[0]["flag"].any() and not runs[1]["flag"].any()
    np.testing.assert_array_equal(runs[0]["g"], runs[1]["g"])


def test_false_alarms_of_white_residuals_match_siegmund():
    """Estimates = healthy reference + sigma N(0, 1) with sigma well above the spread floor
    and min_fault small: after the warm-up the spread estimate is sigma, z is N(0, 1), and
    the two-sided CUSUM (drift 0.5, h 3) alarms first after about ARL+/2 samples."""
    num, drift, h, sigma = 2000, 0.5, 3.0, 1.0 * DEG
    p = DecisionParams(drift=drift, threshold=h, min_fault=0.01 * DEG, warmup=5.0,
                       spread_time=20.0, **EXACT_MODEL)
    fd, cmd = started(num, 1.0 * DEG, -4.0 * DEG, p)
    rng = np.random.default_rng(7)
    first = np.zeros((num, 2), dtype=np.int64)
    zs = []
    warm = round(p.warmup / DT)
    samples = np.tile(SAMPLE, (num, 1))
    for k in range(1, warm + 1200):
        fd.healthy(cmd)
        fd.step(samples[:, ALPHA], fd.reference + sigma * rng.standard_normal((num, 2)),
                np.full((num, 2), 0.1 * DEG))
        if k > warm:
            zs.append(fd.z.copy())
            first[(first == 0) & fd.flag] = k - warm
    assert (first > 0).all()
    assert np.std(np.array(zs)) == pytest.approx(1.0, rel=0.05)
    expected = siegmund_arl(h, drift) / 2.0
    assert first.mean() == pytest.approx(expected, rel=0.25)


def test_reset_clears_one_aircraft_only():
    p = DecisionParams(warmup=0.05, **EXACT_MODEL)
    fd, cmd = started(2, 0.0, 0.0, p)
    fly(fd, cmd, lambda k, ref: ref + (2.0 * DEG if k > 10 else 0.0), 30)
    assert fd.flag.all()
    detection = fd.detection_time.copy()
    fd.reset(0, cmd[0])
    assert not fd.flag[0].any() and np.isnan(fd.detection_time[0]).all()
    assert np.isnan(fd.onset_time[0]).all() and fd.kind_names(0) == ("none", "none")
    assert fd.flag[1].all()
    np.testing.assert_array_equal(fd.detection_time[1], detection[1])


# ------------------------------------------------------------------ 2. calibration
def test_calibration_learns_a_model_error_and_still_flags_a_fault():
    """The estimate = reference + b + c (alpha - alpha0) + a reference, a model's error in
    pitching moment, static stability and control power (the elevator's within its
    model-error prior, the aileron's smaller, as a nominal model's are): with alpha
    sweeping, the calibration's coefficients are least squares' on its documented
    regressors (1, alpha - alpha0; the control power is the allowance's) over the samples
    that teach it (here all of them: within the gate from the first), no flag is raised
    in healthy flight although the reference sweeps, and a 2 deg fault is flagged within
    0.1 s."""
    p = DecisionParams()
    a, c = 0.1, 0.3
    b = np.array([0.1 * DEG, 1.5 * DEG])
    learn = 500  # samples without a control-power error: the fit is exact
    on = learn + 1500
    fd, _ = started(1, 0.0, -3.0 * DEG)
    t = np.arange(1, on + 101) * DT
    ail = 4.0 * DEG * np.sin(2 * math.pi * 0.3 * t)
    ele = -3.0 * DEG + 3.0 * DEG * np.sin(2 * math.pi * 0.17 * t)
    alpha = p.calibration_alpha + 2.0 * DEG * np.sin(2 * math.pi * 0.11 * t + 1.0)
    residuals, flags = [], []
    sample = SAMPLE.copy()
    for k in range(len(t)):
        fd.healthy(channels(ail[k:k + 1], ele[k:k + 1]))
        ref = fd.reference.copy()
        sample[9] = alpha[k]
        hat = ref + b + c * (alpha[k] - p.calibration_alpha)
        if k < learn:
            residuals.append(hat[0, 1] - ref[0, 1])
        else:
            hat += a * ref
        if k + 1 >= on:
            hat[0, 1] += 2.0 * DEG
        fd.step(sample[np.newaxis, ALPHA], hat, np.full((1, 2), 0.1 * DEG))
        flags.append(fd.flag[0].copy())
        if k == learn - 1:
            learnt = fd.offset[0, 1]
    flags_arr = np.array(flags)
    assert not flags_arr[:on - 1].any()
    assert flags_arr[on - 1 + 10, 1] and not flags_arr[:, 0].any()
    # Recursive least squares with forgetting lam from the prior P0 = COV0 I is, in batch
    # form, ridge regression: (lam^n / COV0 I + sum lam^(n-k) x x^T) theta =
    # sum lam^(n-k) x y. The prediction at the last sample of the exact stretch (made
    # before it learns from that sample) is the batch fit's of the samples before.
    X = np.stack([np.ones(learn), alpha[:learn] - p.calibration_alpha], 1)
    lam = 1.0 - DT / p.calibration_time
    n = learn - 1
    w = lam ** np.arange(n - 1, -1, -1)
    A = lam**n / decision_module._COV0 * np.eye(2) + (X[:n] * w[:, None]).T @ X[:n]
    before = np.linalg.solve(A, (X[:n] * w[:, None]).T @ np.array(residuals[:n]))
    np.testing.assert_allclose(before, [b[1], c], rtol=0.1)  # the data, shrunk by the prior
    assert learnt == pytest.approx(before[0] + before[1] * X[n, 1], rel=1e-6)


def test_the_model_error_allowance_follows_its_documented_mean():
    """A noise-free residual of a constant slow part r (within the gate from the start;
    the calibration held): the model error's variance is the prior's until the warm-up
    ends, then the mean of the prior (weighing model_prior_time) and the slow part's
    squares, then their exponential average over model_time."""
    p = DecisionParams(calibration_weight=1e-12)  # a calibration that does not move
    fd, cmd = started(1, 0.0, -3.0 * DEG, p)
    slow = 0.2 * DEG
    steps = 400
    model = []
    for _ in range(steps):
        fd.healthy(cmd)
        hat = fd.reference + np.array([0.0, slow])
        fd.step(SAMPLE[np.newaxis, ALPHA].repeat(1), hat, np.full((1, 2), 0.1 * DEG))
        model.append(fd.state[0, 1, decision_module.MODEL2])
    # The slow part: the constant residual from the first sample on.
    slow_part = np.full(steps, slow)
    n0 = p.model_prior_time / DT
    want, m, j = [], p.model_prior_elevator**2, 0
    for k, sp in enumerate(slow_part, start=1):
        if k * DT >= p.warmup:  # it learns once armed
            j += 1
            m += max(DT / p.model_time, 1.0 / (j + n0)) * (sp * sp - m)
        want.append(m)
    np.testing.assert_allclose(model, want, rtol=1e-7)


@pytest.mark.parametrize(("offset", "flagged"), [(0.2, False), (3.0, True)])
def test_armed_from_the_start_a_fault_beyond_the_model_prior_is_flagged(
        offset: float, flagged: bool):
    """An aileron offset present from the first sample: one within its model-error prior
    is learnt as the model's error, not flagged; one far beyond it is flagged as soon as
    the warm-up ends (the calibration learns only within its gate)."""
    p = DecisionParams()
    fd, cmd = started(1, 0.0, -3.0 * DEG)
    res = fly(fd, cmd, lambda k, ref: ref + np.array([offset * DEG, 0.0]),
              round(p.warmup / DT) + 100)
    flag = res["flag"][:, 0, 0]
    assert flag.any() == flagged
    if flagged:
        first = int(np.argmax(flag)) + 1
        assert first * DT <= p.warmup + 0.1
        assert abs(fd.offset[0, 0]) < 0.5 * DEG
    else:
        assert fd.offset[0, 0] == pytest.approx(offset * DEG, rel=0.05)


# ------------------------------------------------------------------ 3. kinds
#: (case, the kind it must be called): the five kinds, then one side of a pair running
#: hard over (its effective surface follows half the command plus half a travel limit),
#: and a bias seen through a control power 10 % low (a slope near 1 alone would not tell
#: it from a loss of effectiveness).
CASES = (("lock_in_place", "lock_in_place"), ("hard_over", "hard_over"), ("bias", "bias"),
         ("loss_of_effectiveness", "loss_of_effectiveness"), ("floating", "floating"),
         ("one_side_hard_over", "hard_over"), ("bias_low_gain", "bias"))


@pytest.mark.parametrize("actuator", [0, 1])
def test_kinds_of_synthetic_histories(actuator: int):
    """One aircraft per case; the reference sweeps (1 Hz); faults act from 2 s to 6 s
    (after a 1 s warm-up)."""
    num, n_steps, on, off = len(CASES), 600, 200, 600
    act = ActuatorParams()
    limit = (act.aileron_limit, act.elevator_limit)[actuator]
    t = np.arange(1, n_steps + 1) * DT
    trim = np.array([0.0, -4.0 * DEG])
    sweep = 5.0 * DEG * np.sin(2.0 * math.pi * 1.0 * t)
    cmd_eff = np.tile(trim, (n_steps, 1))
    cmd_eff[:, actuator] += sweep
    cmd = channels(cmd_eff[:, 0], cmd_eff[:, 1])  # (steps, 5)
    rng = np.random.default_rng(2013)
    # A band-limited random surface (Gauss-Markov, 2 Hz corner, 3 deg), independent of
    # the sweep.
    a = math.exp(-2.0 * math.pi * 2.0 * DT)
    floating = np.zeros(n_steps)
    for k in range(1, n_steps):
        floating[k] = a * floating[k - 1] + math.sqrt(1 - a * a) * rng.standard_normal()
    floating = trim[actuator] + 3.0 * DEG * floating

    fd = FaultDecision(num, DT, act, DecisionParams(warmup=1.0))
    start = channels(np.full(num, trim[0]), np.full(num, trim[1]))
    replica = ServoReplica(start, act)  # an independent healthy reference
    for i in range(num):
        fd.reset(i, start[i])
    samples = np.tile(SAMPLE, (num, 1))
    std = np.full((num, 2), 0.1 * DEG)
    kinds, flags = [], []
    lock_value = 0.0
    for k in range(n_steps):
        cmd_k = np.tile(cmd[k], (num, 1))
        ref = replica.step(cmd_k)
        hat = ref + 0.02 * DEG * rng.standard_normal((num, 2))
        if on <= k < off:
            col = hat[:, actuator]
            if k == on:
                lock_value = ref[0, actuator]
            col[0] = lock_value + 0.02 * DEG * rng.standard_normal()
            col[1] = min(limit, ref[1, actuator] + (k - on + 1) * act.rate_surface * DT)
            col[2] = ref[2, actuator] + 3.0 * DEG
            col[3] = 0.4 * ref[3, actuator]
            col[4] = floating[k]
            side = min(limit, ref[5, actuator] + (k - on + 1) * act.rate_surface * DT)
            col[5] = 0.5 * (ref[5, actuator] + side)
            col[6] = 0.9 * (ref[6, actuator] + 3.0 * DEG)
        fd.healthy(cmd_k)
        np.testing.assert_allclose(fd.reference, ref, rtol=0, atol=1e-15)
        fd.step(samples[:, ALPHA], hat, std)
        kinds.append([fd.kind_names(i)[actuator] for i in range(num)])
        flags.append(fd.flag[:, actuator].copy())
        assert np.all((fd.confidence >= 0.0) & (fd.confidence <= 1.0))
    kinds_arr, flags_arr = np.array(kinds), np.array(flags)
    other = np.array([[fd.kind_names(i)[1 - actuator] for i in range(num)]])
    assert (other == "none").all()
    assert not flags_arr[:on].any(), "flag before any fault"
    late = slice(on + 100, off)  # the 1 s window is full of faulty history
    for i, (case, expected) in enumerate(CASES):
        assert flags_arr[on:on + 50, i].any(), f"{case}: not detected within 0.5 s"
        assert flags_arr[late, i].all(), f"{case}: flag dropped during the fault"
        share = float(np.mean(kinds_arr[late, i] == expected))
        values, counts = np.unique(kinds_arr[late, i], return_counts=True)
        assert share >= 0.9, f"{case}: classified as {dict(zip(values, counts, strict=True))}"
    assert set(KIND_NAMES) >= {expected for _, expected in CASES}


def test_parallel_decision_equals_the_serial_one():
    """From PARALLEL_MIN_AIRCRAFT aircraft on the threaded kernel runs (with 2+ numba
    threads); its flags, kinds and state equal the serial kernel's bit for bit."""
    num, steps = decision_module.PARALLEL_MIN_AIRCRAFT, 700
    rng = np.random.default_rng(7)
    runs = [FaultDecision(num, DT, params=DecisionParams(warmup=1.0)) for _ in range(2)]
    assert runs[0]._decide is decision_module.decide_parallel or get_num_threads() == 1
    runs[1]._decide = decision_module.decide
    size = rng.uniform(1.0, 6.0, num) * DEG  # a step fault of each aircraft's size
    samples = np.tile(SAMPLE, (num, 1))
    std = np.full((num, 2), 0.1 * DEG)
    for k in range(steps):
        cmd = channels(np.full(num, 4.0 * DEG * math.sin(0.02 * k)), np.full(num, -0.05))
        noise = 0.05 * DEG * rng.standard_normal((num, 2))
        for fd in runs:
            fd.healthy(cmd)
            hat = fd.reference + noise
            if k >= 300:
                hat[::2, 0] += size[::2]
                hat[1::2, 1] += size[1::2] * math.sin(0.05 * k)
            fd.step(samples[:, ALPHA], hat, std)
    assert runs[0].flag.any() and (runs[0].kind > 0).any()
    for name in ("flag", "kind", "state"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))


# ------------------------------------------------------------------ 4. healthy replica
def reference_response(cmd: np.ndarray, steps: int,
                       act: ActuatorParams | None = None) -> np.ndarray:
    """FaultDecision's healthy reference (N, steps, 2) from rest under constant commands."""
    num = cmd.shape[0]
    fd = FaultDecision(num, DT, act)
    for i in range(num):
        fd.reset(i, np.r_[np.zeros(4), cmd[i, 4]])
    np.testing.assert_array_equal(fd.reference, 0.0)
    out, previous = [], fd.reference.copy()
    for _ in range(steps):
        inputs = fd.healthy(cmd)  # nothing suspect: the increments, no flags
        np.testing.assert_allclose(inputs[:, :2], fd.reference - previous, rtol=0, atol=1e-17)
        np.testing.assert_array_equal(inputs[:, 2:], 0.0)
        previous = fd.reference.copy()
        out.append(previous)
    return np.swapaxes(np.array(out), 0, 1)


def test_healthy_reference_follows_the_first_order_step_response():
    """Below the rate limit the replica is exactly A (1 - exp(-t / tau)) at the samples."""
    act = ActuatorParams()
    tau = act.tau_surface
    amp = np.array([2.0 * DEG, -3.0 * DEG])  # first step 0.18 * 3 deg < 1 deg = rate * dt
    assert np.all(np.abs(amp) * (1 - math.exp(-DT / tau)) < act.rate_surface * DT)
    ref = reference_response(channels(amp[:1], amp[1:]), 40)[0]
    t = np.arange(1, 41) * DT
    expected = amp * (1.0 - np.exp(-t / tau))[:, None]
    np.testing.assert_allclose(ref, expected, rtol=1e-12, atol=1e-15)


def test_healthy_reference_respects_rate_and_travel_limits():
    act = ActuatorParams()
    cmd = channels(np.array([40.0 * DEG]), np.array([-40.0 * DEG]))  # beyond the travel
    ref = reference_response(cmd, 100, act)[0]
    steps = np.abs(np.diff(np.vstack([np.zeros(2), ref]), axis=0))
    assert np.all(steps <= act.rate_surface * DT * (1 + 1e-12))
    # Rate-limited at first: a straight ramp at 100 deg/s.
    np.testing.assert_allclose(ref[:5, 0], np.arange(1, 6) * act.rate_surface * DT,
                               rtol=1e-12)
    np.testing.assert_allclose(ref[-1], [act.aileron_limit, -act.elevator_limit], atol=1e-6)
    assert np.all(np.abs(ref[:, 0]) <= act.aileron_limit + 1e-15)
    # The same as the replica written from the documented servo model.
    replica = ServoReplica(np.r_[np.zeros(4), cmd[0, 4]], act)
    mine = np.array([replica.step(cmd[0]) for _ in range(100)])
    np.testing.assert_allclose(ref, mine, rtol=0, atol=1e-15)


def test_healthy_reference_uses_the_given_actuator_model():
    slow = ActuatorParams(tau_surface=0.2)
    amp = np.array([1.0 * DEG, 1.0 * DEG])
    ref = reference_response(channels(amp[:1], amp[1:]), 30, slow)[0]
    t = np.arange(1, 31) * DT
    np.testing.assert_allclose(ref, amp * (1.0 - np.exp(-t / 0.2))[:, None], rtol=1e-12)


# ------------------------------------------------------------------ 5. argument checks
@pytest.mark.parametrize("field", ["threshold", "cusum_limit", "drift", "min_fault", "warmup",
                                   "calibration_time", "calibration_weight", "spread_time",
                                   "slow_time", "suspect_level", "spread_floor",
                                   "control_uncertainty", "gate", "clear_time", "window",
                                   "still_std", "limit_fraction"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_decision_params_reject_invalid_values(field: str, value: float):
    with pytest.raises(ValueError, match=field):
        DecisionParams(**{field: value})


def test_the_threshold_must_be_below_the_statistics_limit():
    with pytest.raises(ValueError, match="threshold"):
        DecisionParams(threshold=60.0, cusum_limit=50.0)
