"""Tests of :mod:`detectors.decision`: threshold, CUSUM flags, onset times, kinds, replica.

References, all independent of the code under test:

* Siegmund's approximation of a one-sided CUSUM's in-control average run length (ARL),
  ``ARL0(h) = (exp(2 nu b) - 2 nu b - 1) / (2 nu^2)`` with ``b = h + 1.166``, solved here
  with scipy's root finder, and checked against a Monte Carlo run of a CUSUM written here;
* for the two-sided test, ``1/ARL = 1/ARL+ + 1/ARL-`` (the two sides alarm independently);
* the exact first-order servo step response ``A (1 - exp(-t / tau))`` (zero-order hold),
  and a servo replica written here from the documented model (lag, rate and travel limits);
* synthetic estimate histories whose kind is known by construction.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from detectors.decision import KIND_NAMES, DecisionParams, FaultDecision
from uasfault_env.actuators import ActuatorParams

DEG = math.pi / 180.0
DT = 0.01


def siegmund_arl(h: float, nu: float) -> float:
    """In-control ARL (samples) of ``g = max(0, g + z - nu) > h`` on iid N(0, 1)."""
    b = h + 1.166
    return (math.exp(2.0 * nu * b) - 2.0 * nu * b - 1.0) / (2.0 * nu**2)


def target_run_length(p: DecisionParams) -> float:
    """Samples per alarm of each one-sided test, as DecisionParams documents it: one
    independent sample per ``correlation_time``, two one-sided tests sharing the rate."""
    return 2.0 * 3600.0 / (p.false_alarm_rate * p.correlation_time)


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


# ------------------------------------------------------------------ 1. threshold
@pytest.mark.parametrize("params", [
    DecisionParams(),
    DecisionParams(false_alarm_rate=1e-4),
    DecisionParams(drift=0.5, false_alarm_rate=1.0, correlation_time=0.05),
    DecisionParams(drift=1.5, false_alarm_rate=100.0, correlation_time=1.0),
])
def test_threshold_meets_siegmund_at_the_stated_rate(params: DecisionParams):
    h = params.threshold()
    target = target_run_length(params)
    assert siegmund_arl(h, params.drift) == pytest.approx(target, rel=1e-9)
    expected = brentq(lambda x: siegmund_arl(x, params.drift) - target, 0.0, 100.0,
                      xtol=1e-14, rtol=1e-14)
    assert h == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_threshold_rises_as_the_false_alarm_rate_falls():
    rates = [100.0, 1.0, 0.01, 1e-4]
    h = [DecisionParams(false_alarm_rate=r).threshold() for r in rates]
    assert all(a < b for a, b in itertools.pairwise(h))
    assert FaultDecision(1, DT).threshold == DecisionParams().threshold()


def one_sided_run_lengths(h: float, nu: float, runs: int,
                          rng: np.random.Generator) -> np.ndarray:
    """Run lengths of an independent one-sided CUSUM on iid N(0, 1), vectorised over runs."""
    g = np.zeros(runs)
    length = np.zeros(runs, dtype=np.int64)
    alive = np.ones(runs, dtype=bool)
    n = 0
    while alive.any():
        n += 1
        g[alive] = np.maximum(0.0, g[alive] + rng.standard_normal(alive.sum()) - nu)
        alarm = alive & (g > h)
        length[alarm] = n
        alive &= ~alarm
    return length


@pytest.mark.parametrize("drift", [0.5, 1.0])
def test_monte_carlo_run_length_of_a_cusum_matches_siegmund(drift: float):
    """A high false-alarm rate (a short ARL) so that the Monte Carlo run is quick."""
    params = DecisionParams(drift=drift, false_alarm_rate=30.0, correlation_time=1.0)
    h = params.threshold()
    arl = siegmund_arl(h, drift)
    assert 100.0 < arl < 500.0
    lengths = one_sided_run_lengths(h, drift, 4000, np.random.default_rng(20130101))
    assert lengths.mean() == pytest.approx(arl, rel=0.25)


@pytest.mark.slow
def test_monte_carlo_false_alarms_of_fault_decision_match_siegmund():
    """Drive FaultDecision with estimates = healthy reference + sigma N(0, 1), sigma the
    documented normaliser, so the residual is exactly N(0, 1): its two-sided CUSUM first
    alarms after ARL+/2 samples on average."""
    num, drift = 2000, 0.5
    params = DecisionParams(drift=drift, false_alarm_rate=30.0, correlation_time=1.0)
    fd = FaultDecision(num, DT, params=params)
    cmd = channels(np.full(num, 1.0 * DEG), np.full(num, -4.0 * DEG))
    for i in range(num):
        fd.reset(i, cmd[i])
    reference = np.tile([1.0, -4.0], (num, 1)) * DEG
    std = np.full((num, 2), 0.2 * DEG)
    sigma = math.sqrt((0.2 * DEG) ** 2 + params.model_std**2)
    rng = np.random.default_rng(7)
    first = np.zeros((num, 2), dtype=np.int64)
    n = 0
    while (first == 0).any() and n < 20000:
        n += 1
        fd.step(cmd, reference + sigma * rng.standard_normal((num, 2)), std)
        first[(first == 0) & fd.flag] = n
    np.testing.assert_allclose(fd.reference, reference, rtol=0, atol=1e-15)
    assert (first > 0).all()
    expected = siegmund_arl(fd.threshold, drift) / 2.0
    assert first.mean() == pytest.approx(expected, rel=0.25)


# ------------------------------------------------------------------ 2. flags and times
def run_offset(offset: float, noise: float, on: int = 200, off: int = 400, total: int = 600,
               seed: int = 0) -> dict[str, Any]:
    """A constant healthy reference; the estimate steps by ``offset`` over samples
    [on, off) (1-based sample k is at time k dt). Returns per-sample flags and times."""
    fd = FaultDecision(1, DT)
    cmd = channels(np.array([0.5 * DEG]), np.array([-3.0 * DEG]))
    fd.reset(0, cmd[0])
    reference = np.array([[0.5, -3.0]]) * DEG
    std = np.full((1, 2), 0.1 * DEG)
    rng = np.random.default_rng(seed)
    out: dict[str, list[Any]] = {"flag": [], "detection": [], "onset": [], "kind": [], "z": []}
    for k in range(1, total + 1):
        hat = reference + noise * rng.standard_normal((1, 2))
        if on <= k < off:
            hat[0, 0] += offset
        fd.step(cmd, hat, std)
        out["flag"].append(fd.flag[0].copy())
        out["detection"].append(fd.detection_time[0].copy())
        out["onset"].append(fd.onset_time[0].copy())
        out["kind"].append(fd.kind_names(0))
        out["z"].append(fd.z[0].copy())
    res = {k: np.array(v) for k, v in out.items()}
    res["fd"] = fd
    return res


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_step_offset_is_flagged_at_the_cusum_crossing(sign: float):
    """Noise-free: the CUSUM climbs by z - nu a sample; it must cross h exactly on time."""
    on = 200
    res = run_offset(sign * 1.0 * DEG, noise=0.0, on=on)
    p = DecisionParams()
    z = 1.0 * DEG / math.sqrt((0.1 * DEG) ** 2 + p.model_std**2)
    samples = math.floor(res["fd"].threshold / (z - p.drift)) + 1  # first g > h
    flag = res["flag"][:, 0]
    first = int(np.argmax(flag)) + 1  # 1-based sample
    assert first == on + samples - 1
    assert samples <= 6  # "within a few samples" at the defaults
    assert not res["flag"][:, 1].any(), "the elevator was never faulty"
    assert res["detection"][first - 1, 0] == pytest.approx(first * DT, abs=1e-9)
    # The CUSUM change-point estimate: the last sample before the step.
    assert res["onset"][first - 1, 0] == pytest.approx((on - 1) * DT, abs=1e-9)
    np.testing.assert_allclose(res["z"][on - 1:400 - 1, 0], sign * z, rtol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_noisy_step_offset_raises_then_clears(seed: int):
    on, off = 200, 400
    res = run_offset(1.0 * DEG, noise=0.05 * DEG, on=on, off=off, seed=seed)
    flag = res["flag"][:, 0]
    assert not flag[:on - 1].any(), "false alarm before the step"
    first = int(np.argmax(flag)) + 1
    assert on <= first <= on + 10
    assert flag[first - 1:off - 1].all(), "flag dropped while the offset persisted"
    onset = res["onset"][first - 1, 0]
    assert on * DT - 0.05 <= onset <= on * DT
    assert res["detection"][first - 1, 0] == pytest.approx(first * DT, abs=1e-9)
    # Cleared after clear_time of |z| < 1 once the offset is gone, and stays cleared.
    cleared = int(np.argmax(~flag[off - 1:])) + off
    elapsed = (cleared - off + 1) * DT
    clear_time = DecisionParams().clear_time
    assert clear_time - DT <= elapsed <= clear_time + 2 * DT
    assert not flag[cleared - 1:].any()
    assert (res["kind"][cleared - 1:] == "none").all()


def test_reset_clears_one_aircraft_only():
    fd = FaultDecision(2, DT)
    cmd = channels(np.zeros(2), np.zeros(2))
    for i in range(2):
        fd.reset(i, cmd[i])
    for _ in range(20):
        fd.step(cmd, np.full((2, 2), 2.0 * DEG), np.full((2, 2), 0.1 * DEG))
    assert fd.flag.all()
    detection = fd.detection_time.copy()
    fd.reset(0, cmd[0])
    assert not fd.flag[0].any() and np.isnan(fd.detection_time[0]).all()
    assert np.isnan(fd.onset_time[0]).all() and fd.kind_names(0) == ("none", "none")
    assert fd.flag[1].all()
    np.testing.assert_array_equal(fd.detection_time[1], detection[1])


# ------------------------------------------------------------------ 3. kinds
CASES = ("lock_in_place", "hard_over", "bias", "loss_of_effectiveness", "floating")


@pytest.mark.parametrize("actuator", [0, 1])
def test_kinds_of_synthetic_histories(actuator: int):
    """One aircraft per case; the reference sweeps (1 Hz); faults act from 2 s to 6 s."""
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

    fd = FaultDecision(num, DT, act)
    start = channels(np.full(num, trim[0]), np.full(num, trim[1]))
    replica = ServoReplica(start, act)  # to know the healthy reference before each step
    for i in range(num):
        fd.reset(i, start[i])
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
        fd.step(cmd_k, hat, std)
        np.testing.assert_allclose(fd.reference, ref, rtol=0, atol=1e-15)
        kinds.append([fd.kind_names(i)[actuator] for i in range(num)])
        flags.append(fd.flag[:, actuator].copy())
        assert np.all((fd.confidence >= 0.0) & (fd.confidence <= 1.0))
    kinds_arr, flags_arr = np.array(kinds), np.array(flags)
    other = np.array([[fd.kind_names(i)[1 - actuator] for i in range(num)]])
    assert (other == "none").all()
    assert not flags_arr[:on].any(), "flag before any fault"
    late = slice(on + 100, off)  # the 1 s window is full of faulty history
    for i, case in enumerate(CASES):
        assert flags_arr[on:on + 50, i].any(), f"{case}: not detected within 0.5 s"
        assert flags_arr[late, i].all(), f"{case}: flag dropped during the fault"
        share = float(np.mean(kinds_arr[late, i] == case))
        values, counts = np.unique(kinds_arr[late, i], return_counts=True)
        assert share >= 0.9, f"{case}: classified as {dict(zip(values, counts, strict=True))}"
    assert set(KIND_NAMES) >= set(CASES)


# ------------------------------------------------------------------ 4. healthy replica
def reference_response(cmd: np.ndarray, steps: int,
                       act: ActuatorParams | None = None) -> np.ndarray:
    """FaultDecision's healthy reference (N, steps, 2) from rest under constant commands."""
    num = cmd.shape[0]
    fd = FaultDecision(num, DT, act)
    for i in range(num):
        fd.reset(i, np.r_[np.zeros(4), cmd[i, 4]])
    np.testing.assert_array_equal(fd.reference, 0.0)
    out = []
    for _ in range(steps):
        fd.step(cmd, np.zeros((num, 2)), np.full((num, 2), 0.1 * DEG))
        out.append(fd.reference.copy())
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
@pytest.mark.parametrize("field", ["drift", "false_alarm_rate", "correlation_time",
                                   "model_std", "clear_time", "window", "still_std",
                                   "limit_fraction"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_decision_params_reject_invalid_values(field: str, value: float):
    with pytest.raises(ValueError, match=field):
        DecisionParams(**{field: value})
