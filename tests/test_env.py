"""Contract tests for ``UASFault-v0`` (:class:`uasfault_env.env.UASFaultEnv`).

Every expectation here is taken from a definition, not from the code's own output: the
environment's docstring (spaces, action scaling, reward formula, termination envelope, info
keys, seeding), the task module's reward formula, the fault presets' ``Fault`` objects (the
windows and lock angles), the actuator limits (15 deg, 25 deg, 100 deg/s) and the paper's
sensor noise (Yang et al. 2013, Section IV).

Time convention used throughout: step ``k`` (0-based) advances the aircraft over
``[k dt, (k + 1) dt)``; a fault acts on that step when ``start <= k dt < end`` (the actuator
kernel's rule, evaluated at the start of the step), and the step's ``info`` reports it.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import fly_episode
from gymnasium.utils.env_checker import check_env

import uasfault_env
from uasfault_env.env import UASFaultEnv
from uasfault_env.faults import FAULT_KINDS, PRESETS, Fault, FaultSampler, preset
from uasfault_env.wind import WindParams

DT = 0.01  #: s, the default step (the paper's sampling time)
DEG = math.pi / 180.0
AILERON_LIMIT = 15.0 * DEG  #: rad, per side (paper, Section IV)
ELEVATOR_LIMIT = 25.0 * DEG  #: rad, per side (paper, Section IV)
SURFACE_RATE = 100.0 * DEG  #: rad/s, servo rate limit

TRUE_STATE_KEYS = ("north", "east", "down", "u", "v", "w", "phi", "theta", "psi",
                   "p", "q", "r", "airspeed", "alpha", "beta")
MEASUREMENT_ORDER = ("u", "v", "w", "p", "q", "r", "phi", "theta",
                     "airspeed", "alpha", "beta", "thrust")
SIDES = ("aileron_left", "aileron_right", "elevator_left", "elevator_right")
ACTUATOR_KEYS = frozenset(
    ["aileron", "elevator", "aileron_cmd", "elevator_cmd", "throttle", "throttle_cmd",
     "aileron_healthy", "elevator_healthy"]
    + list(SIDES) + [f"{s}_cmd" for s in SIDES] + [f"{s}_healthy" for s in SIDES])
REWARD_KEYS = ("alive", "airspeed", "altitude", "roll", "effort")
REFERENCE_KEYS = ("airspeed", "altitude", "roll")
STEP_INFO_KEYS = frozenset(["true_state", "measurement", "actuators", "faults",
                            "reward_terms", "references", "time", "termination"])
FAILURE_REASONS = frozenset(["ground", "airspeed", "alpha", "beta", "roll", "pitch",
                             "non_finite"])

#: Warnings check_env is expected to raise for this env: the documented Box(-inf, inf)
#: observation bounds, and "no spec" because the env is checked unwrapped.
EXPECTED_CHECKER_WARNINGS = ("infinity", "spec")


def trim_action(obs: np.ndarray, env: UASFaultEnv) -> np.ndarray:
    """The previous-action entries of a reset observation: the trim action."""
    n = env.action_space.shape[0]
    return np.asarray(obs[15:15 + n], dtype=np.float64).copy()


def violated(ts: dict[str, float]) -> set[str]:
    """Failure conditions that hold for a true state, per the env docstring's envelope."""
    out = set()
    if not all(math.isfinite(v) for v in ts.values()):
        return {"non_finite"}
    if ts["down"] > 0.0:
        out.add("ground")
    if not 15.0 <= ts["airspeed"] <= 50.0:
        out.add("airspeed")
    if not -0.1 <= ts["alpha"] <= 0.3:
        out.add("alpha")
    if not -0.5 <= ts["beta"] <= 0.5:
        out.add("beta")
    if abs(ts["phi"]) > 90.0 * DEG:
        out.add("roll")
    if abs(ts["theta"]) > 60.0 * DEG:
        out.add("pitch")
    return out


def step_time(k: int) -> float:
    """Start time of step k, s, computed exactly (no accumulated rounding)."""
    return k / 100


def expected_kind(faults: Sequence[Fault], surface: str, t: float) -> str:
    """Kind acting on a physical surface at t: the active fault with the latest start."""
    index = SIDES.index(surface)
    acting = [f for f in faults
              if f.active(t) and any(i == index for i, _ in f.physical())]
    if not acting:
        return "none"
    return max(acting, key=lambda f: f.start).kind


def early_sampler(kinds: tuple[str, ...] = FAULT_KINDS) -> FaultSampler:
    """A sampler that always faults, early enough to act within a short test flight."""
    return FaultSampler(p_nominal=0.0, onset_range=(0.5, 3.0), kinds=kinds)


# ----------------------------------------------------------------------------------------
# Registration, API conformance, rendering
# ----------------------------------------------------------------------------------------


def test_registered_with_100_s_episodes() -> None:
    """The episode lasts duration = 100 s (10,000 steps of 0.01 s), the env's own limit:
    the registration has no max_episode_steps (it would count steps, whatever dt)."""
    assert "UASFault-v0" in gym.registry
    env = gym.make("UASFault-v0")
    assert env.spec is not None and env.spec.max_episode_steps is None
    assert isinstance(env.unwrapped, UASFaultEnv)
    assert env.unwrapped.episode_steps == 10_000 == uasfault_env.MAX_EPISODE_STEPS
    env.close()


def test_truncates_exactly_at_step_10000() -> None:
    env = gym.make("UASFault-v0", faults="none")
    obs, _ = env.reset(seed=0)
    action = trim_action(obs, env.unwrapped).astype(np.float32)
    for k in range(1, 10_001):
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated, f"terminated at step {k}: {info['termination']}"
        assert truncated == (k == 10_000), f"truncated={truncated} at step {k}"
    assert info["time"] == pytest.approx(100.0, abs=1e-9)
    env.close()


CHECK_ENV_CONFIGS: list[dict[str, Any]] = [
    {},
    {"action_mode": "effective"},
    {"action_mode": "surfaces"},
    {"noise": True},
    {"noise": False},
    {"wind": "moderate"},
    {"faults": "random"},
    {"faults": "none"},
    *({"faults": name} for name in sorted(PRESETS)),
    {"faults": [Fault("elevator_left", "hard_over", 0.0)]},
    {"action_mode": "surfaces", "wind": "moderate", "noise": False,
     "faults": "paper-floating"},
    {"render_mode": "rgb_array"},
]


