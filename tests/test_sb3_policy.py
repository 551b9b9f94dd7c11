"""``agents.SB3Policy``: the saved directory round-trips into a deterministic Controller.

A policy directory comes from a tiny real run of ``scripts/train.py`` (one PPO update, a
few seconds: no learning is asked of it here; ``tests/test_train.py`` checks learning).
The normalisation and the residual composition are checked against formulas written out
here (frozen ``(obs - mean) / sqrt(var + eps)`` clipped to +/-10; PID + scale * a), not
against the controller's own output.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import fly_episode

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.running_mean_std import RunningMeanStd

import uasfault_env
from agents.base import Controller
from agents.gate import FaultGate
from agents.pid import PIDAutopilot
from agents.sb3_policy import SB3Policy
from detectors.wrappers import UKFBankObservation

ROOT = Path(__file__).resolve().parents[1]
#: The shipped policies with the detector: the recommended one (GSXUE's seed chosen on
#: validation under the exclusive aileron gate) first, then the earlier ones.
SHIPPED_WITH_DETECTOR = tuple(ROOT / "agents" / "policies" / name for name in (
    "ppo_aileron_gated_ftpid", "ppo_kind_gated_ftpid", "ppo_gated_ftpid",
    "ppo_residual_ftpid"))
SHIPPED = SHIPPED_WITH_DETECTOR[0]


def _train(out: Path, *extra: str) -> Path:
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "--algo", "ppo",
           "--num-envs", "2", "--timesteps", "256", "--episode-seconds", "5",
           "--faults", "none", "--set", "n_steps=128", "--checkpoint-every", "0",
           "--no-progress", "--out", str(out), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def residual_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train(tmp_path_factory.mktemp("residual"), "--detector", "--action", "residual")


@pytest.fixture(scope="module")
def direct_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train(tmp_path_factory.mktemp("direct"), "--no-detector", "--action", "direct")


def _observations(detector: bool, steps: int = 60, seed: int = 3) -> list[np.ndarray]:
    """Observations of a PID flight with a fault (inputs for the policies)."""
    env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0",
                                                    faults="paper-lock-in-place")
    if detector:
        env = UKFBankObservation(env)
    pid = PIDAutopilot()
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(pid.act(obs, info))
        out.append(obs)
        assert not terminated
    return out


def test_load_reads_the_config_and_is_a_controller(residual_dir: Path) -> None:
    policy = SB3Policy.load(residual_dir)
    config = json.loads((residual_dir / "config.json").read_text())
    assert isinstance(policy, Controller)
    assert (policy.algo, policy.detector, policy.action) == ("ppo", True, "residual")
    assert policy.residual_scale == config["env"]["residual_scale"] == 0.3
    assert policy.observation_size == 26 and policy.action_mode == "effective"
    assert policy.normalizer.training is False
    # A path to the model.zip inside the directory works too.
    assert SB3Policy.load(residual_dir / "model.zip").observation_size == 26


def test_normalisation_is_the_frozen_training_statistics(residual_dir: Path) -> None:
    policy = SB3Policy.load(residual_dir)
    rms = policy.normalizer.obs_rms
    assert isinstance(rms, RunningMeanStd)
    for obs in _observations(detector=True)[::10]:
        expected = np.clip((obs - rms.mean) / np.sqrt(rms.var + 1e-8), -10.0, 10.0)
        np.testing.assert_allclose(policy.normalize(obs), expected, rtol=1e-6, atol=1e-6)
    before = rms.mean.copy()
    policy.act(obs, {})
    np.testing.assert_array_equal(rms.mean, before)  # acting does not update statistics


def test_round_trip_gives_deterministic_actions(residual_dir: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(residual_dir, copy)
    a, b = SB3Policy.load(residual_dir), SB3Policy.load(copy)
    observations = _observations(detector=True)
    runs = []
    for policy in (a, b, a):  # a twice: reset() really restarts the episode
        policy.reset(seed=0)
        runs.append(np.array([policy.act(obs, {}) for obs in observations]))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
    assert runs[0].dtype == np.float32 and runs[0].shape == (len(observations), 3)
    assert np.all(np.abs(runs[0]) <= 1.0)
    # Deterministic: the network's action is its mean, as SB3's deterministic predict
    # (torch) computes it, within float32 rounding (agents.actor).
    norm = a.normalize(observations[5])[np.newaxis]
    mean, _ = a.model.predict(norm, deterministic=True)
    np.testing.assert_allclose(a.policy_action(observations[5]), mean[0], rtol=0, atol=1e-5)


def test_residual_composes_with_its_own_pid(residual_dir: Path) -> None:
    policy = SB3Policy.load(residual_dir)
    pid = PIDAutopilot()
    policy.reset()
    for obs in _observations(detector=True):
        expected = np.clip(pid.act(obs, {}) + 0.3 * np.clip(policy.policy_action(obs), -1, 1),
                           -1.0, 1.0)
        np.testing.assert_allclose(policy.act(obs, {}), expected, rtol=0, atol=1e-6)


def test_per_channel_residual_scale_is_read_from_the_config(residual_dir: Path,
                                                             tmp_path: Path) -> None:
    """A config whose ``residual_scale`` lists three numbers (aileron, elevator, throttle)
    scales each channel of the residual by its own."""
    copy = tmp_path / "per_channel"
    shutil.copytree(residual_dir, copy)
    config = json.loads((copy / "config.json").read_text())
    config["env"]["residual_scale"] = [0.1, 0.2, 1.0]
    (copy / "config.json").write_text(json.dumps(config))
    policy = SB3Policy.load(copy)
    assert policy.residual_scale == (0.1, 0.2, 1.0)
    pid = PIDAutopilot()
    policy.reset()
    scale = np.array([0.1, 0.2, 1.0])
    for obs in _observations(detector=True)[::10]:
        expected = np.clip(pid.act(obs, {}) + scale * np.clip(policy.policy_action(obs), -1, 1),
                           -1.0, 1.0)
        np.testing.assert_allclose(policy.act(obs, {}), expected, rtol=0, atol=1e-6)
    config["env"]["residual_scale"] = [0.1, 0.2]
    (copy / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="residual_scale"):
        SB3Policy.load(copy)


def _with_env(residual_dir: Path, copy: Path, **env: Any) -> dict[str, Any]:
    """Copy the residual policy to ``copy`` with ``env`` entries set in its config; the
    config written."""
    shutil.copytree(residual_dir, copy)
    config: dict[str, Any] = json.loads((copy / "config.json").read_text())
    config["env"].update(env)
    (copy / "config.json").write_text(json.dumps(config))
    return config


def test_fault_gate_is_read_from_the_config(residual_dir: Path, tmp_path: Path) -> None:
    """A config with ``gate: true``: the policy acts as its PID base alone while the
    observation's detector flags are down, and adds the residual while one is up."""
    copy = tmp_path / "gated"
    config = _with_env(residual_dir, copy, gate=True)
    policy = SB3Policy.load(copy)
    assert policy.gate == FaultGate() and SB3Policy.load(residual_dir).gate is None
    pid = PIDAutopilot()
    policy.reset()
    flags = [-2, -1]  # aileron_fault, elevator_fault: the observation's last two entries
    seen = set()
    for k, obs in enumerate(_observations(detector=True)):
        obs[flags] = (0.0, 1.0) if k % 3 == 0 else (0.0, 0.0)  # the elevator flagged now and then
        flagged = bool(obs[flags].any())
        res = 0.3 * np.clip(policy.policy_action(obs), -1, 1) if flagged else 0.0
        np.testing.assert_allclose(policy.act(obs, {}), np.clip(pid.act(obs, {}) + res, -1, 1),
                                   rtol=0, atol=1e-6)
        seen.add(flagged)
    assert seen == {False, True}
    batch = policy.batch(2)
    obs = np.stack(_observations(detector=True)[-2:])
    obs[0, flags] = 0.0
    obs[1, flags] = [1.0, 0.0]
    out = batch.act(obs, {})  # a fresh batch: its base takes over on these observations
    fresh = PIDAutopilot().batch(2).act(obs, {})
    np.testing.assert_array_equal(out[0], fresh[0].astype(np.float32))  # gate closed
    np.testing.assert_allclose(
        out[1], np.clip(fresh[1] + 0.3 * np.clip(policy.policy_action(obs[1]), -1, 1), -1, 1),
        rtol=0, atol=1e-5)  # gate open
    config["env"]["gate"] = "yes"
    (copy / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="gate"):
        SB3Policy.load(copy)


