"""Tests of the servo model and of every fault kind in the numba actuator kernel."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uasfault_env.actuators import (
    FS_FLOAT_STARTED,
    FS_FLOAT_X,
    FS_LOCK_LATCHED,
    FSTATE_WIDTH,
    ActuatorParams,
    actuator_reset_state,
    actuator_step,
    allocate_fault_state,
    effective,
    mix,
)
from uasfault_env.faults import (
    KIND_BIAS,
    KIND_FLOATING,
    KIND_HARD_OVER,
    KIND_LOCK_IN_PLACE,
    KIND_LOSS_OF_EFFECTIVENESS,
    Fault,
    FaultSampler,
    compile_fault_batch,
)

DEG = math.pi / 180.0
DT = 0.01
PARAMS = ActuatorParams()
TAU, RATE, LO, HI = PARAMS.arrays()
M = 8

Command = Callable[[float], NDArray[np.float64]]


@dataclass
class Run:
    """History of a simulation: ``t[k]`` is the time of ``pos[k]``; ``kind[k]`` acts on step k."""

    t: NDArray[np.float64]
    pos: NDArray[np.float64]
    kind: NDArray[np.int64]


def simulate(
    faults: Sequence[Sequence[Fault]],
    command: Command,
    duration: float,
    *,
    seed: int = 0,
    arrays: tuple[NDArray[np.float64], ...] = (TAU, RATE, LO, HI),
    pos0: NDArray[np.float64] | None = None,
) -> Run:
    """Step ``len(faults)`` aircraft for ``duration`` s; ``command(t)`` gives (5,) or (N, 5)."""
    n = len(faults)
    steps = round(duration / DT)
    table = compile_fault_batch(faults, M)
    fstate = allocate_fault_state(n, M)
    pos = np.zeros((n, 5)) if pos0 is None else np.array(pos0, dtype=np.float64)
    kind = np.zeros((n, 4), dtype=np.int64)
    rng = np.random.default_rng(seed)
    hist_pos = np.empty((steps + 1, n, 5))
    hist_kind = np.empty((steps, n, 4), dtype=np.int64)
    hist_pos[0] = pos
    tau, rate, lo, hi = arrays
    for k in range(steps):
        tk = k * DT
        cmd = np.broadcast_to(np.asarray(command(tk), dtype=np.float64), (n, 5)).copy()
        noise = rng.standard_normal((n, M))
        actuator_step(pos, cmd, np.full(n, tk), DT, tau, rate, lo, hi, table, fstate, noise, kind)
        hist_pos[k + 1] = pos
        hist_kind[k] = kind
    return Run(np.arange(steps + 1, dtype=np.float64) * DT, hist_pos, hist_kind)


def const(values: ArrayLike) -> Command:
    arr = np.asarray(values, dtype=np.float64)
    return lambda t: arr


# ------------------------------------------------------------------------------------------
# Parameters and helpers
# ------------------------------------------------------------------------------------------


def test_params_arrays() -> None:
    assert TAU.shape == RATE.shape == LO.shape == HI.shape == (5,)
    np.testing.assert_allclose(TAU, [0.05, 0.05, 0.05, 0.05, 0.2])
    np.testing.assert_allclose(RATE, [100 * DEG] * 4 + [2.0])
    np.testing.assert_allclose(HI, [15 * DEG, 15 * DEG, 25 * DEG, 25 * DEG, 1.0])
    np.testing.assert_allclose(LO, [-15 * DEG, -15 * DEG, -25 * DEG, -25 * DEG, 0.0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tau_surface": -0.1}, "tau_surface"),
        ({"tau_throttle": math.nan}, "tau_throttle"),
        ({"rate_surface": 0.0}, "rate_surface"),
        ({"rate_throttle": -1.0}, "rate_throttle"),
        ({"aileron_limit": 15.0}, "aileron_limit"),
        ({"elevator_limit": 0.0}, "elevator_limit"),
        ({"throttle_min": 1.0}, "throttle_min"),
    ],
)
def test_params_validation(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ActuatorParams(**kwargs)


def test_effective_and_mix() -> None:
    pos = np.array([0.1, -0.04, 0.02, 0.06, 0.5])
    a, e = effective(pos)
    assert a == pytest.approx(0.07) and e == pytest.approx(0.04)
    cmd = mix(0.03, -0.02, 0.4)
    np.testing.assert_allclose(cmd, [0.03, -0.03, -0.02, -0.02, 0.4])
    batch = mix(np.array([0.01, 0.02]), np.array([0.03, 0.04]), 0.5)
    assert batch.shape == (2, 5)
    a2, e2 = effective(batch)
    np.testing.assert_allclose(a2, [0.01, 0.02])
    np.testing.assert_allclose(e2, [0.03, 0.04])


def test_fstate_alloc_reset() -> None:
    fs = allocate_fault_state(3, 5)
    assert fs.shape == (3, 5, FSTATE_WIDTH) and not fs.any()
    fs[...] = 1.0
    actuator_reset_state(fs)
    assert not fs.any()


# ------------------------------------------------------------------------------------------
# Healthy servo
# ------------------------------------------------------------------------------------------


def test_small_step_matches_first_order_response() -> None:
    # Step of 1 deg: peak rate 1 deg / 0.05 s = 20 deg/s, below the 100 deg/s limit.
    # Oracle: the continuous lag x(t) = c (1 - exp(-t / tau)), sampled.
    c = np.array([1 * DEG, -1 * DEG, 0.5 * DEG, 2 * DEG, 0.1])
    run = simulate([[]], const(c), 1.0)
    expected = c * (1.0 - np.exp(-run.t[:, None] / TAU[None, :]))
    np.testing.assert_allclose(run.pos[:, 0, :], expected, rtol=0, atol=1e-13)
    assert not run.kind.any()


def test_large_step_moves_at_rate_limit() -> None:
    c = np.array([15 * DEG, -15 * DEG, 20 * DEG, -25 * DEG, 1.0])
    run = simulate([[]], const(c), 5.0)
    steps = np.diff(run.pos[:, 0, :], axis=0)
    max_step = RATE * DT
    alpha = 1.0 - np.exp(-DT / TAU)
    gap = c - run.pos[:-1, 0, :]
    limited = np.abs(alpha * gap) > max_step
    # While the lag would ask for more than rate * dt, the step is exactly rate * dt.
    assert limited[:5].all()
    np.testing.assert_allclose(
        np.abs(steps[limited]), np.broadcast_to(max_step, steps.shape)[limited], rtol=1e-12
    )
    # Otherwise the exact lag step is taken.
    np.testing.assert_allclose(steps[~limited], (alpha * gap)[~limited], rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(run.pos[-1, 0, :], c, atol=1e-9)


def test_zero_tau_is_ideal() -> None:
    tau = np.zeros(5)
    rate = np.full(5, np.inf)
    c = np.array([0.1, -0.2, 0.3, -0.4, 0.7])
    run = simulate([[]], const(c), 0.02, arrays=(tau, rate, LO, HI))
    np.testing.assert_array_equal(run.pos[1, 0], np.clip(c, LO, HI))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_limits_hold_under_random_commands_and_faults(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sampler = FaultSampler(
        p_nominal=0.1, max_faults=3, onset_range=(0.0, 3.0), duration_range=(0.2, 2.0)
    )
    n = 16
    faults = [sampler.sample(rng, 5.0) for _ in range(n)]
    commands = rng.uniform(-3.0, 3.0, size=(500, n, 5))
    run = simulate(faults, lambda t: commands[round(t / DT)], 5.0, seed=seed)
    assert np.all(run.pos >= LO - 1e-15) and np.all(run.pos <= HI + 1e-15)


def test_batch_rows_are_independent() -> None:
    faults = [[Fault("aileron", "floating", 0.5, 2.0)], [], [Fault("elevator", "hard_over", 1.0)]]
    cmd = const([0.05, -0.05, 0.02, 0.02, 0.6])
    together = simulate(faults, cmd, 3.0, seed=5)
    for i, f in enumerate(faults):
        alone = simulate([f], cmd, 3.0, seed=5)
        if f and f[0].kind == "floating":
            continue  # its noise row differs with the batch size; the rest draws no noise
        np.testing.assert_array_equal(alone.pos[:, 0], together.pos[:, i])
    # Aircraft 1 is healthy: pure servo.
    assert not together.kind[:, 1].any()


def test_callable_from_njit() -> None:
    @njit
    def many_steps(pos, cmd, dt, tau, rate, lo, hi, table, fstate, noise, kind, steps):
        t = np.zeros(pos.shape[0])
        for k in range(steps):
            t[:] = k * dt
            actuator_step(pos, cmd, t, dt, tau, rate, lo, hi, table, fstate, noise, kind)

    c = np.array([[1 * DEG, 0.0, 0.0, 0.0, 0.0]])
    pos = np.zeros((1, 5))
    table = compile_fault_batch([[]], M)
    many_steps(
        pos,
        c,
        DT,
        TAU,
        RATE,
        LO,
        HI,
        table,
        allocate_fault_state(1, M),
        np.zeros((1, M)),
        np.zeros((1, 4), np.int64),
        10,
    )
    assert pos[0, 0] == pytest.approx(1 * DEG * (1 - math.exp(-10 * DT / 0.05)), abs=1e-14)


# ------------------------------------------------------------------------------------------
# Fault kinds
# ------------------------------------------------------------------------------------------


def wild_command(t: float) -> NDArray[np.float64]:
    """A command that keeps moving, to show a fault ignores it."""
    s = math.sin(2.0 * math.pi * 0.7 * t)
    return np.array([10 * DEG * s, -8 * DEG * s, 20 * DEG * s, -20 * DEG * s, 0.5])


def test_lock_at_onset_holds_exactly() -> None:
    f = Fault("aileron_left", "lock_in_place", 1.005, 2.0)
    run = simulate([[f]], wild_command, 3.0)
    # Step k runs from t = k dt (pos[k]) to pos[k + 1]; the first active step is k = 101
    # (t = 1.01 s), the last k = 199. The position at its start, pos[101], is held.
    held = run.pos[101, 0, 0]
    assert abs(held) > 1 * DEG  # the command had moved the surface
    assert run.pos[100, 0, 0] != held
    np.testing.assert_array_equal(run.pos[101:201, 0, 0], held)
    assert np.all(run.kind[101:200, 0, 0] == KIND_LOCK_IN_PLACE)
    assert run.kind[100, 0, 0] == 0 and run.kind[200, 0, 0] == 0
    assert run.pos[201, 0, 0] != held  # released
    # Other surfaces keep following the command.
    assert np.ptp(run.pos[101:201, 0, 1]) > 5 * DEG


def test_lock_second_window_recaptures() -> None:
    faults = [
        Fault("elevator_right", "lock_in_place", 0.5, 1.0),
        Fault("elevator_right", "lock_in_place", 1.6, 2.0),
    ]
    run = simulate([faults], wild_command, 2.5)
    first = run.pos[50:101, 0, 3]
    second = run.pos[160:201, 0, 3]
    assert np.ptp(first) == 0.0 and np.ptp(second) == 0.0
    assert run.pos[49, 0, 3] != first[0] and run.pos[159, 0, 3] != second[0]
    assert abs(first[0] - second[0]) > 1 * DEG


def test_lock_at_given_angle_behaves_as_servo_to_angle() -> None:
    angle = -10 * DEG
    f = Fault("aileron_right", "lock_in_place", 0.0, position=angle)
    run = simulate([[f]], wild_command, 1.0)
    # Oracle: a healthy servo commanded straight to the angle.
    ref = simulate([[]], const([0.0, angle, 0.0, 0.0, 0.5]), 1.0)
    np.testing.assert_array_equal(run.pos[:, 0, 1], ref.pos[:, 0, 1])
    assert run.pos[-1, 0, 1] == pytest.approx(angle, abs=1e-9)
    # Angle beyond the travel: held at the limit.
    f2 = Fault("elevator_left", "lock_in_place", 0.0, position=40 * DEG)
    run2 = simulate([[f2]], wild_command, 1.0)
    assert run2.pos[-1, 0, 2] == pytest.approx(HI[2], abs=1e-6)
    assert np.all(run2.pos[:, 0, 2] <= HI[2])


def test_effective_lock_angle_signs() -> None:
    f = Fault("aileron", "lock_in_place", 0.0, position=3 * DEG)
    run = simulate([[f]], wild_command, 1.0)
    a, _ = effective(run.pos[-1, 0])
    assert run.pos[-1, 0, 0] == pytest.approx(3 * DEG)
    assert run.pos[-1, 0, 1] == pytest.approx(-3 * DEG)
    assert a == pytest.approx(3 * DEG)


@pytest.mark.parametrize("direction", [1, -1])
def test_hard_over_runs_to_limit_at_rate(direction: int) -> None:
    f = Fault("elevator_left", "hard_over", 0.0, direction=direction)
    run = simulate([[f]], const([0.0, 0.0, 0.0, 0.0, 0.5]), 0.5)
    limit = HI[2] if direction > 0 else LO[2]
    k = np.arange(run.t.size)
    expected = np.sign(limit) * np.minimum(k * RATE[2] * DT, abs(limit))
    np.testing.assert_allclose(run.pos[:, 0, 2], expected, rtol=0, atol=1e-12)
    assert run.pos[-1, 0, 2] == limit
    assert np.all(run.kind[:, 0, 2] == KIND_HARD_OVER)


def test_effective_aileron_hard_over() -> None:
    f = Fault("aileron", "hard_over", 0.0, direction=1)
    run = simulate([[f]], const([0.0, 0.0, 0.0, 0.0, 0.5]), 0.5)
    assert run.pos[-1, 0, 0] == HI[0] and run.pos[-1, 0, 1] == LO[1]
    assert effective(run.pos[-1, 0])[0] == pytest.approx(15 * DEG)


@pytest.mark.parametrize("k", [0.0, 0.3, 0.8, 1.0])
def test_loss_of_effectiveness_steady_state(k: float) -> None:
    c = np.array([8 * DEG, -6 * DEG, 12 * DEG, -20 * DEG, 0.5])
    f = Fault("aileron", "loss_of_effectiveness", 0.0, effectiveness=k)
    g = Fault("elevator_right", "loss_of_effectiveness", 0.0, effectiveness=k)
    run = simulate([[f, g]], const(c), 2.0)
    expected = np.array([k * c[0], k * c[1], c[2], k * c[3], c[4]])
    np.testing.assert_allclose(run.pos[-1, 0, :4], expected[:4], atol=1e-9)
    assert list(run.kind[-1, 0]) == [
        KIND_LOSS_OF_EFFECTIVENESS,
        KIND_LOSS_OF_EFFECTIVENESS,
        0,
        KIND_LOSS_OF_EFFECTIVENESS,
    ]


def test_bias_steady_state_and_saturation() -> None:
    b = 4 * DEG
    c = np.array([2 * DEG, 13 * DEG, -3 * DEG, -3 * DEG, 0.5])
    faults = [Fault("aileron", "bias", 0.0, bias=b), Fault("elevator", "bias", 0.0, bias=-b)]
    run = simulate([faults], const(c), 2.0)
    # Left aileron +b, right aileron -b (effective aileron + b), elevators -b.
    expected = np.clip(c + np.array([b, -b, -b, -b, 0.0]), LO, HI)
    np.testing.assert_allclose(run.pos[-1, 0, :4], expected[:4], atol=1e-9)
    a, e = effective(run.pos[-1, 0])
    assert e == pytest.approx(-3 * DEG - b)
    # Saturation: command beyond the limit is saturated, then biased, then saturated again.
    c2 = np.array([40 * DEG, 0.0, 0.0, 0.0, 0.5])
    run2 = simulate([[Fault("aileron_left", "bias", 0.0, bias=-b)]], const(c2), 2.0)
    assert run2.pos[-1, 0, 0] == pytest.approx(HI[0] - b, abs=1e-9)
    run3 = simulate([[Fault("aileron_left", "bias", 0.0, bias=b)]], const(c2), 2.0)
    assert run3.pos[-1, 0, 0] == pytest.approx(HI[0], abs=1e-12)
    assert a == pytest.approx(0.5 * (2 * DEG + b - (13 * DEG - b)))


@pytest.mark.parametrize(
    "fault",
    [
        Fault("aileron_left", "lock_in_place", 1.0, 2.0),
        Fault("aileron_left", "lock_in_place", 1.0, 2.0, position=-12 * DEG),
        Fault("aileron_left", "floating", 1.0, 2.0, amplitude=10 * DEG),
        Fault("aileron_left", "hard_over", 1.0, 2.0),
        Fault("aileron_left", "loss_of_effectiveness", 1.0, 2.0, effectiveness=0.0),
        Fault("aileron_left", "bias", 1.0, 2.0, bias=-8 * DEG),
    ],
)
def test_fault_clears_at_end_of_window(fault: Fault) -> None:
    c = np.array([6 * DEG, 0.0, 0.0, 0.0, 0.5])
    # Zero command until the onset, then c: a lock at onset then holds 0, not c.
    run = simulate([[fault]], lambda t: c if t >= 1.0 else 0.0 * c, 4.0)
    assert np.all(run.kind[100:200, 0, 0] == fault.code)
    assert not run.kind[:100, 0, 0].any() and not run.kind[200:, 0, 0].any()
    assert abs(run.pos[200, 0, 0] - c[0]) > 1 * DEG  # the fault had displaced the surface
    np.testing.assert_allclose(run.pos[-1, 0, 0], c[0], atol=1e-9)
    # After the window, the servo acts as a healthy servo starting from where it was.
    ref = simulate([[]], const(c), 2.0, pos0=run.pos[200])
    np.testing.assert_array_equal(run.pos[200:, 0, 0], ref.pos[:, 0, 0])


def test_later_starting_fault_wins() -> None:
    faults = [
        Fault("elevator_left", "bias", 0.0, bias=5 * DEG),
        Fault("elevator_left", "lock_in_place", 1.0, 2.0, position=-7 * DEG),
    ]
    run = simulate([faults], const([0.0, 0.0, 2 * DEG, 0.0, 0.5]), 3.0)
    assert run.pos[100, 0, 2] == pytest.approx(7 * DEG, abs=1e-6)
    assert run.pos[200, 0, 2] == pytest.approx(-7 * DEG, abs=1e-6)
    assert run.pos[-1, 0, 2] == pytest.approx(7 * DEG, abs=1e-6)
    assert run.kind[150, 0, 2] == KIND_LOCK_IN_PLACE and run.kind[250, 0, 2] == KIND_BIAS


# ------------------------------------------------------------------------------------------
# Floating
# ------------------------------------------------------------------------------------------


def test_floating_independent_of_command_and_within_limits() -> None:
    f = Fault("elevator_left", "floating", 0.0, amplitude=math.pi / 2, bandwidth=2.0)
    a = simulate([[f]], const([0.0, 0.0, 0.0, 0.0, 0.5]), 20.0, seed=11)
    b = simulate([[f]], wild_command, 20.0, seed=11)
    np.testing.assert_array_equal(a.pos[:, 0, 2], b.pos[:, 0, 2])
    assert np.all(a.pos[:, 0, 2] >= LO[2]) and np.all(a.pos[:, 0, 2] <= HI[2])
    # The target saturates at the travel limits; the lagged surface comes within 0.1 deg.
    assert a.pos[:, 0, 2].max() > HI[2] - 0.1 * DEG and a.pos[:, 0, 2].min() < LO[2] + 0.1 * DEG
    assert np.all(a.kind[:, 0, 2] == KIND_FLOATING)


def test_floating_target_has_requested_std() -> None:
    # Ideal servo (no lag, no rate limit): the surface *is* the target, std = amplitude.
    amp, bw, n = 3 * DEG, 0.5, 200
    f = Fault("aileron_right", "floating", 0.0, amplitude=amp, bandwidth=bw)
    ideal = (np.zeros(5), np.full(5, np.inf), LO, HI)
    run = simulate([[f]] * n, const([0.0] * 4 + [0.5]), 100.0, seed=1, arrays=ideal)
    x = run.pos[1:, :, 1]
    # 200 x 100 s at 0.32 s correlation time: relative std error ~0.3 %; allow 3 %.
    assert x.std() == pytest.approx(amp, rel=0.03)
    assert abs(x.mean()) < 0.03 * amp
    # Lag-1 autocorrelation of the OU target: exp(-2 pi f dt).
    rho = np.mean(x[1:] * x[:-1]) / np.mean(x * x)
    assert rho == pytest.approx(math.exp(-2 * math.pi * bw * DT), abs=0.003)


def test_floating_through_servo_std() -> None:
    # Default servo, small amplitude (never rate- or travel-limited). Oracle: the stationary
    # variance of an AR(1) process (coefficient a) through the ZOH first-order lag
    # (pole b): var = A^2 (1 - b) / (1 + b) * (1 + a b) / (1 - a b).
    amp, bw, n = 1 * DEG, 0.5, 200
    f = Fault("aileron_left", "floating", 0.0, amplitude=amp, bandwidth=bw)
    run = simulate([[f]] * n, const([0.0] * 4 + [0.5]), 100.0, seed=2)
    x = run.pos[101:, :, 0]
    a = math.exp(-2 * math.pi * bw * DT)
    b = math.exp(-DT / TAU[0])
    expected = amp * math.sqrt((1 - b) / (1 + b) * (1 + a * b) / (1 - a * b))
    assert x.std() == pytest.approx(expected, rel=0.03)
    assert expected < amp


def test_effective_floating_moves_sides_together() -> None:
    faults = [
        Fault("aileron", "floating", 0.0, 5.0, amplitude=5 * DEG),
        Fault("elevator", "floating", 0.0, 5.0, amplitude=5 * DEG),
    ]
    run = simulate([faults], wild_command, 5.0, seed=3)
    left_a, right_a = run.pos[:, 0, 0], run.pos[:, 0, 1]
    np.testing.assert_allclose(left_a, -right_a, atol=1e-15)
    np.testing.assert_allclose(run.pos[:, 0, 2], run.pos[:, 0, 3], atol=1e-15)
    assert np.ptp(left_a) > 2 * DEG
    # The aileron and elevator faults have their own processes.
    assert np.corrcoef(left_a, run.pos[:, 0, 2])[0, 1] < 0.9


def test_floating_noise_consumption_and_restart() -> None:
    f = Fault("elevator", "floating", 0.0, 1.0, amplitude=2 * DEG)
    g = Fault("aileron_left", "bias", 0.0)
    table = compile_fault_batch([[g, f]], M)  # rows: 0 bias (fault 0), 1-2 floating (fault 1)
    tau, rate, lo, hi = PARAMS.arrays()

    def one_step(noise: NDArray[np.float64], t: float, fstate: NDArray[np.float64]) -> NDArray:
        pos = np.zeros((1, 5))
        actuator_step(
            pos,
            np.zeros((1, 5)),
            np.array([t]),
            DT,
            tau,
            rate,
            lo,
            hi,
            table,
            fstate,
            noise,
            np.zeros((1, 4), np.int64),
        )
        return pos

    base = np.zeros((1, M))
    base[0, 1] = 1.5
    other = np.full((1, M), 9.0)
    other[0, 1] = 1.5
    # Only noise[:, 1] (fault index 1, floating) is consumed; the rest is ignored.
    fs1, fs2 = allocate_fault_state(1, M), allocate_fault_state(1, M)
    np.testing.assert_array_equal(one_step(base, 0.0, fs1), one_step(other, 0.0, fs2))
    # First active step: the process starts from the draw itself (stationary law).
    assert fs1[0, 1, FS_FLOAT_X] == 1.5 and fs1[0, 1, FS_FLOAT_STARTED] == 1.0
    # Next step: exact AR(1) update, once per fault (not once per row).
    nxt = base.copy()
    nxt[0, 1] = -0.5
    one_step(nxt, DT, fs1)
    a = math.exp(-2 * math.pi * 0.5 * DT)
    assert fs1[0, 1, FS_FLOAT_X] == pytest.approx(a * 1.5 + math.sqrt(1 - a * a) * -0.5)
    # Outside the window the process is reset, so the next window starts afresh.
    one_step(base, 1.5, fs1)
    assert fs1[0, 1, FS_FLOAT_STARTED] == 0.0 and fs1[0, 0, FS_LOCK_LATCHED] == 0.0
