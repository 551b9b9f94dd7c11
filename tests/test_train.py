"""Residual-on-PID actions and ``scripts/train.py``.

The residual wrappers are checked against the PID flying the plain environment (a zero
residual must reproduce it bit for bit) and the vector wrapper against the single one.
The training run (marked ``training``) checks the saved directory, its config, and that
PPO learns something measurable (see :func:`test_short_training_run_learns`).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import VectorWrapper

pytest.importorskip("stable_baselines3")

import torch

import uasfault_env
from agents.actor import MLPActor
from agents.ftpid import FaultTolerantPID, MissingDetectorError
from agents.gate import FaultGate
from agents.pid import PIDAutopilot
from agents.residual import (
    ResidualPIDAction,
    ResidualPIDVectorAction,
    compose,
)
from agents.sb3_policy import SB3Policy
from agents.sb3_vec import InfoRow, SB3VecEnv, _unbatch
from agents.suites import train_sampler
from detectors import DecisionParams, UKFBankObservation, UKFBankVectorObservation
from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import FaultSampler
from uasfault_env.task import TaskParams

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ROOT / "scripts" / "train.py"
# A stuck elevator and an aileron bias, 2 s and 1 s after the detector arms (its warm-up):
# the PID's loops saturate and integrate.
WARMUP = DecisionParams().warmup
FAULTS = [uasfault_env.Fault("elevator", "lock_in_place", start=WARMUP + 2.0, position=0.08),
          uasfault_env.Fault("aileron", "bias", start=WARMUP + 1.0, bias=0.05)]
STEPS = round(WARMUP / 0.01) + 600  #: 6 s of flight after the warm-up


def _run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(TRAIN), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


# --- residual wrappers ----------------------------------------------------------------
@pytest.mark.parametrize("detector", [False, True])
def test_zero_residual_reproduces_the_pid(detector: bool) -> None:
    def make() -> gym.Env[np.ndarray, np.ndarray]:
        env: gym.Env[np.ndarray, np.ndarray] = gym.make("UASFault-v0", faults=FAULTS)
        return UKFBankObservation(env) if detector else env

    residual = ResidualPIDAction(make(), residual_scale=0.3)
    plain, pid = make(), PIDAutopilot()
    obs_r, _ = residual.reset(seed=7)
    obs_p, info_p = plain.reset(seed=7)
    pid.reset(seed=7)
    for _ in range(STEPS):
        obs_r, rew_r, term_r, _, info_r = residual.step(np.zeros(3, dtype=np.float32))
        obs_p, rew_p, term_p, _, info_p = plain.step(pid.act(obs_p, info_p))
        np.testing.assert_array_equal(obs_r, obs_p)
        assert (rew_r, term_r) == (rew_p, term_p)
        np.testing.assert_array_equal(info_r["residual"]["action"], info_r["residual"]["pid"])
    assert info_p["faults"]["elevator_left"] == "lock_in_place"  # the faults did act


def test_zero_residual_on_ftpid_reproduces_the_ftpid() -> None:
    """With ``base="ftpid"`` a zero residual flies the FaultTolerantPID bit for bit, and it
    does reconfigure (the stuck elevator moves altitude to the throttle)."""
    residual = ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0", faults=FAULTS)),
                                 residual_scale=0.3, base="ftpid")
    plain = UKFBankObservation(gym.make("UASFault-v0", faults=FAULTS))
    ftpid = FaultTolerantPID()
    obs_r, _ = residual.reset(seed=7)
    obs_p, info_p = plain.reset(seed=7)
    ftpid.reset(seed=7)
    for _ in range(STEPS):
        obs_r, *_ = residual.step(np.zeros(3, dtype=np.float32))
        obs_p, _, _, _, info_p = plain.step(ftpid.act(obs_p, info_p))
        np.testing.assert_array_equal(obs_r, obs_p)
    assert ftpid.throttle_for_altitude
    assert isinstance(residual.pilot, FaultTolerantPID) and residual.pilot.throttle_for_altitude


def test_residual_on_ftpid_needs_the_detector() -> None:
    env = ResidualPIDAction(gym.make("UASFault-v0", faults="none"), base="ftpid")
    env.reset(seed=0)
    with pytest.raises(MissingDetectorError, match="UKFBankObservation"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="base must be one of"):
        ResidualPIDAction(gym.make("UASFault-v0"), base="lqr")
    with pytest.raises(ValueError, match="base must be one of"):
        ResidualPIDVectorAction(gym.make_vec("UASFault-v0", num_envs=2), base="lqr")


def test_residual_adds_the_scaled_policy_action_and_clips() -> None:
    pid = np.array([0.1, -0.9, 0.95], dtype=np.float32)
    out = compose(pid, np.array([1.0, -1.0, 3.0]), 0.3)  # the residual is clipped to 1
    np.testing.assert_allclose(out, [0.4, -1.0, 1.0], atol=1e-7)
    env = ResidualPIDAction(gym.make("UASFault-v0", faults="none"), residual_scale=0.5)
    obs, info = env.reset(seed=0)
    pid_a = PIDAutopilot().act(obs, info)
    _, _, _, _, info = env.step(np.array([0.2, -0.4, 0.0], dtype=np.float32))
    np.testing.assert_allclose(info["residual"]["action"],
                               np.clip(pid_a + 0.5 * np.array([0.2, -0.4, 0.0]), -1, 1),
                               atol=1e-6)
    np.testing.assert_allclose(info["actuators"]["aileron_cmd"],
                               info["residual"]["action"][0] * ActuatorParams().aileron_limit,
                               rtol=1e-6)


def test_per_channel_residual_scale_scales_each_channel() -> None:
    """Scales (aileron, elevator, throttle) = (0.1, 0.2, 1.0): each channel of the applied
    action is the autopilot's plus its own scale times the residual, clipped to [-1, 1]."""
    env = ResidualPIDAction(gym.make("UASFault-v0", faults="none"),
                            residual_scale=[0.1, 0.2, 1.0])  # type: ignore[arg-type]
    assert env.residual_scale == (0.1, 0.2, 1.0)
    obs, info = env.reset(seed=0)
    pid_a = np.asarray(PIDAutopilot().act(obs, info), dtype=np.float64)
    _, _, _, _, info = env.step(np.array([0.5, -0.5, 1.0], dtype=np.float32))
    expected = [min(max(pid_a[0] + 0.05, -1.0), 1.0), min(max(pid_a[1] - 0.1, -1.0), 1.0),
                min(max(pid_a[2] + 1.0, -1.0), 1.0)]
    np.testing.assert_allclose(info["residual"]["action"], expected, atol=1e-6)
    assert info["residual"]["action"][2] == 1.0  # the throttle residual overrides the PID
    # One number equals three equal ones, bit for bit.
    pid = np.array([[0.3, -0.2, 0.5]])
    res = np.array([[0.7, 0.1, -0.9]])
    assert np.array_equal(compose(pid, res, 0.3), compose(pid, res, (0.3, 0.3, 0.3)))