def test_gate_kinds_are_read_from_the_config(residual_dir: Path, tmp_path: Path) -> None:
    """A config with ``gate_kinds: ["hard_over"]``: with the elevator flagged, the policy
    adds its residual while the detector's info names a hard-over or no kind yet, and flies
    its base alone once it names a bias; alone and batched."""
    copy = tmp_path / "kind-gated"
    config = _with_env(residual_dir, copy, gate=True, gate_kinds=["hard_over"])
    policy = SB3Policy.load(copy)
    assert policy.gate == FaultGate(kinds=("hard_over",))
    obs = _observations(detector=True)[-1]
    obs[[-2, -1]] = (0.0, 1.0)  # the elevator flagged
    for named, opens in (("none", True), ("hard_over", True), ("bias", False)):
        info = {"detector": {"fault_kind": {"aileron": "none", "elevator": named}}}
        pid = PIDAutopilot()
        res = 0.3 * np.clip(policy.policy_action(obs), -1, 1) if opens else 0.0
        policy.reset()
        np.testing.assert_allclose(policy.act(obs, info), np.clip(pid.act(obs, {}) + res, -1, 1),
                                   rtol=0, atol=1e-6, err_msg=named)
    batch = policy.batch(3)
    rows = np.stack([obs] * 3)
    info = {"detector": {"fault_kind": {"aileron": np.array(["none"] * 3, dtype=object),
                                        "elevator": np.array(["none", "hard_over", "bias"],
                                                             dtype=object)}}}
    out = batch.act(rows, info)
    fresh = PIDAutopilot().batch(3).act(rows, info)
    np.testing.assert_array_equal(out[2], fresh[2].astype(np.float32))  # shut on the bias
    scaled = np.clip(fresh[:2] + 0.3 * np.clip(policy.policy_action(obs), -1, 1), -1, 1)
    np.testing.assert_allclose(out[:2], scaled, rtol=0, atol=1e-5)
    config["env"].update(gate=False)
    (copy / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="gate_kinds"):
        SB3Policy.load(copy)


