"""Batched controllers and suites flown on the vector env equal the per-env path.

The reference is the per-env path itself (``agents.evaluation.evaluate``, one
``gym.make`` env and one controller per flight, unchanged by the batched code): every
result dict and every action must be equal, bit for bit. The network of the SB3 policies
is checked against SB3's own ``predict`` (torch) within float32 rounding.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents.evaluation import evaluate
from agents.ftpid import BatchFaultTolerantPID, FaultTolerantPID, MissingDetectorError
from agents.pid import PIDAutopilot
from agents.suites import Scenario, make_scenario
from agents.vector_evaluation import evaluate_batched
from detectors import DecisionParams, UKFBankObservation, UKFBankVectorObservation
from uasfault_env.faults import Fault

DEG = math.pi / 180.0
ROOT = Path(__file__).resolve().parents[1]
POLICIES = ROOT / "agents" / "policies"
ON = DecisionParams().warmup + 1.0  #: s, a fault onset just after the detector arms


def _scenarios(duration: float) -> list[Scenario]:
    """Flights through every reconfiguration of the fault-tolerant PID: elevator lost
    (throttle holds altitude), loss of effectiveness, bias, a crash, the unloading bank,
    both conditions."""
    return [
        make_scenario((Fault("elevator", "lock_in_place", ON, position=2 * DEG),), 21,
                      duration, "none", name="elevator-lock"),
        make_scenario((Fault("elevator", "loss_of_effectiveness", ON, effectiveness=0.3),
                       Fault("aileron", "bias", ON + 1.0, bias=-3 * DEG)), 22, duration,
                      "moderate", name="loe-and-bias", plant_uncertainty=0.1),
        make_scenario((Fault("aileron", "hard_over", ON, direction=1),), 23, duration,
                      "moderate", name="aileron-hard-over", plant_uncertainty=0.1),
        make_scenario((Fault("elevator_left", "floating", ON, amplitude=5 * DEG,
                             bandwidth=0.5),), 24, duration, "none", name="floating-left"),
        make_scenario((), 25, duration, "moderate", name="nominal", plant_uncertainty=0.1),
        make_scenario((Fault("elevator", "hard_over", ON, direction=-1),), 26, duration,
                      "moderate", name="elevator-nose-up", plant_uncertainty=0.1),
    ]


def _per_env_actions(controller: FaultTolerantPID, scenario: Scenario,
                     steps: int) -> np.ndarray:
    env = UKFBankObservation(gym.make(
        "UASFault-v0", faults=list(scenario.faults), wind=scenario.turbulence,
        plant_uncertainty=scenario.plant_uncertainty or None, duration=scenario.duration))
    obs, info = env.reset(seed=scenario.seed)
    controller.reset(seed=scenario.seed)
    actions = []
    for _ in range(steps):
        action = controller.act(obs, info)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return np.array(actions)


@pytest.mark.slow
def test_batched_ftpid_acts_as_one_ftpid_per_environment() -> None:
    """Every action of every step, bit for bit, through each reconfiguration."""
    suite = [s for s in _scenarios(ON + 8.0) if s.plant_uncertainty == 0.1]
    steps = round((ON + 8.0) / 0.01)
    envs = UKFBankVectorObservation(gym.make_vec(
        "UASFault-v0", num_envs=len(suite), faults=[list(s.faults) for s in suite],
        wind=[s.turbulence for s in suite], plant_uncertainty=0.1, duration=ON + 8.0))
    batch = FaultTolerantPID().batch(len(suite))
    obs, info = envs.reset(seed=[s.seed for s in suite])
    batch.reset()
    actions = []
    modes = set()
    unloaded = np.zeros(len(suite), dtype=np.bool_)
    for _ in range(steps):
        action = batch.act(obs, info)
        actions.append(action)
        modes |= {int(m) for m in batch._mode.ravel()}
        unloaded |= batch._unload_side != 0.0
        obs, _, _, _, info = envs.step(action)
    assert {0, 1, 3} <= modes  # healthy, bias and lost beliefs are all exercised
    assert unloaded[[s.name for s in suite].index("elevator-nose-up")]
    for i, scenario in enumerate(suite):
        single = _per_env_actions(FaultTolerantPID(), scenario, steps)
        np.testing.assert_array_equal(np.array(actions)[:len(single), i], single)


def test_batched_ftpid_through_every_belief_on_scripted_detector_outputs() -> None:
    """Bias, loss of effectiveness and lost, entered and left in every order (the
    detector's verdicts scripted per environment, segments of 0.3-1.5 s), on observations
    about the trim with noise: every action equal to N single controllers'."""
    n, steps, dt = 6, 800, 0.01
    rng = np.random.default_rng(7)
    env = gym.make("UASFault-v0", faults="none")
    trim_obs, _ = env.reset(seed=0)
    kinds = np.array(["none", "bias", "loss_of_effectiveness", "lock_in_place", "hard_over",
                      "floating"], dtype=object)
    script = {}
    for a in ("aileron", "elevator"):
        segment = rng.integers(30, 150, size=(n, steps)).cumsum(axis=1)
        draws = rng.integers(len(kinds), size=(n, steps))
        index = np.array([np.searchsorted(segment[i], np.arange(steps), side="right")
                          for i in range(n)])
        script[a] = np.take_along_axis(draws, index, axis=1)
    singles = [FaultTolerantPID() for _ in range(n)]
    batch = FaultTolerantPID().batch(n)
    batch.reset()
    modes = set()
    for k in range(steps):
        obs = (trim_obs + rng.normal(scale=0.02, size=(n, trim_obs.size))).astype(np.float32)
        hat = {a: rng.normal(scale=0.05, size=n) for a in ("aileron", "elevator")}
        healthy = {a: hat[a] * rng.uniform(0.2, 1.0, size=n) + rng.normal(scale=0.01, size=n)
                   for a in ("aileron", "elevator")}
        det = {"delta_calibrated": hat, "healthy": healthy,
               "fault": {a: script[a][:, k] > 0 for a in hat},
               "fault_kind": {a: kinds[script[a][:, k]] for a in hat}}
        got = batch.act(obs, {"time": np.full(n, k * dt), "detector": det})
        modes |= {int(m) for m in batch._mode.ravel()}
        for i, one in enumerate(singles):
            row = {key: {a: v[a][i] for a in v} for key, v in det.items()}
            np.testing.assert_array_equal(got[i], one.act(obs[i], {"time": k * dt,
                                                                   "detector": row}))
    assert modes == {0, 1, 2, 3}


@pytest.mark.slow
def test_suite_flown_batched_equals_per_env_pid_and_ftpid() -> None:
    suite = _scenarios(ON + 6.0)
    per_env = (evaluate(PIDAutopilot, suite, name="pid")
               + evaluate(FaultTolerantPID, suite, name="ftpid"))
    batched = evaluate_batched({"pid": PIDAutopilot, "ftpid": FaultTolerantPID}, suite,
                               batch=4)  # batch 4: several vector envs per condition
    assert batched == per_env
    assert {r["survived"] for r in per_env} == {True, False}
    assert {r["condition"] for r in per_env} == {"none/0%", "moderate/10%"}
    assert any(r["false_alarms"] is not None and r["detected"] for r in per_env)


@pytest.mark.slow
def test_suite_flown_batched_equals_per_env_with_the_shipped_policies() -> None:
    """The four controllers of scripts/evaluate.py, 16 s flights: identical results
    (survival, termination, tracking errors, effort, reward, detector figures)."""
    pytest.importorskip("stable_baselines3")
    from agents.sb3_policy import SB3Policy

    suite = _scenarios(ON + 5.0)
    specs = {"ftpid": FaultTolerantPID,
             "sb3": lambda: SB3Policy.load(POLICIES / "ppo_residual_ftpid"),
             "blind": lambda: SB3Policy.load(POLICIES / "ppo_residual_pid_blind")}
    per_env = [r for name, make in specs.items() for r in evaluate(make, suite, name=name)]
    batched = evaluate_batched(specs, suite)
    assert batched == per_env
    assert not all(r["survived"] for r in per_env)


@pytest.mark.slow
def test_sb3_network_in_numpy_is_sb3s_and_batch_invariant() -> None:
    pytest.importorskip("stable_baselines3")
    from agents.sb3_policy import SB3Policy

    policy = SB3Policy.load(POLICIES / "ppo_residual_ftpid")
    rng = np.random.default_rng(0)
    norm = rng.normal(size=(105, policy.observation_size)).astype(np.float32)
    whole = policy.actor(norm)
    reference, _ = policy.model.predict(norm, deterministic=True)  # torch, SB3's own
    np.testing.assert_allclose(whole, reference, rtol=0, atol=1e-5)
    for size in (1, 7, 64):
        parts = np.concatenate([policy.actor(norm[a:a + size])
                                for a in range(0, len(norm), size)])
        np.testing.assert_array_equal(parts, whole)


def test_batched_forms_reject_what_they_cannot_fly() -> None:
    with pytest.raises(ValueError, match="action_mode='effective' only"):
        FaultTolerantPID(action_mode="surfaces").batch(2)
    with pytest.raises(ValueError, match="lateral"):
        PIDAutopilot.preset("paper").batch(2)
    with pytest.raises(MissingDetectorError, match="UKFBankVectorObservation"):
        BatchFaultTolerantPID(2).act(np.zeros((2, 18)), {"time": np.zeros(2)})
    suite = _scenarios(ON + 2.0)[:1]  # its faults start within the flight
    with pytest.raises(ValueError, match="batch must be an int >= 1"):
        evaluate_batched({"pid": PIDAutopilot}, suite, batch=0)

    class NoBatch(PIDAutopilot):
        batch = None  # type: ignore[assignment]

    with pytest.raises(ValueError, match="NoBatch has no batched form"):
        evaluate_batched({"x": NoBatch}, suite)
    with pytest.raises(ValueError, match="needs the UKF-bank detector"):
        evaluate_batched({"ftpid": FaultTolerantPID}, suite, detector=False)