@pytest.mark.parametrize("scale", [0.0, -0.1, float("nan"), 2.5, True, "0.3", [0.1, 0.1],
                                   [0.1, 0.1, 2.5], (0.1, 0.1, "1")])
def test_residual_scale_is_validated(scale: object) -> None:
    with pytest.raises(ValueError, match="residual_scale"):
        ResidualPIDAction(gym.make("UASFault-v0"), residual_scale=scale)  # type: ignore[arg-type]


def test_residual_needs_effective_actions() -> None:
    with pytest.raises(ValueError, match="effective"):
        ResidualPIDAction(gym.make("UASFault-v0", action_mode="surfaces"))
    with pytest.raises(ValueError, match="effective"):
        ResidualPIDVectorAction(gym.make_vec("UASFault-v0", num_envs=2,
                                             action_mode="surfaces"))


@pytest.mark.parametrize("base", ["pid", "ftpid"])
def test_vector_residual_through_sb3_matches_single_residual_envs(base: str) -> None:
    """Env i of the vector wrapper (SB3 adapter, autoresets every 40 steps and on
    termination) flies the single wrapper seeded 5 + i, episode after episode; with the
    fault-tolerant base each env's controller reads its own row of the detector's info."""
    n, limit, steps = 3, 40, 130
    faults = "random"
    sampler = uasfault_env.FaultSampler(onset_range=(0.05, 0.3), p_nominal=0.0)
    venv = SB3VecEnv(ResidualPIDVectorAction(UKFBankVectorObservation(gym.make_vec(
        "UASFault-v0", num_envs=n, faults=faults, sampler=sampler,
        max_episode_steps=limit)), base=base))
    venv.seed(5)
    obs = np.asarray(venv.reset())
    singles = []
    for i in range(n):
        env = ResidualPIDAction(UKFBankObservation(gym.make(
            "UASFault-v0", faults=faults, sampler=sampler, max_episode_steps=limit)),
            base=base)
        first, _ = env.reset(seed=5 + i)
        np.testing.assert_array_equal(obs[i], first)
        singles.append(env)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        residual = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        step_obs, _, dones, infos = venv.step(residual)
        obs = np.asarray(step_obs)
        for i, env in enumerate(singles):
            o, _, term, trunc, _ = env.step(residual[i])
            assert bool(dones[i]) == (term or trunc)
            if term or trunc:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)


@pytest.mark.parametrize(("base", "gate", "kinds", "surfaces", "exclusive"), [
    ("pid", False, None, None, False), ("ftpid", False, None, None, False),
    ("ftpid", True, None, None, False),
    ("ftpid", True, ("hard_over", "floating"), None, False),
    ("ftpid", True, None, ("aileron",), False),
    ("ftpid", True, ("hard_over", "lock_in_place"), ("elevator",), False),
    ("ftpid", True, None, ("aileron",), True)])