@pytest.mark.parametrize("exclusive", [False, True])
def test_gate_surfaces_are_read_from_the_config(residual_dir: Path, tmp_path: Path,
                                                exclusive: bool) -> None:
    """A config with ``gate_surfaces: ["aileron"]``: the residual acts while the aileron is
    flagged, and the base flies alone while only the elevator is, and with
    ``gate_exclusive: true`` also while both are; alone and batched."""
    copy = tmp_path / "surface-gated"
    config = _with_env(residual_dir, copy, gate=True, gate_surfaces=["aileron"],
                       gate_exclusive=exclusive)
    policy = SB3Policy.load(copy)
    assert policy.gate == FaultGate(surfaces=("aileron",), exclusive=exclusive)
    obs = _observations(detector=True)[-1]
    rows = []
    for flags, opens in (((1.0, 0.0), True), ((0.0, 1.0), False),
                         ((1.0, 1.0), not exclusive)):
        obs[[-2, -1]] = flags  # the aileron's and the elevator's flags
        rows.append(obs.copy())
        res = 0.3 * np.clip(policy.policy_action(obs), -1, 1) if opens else 0.0
        policy.reset()
        np.testing.assert_allclose(policy.act(obs, {}),
                                   np.clip(PIDAutopilot().act(obs, {}) + res, -1, 1),
                                   rtol=0, atol=1e-6, err_msg=str(flags))
    batch, stacked = policy.batch(3), np.stack(rows)
    out = batch.act(stacked, {})
    fresh = PIDAutopilot().batch(3).act(stacked, {})
    shut = [1, 2] if exclusive else [1]
    np.testing.assert_array_equal(out[shut], fresh[shut].astype(np.float32))
    scaled = np.clip(fresh + 0.3 * np.clip(policy.actor(np.asarray(
        policy.normalizer.normalize_obs(stacked))), -1, 1), -1, 1)
    opened = [0] if exclusive else [0, 2]
    np.testing.assert_allclose(out[opened], scaled[opened], rtol=0, atol=1e-5)
    config["env"].update(gate_surfaces=["rudder"])
    (copy / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="gate_surfaces"):
        SB3Policy.load(copy)