@pytest.mark.parametrize("config", CHECK_ENV_CONFIGS, ids=repr)
def test_check_env_passes(config: dict[str, Any]) -> None:
    env = UASFaultEnv(**config)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    unexpected = [str(w.message) for w in caught
                  if not any(s in str(w.message) for s in EXPECTED_CHECKER_WARNINGS)]
    assert not unexpected, unexpected
    env.close()


@pytest.mark.parametrize("action_mode, n_actions", [("effective", 3), ("surfaces", 5)])
def test_spaces_as_documented(action_mode: str, n_actions: int) -> None:
    env = UASFaultEnv(action_mode=action_mode)
    assert env.action_space.shape == (n_actions,)
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert env.observation_space.shape == (15 + n_actions,)
    assert env.observation_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.shape == (15 + n_actions,) and obs.dtype == np.float32


def test_render_rgb_array_returns_uint8_frames() -> None:
    env = UASFaultEnv(render_mode="rgb_array", faults="paper-floating")
    env.reset(seed=0)
    frames = [env.render()]
    env.step(env.action_space.sample())
    frames.append(env.render())
    for frame in frames:
        assert isinstance(frame, np.ndarray)
        assert frame.ndim == 3 and frame.shape[2] == 3
        assert frame.shape[0] > 0 and frame.shape[1] > 0
        assert frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize(("kwargs", "fps"), [({}, 100), ({"dt": 0.005, "substeps": 4}, 50),
                                             ({"dt": 0.001}, 1000)])
def test_render_fps_is_one_frame_per_control_step(kwargs: dict[str, Any], fps: int) -> None:
    """A recorder at render_fps (RecordVideo's default) plays the flight in real time; the
    class's metadata stays as it was."""
    env = gym.make("UASFault-v0", render_mode="rgb_array", **kwargs)
    assert env.metadata["render_fps"] == fps == round(1.0 / env.unwrapped.dt)
    envs = gym.make_vec("UASFault-v0", num_envs=2, render_mode="rgb_array", **kwargs)
    assert envs.metadata["render_fps"] == fps
    assert UASFaultEnv.metadata["render_fps"] == 100


def test_bad_render_mode_raises() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        UASFaultEnv(render_mode="rgb")


# ----------------------------------------------------------------------------------------
# Determinism
# ----------------------------------------------------------------------------------------


def fly_record(env: UASFaultEnv, seed: int | None, n: int, action_seed: int,
               options: dict[str, Any] | None = None) -> list[tuple[Any, ...]]:
    """Reset (seeded or not) and fly n steps of seeded random actions around trim."""
    obs, info = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(action_seed)
    trim = trim_action(obs, env)
    record: list[tuple[Any, ...]] = [(obs.tobytes(), 0.0, info["true_state"],
                                      tuple(info["scheduled_faults"]))]
    for _ in range(n):
        action = trim + 0.2 * rng.uniform(-1.0, 1.0, trim.shape)
        obs, reward, terminated, truncated, info = env.step(action)
        record.append((obs.tobytes(), reward, info["true_state"],
                       info["measurement"].tobytes(), info["actuators"], info["faults"],
                       terminated, truncated))
        if terminated:
            break
    return record


@pytest.mark.parametrize("sampler", [None, early_sampler(), early_sampler(("floating",))],
                         ids=["default-sampler", "early-faults", "early-floating"])
@pytest.mark.parametrize("action_mode", ["effective", "surfaces"])
def test_same_seed_is_bit_identical(sampler: FaultSampler | None, action_mode: str) -> None:
    kwargs = {"faults": "random", "wind": "moderate", "noise": True,
              "action_mode": action_mode, "sampler": sampler}
    a = fly_record(UASFaultEnv(**kwargs), seed=123, n=800, action_seed=7)
    b = fly_record(UASFaultEnv(**kwargs), seed=123, n=800, action_seed=7)
    if sampler is not None:
        assert a[0][3], "the early sampler must schedule at least one fault"
    assert len(a) == len(b)
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        assert ra == rb, f"trajectories differ at step {k}"


def test_different_seed_differs() -> None:
    kwargs = {"faults": "random", "wind": "moderate", "noise": True}
    a = fly_record(UASFaultEnv(**kwargs), seed=1, n=200, action_seed=7)
    b = fly_record(UASFaultEnv(**kwargs), seed=2, n=200, action_seed=7)
    assert [r[0] for r in a] != [r[0] for r in b]


def test_turbulence_and_noise_actually_randomise() -> None:
    """Without faults, two seeds still differ in the true state (turbulence) and sensors."""
    kwargs = {"faults": "none", "wind": "moderate", "noise": True}
    a = fly_record(UASFaultEnv(**kwargs), seed=1, n=100, action_seed=7)
    b = fly_record(UASFaultEnv(**kwargs), seed=2, n=100, action_seed=7)
    assert a[-1][2] != b[-1][2]  # true_state: the turbulence differs
    nl = fly_record(UASFaultEnv(faults="none", noise=True), seed=1, n=5, action_seed=7)
    nr = fly_record(UASFaultEnv(faults="none", noise=True), seed=2, n=5, action_seed=7)
    assert nl[-1][2] == nr[-1][2]  # same truth without turbulence...
    assert nl[-1][3] != nr[-1][3]  # ...but different sensor noise


_HASH_SCRIPT = """
import hashlib, sys
import numpy as np
from uasfault_env.env import UASFaultEnv
seed = int(sys.argv[1])
env = UASFaultEnv(faults="random", wind="moderate", noise=True)
obs, info = env.reset(seed=seed)
rng = np.random.default_rng(seed)
digest = hashlib.sha256(obs.tobytes())
for _ in range(500):
    action = env.action_space.low + (env.action_space.high - env.action_space.low) * (
        rng.random(env.action_space.shape))
    obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
    digest.update(obs.tobytes())
    digest.update(np.float64(reward).tobytes())
print(digest.hexdigest())
"""