def test_vector_residual_base_acts_as_one_controller_per_env(
        base: str, gate: bool, kinds: tuple[str, ...] | None,
        surfaces: tuple[str, ...] | None, exclusive: bool) -> None:
    """The batched base of the vector wrapper against one single controller per env (the
    wrapper's former per-env path): over flights with faults flagged by the detector (a
    0.3 s warm-up), autoresets (terminations and 120-step time limits) and a
    ``reset_mask`` reset, every step's ``info["residual"]`` ``pid`` and ``action`` equal,
    bit for bit, each env's own controller on its rows of the observation and info, reset
    when its env restarts, composed with the residual (with the fault gate, only on the
    rows whose info says the detector flags a fault; with ``kinds``, a fault whose kind is
    one of them or not yet named; with ``surfaces``, a fault of one of them; exclusive,
    and no other fault flagged)."""
    n, limit, steps = 4, 120, 300
    sampler = uasfault_env.FaultSampler(onset_range=(0.4, 0.8), p_nominal=0.0)
    venv = ResidualPIDVectorAction(UKFBankVectorObservation(
        gym.make_vec("UASFault-v0", num_envs=n, faults="random", sampler=sampler,
                     max_episode_steps=limit),
        decision_params=DecisionParams(warmup=0.3)), residual_scale=0.5, base=base,
        gate=FaultGate(kinds, surfaces, exclusive) if gate else False)
    opens_for = ("none", *kinds) if kinds else ("none", *uasfault_env.faults.FAULT_KINDS)
    watched = surfaces or ("aileron", "elevator")
    named_shut = 0  # rows flagged whose named kind or surface keeps the gate shut
    singles = [FaultTolerantPID() if base == "ftpid" else PIDAutopilot() for _ in range(n)]
    gated = vetoed = 0  # vetoed: rows with an admitted and another fault flagged
    obs, info = venv.reset(seed=26)
    rng = np.random.default_rng(3)
    ended = np.zeros(n, dtype=np.bool_)
    flagged = restarts = 0
    for k in range(steps):
        if k == 170:  # env 2 alone starts again by mask
            mask = np.arange(n) == 2
            obs, info = venv.reset(options={"reset_mask": mask})
            ended[mask] = False
            singles[2].reset()
        rows = [uasfault_env.env.info_row(info, i) for i in range(n)]
        want = np.stack([p.act(obs[i], {"detector": rows[i]["detector"]})
                         for i, p in enumerate(singles)])
        residual = rng.uniform(-1.5, 1.5, size=(n, 3)).astype(np.float32)
        flagged_rows = np.array([any(r["detector"]["fault"][s] for s in ("aileron", "elevator"))
                                 for r in rows])
        admits = [{s: s in watched and r["detector"]["fault_kind"][s] in opens_for
                   for s in ("aileron", "elevator")} for r in rows]
        active = np.array([
            any(r["detector"]["fault"][s] and a[s] for s in watched)
            and not (exclusive and any(r["detector"]["fault"][s] and not a[s]
                                       for s in ("aileron", "elevator")))
            for r, a in zip(rows, admits, strict=True)]) if gate \
            else np.ones(n, dtype=np.bool_)
        gated += int(np.count_nonzero(~active))
        vetoed += sum(1 for r, a in zip(rows, admits, strict=True)
                      if any(r["detector"]["fault"][s] and a[s] for s in watched)
                      and any(r["detector"]["fault"][s] and not a[s]
                              for s in ("aileron", "elevator")))
        named_shut += int(np.count_nonzero(flagged_rows & ~active))
        for i in np.flatnonzero(ended).tolist():  # NEXT_STEP: this step restarts env i
            singles[i].reset()
            restarts += 1
        obs, _, terminated, truncated, info = venv.step(residual)
        np.testing.assert_array_equal(info["residual"]["pid"], want, err_msg=f"step {k}")
        scaled = np.clip(want + 0.5 * np.clip(residual, -1, 1), -1, 1).astype(np.float32)
        np.testing.assert_array_equal(info["residual"]["action"],
                                      np.where(active[:, None], scaled, want),
                                      err_msg=f"step {k}")
        ended = terminated | truncated
        flagged += int(sum(np.count_nonzero(v) for v in info["detector"]["fault"].values()))
    assert restarts >= n and flagged > 0  # every env restarted; the detector flagged
    assert gated > 0 if gate else gated == 0  # the gate closed on some rows
    # ... and some of them flagged
    assert named_shut > 0 if kinds or surfaces else named_shut == 0
    if exclusive:
        assert vetoed > 0  # the exclusive gate met a second fault
    venv.close()


def test_fault_gate_lets_the_residual_act_only_while_a_fault_is_flagged() -> None:
    """One env with the gate: while the detector's info says no fault the applied action is
    the FTPID's, bit for bit; once it flags the stuck elevator, the scaled residual."""
    env = ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0", faults=FAULTS)),
                            residual_scale=0.5, base="ftpid", gate=True)
    _, info = env.reset(seed=7)
    residual = np.array([0.2, -0.4, 0.6], dtype=np.float32)
    phases = set()
    for _ in range(STEPS):
        flagged = bool(info["detector"]["fault"]["aileron"]
                       or info["detector"]["fault"]["elevator"])
        _, _, terminated, _, info = env.step(residual)
        r = info["residual"]
        want = np.clip(r["pid"] + 0.5 * residual.astype(np.float64), -1, 1).astype(np.float32) \
            if flagged else r["pid"]
        np.testing.assert_array_equal(r["action"], want)
        phases.add(flagged)
        assert not terminated
    assert phases == {False, True}


@pytest.mark.parametrize(("fault", "kind"), [
    (uasfault_env.Fault("aileron", "bias", start=WARMUP + 1.0, bias=0.05), "bias"),
    (uasfault_env.Fault("aileron_right", "hard_over", start=WARMUP + 1.0, direction=1),
     "hard_over")])