@pytest.mark.slow
def test_direct_policy_is_the_network_action(direct_dir: Path) -> None:
    policy = SB3Policy.load(direct_dir)
    assert (policy.detector, policy.action, policy.residual_scale) == (False, "direct", None)
    for obs in _observations(detector=False)[::15]:
        np.testing.assert_array_equal(policy.act(obs, {}),
                                      np.clip(policy.policy_action(obs), -1, 1))


@pytest.mark.slow
def test_wrong_observation_size_is_refused(residual_dir: Path, direct_dir: Path) -> None:
    with_detector, without = SB3Policy.load(residual_dir), SB3Policy.load(direct_dir)
    plain = _observations(detector=False, steps=1)[0]
    detected = _observations(detector=True, steps=1)[0]
    with pytest.raises(ValueError, match=r"shape \(26,\).*trained with the detector"):
        with_detector.act(plain, {})
    with pytest.raises(ValueError, match=r"shape \(18,\).*without the detector"):
        without.act(detected, {})
    with pytest.raises(ValueError, match="shape"):
        with_detector.act(detected[np.newaxis], {})


def test_missing_files_raise_file_not_found(residual_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no policy directory"):
        SB3Policy.load(tmp_path / "nowhere")
    partial = tmp_path / "partial"
    shutil.copytree(residual_dir, partial)
    (partial / "vecnormalize.pkl").unlink()
    with pytest.raises(FileNotFoundError, match=r"vecnormalize\.pkl"):
        SB3Policy.load(partial)


def test_inconsistent_config_is_refused(residual_dir: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    shutil.copytree(residual_dir, bad)
    config = json.loads((bad / "config.json").read_text())
    config["observation_size"] = 18
    (bad / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="does not match config observation_size 18"):
        SB3Policy.load(bad)
    config["format"] = 99
    (bad / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="unknown format"):
        SB3Policy.load(bad)
    config = json.loads((residual_dir / "config.json").read_text())
    config["env"]["base"] = "lqr"
    (bad / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="base must be one of"):
        SB3Policy.load(bad)
    config["env"].update(base="ftpid", detector=False)
    (bad / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="needs the detector"):
        SB3Policy.load(bad)


needs_shipped = pytest.mark.skipif(
    not all((p / "config.json").is_file() for p in SHIPPED_WITH_DETECTOR),
    reason="no shipped policy in agents/policies/")
shipped = pytest.mark.parametrize("path", SHIPPED_WITH_DETECTOR, ids=lambda p: p.name)


def _fly(controller: Controller, faults: Any, detector: bool,
         steps: int = 10_000) -> tuple[bool, dict[str, Any]]:
    """Fly 100 s (default) from seed 0; (terminated, last info)."""
    env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0", faults=faults)
    if detector:
        env = UKFBankObservation(env)
    flight = fly_episode(env, controller, seed=0, steps=steps)
    return flight.terminated, flight.info


@pytest.mark.slow
@needs_shipped
@shipped
def test_shipped_policy_survives_a_stuck_elevator_that_kills_the_pid(path: Path) -> None:
    """The effective elevator locked at +2 deg from 10 s: the fault-blind PID dives into the
    ground; the shipped policy (with the detector) flies the 100 s."""
    faults = [uasfault_env.Fault("elevator", "lock_in_place", 10.0, position=np.radians(2.0))]
    crashed, info = _fly(PIDAutopilot(), faults, detector=False)
    assert crashed and info["termination"] == "ground"
    policy = SB3Policy.load(path)
    assert policy.detector
    crashed, info = _fly(policy, faults, detector=True)
    assert not crashed, f"terminated at {info['time']:.2f} s: {info['termination']}"


@needs_shipped
@shipped
def test_shipped_policy_is_small_and_documents_its_training(path: Path) -> None:
    size = sum(f.stat().st_size for f in path.iterdir() if f.is_file())
    assert size < 2 * 1024 * 1024
    config = json.loads((path / "config.json").read_text())
    assert config["wall_time_s"] < 30 * 60  # trained in under 30 minutes on 2 cores
    assert config["command_line"].startswith("python scripts/train.py")
    assert {"versions", "seed", "hyperparameters"} <= set(config)


@needs_shipped
def test_recommended_policy_was_chosen_on_validation() -> None:
    """The recommended policy's seed was chosen on the validation suite by
    scripts/ship_policy.py, its campaign's five seeds and its own figures on record."""
    config = json.loads((SHIPPED / "config.json").read_text())
    selection = config["selection"]
    assert selection["suite"] == "validation" and selection["seed"] == config["seed"]
    report = selection["campaign_report"]["all"]["survival_rate_recoverable"]
    assert len(report["values"]) == 5
    assert selection["figures"]["all"]["survival_rate_recoverable"] == max(report["values"])
    # ... and ranks first by ship_policy.py's rule against the earlier gated policies.
    def rank(path: Path) -> tuple[float, float]:
        figures = json.loads((path / "config.json").read_text())["selection"]["figures"]["all"]
        return (-figures["survival_rate_recoverable"], figures["paired_tracking_difference"])

    assert rank(SHIPPED) < rank(SHIPPED_WITH_DETECTOR[1]) < rank(SHIPPED_WITH_DETECTOR[2])


@pytest.mark.slow
@needs_shipped
def test_recommended_policy_hands_a_second_elevator_hard_over_to_the_ftpid(
        tmp_path: Path) -> None:
    """The `test` suite's right aileron hard over at 10 s, then the right elevator at 15 s,
    in moderate turbulence with the plant 10 % off: the FTPID flies it to the end, and so
    does the recommended policy, whose exclusive gate hands the flight back to the FTPID
    once the elevator is flagged; the same policy with the gate left open through the
    elevator's fault loses it (its angle of attack leaves the envelope at 74 s)."""
    from agents.evaluation import fly
    from agents.ftpid import FaultTolerantPID
    from agents.suites import load_suite

    (scenario,) = [s for s in load_suite("test") if s.name.startswith(
        "aileron_right:hard_over:up@10s+elevator_right:hard_over:up@15s|moderate")]
    assert fly(FaultTolerantPID(), scenario)["survived"]
    policy = SB3Policy.load(SHIPPED)
    assert policy.gate == FaultGate(("hard_over", "lock_in_place"), ("aileron",), True)
    assert fly(policy, scenario)["survived"]
    open_gate = tmp_path / "open"
    _with_env(SHIPPED, open_gate, gate_exclusive=False)
    result = fly(SB3Policy.load(open_gate), scenario)
    assert not result["survived"]


@pytest.mark.slow
@needs_shipped
@shipped
def test_shipped_policy_flies_the_nominal_cruise(path: Path) -> None:
    policy = SB3Policy.load(path)
    env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0", faults="none")
    if policy.detector:
        env = UKFBankObservation(env)
    obs, info = env.reset(seed=0)
    policy.reset(seed=0)
    worst = np.zeros(3)
    for _ in range(10_000):  # the paper's 100 s
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        assert not terminated, info["termination"]
        ts, ref = info["true_state"], info["references"]
        worst = np.maximum(worst, [abs(ts["airspeed"] - ref["airspeed"]),
                                   abs(-ts["down"] - ref["altitude"]),
                                   abs(ts["phi"] - ref["roll"])])
    assert truncated
    # Bounds of a held cruise: 2 m/s, 10 m, 10 deg.
    assert worst[0] < 2.0 and worst[1] < 10.0 and worst[2] < np.radians(10.0), worst


def test_a_policy_flies_the_sensor_suite_it_was_trained_on(residual_dir: Path,
                                                           tmp_path: Path) -> None:
    """The config records the suite (absent: the paper's); another suite's observation is
    refused naming the suite, and the evaluation refuses to fly it on another suite."""
    from agents.evaluation import make_factory

    policy = SB3Policy.load(residual_dir)
    assert policy.sensors == "paper"
    with pytest.raises(ValueError, match=r"reads the sensor suite 'paper', but the flight "
                                         r"flies 'small-uas'"):
        make_factory(f"sb3:{residual_dir}", "small-uas")
    small = gym.make("UASFault-v1", faults="none")
    obs, info = small.reset(seed=0)
    with pytest.raises(ValueError, match=r"on the sensor suite 'paper'; got \(23,\)"):
        policy.act(obs, info)
    _with_env(residual_dir, tmp_path / "other", sensors="noisy")
    with pytest.raises(ValueError, match=r"config sensors: unknown preset 'noisy'"):
        SB3Policy.load(tmp_path / "other")