@pytest.mark.slow
def test_cross_process_reproducible() -> None:
    runs = [(3, "0"), (3, "12345"), (4, "0")]  # (env seed, PYTHONHASHSEED)
    procs = []
    for seed, hash_seed in runs:
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        procs.append(subprocess.Popen([sys.executable, "-c", _HASH_SCRIPT, str(seed)],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True, env=env))
    digests = []
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        digests.append(out.strip())
    assert all(len(d) == 64 for d in digests), digests
    assert digests[0] == digests[1], "same seed, different processes: different trajectories"
    assert digests[0] != digests[2], "different seeds gave the same trajectory"


def test_reseeding_the_same_env_reproduces() -> None:
    env = UASFaultEnv(faults="random", wind="moderate", noise=True, sampler=early_sampler())
    first = fly_record(env, seed=11, n=400, action_seed=3)
    fly_record(env, seed=99, n=50, action_seed=4)  # an unrelated episode in between
    again = fly_record(env, seed=11, n=400, action_seed=3)
    assert first == again


def test_unseeded_reset_continues_deterministically() -> None:
    kwargs = {"faults": "random", "wind": "moderate", "noise": True,
              "sampler": early_sampler()}
    episodes = []
    for _ in range(2):
        env = UASFaultEnv(**kwargs)
        eps = [fly_record(env, seed=5, n=100, action_seed=0)]
        eps += [fly_record(env, seed=None, n=200, action_seed=i) for i in (1, 2)]
        episodes.append(eps)
    assert episodes[0] == episodes[1]
    # Reset without a seed continues the stream: a new episode, not a replay.
    first, second, _ = episodes[0]
    assert first[0][0] != second[0][0]


def test_unseeded_reset_does_not_depend_on_previous_episode_length() -> None:
    """Each episode's randomness is spawned at reset, not drawn by the previous episode."""
    kwargs = {"faults": "random", "wind": "moderate", "noise": True,
              "sampler": early_sampler()}
    a, b = UASFaultEnv(**kwargs), UASFaultEnv(**kwargs)
    fly_record(a, seed=5, n=10, action_seed=0)
    fly_record(b, seed=5, n=400, action_seed=0)
    assert fly_record(a, None, 300, 1) == fly_record(b, None, 300, 1)


# ----------------------------------------------------------------------------------------
# Bad inputs
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("action_mode, action", [
    ("effective", [math.nan, 0.0, 0.0]),
    ("effective", [0.0, math.inf, 0.0]),
    ("effective", [0.0, 0.0, -math.inf]),
    ("effective", [0.0, 0.0]),
    ("effective", [0.0, 0.0, 0.0, 0.0]),
    ("effective", [[0.0, 0.0, 0.0]]),
    ("effective", 0.0),
    ("surfaces", [0.0, 0.0, 0.0]),
    ("surfaces", [0.0, 0.0, math.nan, 0.0, 0.0]),
])
def test_bad_action_raises(action_mode: str, action: Any) -> None:
    env = UASFaultEnv(action_mode=action_mode)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.asarray(action, dtype=np.float32))


def test_bad_action_leaves_env_usable() -> None:
    env = UASFaultEnv(faults="none", noise=False)
    obs, _ = env.reset(seed=0)
    ref = UASFaultEnv(faults="none", noise=False)
    ref.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([math.nan, 0.0, 0.0]))
    trim = trim_action(obs, env)
    assert env.step(trim)[0].tobytes() == ref.step(trim)[0].tobytes()


@pytest.mark.parametrize("spec", [
    42, None, ["aileron"], {"surface": "aileron"}, Fault("aileron", "bias", 1.0),
    [Fault("aileron", "bias", 1.0), "elevator"], [{"surface": "aileron", "kind": "bias"}],
], ids=repr)
def test_bad_faults_spec_raises(spec: Any) -> None:
    with pytest.raises(ValueError, match=r"\bfaults\b"):
        UASFaultEnv(faults=spec)
    env = UASFaultEnv(faults="none")
    with pytest.raises(ValueError, match=r"options\['faults'\]"):
        env.reset(seed=0, options={"faults": spec})


def test_unknown_preset_raises() -> None:
    with pytest.raises(ValueError, match=r"(?s)preset.*paper-foo.*paper-floating"):
        UASFaultEnv(faults="paper-foo")
    env = UASFaultEnv(faults="none")
    with pytest.raises(ValueError, match="paper-foo"):
        env.reset(seed=0, options={"faults": "paper-foo"})


def test_unknown_reset_option_raises() -> None:
    env = UASFaultEnv()
    with pytest.raises(ValueError, match=r"(?s)unknown.*'fault'"):
        env.reset(seed=0, options={"fault": "none"})
    env.reset(seed=0, options={"faults": "none"})  # the one documented key works


@pytest.mark.parametrize("mode", ["foo", "", "Effective", None])
def test_bad_action_mode_raises(mode: Any) -> None:
    with pytest.raises(ValueError, match="action_mode"):
        UASFaultEnv(action_mode=mode)


@pytest.mark.parametrize("field, value", [
    ("dt", 0.0), ("dt", -0.01), ("dt", math.nan), ("dt", math.inf), ("dt", 0.5),
    ("dt", "0.01"), ("dt", None),
    ("substeps", 0), ("substeps", 1.5),
    ("duration", 0.0), ("duration", -1.0), ("duration", math.nan),
])
def test_bad_numeric_argument_raises(field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field):
        UASFaultEnv(**{field: value})