def test_kind_gate_opens_only_for_its_kinds_and_unnamed_faults(
        fault: uasfault_env.Fault, kind: str) -> None:
    """One env with ``FaultGate(kinds=("hard_over",))``: the residual acts from the detector's
    flag while it has not named the kind; then on through a hard-over, and no more once it
    names a bias (the FTPID's action, bit for bit)."""
    env = ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0", faults=[fault])),
                            residual_scale=0.5, base="ftpid",
                            gate=FaultGate(kinds=("hard_over",)))
    _, info = env.reset(seed=7)
    residual = np.array([0.2, -0.4, 0.6], dtype=np.float32)
    phases = []
    for _ in range(STEPS):
        det = info["detector"]
        flagged = bool(det["fault"]["aileron"] or det["fault"]["elevator"])
        named = det["fault_kind"]["aileron"]
        _, _, terminated, _, info = env.step(residual)
        r = info["residual"]
        opens = flagged and named in ("none", "hard_over")
        want = np.clip(r["pid"] + 0.5 * residual.astype(np.float64), -1, 1).astype(np.float32) \
            if opens else r["pid"]
        np.testing.assert_array_equal(r["action"], want)
        if not phases or phases[-1] != (flagged, named):
            phases.append((flagged, named))
        if terminated:
            break
    assert phases == [(False, "none"), (True, "none"), (True, kind)]


@pytest.mark.parametrize(("fault", "opens"), [
    (uasfault_env.Fault("elevator", "lock_in_place", start=WARMUP + 1.0, position=0.03),
     False),
    (uasfault_env.Fault("aileron_right", "hard_over", start=WARMUP + 1.0, direction=1),
     True)])
def test_surface_gate_opens_only_for_its_surfaces(fault: uasfault_env.Fault,
                                                  opens: bool) -> None:
    """One env with ``FaultGate(surfaces=("aileron",))``: an elevator's flagged fault leaves the
    FTPID alone, bit for bit; an aileron's opens the gate from its flag."""
    env = ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0", faults=[fault])),
                            residual_scale=0.5, base="ftpid",
                            gate=FaultGate(surfaces=("aileron",)))
    _, info = env.reset(seed=7)
    residual = np.array([0.2, -0.4, 0.6], dtype=np.float32)
    seen = set()
    for _ in range(STEPS):
        flags = {s: bool(info["detector"]["fault"][s]) for s in ("aileron", "elevator")}
        _, _, terminated, _, info = env.step(residual)
        r = info["residual"]
        want = np.clip(r["pid"] + 0.5 * residual.astype(np.float64), -1, 1).astype(np.float32) \
            if flags["aileron"] else r["pid"]
        np.testing.assert_array_equal(r["action"], want)
        seen |= {s for s, flag in flags.items() if flag}
        if terminated:
            break
    assert seen == ({"aileron"} if opens else {"elevator"})


def test_exclusive_gate_hands_the_flight_back_when_another_fault_is_flagged() -> None:
    """One env with ``FaultGate(surfaces=("aileron",), exclusive=True)`` through an aileron
    hard-over and then an elevator lock: the residual acts while the aileron alone is
    flagged, and the FTPID flies alone, bit for bit, once the elevator is flagged too."""
    faults = [uasfault_env.Fault("aileron_right", "hard_over", start=WARMUP + 1.0,
                                 direction=1),
              uasfault_env.Fault("elevator", "lock_in_place", start=WARMUP + 3.0,
                                 position=0.08)]
    env = ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0", faults=faults)),
                            residual_scale=0.5, base="ftpid",
                            gate=FaultGate(surfaces=("aileron",), exclusive=True))
    _, info = env.reset(seed=7)
    residual = np.array([0.2, -0.4, 0.6], dtype=np.float32)
    phases = []
    for _ in range(STEPS):
        flags = tuple(bool(info["detector"]["fault"][s]) for s in ("aileron", "elevator"))
        _, _, terminated, _, info = env.step(residual)
        r = info["residual"]
        want = np.clip(r["pid"] + 0.5 * residual.astype(np.float64), -1, 1).astype(np.float32) \
            if flags == (True, False) else r["pid"]
        np.testing.assert_array_equal(r["action"], want)
        if not phases or phases[-1] != flags:
            phases.append(flags)
        if terminated:
            break
    assert phases[:3] == [(False, False), (True, False), (True, True)]


