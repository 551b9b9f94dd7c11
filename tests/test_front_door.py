"""Regression tests of issue 13, part 2: the bugs and traps a new user meets first.

Copies that fly like the original, references that cannot be trimmed, the evaluation
script without the detector, SB3's infos, episode length and the control step, argument
checks, the detector on Gymnasium's own vector envs, headless rendering, and a soak test.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import math
import os
import pickle
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from agents.ftpid import FaultTolerantPID, FTParams
from agents.pid import BatchPIDAutopilot, PeriodMismatchError, PIDAutopilot, PIDGains
from agents.residual import ResidualPIDAction, ResidualPIDVectorAction
from detectors import UKFBankObservation, UKFBankVectorObservation
from detectors.bank import BankParams
from detectors.decision import DecisionParams
from uasfault_env import TaskParams, TrimError, trim, trim_range
from uasfault_env._numba_cache import COMPILE_NOTICE
from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import FaultSampler
from uasfault_env.params import AerosondeParams
from uasfault_env.references import Manoeuvres
from uasfault_env.sensors import SensorParams
from uasfault_env.vector_env import UASFaultVectorEnv

ROOT = Path(__file__).resolve().parents[1]
Copier = Callable[[Any], Any]
COPIERS: dict[str, Copier] = {"pickle": lambda o: pickle.loads(pickle.dumps(o)),
                              "deepcopy": copy.deepcopy}


def assert_same(a: Any, b: Any, where: str = "") -> None:
    """``a`` and ``b`` equal bit for bit (nested dicts, arrays, NaN equal to NaN)."""
    if isinstance(a, (tuple, list)):
        assert isinstance(b, type(a)) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        if a.dtype.kind == "f":
            assert a.tobytes() == b.tobytes(), where
        else:
            assert np.array_equal(a, b), where
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, where


# ----------------------------------------------------------------------------------------
# 1. Copies fly exactly like the original
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("how", sorted(COPIERS))
def test_a_copy_made_before_the_first_reset_measures(how: str) -> None:
    env = COPIERS[how](gym.make("UASFault-v0", faults="none"))
    obs, _ = env.reset(seed=0)
    seen = []
    for _ in range(100):
        obs, *_ = env.step(obs[15:])
        seen.append(obs[:12].copy())
    assert np.abs(seen[-1]).max() > 1.0  # airspeed ~27.5 m/s, not 0
    assert not np.array_equal(seen[0], seen[-1])  # the sensors' noise moves


def _single(detector: bool) -> Any:
    env = gym.make("UASFault-v0", faults="paper-floating", wind="moderate")
    return UKFBankObservation(env) if detector else env


def _vector(detector: bool) -> Any:
    envs = gym.make_vec("UASFault-v0", num_envs=3, wind="moderate", max_episode_steps=150,
                        sampler=FaultSampler(p_nominal=0.0, onset_range=(0.2, 1.0)))
    return UKFBankVectorObservation(envs) if detector else envs


@pytest.mark.parametrize("detector", [False, True], ids=["plain", "detector"])
@pytest.mark.parametrize("how", sorted(COPIERS))
def test_a_copy_made_mid_flight_flies_the_original_trajectory(how: str,
                                                              detector: bool) -> None:
    env = _single(detector)
    obs, _ = env.reset(seed=3)
    trim_action = obs[15:18].copy()
    rng = np.random.default_rng(0)
    actions = [trim_action + 0.05 * rng.standard_normal(3).astype(np.float32)
               for _ in range(250)]
    for a in actions[:50]:
        env.step(a)
    twin = COPIERS[how](env)
    for k, a in enumerate(actions[50:]):
        assert_same(env.step(a), twin.step(a), f"step {k}")
    # And they reset alike: the copy carries the generator on.
    assert_same(env.reset(), twin.reset(), "reset")


@pytest.mark.parametrize("detector", [False, True], ids=["plain", "detector"])
@pytest.mark.parametrize("how", sorted(COPIERS))
def test_a_vector_copy_made_mid_flight_flies_the_original_trajectory(how: str,
                                                                     detector: bool) -> None:
    envs = _vector(detector)
    obs, _ = envs.reset(seed=4)
    pilot = BatchPIDAutopilot(3)
    for _ in range(60):
        obs, *_ = envs.step(pilot.act(obs))
    twin, twin_pilot = COPIERS[how]((envs, pilot))
    twin_obs = obs.copy()
    for k in range(150):  # through an autoreset (150-step episodes)
        out, twin_out = envs.step(pilot.act(obs)), twin.step(twin_pilot.act(twin_obs))
        assert_same(out, twin_out, f"step {k}")
        obs, twin_obs = out[0], twin_out[0]


def _shared_pairs(obj: object) -> set[tuple[str, str]]:
    arrays = {k: v for k, v in vars(obj).items() if isinstance(v, np.ndarray)}
    return {(a, b) for a in arrays for b in arrays
            if a < b and np.shares_memory(arrays[a], arrays[b])}


@pytest.mark.parametrize("how", sorted(COPIERS))
def test_copies_keep_every_array_view_attached(how: str) -> None:
    """Wherever two array attributes of one object share memory (a view kept as an
    attribute), they still do in a copy: found generically, so a view added later is
    held to it too."""
    single = UKFBankObservation(gym.make("UASFault-v0"))
    vector = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=2))
    for wrapper in (single, vector):
        base = wrapper.unwrapped
        twin = COPIERS[how](wrapper)
        tbase = twin.unwrapped
        pairs = [(o, t) for o, t in ((base.sim, tbase.sim), (base.flight, tbase.flight),
                                     (base.sim.sensing, tbase.sim.sensing),
                                     (wrapper.bank, twin.bank),
                                     (wrapper.decision, twin.decision))]
        assert _shared_pairs(wrapper.bank) and _shared_pairs(wrapper.decision)
        for original, copied in pairs:
            assert _shared_pairs(copied) == _shared_pairs(original), type(original).__name__
        # The step kernel's arguments are still the copy's own arrays.
        for name, array in tbase.sim.step_args._asdict().items():
            if isinstance(array, np.ndarray):
                assert any(array is a for a in (*vars(tbase.sim).values(),
                                                *vars(tbase.sim.sensing).values(),
                                                tbase.sim.fault_noise.buffer,
                                                tbase.sim.fault_noise.cursor,
                                                tbase.sim.wind_noise.buffer,
                                                tbase.sim.wind_noise.cursor,
                                                tbase.sim.sensor_noise.buffer,
                                                tbase.sim.sensor_noise.cursor)), name


# ----------------------------------------------------------------------------------------
# 2. References that cannot be trimmed within the surfaces' travel
# ----------------------------------------------------------------------------------------

LOW, HIGH = trim_range()


def test_feasible_range_of_the_default_aerosonde() -> None:
    """The range (documented in uasfault_env.trim): the elevator's travel bounds it below,
    the throttle above; its ends trim, 0.1 m/s beyond them does not."""
    assert (LOW, HIGH) == (19.9, 36.6)
    limit = ActuatorParams().elevator_limit
    slow, fast = trim(LOW), trim(HIGH)
    assert abs(slow.elevator) <= limit and abs(slow.elevator) > limit - math.radians(1.0)
    assert fast.throttle > 0.99
    for va in (LOW - 0.1, HIGH + 0.1):
        with pytest.raises(TrimError):
            trim(va)


def test_feasible_range_follows_the_elevator_travel() -> None:
    wide = ActuatorParams(elevator_limit=math.radians(35.0))
    low, high = trim_range(actuators=wide)
    assert low is not None and 17.5 < low < LOW and high == HIGH
    trim(18.0, actuators=wide)  # -34.9 deg: within 35 deg of travel


@pytest.mark.parametrize("airspeed", [14.0, 18.0, 45.0])
def test_untrimmable_reference_airspeed_is_refused(airspeed: float) -> None:
    with pytest.raises(TrimError, match=r"feasible airspeeds are 19\.9 to 36\.6 m/s"):
        trim(airspeed)
    with pytest.raises(ValueError,
                       match=r"TaskParams\.airspeed.*feasible airspeeds are 19\.9 to 36\.6"):
        gym.make("UASFault-v0", task=TaskParams(airspeed=airspeed))
    with pytest.raises(ValueError, match=r"TaskParams\.airspeed"):
        gym.make_vec("UASFault-v0", num_envs=2, task=TaskParams(airspeed=airspeed))


def test_the_elevator_beyond_its_travel_is_named() -> None:
    with pytest.raises(TrimError, match=r"-34\.9 deg, beyond its travel of \+/-25\.0 deg"):
        trim(18.0)


# ----------------------------------------------------------------------------------------
# 3. The evaluation script: a controller that needs the detector, without it
# ----------------------------------------------------------------------------------------


def test_evaluate_ftpid_without_detector_exits_2_with_one_line(
        capsys: pytest.CaptureFixture[str]) -> None:
    spec = importlib.util.spec_from_file_location("evaluate_script",
                                                  ROOT / "scripts" / "evaluate.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    status = script.main(["--controller", "ftpid", "--no-detector", "--suite", "nominal",
                          "--limit", "1"])
    err = capsys.readouterr().err
    assert status == 2
    # The compile notice is printed by whichever call compiles first in the process.
    lines = [line for line in err.strip().splitlines() if line != COMPILE_NOTICE]
    assert len(lines) == 1 and "ftpid" in lines[0] and "detector" in lines[0], err
    assert "Traceback" not in err


# ----------------------------------------------------------------------------------------
# 4. SB3's VecEnv adapter passes the infos on
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_sb3_vec_env_passes_each_env_info(mode: AutoresetMode) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.sb3_vec import SB3VecEnv

    venv = SB3VecEnv(UASFaultVectorEnv(2, faults="none", max_episode_steps=3,
                                       autoreset_mode=mode))
    venv.seed(0)
    obs = venv.reset()
    trim_action = obs[:, 15:].copy()
    for k in range(1, 4):
        venv.step_async(trim_action)
        obs, _, dones, infos = venv.step_wait()
        for i, info in enumerate(infos):
            assert info["time"] == pytest.approx(0.01 * k)  # the step's, not the reset's
            assert set(info["true_state"]) >= {"airspeed", "phi", "down"}
            assert info["termination"] == "" and info["faults"]["aileron_left"] == "none"
            assert isinstance(info["measurement"], np.ndarray)
            assert info["TimeLimit.truncated"] is (k == 3)
            assert ("terminal_observation" in info) is (k == 3)
            assert not any(key.startswith("_") for key in info), i
            assert "final_info" not in info and "final_obs" not in info
        assert dones.tolist() == [k == 3] * 2
    assert all(info["terminal_observation"].shape == (18,) for info in infos)
    assert venv.reset_infos[0]["time"] == 0.0  # the new episode's reset info


# ----------------------------------------------------------------------------------------
# 5. Episode length in seconds; the control step
# ----------------------------------------------------------------------------------------

#: The default flight (PID, 3,000 steps, random faults, moderate turbulence, seed 7: see
#: default_flight_hash), pinned when the trim's linear algebra left BLAS
#: (:mod:`uasfault_env.portable_linalg`). Before, it depended on the CPU: OpenBLAS, which
#: NumPy's lstsq called, picks its kernels by CPU, and the flight hashed b8f82259... on
#: Haswell kernels (AVX2 machines), 1acb53ce... on Sandybridge ones and 501a9a4a... on
#: SkylakeX ones (AVX-512), the last being this pin's: those kernels' trims came out
#: correctly rounded.
DEFAULT_FLIGHT_SHA256 = "501a9a4a44c4cf6f973eb4e1894c4d27b61fc370c3ae50e7c7186afd1683a1fc"
#: OpenBLAS kernel sets (``OPENBLAS_CORETYPE``) that any x86-64 machine with AVX2 runs, and
#: under which the old trims differed in their last bits.
BLAS_KERNELS = ("Haswell", "Sandybridge")


def default_flight_hash(steps: int = 3000, seed: int = 7) -> str:
    """SHA-256 of a default-configured flight: observations, rewards, flags, true states
    and measurements, every step."""
    env = gym.make("UASFault-v0", faults="random", wind="moderate")
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=seed)
    pilot.reset()
    h = hashlib.sha256()
    h.update(obs.tobytes())
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(pilot.act(obs, info))
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        h.update(bytes([term, trunc]))
        h.update(np.array(list(info["true_state"].values())).tobytes())
        h.update(info["measurement_substeps"].tobytes())
        if term or trunc:
            break
    return h.hexdigest()


def _flight_hash_with(environment: dict[str, str]) -> str:
    """:func:`default_flight_hash` in another process, with ``environment`` added."""
    code = ("import sys; sys.path.insert(0, sys.argv[1]); "
            "from test_front_door import default_flight_hash; print(default_flight_hash())")
    proc = subprocess.run([sys.executable, "-c", code, str(ROOT / "tests")],
                          env={**os.environ, **environment}, capture_output=True, text=True,
                          timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()[-1]


@pytest.mark.slow
@pytest.mark.parametrize("kernels", BLAS_KERNELS)
def test_default_flight_is_unchanged_bit_for_bit_whatever_the_blas(kernels: str) -> None:
    assert _flight_hash_with({"OPENBLAS_CORETYPE": kernels}) == DEFAULT_FLIGHT_SHA256


def test_default_episode_is_100_s_of_0_01_s_steps() -> None:
    env = gym.make("UASFault-v0")
    assert env.unwrapped.dt == 0.01 and env.unwrapped.episode_steps == 10_000
    assert env.spec is not None and env.spec.max_episode_steps is None
    fine = gym.make("UASFault-v0", dt=0.001)
    assert fine.unwrapped.dt == 0.001 and fine.unwrapped.episode_steps == 100_000
    envs = gym.make_vec("UASFault-v0", num_envs=2, dt=0.002, substeps=5)
    assert envs.dt == 0.01 and envs.max_episode_steps == 10_000


@pytest.mark.parametrize(("dt", "substeps", "steps"), [(0.001, 1, 50), (0.01, 2, 3),
                                                        (0.005, 2, 5)])
def test_episode_ends_at_duration_whatever_the_step(dt: float, substeps: int,
                                                    steps: int) -> None:
    """duration 0.05 s: 50 steps of 1 ms, 3 of 20 ms (rounded up), 5 of 10 ms."""
    env = gym.make("UASFault-v0", faults="none", dt=dt, substeps=substeps, duration=0.05)
    assert env.unwrapped.dt == pytest.approx(dt * substeps)
    obs, _ = env.reset(seed=0)
    for k in range(1, steps + 1):
        obs, _, terminated, truncated, info = env.step(obs[15:])
        assert not terminated and truncated is (k == steps), k
    assert info["time"] == pytest.approx(steps * dt * substeps)
    envs = gym.make_vec("UASFault-v0", num_envs=2, faults="none", dt=dt, substeps=substeps,
                        duration=0.05)
    obs, _ = envs.reset(seed=0)
    for k in range(1, steps + 1):
        obs, _, _, truncated, _ = envs.step(obs[:, 15:])
        assert truncated.tolist() == [k == steps] * 2, k


def test_a_step_limit_can_only_shorten_the_episode() -> None:
    envs = UASFaultVectorEnv(2, faults="none", duration=0.05, max_episode_steps=100)
    assert envs.max_episode_steps == 5
    assert UASFaultVectorEnv(1, faults="none", max_episode_steps=7).max_episode_steps == 7


def test_controllers_refuse_another_period_than_the_env() -> None:
    env = gym.make("UASFault-v0", faults="none", dt=0.002)
    obs, info = env.reset(seed=0)
    pilot = PIDAutopilot()
    obs, *_, info = env.step(pilot.act(obs, info))
    with pytest.raises(PeriodMismatchError, match=r"dt=0\.01 s.*steps 0\.002 s.*env\."
                                                  r"unwrapped\.dt"):
        pilot.act(obs, info)
    # Built with the env's step it flies, and its integrators use that step.
    pilot = PIDAutopilot(dt=env.unwrapped.dt)
    assert pilot.gains.dt == 0.002
    obs, info = env.reset(seed=0)
    pilot.reset()
    for _ in range(20):
        obs, *_, info = env.step(pilot.act(obs, info))
    denv = UKFBankObservation(gym.make("UASFault-v0", faults="none", dt=0.0025, substeps=2))
    obs, info = denv.reset(seed=0)
    ft = FaultTolerantPID()
    obs, *_, info = denv.step(ft.act(obs, info))
    with pytest.raises(PeriodMismatchError):
        ft.act(obs, info)
    ft = FaultTolerantPID(dt=denv.unwrapped.dt)
    assert ft.gains.dt == 0.005
    obs, info = denv.reset(seed=0)
    ft.reset()
    for _ in range(3):
        obs, *_, info = denv.step(ft.act(obs, info))


def test_batch_pid_and_residuals_take_the_env_step() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=2, faults="none", dt=0.004)
    obs, info = envs.reset(seed=0)
    batch = BatchPIDAutopilot(2)
    obs, *_, info = envs.step(batch.act(obs, info))
    with pytest.raises(PeriodMismatchError):
        batch.act(obs, info)
    batch = BatchPIDAutopilot(2, dt=envs.dt)
    obs, info = envs.reset(seed=0)
    for _ in range(3):
        obs, *_, info = envs.step(batch.act(obs, info))
    res = ResidualPIDAction(gym.make("UASFault-v0", faults="none", dt=0.004))
    assert res.pilot.gains.dt == 0.004
    obs, _ = res.reset(seed=0)
    for _ in range(3):
        res.step(np.zeros(3, dtype=np.float32))
    vres = ResidualPIDVectorAction(envs, base="pid")
    assert vres.pilot.gains.dt == 0.004


def test_default_controllers_keep_their_period() -> None:
    assert PIDAutopilot().gains.dt == 0.01
    assert FaultTolerantPID().gains.dt == 0.01
    assert BatchPIDAutopilot(2).gains.dt == 0.01
    res = ResidualPIDAction(gym.make("UASFault-v0", faults="none"))
    assert res.pilot.gains.dt == 0.01


# ----------------------------------------------------------------------------------------
# 6. Argument checks
# ----------------------------------------------------------------------------------------

NUMPY_NUMBERS = [{"dt": np.float32(0.01)}, {"dt": np.float64(0.005)},
                 {"substeps": np.int64(2)}, {"substeps": np.int32(3)},
                 {"duration": np.float32(5.0)}, {"noise": np.bool_(False)}]


@pytest.mark.parametrize("kwargs", NUMPY_NUMBERS, ids=lambda k: next(iter(k)))
def test_numpy_numbers_are_accepted_as_numbers(kwargs: dict[str, Any]) -> None:
    env = gym.make("UASFault-v0", faults="none", **kwargs)
    obs, _ = env.reset(seed=0)
    env.step(obs[15:])
    envs = gym.make_vec("UASFault-v0", num_envs=np.int64(2), faults="none", **kwargs)
    obs, _ = envs.reset(seed=0)
    envs.step(obs[:, 15:])
    assert isinstance(env.unwrapped.sim.substeps, int) and isinstance(env.unwrapped.dt, float)
    base = env.unwrapped  # the episode: the fewest steps that last its duration
    assert (base.episode_steps - 1) * base.dt < base.duration
    assert base.duration <= base.episode_steps * base.dt * (1.0 + 1e-6)


def test_a_float32_step_still_makes_10_000_steps_of_100_s() -> None:
    assert gym.make("UASFault-v0", dt=np.float32(0.01)).unwrapped.episode_steps == 10_000


#: A float field of each parameter dataclass (a tuple field where it has one).
PARAMETER_FIELDS = [(TaskParams, "airspeed"), (AerosondeParams, "mass"),
                    (AerosondeParams, "alpha_range"), (SensorParams, "u"),
                    (Manoeuvres, "quiet"), (Manoeuvres, "airspeed_range"),
                    (ActuatorParams, "tau_surface"), (BankParams, "q_rate"),
                    (DecisionParams, "threshold"), (FTParams, "probe_window"),
                    (PIDGains, "kp_roll")]


@pytest.mark.parametrize(("cls", "name"), PARAMETER_FIELDS,
                         ids=lambda v: getattr(v, "__name__", v))
@pytest.mark.parametrize("kind", [np.float32, np.int64, np.float64])
def test_parameter_dataclasses_take_numpy_numbers_as_the_numbers_they_are(
        cls: type, name: str, kind: type) -> None:
    default = getattr(cls(), name)
    given = (tuple(kind(round(v)) for v in default) if isinstance(default, tuple)
             else kind(round(default) or 1))
    stored = getattr(cls(**{name: given}), name)
    if isinstance(default, tuple):
        assert all(type(v) is float for v in stored) and stored == tuple(map(float, given))
    else:
        assert type(stored) is float and stored == float(given)


@pytest.mark.parametrize(("cls", "name"), PARAMETER_FIELDS,
                         ids=lambda v: getattr(v, "__name__", v))
@pytest.mark.parametrize("bad", [True, "1.0", None])
def test_parameter_dataclasses_refuse_non_numbers_naming_the_field(
        cls: type, name: str, bad: object) -> None:
    default = getattr(cls(), name)
    if isinstance(default, tuple):
        bad = (bad, default[1])
    if bad is None and name == "airspeed_range":
        pytest.skip("None is Manoeuvres.airspeed_range's 'never'")
    with pytest.raises((TypeError, ValueError), match=rf"{cls.__name__}\.{name} must be"):
        cls(**{name: bad})


WRONG_TYPES = [
    ({"sensors": {"u": 0.3}}, r"sensors must be a preset name .*SensorSuite"),
    ({"task": {"airspeed": 25.0}}, r"task must be a TaskParams or None"),
    ({"airframe": "x"}, r"airframe must be an AerosondeParams or None"),
    ({"actuators": {}}, r"actuators must be an ActuatorParams or None"),
    ({"sampler": "random"}, r"sampler must be a FaultSampler or None"),
    ({"noise": "no"}, r"noise must be True or False"),
    ({"noise": 0}, r"noise must be True or False"),
    ({"dt": "0.01"}, r"dt must be a finite number in \(0, 0\.1\] s"),
    ({"dt": True}, r"dt must be a finite number"),
    ({"substeps": 2.0}, r"substeps must be an integer >= 1"),
    ({"duration": None}, r"duration must be a finite number"),
    ({"action_mode": 3}, r"action_mode must be one of \('effective', 'surfaces'\)"),
]


@pytest.mark.parametrize(("kwargs", "message"), WRONG_TYPES, ids=lambda v: str(v)[:20])
def test_wrong_types_are_refused_naming_the_field(kwargs: dict[str, Any],
                                                  message: str) -> None:
    with pytest.raises(TypeError, match=message):
        gym.make("UASFault-v0", **kwargs)
    with pytest.raises(TypeError, match=message):
        gym.make_vec("UASFault-v0", num_envs=2, **kwargs)
    with pytest.raises(ValueError, match=message):  # also a ValueError, as before
        UASFaultVectorEnv(2, **kwargs)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"dt": 0.0}, r"dt must be a finite number in \(0, 0\.1\] s, got 0\.0"),
    ({"dt": 0.2}, r"dt must be"), ({"substeps": 0}, r"substeps must be an integer >= 1"),
    ({"duration": -1.0}, r"duration must be"), ({"action_mode": "both"}, "action_mode"),
])
def test_out_of_range_values_are_refused(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make("UASFault-v0", **kwargs)


def test_num_envs_is_checked() -> None:
    with pytest.raises(TypeError, match="num_envs must be an integer >= 1"):
        UASFaultVectorEnv(2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        UASFaultVectorEnv(0)


@pytest.mark.parametrize("action", [np.array(["0.1", "0", "0"]), ["0.1", "0", "0"],
                                    np.array([True, False, True]),
                                    np.array([0.1, 0.0, 0.0], dtype=object)],
                         ids=["str-array", "str-list", "bool", "object"])
def test_actions_that_are_not_numbers_are_refused(action: Any) -> None:
    env = gym.make("UASFault-v0", faults="none", disable_env_checker=True)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be an array of numbers"):
        env.step(action)
    envs = UASFaultVectorEnv(1, faults="none")
    envs.reset(seed=0)
    with pytest.raises(TypeError, match="action must be an array of numbers"):
        envs.step(np.asarray(action)[np.newaxis])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"airframe": "x"}, "airframe must be an AerosondeParams or None"),
    ({"actuators": {}}, "actuators must be an ActuatorParams or None"),
    ({"replace_measurements": "yes"}, "replace_measurements must be True or False"),
    ({"engine": 1}, "engine must be one of"),
    ({"bank_params": {}}, "bank_params must be a BankParams or None"),
    ({"decision_params": {}}, "decision_params must be a DecisionParams or None"),
])
def test_detector_wrappers_refuse_wrong_types(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(TypeError, match=message):
        UKFBankObservation(gym.make("UASFault-v0"), **kwargs)
    with pytest.raises(TypeError, match=message):
        UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=2), **kwargs)


# ----------------------------------------------------------------------------------------
# 7. The detector on Gymnasium's sync and async vector envs
# ----------------------------------------------------------------------------------------


def test_vector_detector_on_gymnasium_vector_envs_names_the_route_that_works() -> None:
    sync = gym.make_vec("UASFault-v0", num_envs=2, vectorization_mode="sync")
    route = (r"vectorization_mode='sync', wrappers=\[detectors\.UKFBankObservation\]\) "
             r"\(or 'async'\)")
    with pytest.raises(ValueError, match=route):
        UKFBankVectorObservation(sync)
    sync.close()
    # The route named works: each env wrapped in the single detector.
    envs = gym.make_vec("UASFault-v0", num_envs=2, vectorization_mode="sync",
                        wrappers=[UKFBankObservation], faults="none")
    obs, info = envs.reset(seed=0)
    assert obs.shape == (2, 26)
    obs, *_, info = envs.step(obs[:, 15:18])
    assert info["detector"]["fault"]["aileron"].shape == (2,)
    envs.close()


# ----------------------------------------------------------------------------------------
# 8. render_mode="human" without a display
# ----------------------------------------------------------------------------------------


def test_human_rendering_without_a_display_warns_once(monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib

    from uasfault_env.render import HeadlessRenderWarning

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    env = gym.make("UASFault-v0", faults="none", render_mode="human")
    obs, _ = env.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            obs, *_ = env.step(obs[15:])
    headless = [w for w in caught if issubclass(w.category, HeadlessRenderWarning)]
    assert len(headless) == 1
    text = str(headless[0].message)
    assert "'agg'" in text and "DISPLAY" in text and "rgb_array" in text
    env.close()


# ----------------------------------------------------------------------------------------
# 9. Soak: a million aircraft-steps of faults and severe turbulence under the FTPID
# ----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_soak_a_million_aircraft_steps_with_the_detector_and_ftpid() -> None:
    """256 aircraft x 4,000 steps (40 s episodes, autoreset), random faults (every
    episode, onsets within 30 s), severe turbulence, the fault-tolerant PID (batched) on
    the detector: no exception, every observation and detector output finite, and the
    covariance repairs counted in the info, per aircraft, as the bank counts them."""
    n, steps = 256, 4000
    sampler = FaultSampler(p_nominal=0.0, onset_range=(1.0, 30.0))
    envs = UKFBankVectorObservation(gym.make_vec(
        "UASFault-v0", num_envs=n, wind="severe", sampler=sampler, duration=40.0))
    # The batched fault-tolerant PID: row i acts as one FaultTolerantPID on env i
    # (tests/test_batch.py), reading the vector env's info["detector"] itself.
    pilot = FaultTolerantPID(dt=envs.unwrapped.dt).batch(n)
    obs, info = envs.reset(seed=2024)
    pilot.reset()
    ended = np.zeros(n, dtype=np.bool_)
    episodes = 0
    for _ in range(steps):
        if ended.any():
            pilot.reset(ended)
        actions = pilot.act(obs, info)
        obs, _, terminated, truncated, info = envs.step(actions)
        ended = terminated | truncated
        episodes += int(ended.sum())
        assert np.isfinite(obs).all()
        det = info["detector"]
        for key in ("delta_hat", "delta_std", "delta_calibrated", "residual", "healthy"):
            for surface in ("aileron", "elevator"):
                assert np.isfinite(det[key][surface]).all(), key
        assert np.isfinite(det["x_hat"]).all()
    repairs = info["detector"]["covariance_repairs"]
    assert repairs.shape == (n,) and repairs.dtype.kind == "i" and (repairs >= 0).all()
    assert int(repairs.sum()) == envs.bank.repairs
    assert episodes >= n  # every aircraft flew at least one whole episode
    envs.close()