@pytest.mark.parametrize("args, kwargs, field", [
    (("rudder", "bias", 1.0), {}, "surface"),
    (("aileron", "stuck", 1.0), {}, "kind"),
    (("aileron", "bias", -1.0), {}, "start"),
    (("aileron", "bias", math.nan), {}, "start"),
    (("aileron", "bias", math.inf), {}, "start"),
    (("aileron", "bias", 5.0, 5.0), {}, "end"),
    (("aileron", "bias", 5.0, 4.0), {}, "end"),
    (("aileron", "bias", 5.0, math.nan), {}, "end"),
    (("aileron", "bias", 1.0), {"amplitude": 0.1}, "amplitude"),
    (("aileron", "bias", 1.0), {"bias": 10.0}, "bias"),
    (("elevator", "hard_over", 1.0), {"direction": 0}, "direction"),
    (("elevator", "floating", 1.0), {"bandwidth": -1.0}, "bandwidth"),
    (("elevator", "loss_of_effectiveness", 1.0), {"effectiveness": 1.5}, "effectiveness"),
])
def test_invalid_fault_raises_naming_field(args: tuple[Any, ...], kwargs: dict[str, Any],
                                           field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Fault(*args, **kwargs)


# ----------------------------------------------------------------------------------------
# Actions: scaling, clipping, sign conventions
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("action_mode, big, clipped", [
    ("effective", [5.0, -7.0, 3.0], [1.0, -1.0, 1.0]),
    ("effective", [-5.0, 1e6, -2.0], [-1.0, 1.0, -1.0]),
    ("surfaces", [5.0, -5.0, 2.0, -3.0, 9.0], [1.0, -1.0, 1.0, -1.0, 1.0]),
])
def test_out_of_range_actions_are_clipped(action_mode: str, big: list[float],
                                          clipped: list[float]) -> None:
    kwargs = {"action_mode": action_mode, "faults": "random", "wind": "moderate",
              "sampler": early_sampler()}
    env_big, env_ref = UASFaultEnv(**kwargs), UASFaultEnv(**kwargs)
    env_big.reset(seed=4)
    env_ref.reset(seed=4)
    for _ in range(30):
        ob, rb, tb, _, ib = env_big.step(np.array(big))
        orf, rr, tr, _, ir = env_ref.step(np.array(clipped))
        assert ob.tobytes() == orf.tobytes()
        assert rb == rr and tb == tr
        assert ib["true_state"] == ir["true_state"]
        assert ib["actuators"] == ir["actuators"]
        np.testing.assert_array_equal(ob[15:], np.array(clipped, dtype=np.float32))


def test_effective_action_scaling_as_documented() -> None:
    env = UASFaultEnv(faults="none", noise=False)
    env.reset(seed=0)
    *_, info = env.step(np.array([0.5, -0.2, 0.0]))
    act = info["actuators"]
    assert act["aileron_cmd"] == pytest.approx(0.5 * AILERON_LIMIT, rel=1e-12)
    assert act["aileron_left_cmd"] == pytest.approx(0.5 * AILERON_LIMIT, rel=1e-12)
    assert act["aileron_right_cmd"] == pytest.approx(-0.5 * AILERON_LIMIT, rel=1e-12)
    assert act["elevator_cmd"] == pytest.approx(-0.2 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["elevator_left_cmd"] == pytest.approx(-0.2 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["elevator_right_cmd"] == pytest.approx(-0.2 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["throttle_cmd"] == pytest.approx(0.5, rel=1e-12)
    *_, info = env.step(np.array([0.0, 0.0, -1.0]))
    assert info["actuators"]["throttle_cmd"] == 0.0
    *_, info = env.step(np.array([0.0, 0.0, 1.0]))
    assert info["actuators"]["throttle_cmd"] == 1.0


def test_surfaces_action_scaling_as_documented() -> None:
    env = UASFaultEnv(faults="none", noise=False, action_mode="surfaces")
    env.reset(seed=0)
    a = np.array([0.2, 0.6, -0.4, 0.1, 0.0])
    *_, info = env.step(a)
    act = info["actuators"]
    assert act["aileron_left_cmd"] == pytest.approx(0.2 * AILERON_LIMIT, rel=1e-12)
    assert act["aileron_right_cmd"] == pytest.approx(0.6 * AILERON_LIMIT, rel=1e-12)
    assert act["elevator_left_cmd"] == pytest.approx(-0.4 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["elevator_right_cmd"] == pytest.approx(0.1 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["throttle_cmd"] == pytest.approx(0.5, rel=1e-12)
    # Effective values are (left - right) / 2 and (left + right) / 2.
    assert act["aileron_cmd"] == pytest.approx(-0.2 * AILERON_LIMIT, rel=1e-12)
    assert act["elevator_cmd"] == pytest.approx(-0.15 * ELEVATOR_LIMIT, rel=1e-12)
    assert act["aileron"] == pytest.approx(
        0.5 * (act["aileron_left"] - act["aileron_right"]), rel=1e-12)
    assert act["elevator"] == pytest.approx(
        0.5 * (act["elevator_left"] + act["elevator_right"]), rel=1e-12)


def _pulse(index: int, delta: float, steps: int) -> dict[str, float]:
    env = UASFaultEnv(faults="none", noise=False)
    obs, _ = env.reset(seed=0)
    action = trim_action(obs, env)
    action[index] += delta
    for _ in range(steps):
        *_, info = env.step(action)
    return info["true_state"]


def test_positive_aileron_rolls_right() -> None:
    ts = _pulse(0, 0.2, 50)
    assert ts["p"] > 0.0 and ts["phi"] > 0.0
    ts = _pulse(0, -0.2, 50)
    assert ts["p"] < 0.0 and ts["phi"] < 0.0


def test_positive_elevator_pitches_nose_down() -> None:
    ts = _pulse(1, 0.1, 30)
    assert ts["q"] < 0.0
    ts = _pulse(1, -0.1, 30)
    assert ts["q"] > 0.0


# ----------------------------------------------------------------------------------------
# Reward
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("action_mode", ["effective", "surfaces"])
def test_reward_terms_sum_and_follow_the_formula(action_mode: str) -> None:
    env = UASFaultEnv(action_mode=action_mode, faults="random", wind="moderate",
                      sampler=early_sampler())
    task = env.task
    obs, info = env.reset(seed=8)
    assert tuple(info["reward_terms"]) == REWARD_KEYS
    rng = np.random.default_rng(0)
    prev = trim_action(obs, env)
    lower = task.alive_bonus - task.w_airspeed - task.w_altitude - task.w_roll - 4 * task.w_effort
    for k in range(1500):
        # Mostly small moves around the previous action, with occasional jumps past [-1, 1].
        scale = 3.0 if k % 97 == 0 else 0.05
        action = np.clip(prev + scale * rng.uniform(-1.0, 1.0, prev.shape), -1.5, 1.5)
        obs, reward, terminated, _, info = env.step(action)
        terms = info["reward_terms"]
        assert tuple(terms) == REWARD_KEYS
        assert isinstance(reward, float)
        assert math.fsum(terms.values()) == pytest.approx(reward, abs=1e-12)
        assert lower - 1e-12 <= reward <= task.alive_bonus + 1e-12
        ts, ref = info["true_state"], info["references"]
        applied = np.clip(action, -1.0, 1.0)
        expected = {
            "alive": task.alive_bonus,
            "airspeed": -task.w_airspeed * min(
                (ts["airspeed"] - ref["airspeed"]) ** 2 / task.s_airspeed ** 2, 1.0),
            "altitude": -task.w_altitude * min(
                (-ts["down"] - ref["altitude"]) ** 2 / task.s_altitude ** 2, 1.0),
            "roll": -task.w_roll * min((ts["phi"] - ref["roll"]) ** 2 / task.s_roll ** 2, 1.0),
            "effort": -task.w_effort * float(np.mean((applied - np.clip(prev, -1, 1)) ** 2)),
        }
        if k == 0:  # the reset's trim action is only known to float32 from the observation
            assert terms["effort"] == pytest.approx(expected.pop("effort"), abs=1e-6)
            terms = {key: v for key, v in terms.items() if key != "effort"}
        assert terms == pytest.approx(expected, rel=1e-9, abs=1e-15)
        prev = action
        if terminated:
            break


# ----------------------------------------------------------------------------------------
# Info and measurements
# ----------------------------------------------------------------------------------------


def test_measurement_names_are_documented_order() -> None:
    assert tuple(uasfault_env.MEASUREMENT_NAMES) == MEASUREMENT_ORDER


def _check_info(info: dict[str, Any]) -> None:
    assert STEP_INFO_KEYS <= set(info)
    assert tuple(info["true_state"]) == TRUE_STATE_KEYS
    assert all(isinstance(v, float) for v in info["true_state"].values())
    m = info["measurement"]
    assert isinstance(m, np.ndarray) and m.dtype == np.float64 and m.shape == (13,)
    assert set(info["actuators"]) == ACTUATOR_KEYS
    assert all(isinstance(v, float) for v in info["actuators"].values())
    assert tuple(info["faults"]) == SIDES
    assert set(info["faults"].values()) <= {"none", *FAULT_KINDS}
    assert tuple(info["reward_terms"]) == REWARD_KEYS
    assert tuple(info["references"]) == REFERENCE_KEYS
    assert isinstance(info["time"], float)
    assert isinstance(info["termination"], str)


@pytest.mark.parametrize("action_mode", ["effective", "surfaces"])
def test_info_keys_types_and_time(action_mode: str) -> None:
    env = UASFaultEnv(action_mode=action_mode, faults="paper-floating")
    obs, info = env.reset(seed=0)
    _check_info(info)
    assert isinstance(info["scheduled_faults"], tuple)
    assert info["scheduled_faults"] == preset("paper-floating")
    assert info["time"] == 0.0
    assert info["references"] == {"airspeed": 27.5, "altitude": 200.0, "roll": 0.0}
    trim = trim_action(obs, env)
    for k in range(1, 201):
        _, _, terminated, _, info = env.step(trim)
        _check_info(info)
        assert not terminated
        assert info["termination"] == ""
        assert info["time"] == pytest.approx(k * DT, abs=1e-9)


def test_reset_state_is_the_trimmed_cruise() -> None:
    env = UASFaultEnv(faults="none", noise=False)
    _, info = env.reset(seed=0)
    ts, act = info["true_state"], info["actuators"]
    tp = env.trim_point
    assert ts["airspeed"] == pytest.approx(27.5, abs=1e-9)
    assert -ts["down"] == pytest.approx(200.0, abs=1e-9)
    assert ts["phi"] == 0.0 and ts["p"] == 0.0 and ts["q"] == 0.0 and ts["r"] == 0.0
    assert act["elevator"] == pytest.approx(tp.elevator, abs=1e-12)
    assert act["aileron"] == pytest.approx(tp.aileron, abs=1e-12)
    assert act["throttle"] == pytest.approx(tp.throttle, abs=1e-12)
    assert info["measurement"][11] == pytest.approx(tp.thrust, rel=1e-9)


@pytest.mark.parametrize("action_mode", ["effective", "surfaces"])
def test_noiseless_measurement_equals_truth(action_mode: str) -> None:
    env = UASFaultEnv(action_mode=action_mode, faults="random", noise=False,
                      wind="moderate", sampler=early_sampler())
    obs, info = env.reset(seed=2)
    rng = np.random.default_rng(1)
    trim = trim_action(obs, env)
    for k in range(400):
        ts, m, ref = info["true_state"], info["measurement"], info["references"]
        for i, name in enumerate(MEASUREMENT_ORDER[:11]):
            assert m[i] == ts[name], f"step {k}: measurement {name} {m[i]} != {ts[name]}"
        assert math.isfinite(m[11]) and m[11] > 0.0  # thrust, N
        assert m[12] == -ts["down"]  # barometric altitude, m
        np.testing.assert_array_equal(obs[:12], m[:12].astype(np.float32))
        expected_errors = [ts["airspeed"] - ref["airspeed"], -ts["down"] - ref["altitude"],
                           ts["phi"] - ref["roll"]]
        np.testing.assert_allclose(obs[12:15], expected_errors, atol=1e-4)
        obs, _, terminated, _, info = env.step(trim + 0.1 * rng.uniform(-1, 1, trim.shape))
        assert not terminated


def test_sensor_noise_matches_documented_std() -> None:
    """Paper, Section IV: 0.3, 0.3, 1.2 m/s on u, v, w and 0.1 deg (deg/s) on angles/rates;
    air data and altitude defaults from SensorParams (0.3 m/s, 0.1 deg, 0.5 m)."""
    env = UASFaultEnv(faults="none", noise=True)
    obs, info = env.reset(seed=21)
    trim = trim_action(obs, env)
    expected = {"u": 0.3, "v": 0.3, "w": 1.2, "p": 0.1 * DEG, "q": 0.1 * DEG,
                "r": 0.1 * DEG, "phi": 0.1 * DEG, "theta": 0.1 * DEG, "airspeed": 0.3,
                "alpha": 0.1 * DEG, "beta": 0.1 * DEG}
    errors: dict[str, list[float]] = {name: [] for name in [*expected, "altitude"]}
    for _ in range(3000):
        obs, _, _, _, info = env.step(trim)
        ts, m = info["true_state"], info["measurement"]
        for name in expected:
            errors[name].append(m[MEASUREMENT_ORDER.index(name)] - ts[name])
        errors["altitude"].append(float(obs[13]) - (-ts["down"] - 200.0))
    expected["altitude"] = 0.5
    for name, std in expected.items():
        e = np.asarray(errors[name])
        assert abs(e.mean()) < 0.1 * std, name  # 5.5 standard errors
        assert e.std() == pytest.approx(std, rel=0.1), name  # ~7.7 standard errors


# ----------------------------------------------------------------------------------------
# Faults
# ----------------------------------------------------------------------------------------


def fly_pid(env: UASFaultEnv, seed: int, steps: int,
            perturb: Callable[[int, np.ndarray], np.ndarray] | None = None
            ) -> list[dict[str, Any]]:
    """Fly ``steps`` steps of the fault-blind PID autopilot (:func:`conftest.fly_episode`),
    optionally perturbing its action; the infos after every step (the flight must survive)."""
    flight = fly_episode(env, seed=seed, steps=steps,
                         perturb=None if perturb is None else lambda k, a, _o, _i: perturb(k, a))
    flight.assert_survived()
    assert flight.steps == steps
    return flight.infos[1:]


def _active(faults: Sequence[Fault], target: str, k: int) -> bool:
    return any(f.surface == target and f.active(step_time(k)) for f in faults)


def _sweep(faults: Sequence[Fault], scale: float) -> Callable[[int, np.ndarray], np.ndarray]:
    """Sweep the commanded aileron/elevator while a fault holds that surface."""
    def perturb(k: int, action: np.ndarray) -> np.ndarray:
        s = math.sin(2.0 * math.pi * 0.5 * step_time(k))
        if _active(faults, "aileron", k):
            action[0] = scale * s
        if _active(faults, "elevator", k):
            action[1] = action[1] + 0.5 * scale * s
        return action
    return perturb


@pytest.fixture(scope="module")
def lock_flight() -> list[dict[str, Any]]:
    env = UASFaultEnv(faults="paper-lock-in-place", noise=False)
    return fly_pid(env, 0, 6600, _sweep(preset("paper-lock-in-place"), 0.8))


@pytest.fixture(scope="module")
def floating_flights() -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Two flights whose faulted-surface commands differ by +/-0.3 during the windows."""
    faults = preset("paper-floating")

    def offset(sign: float) -> Callable[[int, np.ndarray], np.ndarray]:
        def perturb(k: int, action: np.ndarray) -> np.ndarray:
            if _active(faults, "aileron", k):
                action[0] += sign * 0.3
            if _active(faults, "elevator", k):
                action[1] += sign * 0.3
            return action
        return perturb

    return tuple(fly_pid(UASFaultEnv(faults="paper-floating", noise=False), 0, 8600,
                         offset(sign)) for sign in (1.0, -1.0))  # type: ignore[return-value]


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_fault_schedule_is_exact(name: str, lock_flight: list[dict[str, Any]],
                                        floating_flights: tuple[list[dict[str, Any]], ...]
                                        ) -> None:
    infos = lock_flight if name == "paper-lock-in-place" else floating_flights[0]
    faults = preset(name)
    assert max(f.end or math.inf for f in faults) < len(infos) * DT  # flight covers windows
    wrong = [(surface, k, step_time(k), info["faults"][surface])
             for surface in SIDES for k, info in enumerate(infos)
             if info["faults"][surface] != expected_kind(faults, surface, step_time(k))]
    assert not wrong, ("info['faults'] disagrees with the preset's windows at "
                       f"(surface, step k, k dt, reported): {wrong}")


def test_lock_in_place_holds_lock_angle_while_command_sweeps(
        lock_flight: list[dict[str, Any]]) -> None:
    for fault in preset("paper-lock-in-place"):
        position = fault.parameters["position"]
        assert position is not None
        ks = [k for k in range(len(lock_flight))
              if fault.start + 1.0 <= step_time(k) < fault.end - DT]
        name = fault.surface  # "aileron" or "elevator" (effective surface)
        sides = {"aileron": (("aileron_left", 1.0), ("aileron_right", -1.0)),
                 "elevator": (("elevator_left", 1.0), ("elevator_right", 1.0))}[name]
        cmd = np.array([lock_flight[k]["actuators"][f"{name}_cmd"] for k in ks])
        assert cmd.max() - cmd.min() > 5.0 * DEG, "the command must actually sweep"
        for k in ks:
            act = lock_flight[k]["actuators"]
            assert act[name] == pytest.approx(position, abs=1e-4), (fault, step_time(k))
            for side, sign in sides:
                assert act[side] == pytest.approx(sign * position, abs=1e-4), (fault, side)


def test_floating_surface_ignores_its_command(
        floating_flights: tuple[list[dict[str, Any]], list[dict[str, Any]]]) -> None:
    up, down = floating_flights
    for fault in preset("paper-floating"):
        name = fault.surface
        ks = [k for k in range(len(up)) if fault.start + 1.0 <= step_time(k) < fault.end - DT]
        pos_up = np.array([up[k]["actuators"][name] for k in ks])
        pos_down = np.array([down[k]["actuators"][name] for k in ks])
        cmd_up = np.array([up[k]["actuators"][f"{name}_cmd"] for k in ks])
        cmd_down = np.array([down[k]["actuators"][f"{name}_cmd"] for k in ks])
        # Commands differ, surfaces do not: the surface floats whatever the command.
        assert np.abs(cmd_up - cmd_down).min() > 0.1 * DEG
        np.testing.assert_allclose(pos_up, pos_down, atol=1e-5, err_msg=repr(fault))
        # And the surface departs from its command by degrees (amplitude 4 deg std).
        assert np.abs(pos_up - cmd_up).max() > 2.0 * DEG, fault
        assert np.std(pos_up) > 1.0 * DEG, fault
        assert all(up[k]["faults"][s] == "floating" for k in ks for s in SIDES
                   if s.startswith(name))


def test_reset_option_faults_override_for_one_episode_only() -> None:
    custom = [Fault("elevator_left", "hard_over", 0.5)]
    env = UASFaultEnv(faults="paper-floating", noise=False)
    obs, info = env.reset(seed=0, options={"faults": custom})
    assert info["scheduled_faults"] == tuple(custom)
    trim = trim_action(obs, env)
    for _ in range(60):
        *_, info = env.step(trim)
    assert info["faults"] == {"aileron_left": "none", "aileron_right": "none",
                              "elevator_left": "hard_over", "elevator_right": "none"}
    _, info = env.reset(seed=0)
    assert info["scheduled_faults"] == preset("paper-floating")
    for _ in range(60):
        *_, info = env.step(trim)
    assert set(info["faults"].values()) == {"none"}
    _, info = env.reset(seed=0, options={"faults": "none"})
    assert info["scheduled_faults"] == ()
    _, info = env.reset(seed=0, options={"faults": "paper-lock-in-place"})
    assert info["scheduled_faults"] == preset("paper-lock-in-place")


def test_hard_over_runs_to_upper_limit_at_rate_limit() -> None:
    fault = Fault("elevator_left", "hard_over", 1.0)
    env = UASFaultEnv(faults=[fault], noise=False)
    obs, info = env.reset(seed=0)
    trim = trim_action(obs, env)
    max_step = SURFACE_RATE * DT
    previous = info["actuators"]
    reached = None
    for k in range(140):
        *_, info = env.step(trim)
        act = info["actuators"]
        assert info["faults"]["elevator_left"] == expected_kind([fault], "elevator_left",
                                                                step_time(k))
        # The healthy side keeps following its (constant) trim command.
        assert act["elevator_right"] == pytest.approx(act["elevator_right_cmd"], abs=1e-7)
        if info["faults"]["elevator_left"] == "hard_over":
            expected = min(previous["elevator_left"] + max_step, ELEVATOR_LIMIT)
            assert act["elevator_left"] == pytest.approx(expected, abs=1e-12), step_time(k)
            if reached is None and act["elevator_left"] == pytest.approx(ELEVATOR_LIMIT,
                                                                         abs=1e-12):
                reached = k
        previous = act
    assert reached is not None, "the surface never reached the +25 deg limit"
    start_pos = env.trim_point.elevator
    assert reached == 100 + math.ceil((ELEVATOR_LIMIT - start_pos) / max_step) - 1
    assert previous["elevator_left"] == pytest.approx(ELEVATOR_LIMIT, abs=1e-12)


# ----------------------------------------------------------------------------------------
# Healthy-surface ground truth
# ----------------------------------------------------------------------------------------


def servo_reference(p: float, cmd: float, tau: float, rate: float, limit: float) -> float:
    """The actuators module's healthy servo, written from its docstring: the command
    saturated to the travel, an exact first-order lag step, the rate limit, the travel."""
    target = min(max(cmd, -limit), limit)
    step = (1.0 - math.exp(-DT / tau)) * (target - p)
    step = min(max(step, -rate * DT), rate * DT)
    return min(max(p + step, -limit), limit)


def fly_surfaces(env: gym.Env[np.ndarray, np.ndarray], seed: int,
                 steps: int) -> list[dict[str, Any]]:
    """Commands that jump about (rate limit) and to the travel, held briefly."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trim = obs[15:20].astype(np.float64)
    out = [info]
    action = trim
    for k in range(steps):
        if k % 15 == 0:
            action = trim + np.append(rng.uniform(-1.5, 1.5, 4), 0.0)
        *_, terminated, _, info = env.step(action)
        out.append(info)
        if terminated:
            break
    return out


def assert_healthy_is_the_servo(flight: list[dict[str, Any]], tau: Sequence[float],
                                rate: Sequence[float]) -> None:
    limits = (AILERON_LIMIT, AILERON_LIMIT, ELEVATOR_LIMIT, ELEVATOR_LIMIT)
    expected = [flight[0]["actuators"][s] for s in SIDES]  # at trim after reset
    for info in flight[1:]:
        act = info["actuators"]
        expected = [servo_reference(p, act[f"{s}_cmd"], tau[c], rate[c], limits[c])
                    for c, (p, s) in enumerate(zip(expected, SIDES, strict=True))]
        got = [act[f"{s}_healthy"] for s in SIDES]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert act["aileron_healthy"] == 0.5 * (got[0] - got[1])
        assert act["elevator_healthy"] == 0.5 * (got[2] + got[3])


def test_healthy_surfaces_are_the_commanded_servo_response_without_faults() -> None:
    env = UASFaultEnv(action_mode="surfaces", faults="none")
    flight = fly_surfaces(env, 0, 300)
    assert len(flight) > 200
    assert_healthy_is_the_servo(flight, [0.05] * 4, [SURFACE_RATE] * 4)
    for info in flight:  # no fault: the surfaces are where healthy ones are, exactly
        act = info["actuators"]
        assert all(act[f"{s}_healthy"] == act[s] for s in SIDES)
        assert act["aileron_healthy"] == act["aileron"]
        assert act["elevator_healthy"] == act["elevator"]
    moves = np.array([[i["actuators"][s] for s in SIDES] for i in flight])
    assert np.abs(np.diff(moves, axis=0)).max() == pytest.approx(SURFACE_RATE * DT)
    assert np.abs(moves[:, 0]).max() > 0.95 * AILERON_LIMIT  # commands at the travel


def test_healthy_surfaces_differ_from_the_faulty_ones_under_a_fault() -> None:
    fault = Fault("elevator_left", "lock_in_place", 0.5, position=3.0 * DEG)
    env = UASFaultEnv(action_mode="surfaces", faults=[fault])
    flight = fly_surfaces(env, 1, 300)
    assert_healthy_is_the_servo(flight, [0.05] * 4, [SURFACE_RATE] * 4)
    late = [i["actuators"] for i in flight if i["time"] > 1.5]  # 20 time constants on
    gap = [abs(a["elevator_left_healthy"] - a["elevator_left"]) for a in late]
    assert max(gap) > 5.0 * DEG  # the healthy surface follows the command, the locked not
    assert all(a["elevator_left"] == pytest.approx(3.0 * DEG, abs=1e-6) for a in late)
    assert all(a[f"{s}_healthy"] == a[s] for a in late for s in SIDES[:2] + SIDES[3:])


def test_healthy_surfaces_follow_the_realised_servos() -> None:
    env = UASFaultEnv(action_mode="surfaces", faults="none",
                      plant_uncertainty=uasfault_env.PlantUncertainty(servo=0.5))
    flight = fly_surfaces(env, 2, 200)
    tau = flight[0]["plant"]["actuators"]["tau"]
    rate = flight[0]["plant"]["actuators"]["rate"]
    assert np.ptp(tau[:4]) > 0.005 and np.ptp(rate[:4]) > 0.1  # channels differ
    assert_healthy_is_the_servo(flight, tau, rate)


# ----------------------------------------------------------------------------------------
# Termination and nominal flight
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("index, value, allowed", [
    (1, 1.0, {"ground", "pitch", "airspeed", "alpha"}),  # full nose-down elevator
    (1, -1.0, FAILURE_REASONS),  # full nose-up elevator
    (0, 1.0, FAILURE_REASONS),  # full right aileron
    (0, -1.0, FAILURE_REASONS),  # full left aileron
])
def test_full_deflection_terminates_with_documented_reason(index: int, value: float,
                                                           allowed: set[str]) -> None:
    env = UASFaultEnv(faults="none", noise=False)
    obs, _ = env.reset(seed=0)
    action = trim_action(obs, env)
    action[index] = value
    for k in range(3000):
        _, _, terminated, truncated, info = env.step(action)
        assert truncated is False
        bad = violated(info["true_state"])
        assert terminated == bool(bad), (k, info["termination"], bad)
        if terminated:
            break
        assert info["termination"] == ""
    assert terminated, "full deflection for 30 s did not terminate"
    assert info["termination"] in allowed
    assert info["termination"] in bad


def test_trim_hold_flies_level_for_100_s() -> None:
    env = UASFaultEnv(faults="none", noise=False)
    obs, info = env.reset(seed=0)
    action = trim_action(obs, env)
    worst = {"altitude": 0.0, "airspeed": 0.0, "rate": 0.0}
    for k in range(1, 10_001):
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated, info["termination"]
        assert truncated is (k == 10_000)  # the episode lasts duration = 100 s
        ts = info["true_state"]
        worst["altitude"] = max(worst["altitude"], abs(-ts["down"] - 200.0))
        worst["airspeed"] = max(worst["airspeed"], abs(ts["airspeed"] - 27.5))
        worst["rate"] = max(worst["rate"], abs(ts["p"]), abs(ts["q"]))
    assert worst["altitude"] < 1.0, worst
    assert worst["airspeed"] < 0.1, worst
    assert worst["rate"] < 1e-4, worst
    assert info["time"] == pytest.approx(100.0, abs=1e-9)



def test_single_env_info_equals_the_batched_info_row() -> None:
    """The single env's fast per-row info carries exactly the batched info's row, with the
    same keys in the same order."""
    from uasfault_env.env import info_row

    env = UASFaultEnv(faults="paper-floating", wind="moderate")
    obs, _ = env.reset(seed=3)
    for _ in range(2100):  # past the first floating onset (20 s)
        obs, *_ = env.step(obs[15:18])
    fast, slow = env.flight.row_info(0), info_row(env.flight.info(), 0)

    def same(a: object, b: object) -> bool:
        if isinstance(a, dict) and isinstance(b, dict):
            return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            return np.array_equal(np.asarray(a), np.asarray(b))
        return type(a) is type(b) and a == b

    assert same(fast, slow)
    assert fast["faults"]["aileron_left"] == "floating"


def test_reset_in_wind_starts_trimmed_relative_to_the_air() -> None:
    """In steady wind and turbulence the aircraft starts at the trim airspeed and alpha."""
    env = UASFaultEnv(faults="none", wind=WindParams(steady_ned=(3.0, -4.0, 0.5),
                                                     turbulence="severe"))
    tp = env.trim_point
    for seed in range(20):
        _, info = env.reset(seed=seed)
        ts = info["true_state"]
        assert ts["airspeed"] == pytest.approx(env.task.airspeed, abs=1e-9)
        assert ts["alpha"] == pytest.approx(tp.alpha, abs=1e-9)
        assert ts["beta"] == pytest.approx(0.0, abs=1e-9)


def test_sensor_faults_are_accepted_as_reset_options_with_their_ground_truth() -> None:
    from uasfault_env.sensor_faults import SensorFault

    env = UASFaultEnv(faults="none")
    fault = SensorFault("theta", "bias", 0.05, 0.08, bias=0.1)
    obs, info = env.reset(seed=0, options={"faults": [fault]})
    assert info["scheduled_sensor_faults"] == (fault,) and info["scheduled_faults"] == ()
    seen = []
    for _ in range(10):
        obs, _, _, _, info = env.step(obs[15:18])
        seen.append(info["sensor_faults"]["theta"])
        assert set(info["sensor_faults"].values()) <= {"none", "bias"}
    assert seen == ["none"] * 4 + ["bias"] * 3 + ["none"] * 3
    with pytest.raises(ValueError, match=r"options\['faults'\]: a SensorFault on channel "
                                         r"'psi', which the suite flown does not carry"):
        env.reset(seed=0, options={"faults": [SensorFault("psi", "stuck", 1.0)]})


def test_a_vector_env_mixes_suites_only_with_equal_channels() -> None:
    from uasfault_env.sensors import SensorParams
    from uasfault_env.vector_env import UASFaultVectorEnv

    envs = UASFaultVectorEnv(2, sensors=["paper", SensorParams(u=0.6)], faults="none")
    obs, _ = envs.reset(seed=0)
    single = UASFaultEnv(sensors=SensorParams(u=0.6), faults="none")
    assert np.array_equal(single.reset(seed=1)[0], obs[1])
    with pytest.raises(ValueError, match=r"sensors\[1\]: a vector env mixes suites only "
                                         r"with equal channels"):
        UASFaultVectorEnv(2, sensors=["paper", "small-uas"])
    with pytest.raises(ValueError, match=r"sensors: a per-environment list needs "
                                         r"num_envs=3 entries, got 2"):
        UASFaultVectorEnv(3, sensors=["paper", "paper"])