def test_fault_gate_needs_the_detector() -> None:
    with pytest.raises(ValueError, match="detector"):
        ResidualPIDAction(gym.make("UASFault-v0"), gate=True)
    with pytest.raises(ValueError, match="detector"):
        ResidualPIDVectorAction(gym.make_vec("UASFault-v0", num_envs=2), gate=True)
    with pytest.raises(ValueError, match="ResidualPIDAction: gate"):
        ResidualPIDAction(UKFBankObservation(gym.make("UASFault-v0")),
                          gate=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ResidualPIDVectorAction: gate"):
        ResidualPIDVectorAction(UKFBankVectorObservation(gym.make_vec("UASFault-v0",
                                                                      num_envs=2)),
                                gate=("hard_over",))  # type: ignore[arg-type]


def _nested_equal(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return (isinstance(b, dict) and a.keys() == b.keys()
                and all(_nested_equal(a[k], b[k]) for k in a))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return bool(type(a) is type(b) and (a == b or (a != a and b != b)))  # NaN == NaN


def test_lazy_info_rows_hold_each_envs_info() -> None:
    """SB3's infos through the detector and residual wrappers: every row, after any
    access, equals env i's entries of the vector info unbatched eagerly (a masked-out key
    absent, the row's own keys first), answers ``in``/``get`` before unbatching, and
    copies and pickles as a plain dict."""
    class Recorder(VectorWrapper):
        def step(self, actions: np.ndarray) -> Any:
            out = self.env.step(actions)
            self.last: dict[str, Any] = out[4]
            return out

    n = 3
    rec = Recorder(ResidualPIDVectorAction(UKFBankVectorObservation(gym.make_vec(
        "UASFault-v0", num_envs=n, faults="random", max_episode_steps=4)), base="ftpid"))
    venv = SB3VecEnv(rec)
    venv.seed(1)
    venv.reset()
    info = {"time": np.array([0.1, 0.2]), "_time": np.array([True, False]),
            "plant": {"mass": np.array([13.0, 14.0])}, "_plant": np.array([True, True]),
            "final_obs": np.zeros((2, 3)), "_final_obs": np.array([True, True])}
    row = InfoRow(info, 1)
    row["TimeLimit.truncated"] = True
    assert "time" not in row and row.get("time", -1.0) == -1.0  # masked out for env 1
    assert "plant" in row and "final_obs" not in row and "_plant" not in row
    assert row.get("TimeLimit.truncated") is True and row.get("episode") is None
    assert _nested_equal(row.copy(), {"TimeLimit.truncated": True,
                                      "plant": {"mass": np.float64(14.0)}})
    row = InfoRow(info, 0)
    row["time"] = 5.0  # set on the row: wins over the vector info's
    assert row["time"] == 5.0 and len(row) == 2 and sorted(row) == ["plant", "time"]
    for k in range(6):  # a time-limit reset at step 4
        venv.step_async(np.zeros((n, 3), dtype=np.float32))
        _, _, dones, infos = venv.step_wait()
        for i, row in enumerate(infos):
            assert isinstance(row, dict)
            assert ("terminal_observation" in row) is bool(dones[i])
            assert row.get("is_success") is None and "detector" in row
            plain = pickle.loads(pickle.dumps(row))
            eager = _unbatch(rec.last, i)
            eager["TimeLimit.truncated"] = k == 3
            if dones[i]:
                eager["terminal_observation"] = row["terminal_observation"]
            assert type(plain) is dict and _nested_equal(plain, eager), (k, i)
            assert row["TimeLimit.truncated"] is (k == 3)
            assert not any(key.startswith("_") for key in row)
            assert row["time"] == pytest.approx(0.01 * (k % 4 + 1))
    venv.close()


# --- the training script ----------------------------------------------------------------
def _train_script() -> Any:
    spec = importlib.util.spec_from_file_location("train_script", TRAIN)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_training_sampler_takes_p_permanent_kinds_and_the_per_channel_scale() -> None:
    """``--p-permanent 1`` makes every training fault permanent and ``--kinds`` draws the
    listed kinds, a repeated one as often as it is listed (the sampler the training env is
    built from); ``--residual-scale 0.1,0.1,1`` is recorded as three numbers."""
    train = _train_script()
    args = train.build_parser().parse_args(
        ["--faults", "train", "--episode-seconds", "20", "--p-permanent", "1",
         "--residual-scale", "0.1,0.1,1", "--kinds", "hard_over,hard_over,bias", "--out", "x"])
    train.validate(args)
    cfg = train.env_config(args, 4)
    assert cfg["residual_scale"] == [0.1, 0.1, 1.0]
    sampler = FaultSampler(**{k: tuple(v) if isinstance(v, list) else v
                              for k, v in cfg["sampler"].items()})
    assert sampler.p_permanent == 1.0 and sampler.surfaces == train_sampler(20.0).surfaces
    rng = np.random.default_rng(0)
    faults = [f for _ in range(200) for f in sampler.sample(rng, 20.0)]
    assert len(faults) > 100 and all(f.end is None for f in faults)
    hard = sum(f.kind == "hard_over" for f in faults)
    assert {f.kind for f in faults} == {"hard_over", "bias"}
    assert abs(hard / len(faults) - 2 / 3) < 4 * (2 / 9 / len(faults)) ** 0.5  # 4 sigma
    assert cfg["task"] == {}


def test_training_sampler_takes_weighted_surfaces() -> None:
    """``--surfaces elevator,elevator,aileron_right`` draws those targets, the repeated one
    twice as often as the other (the sampler the training env is built from)."""
    train = _train_script()
    args = train.build_parser().parse_args(
        ["--faults", "train", "--episode-seconds", "20", "--p-permanent", "1", "--surfaces",
         "elevator,elevator,aileron_right", "--out", "x"])
    train.validate(args)
    sampler = FaultSampler(**{k: tuple(v) if isinstance(v, list) else v
                              for k, v in train.env_config(args, 4)["sampler"].items()})
    rng = np.random.default_rng(1)
    episodes = [sampler.sample(rng, 20.0) for _ in range(1500)]
    assert {f.surface for fs in episodes for f in fs} == {"elevator", "aileron_right"}
    # Permanent faults on these two targets: a second fault always finds the other free,
    # so the one-fault episodes are those drawn with one fault, its target by the weights.
    single = [fs[0] for fs in episodes if len(fs) == 1]
    share = sum(f.surface == "elevator" for f in single) / len(single)
    assert abs(share - 2 / 3) < 4 * (2 / 9 / len(single)) ** 0.5  # 4 sigma


def test_task_overrides_reach_the_training_env(tmp_path: Path) -> None:
    """``--task s_airspeed=1.5`` is recorded and the training env's task has it (the rest
    default); a field TaskParams lacks, or a value it refuses, is an error naming it."""
    train = _train_script()
    args = train.build_parser().parse_args(
        ["--faults", "none", "--num-envs", "2", "--task", "s_airspeed=1.5",
         "--task", "w_roll=0.5", "--out", "x"])
    train.validate(args)
    cfg = train.env_config(args, 2)
    assert cfg["task"] == {"s_airspeed": 1.5, "w_roll": 0.5}
    venv = train.make_training_env(json.loads(json.dumps(cfg)), 0.99, tmp_path)
    task = venv.venv.venv.env.unwrapped.task  # VecNormalize > VecMonitor > SB3VecEnv
    assert task == dataclasses.replace(TaskParams(), s_airspeed=1.5, w_roll=0.5)
    venv.close()
    with pytest.raises(SystemExit):
        train.build_parser().parse_args(["--task", "s_speed=1", "--out", "x"])
    bad = train.build_parser().parse_args(["--task", "s_airspeed=nan", "--out", "x"])
    with pytest.raises(ValueError, match="s_airspeed"):
        train.validate(bad)


def test_gate_flags_reach_the_config_and_the_training_env(
        tmp_path: Path) -> None:
    train = _train_script()
    args = train.build_parser().parse_args(
        ["--faults", "none", "--num-envs", "2", "--detector", "--base", "ftpid", "--gate",
         "--gate-kinds", "hard_over,floating", "--gate-surfaces", "aileron",
         "--gate-exclusive", "--out", "x"])
    train.validate(args)
    cfg = train.env_config(args, 2)
    assert cfg["gate"] is True and cfg["gate_kinds"] == ["hard_over", "floating"]
    assert cfg["gate_surfaces"] == ["aileron"] and cfg["gate_exclusive"] is True
    venv = train.make_training_env(json.loads(json.dumps(cfg)), 0.99, tmp_path)
    residual = venv.venv.venv.env  # VecNormalize > VecMonitor > SB3VecEnv
    assert residual.gate == FaultGate(("hard_over", "floating"), ("aileron",), True)
    venv.close()
    plain = train.env_config(train.build_parser().parse_args(["--out", "x"]), 2)
    assert plain["gate_kinds"] is None and plain["gate_surfaces"] is None
    assert plain["gate"] is False and plain["gate_exclusive"] is False
    for flags, flag in ((["--gate-surfaces", "aileron"], "--gate-surfaces"),
                        (["--gate", "--gate-surfaces", "aileron,aileron"], "--gate-surfaces"),
                        (["--gate", "--gate-kinds", "bias,bias"], "--gate-kinds"),
                        (["--gate-exclusive"], "--gate-exclusive"),
                        (["--gate", "--gate-exclusive"], "--gate-exclusive")):
        bad = train.build_parser().parse_args(
            ["--detector", "--base", "ftpid", *flags, "--out", "x"])
        with pytest.raises(ValueError, match=flag):
            train.validate(bad)
    with pytest.raises(SystemExit):
        train.build_parser().parse_args(["--gate-surfaces", "rudder", "--out", "x"])


@pytest.mark.slow
def test_gsde_override_builds_a_gsde_ppo_whose_mean_the_numpy_actor_computes(
        tmp_path: Path) -> None:
    """``--set use_sde=true --set sde_sample_freq=8`` reaches SB3's PPO (state-dependent
    noise); its deterministic action is the mean, which :class:`MLPActor` computes within
    float32 rounding of SB3's own ``predict``, and a squashed output is refused."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    train = _train_script()
    hyper = train.parse_overrides(train.PPOHyper, ["use_sde=true", "sde_sample_freq=8",
                                                   "batch_size=256"])
    assert (hyper.use_sde, hyper.sde_sample_freq) == (True, 8)
    assert train.parse_overrides(train.PPOHyper, []).use_sde is False
    venv = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    model = train.make_model("ppo", hyper, venv, 0, str(tmp_path))
    assert model.use_sde and model.sde_sample_freq == 8 and model.policy.use_sde
    obs = np.random.default_rng(1).normal(size=(33, 3)).astype(np.float32)
    model.policy.reset_noise()  # the exploration noise must not enter the mean
    reference, _ = model.predict(obs, deterministic=True)
    actor = MLPActor(model.policy, model.action_space)
    np.testing.assert_allclose(actor(obs), reference, rtol=0, atol=1e-5)
    assert not np.allclose(model.predict(obs, deterministic=False)[0], reference)
    squashed = PPO("MlpPolicy", venv, use_sde=True, device="cpu",
                   policy_kwargs={"squash_output": True})
    with pytest.raises(ValueError, match="squash"):
        MLPActor(squashed.policy, squashed.action_space)


def test_default_sampler_keeps_its_p_permanent() -> None:
    train = _train_script()
    default = train.env_config(train.build_parser().parse_args(
        ["--faults", "train", "--episode-seconds", "20", "--out", "x"]), 4)
    assert default["sampler"]["p_permanent"] == train_sampler(20.0).p_permanent == 0.5


@pytest.mark.slow
def test_cli_rejects_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Each bad argument exits with status 2 and a message naming it (argparse's error),
    before any training starts: once through a real process, then in this one."""
    proc = _run("--faults", "bogus", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2 and "--faults must be" in proc.stderr
    assert "Traceback" not in proc.stderr
    train = _train_script()

    def rejected(*args: str) -> str:
        with pytest.raises(SystemExit) as exit_info:
            train.main(["train.py", *args, "--out", str(tmp_path / "x")])
        assert exit_info.value.code == 2
        return capsys.readouterr().err

    err = rejected("--faults", "random", "--episode-seconds", "5")
    assert "episode-seconds > 6" in err
    err = rejected("--set", "n_stepz=3")
    assert "n_stepz" in err
    err = rejected("--base", "ftpid", "--no-detector")
    assert "--base ftpid" in err and "--detector" in err
    err = rejected("--turbulence", "none,gale")
    assert "gale" in err and "moderate" in err
    err = rejected("--wind", "none,gale")
    assert "--wind" in err and "gale" in err and "moderate" in err
    err = rejected("--plant-uncertainty", "2")
    assert "--plant-uncertainty" in err
    err = rejected("--residual-scale", "0.1,0.1")
    assert "residual_scale" in err and "throttle" in err
    err = rejected("--gate", "--no-detector")
    assert "--gate" in err and "--detector" in err
    err = rejected("--detector", "--gate-kinds", "hard_over")
    assert "--gate-kinds" in err and "--gate" in err
    err = rejected("--detector", "--gate", "--gate-kinds", "hard_over,stuck")
    assert "stuck" in err and "bias" in err
    err = rejected("--kinds", "hard_over,stuck")
    assert "stuck" in err and "floating" in err
    err = rejected("--faults", "none", "--kinds", "bias")
    assert "--kinds" in err
    err = rejected("--surfaces", "elevator,rudder")
    assert "rudder" in err and "aileron_left" in err
    err = rejected("--faults", "none", "--surfaces", "elevator")
    assert "--surfaces" in err
    err = rejected("--faults", "none", "--p-permanent", "1")
    assert "--p-permanent" in err
    err = rejected("--faults", "train", "--p-permanent", "1.5")
    assert "--p-permanent" in err and "[0, 1]" in err
    err = rejected("--backend", "ray")
    assert "--seeds" in err
    assert not (tmp_path / "x").exists()


def _mean_return(policy: SB3Policy, seeds: range, steps: int) -> float:
    returns = []
    for seed in seeds:
        env = gym.make("UASFault-v0", faults="none", max_episode_steps=steps)
        obs, info = env.reset(seed=seed)
        policy.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.slow
@pytest.mark.training
def test_short_training_run_learns(tmp_path: Path) -> None:
    """64k steps of PPO (4 envs, 10 s nominal episodes, direct actions, ~30-60 s here).

    Criterion: on four evaluation seeds not used in training, the trained policy's mean
    deterministic return beats that of a randomly initialised network of the same
    architecture (same saved normalisation statistics) by at least 20 (2 % of the
    maximal return, 1000; the spread over the evaluation seeds is below 3). The initial
    network outputs almost zero actions (SB3's action head starts at gain 0.01): the
    aircraft flies off trim and earns 652; learning to hold trim and track raises it
    (measured here: 692 after this run; 783 with --seed 1 and 60k steps). Direct
    actions, because with residual actions on nominal flights the PID already earns 999 of
    1000, leaving nothing measurable to learn in a short run. The criterion fails if the
    update does nothing (e.g. learning_rate=0) or if the saved model or statistics are not
    the trained ones; the run is seeded with one torch thread, so it is deterministic.
    """
    out = tmp_path / "run"
    proc = _run("--algo", "ppo", "--no-detector", "--action", "direct", "--faults", "none",
                "--num-envs", "4", "--timesteps", "64000", "--episode-seconds", "10",
                "--set", "n_steps=256", "--checkpoint-every", "32000", "--seed", "0",
                "--out", str(out), timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert {"model.zip", "vecnormalize.pkl", "config.json"} <= {p.name for p in out.iterdir()}
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "ppo" and config["timesteps_done"] >= 64000
    assert config["env"]["num_envs"] == 4 and config["env"]["max_episode_steps"] == 1000
    assert config["hyperparameters"]["n_steps"] == 256
    assert config["versions"]["stable_baselines3"] and config["wall_time_s"] > 0
    assert "--timesteps 64000" in config["command_line"]
    logs = out / "logs"
    assert list((logs / "tb").rglob("events.out.tfevents.*"))
    assert len(list((logs / "checkpoints").glob("model_*_steps.zip"))) >= 2
    assert (logs / "monitor.csv").read_text().count("\n") > 50  # ~64 episodes logged
    # stderr is a pipe, not a terminal: progress as ten lines, no carriage returns; the
    # first finished episode reported; no warning (the run reaches both).
    assert "\r" not in proc.stderr and "train.py: warning" not in proc.stderr
    progress = [line for line in proc.stderr.splitlines()
                if line.startswith("train.py: ") and "% (" in line]
    assert [line.split("%")[0] for line in progress] == [
        f"train.py: {k}" for k in range(10, 101, 10)]
    assert progress[-1].endswith("steps") and "mean return" in progress[-1]
    assert "train.py: first episode finished at step" in proc.stderr
    assert "episodes, recent mean return" in proc.stdout

    policy = SB3Policy.load(out)
    seeds = range(10_000, 10_004)
    trained = _mean_return(policy, seeds, 1000)
    model = policy.model
    torch.manual_seed(0)
    model.policy = model.policy_class(model.observation_space, model.action_space,
                                      lambda _: 0.0, **model.policy_kwargs)
    policy.actor = MLPActor(model.policy, model.action_space)  # the controller's network
    initial = _mean_return(policy, seeds, 1000)
    assert trained > initial + 20.0, (trained, initial)


@pytest.mark.slow
@pytest.mark.training
def test_training_is_seeded(tmp_path: Path) -> None:
    """Same seed, same model parameters (one torch thread); another seed differs."""
    common = ("--algo", "ppo", "--action", "residual", "--faults", "random",
              "--episode-seconds", "8", "--num-envs", "2", "--timesteps", "1024",
              "--set", "n_steps=256", "--checkpoint-every", "0", "--no-progress")
    params = []
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        proc = _run(*common, "--seed", seed, "--out", str(tmp_path / name))
        assert proc.returncode == 0, proc.stderr
        # 512 steps per environment, episodes of 800: said in one line, and no progress
        warned = [line for line in proc.stderr.splitlines() if "train.py: warning" in line]
        assert warned == [line for line in warned if "no episode may finish" in line]
        assert len(warned) == 1 and "needs --timesteps 1600" in warned[0]
        assert "% (" not in proc.stderr  # --no-progress
        params.append(SB3Policy.load(tmp_path / name).model.policy.state_dict())
    for key, value in params[0].items():
        assert torch.equal(value, params[1][key]), key
    assert any(not torch.equal(v, params[2][k]) for k, v in params[0].items())


@pytest.mark.slow
@pytest.mark.training
def test_seed_campaign_writes_per_seed_results_and_the_bootstrap_report(
        tmp_path: Path) -> None:
    """``--seeds 0-1 --evaluate SUITE``: a directory per seed (the single-seed command's
    files and config), each seed's flights on SUITE, and summary.json with the report
    over the seeds (agents.statistics) against the fault-tolerant PID."""
    suite = tmp_path / "tiny.json"
    suite.write_text(json.dumps([
        {"name": "calm", "faults": [], "seed": 5, "duration": 3.0, "turbulence": "none"},
        {"name": "rough", "faults": [], "seed": 6, "duration": 3.0,
         "turbulence": "moderate", "plant_uncertainty": 0.1}]))
    out = tmp_path / "campaign"
    proc = _run("--algo", "ppo", "--detector", "--base", "ftpid", "--faults", "train",
                "--episode-seconds", "8", "--num-envs", "2", "--timesteps", "256",
                "--set", "n_steps=128", "--checkpoint-every", "0", "--no-progress",
                "--seeds", "0-1", "--evaluate", str(suite), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for seed in (0, 1):
        config = json.loads((out / f"seed-{seed}" / "config.json").read_text())
        assert config["seed"] == seed and f"--seed {seed}" in config["command_line"]
        assert "--seeds" not in config["command_line"]
        flights = json.loads((out / f"seed-{seed}" / "evaluation-tiny.json").read_text())
        assert [r["scenario"] for r in flights] == ["calm", "rough"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == [0, 1] and summary["evaluation"]["suite"] == str(suite)
    report = summary["evaluation"]["report"]
    tracking = report["all"]["tracking_error"]
    per_seed = [np.mean([r["airspeed_error"] + r["altitude_error"] + r["roll_error"]
                         for r in json.loads((out / f"seed-{k}" / "evaluation-tiny.json")
                                             .read_text()) if r["survived"]])
                for k in (0, 1)]
    np.testing.assert_allclose(tracking["values"], per_seed, rtol=1e-12)
    assert tracking["low"] <= tracking["mean"] <= tracking["high"]
    assert set(report["conditions"]) == {"none/0%", "moderate/10%"}
    assert report["all"]["paired_scenarios"] in ([2, 2], [1, 2], [2, 1], [1, 1])
    proc = _run("--seeds", "3-1", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2 and "--seeds" in proc.stderr


def test_sensors_flag_reaches_the_config_and_the_training_env(tmp_path: Path) -> None:
    train = _train_script()
    args = train.build_parser().parse_args(["--faults", "none", "--num-envs", "2",
                                            "--sensors", "small-uas", "--out", "x"])
    train.validate(args)
    cfg = train.env_config(args, 2)
    assert cfg["sensors"] == "small-uas"
    venv = train.make_training_env(json.loads(json.dumps(cfg)), 0.99, tmp_path)
    base = venv.venv.venv.env.unwrapped  # VecNormalize > VecMonitor > SB3VecEnv
    assert base.sensor_channels[:3] == ("p", "q", "r")
    assert venv.observation_space.shape == (23,)
    venv.close()
    assert train.env_config(train.build_parser().parse_args(["--out", "x"]), 2)[
        "sensors"] == "paper"
    detected = train.build_parser().parse_args(["--detector", "--sensors", "small-uas",
                                                "--out", "x"])
    train.validate(detected)  # the detector flies the small UAS's sensors too
    with pytest.raises(SystemExit):
        train.build_parser().parse_args(["--sensors", "vanes", "--out", "x"])
