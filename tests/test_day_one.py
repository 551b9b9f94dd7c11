"""Regression tests of the day-one traps a researcher meets (the front door, part 5).

Faults that would start after the episode, suite files that are empty or misspelt, a
training run too short to show anything, models trained with plain stable-baselines3,
the evaluation figure's paired comparison, progress in a redirected log, one name for one
thing (``airframe=``, ``--wind``), batched controllers built and reset like single ones,
and one plant-uncertainty rule. Every refusal is checked by its message.
"""

from __future__ import annotations

import importlib.util
import inspect
import io
import json
import math
import sys
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents.base import BatchController
from agents.evaluation import compare_on_common, summarise
from agents.ftpid import BatchFaultTolerantPID, FaultTolerantPID
from agents.pid import BatchPIDAutopilot, PIDAutopilot
from agents.suites import SCENARIO_FIELDS, Scenario, load_suite, make_scenario
from uasfault_env import AerosondeParams, Fault, SensorFault, trim, trim_range
from uasfault_env.config import EnvConfig

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str) -> ModuleType:
    """``scripts/<name>.py`` as a module (not a package: loaded from its path)."""
    spec = importlib.util.spec_from_file_location(f"{name}_script", ROOT / "scripts" /
                                                  f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def train() -> ModuleType:
    """``scripts/train.py`` (stable-baselines3 and torch: imported once per module)."""
    pytest.importorskip("stable_baselines3")
    return _script("train")


@pytest.fixture(scope="module")
def evaluate() -> ModuleType:
    """``scripts/evaluate.py``."""
    return _script("evaluate")


# ----------------------------------------------------------------------------------------
# A fault that starts at or after the episode's end is refused
# ----------------------------------------------------------------------------------------
LATE = Fault("elevator", "bias", 120.0)
LATE_MESSAGE = (r"starts at 120 s, at or after the episode's end \(duration = 100 s\), so "
                r"it would never act")


def test_env_refuses_a_fault_after_the_episode_naming_the_field_and_the_duration() -> None:
    with pytest.raises(ValueError, match=r"^faults\[1\]: Fault\('elevator', 'bias'\) "
                       + LATE_MESSAGE):
        gym.make("UASFault-v0", faults=[Fault("aileron", "bias", 5.0), LATE])
    with pytest.raises(ValueError, match=r"^faults\[0\]: Fault\('elevator', 'bias'\) starts "
                       r"at 30 s, at or after the episode's end \(duration = 30 s\)"):
        gym.make("UASFault-v0", faults=[Fault("elevator", "bias", 30.0)], duration=30.0)
    with pytest.raises(ValueError, match=r"^faults\[0\]: SensorFault\('airspeed', 'stuck'\) "
                       r"starts at 100 s"):
        gym.make("UASFault-v0", faults=[SensorFault("airspeed", "stuck", 100.0)])
    env = gym.make("UASFault-v0", faults="none")
    with pytest.raises(ValueError, match=r"^options\['faults'\]\[0\]: Fault\('elevator', "
                       r"'bias'\) " + LATE_MESSAGE):
        env.reset(seed=0, options={"faults": [LATE]})
    cfg = EnvConfig(faults=[Fault("elevator", "bias", 50.0)])
    with pytest.raises(ValueError, match=r"duration = 40 s"):  # a shorter episode re-checks
        EnvConfig.build(cfg, duration=40.0)


def test_vector_env_refuses_a_late_fault_shared_or_per_environment() -> None:
    with pytest.raises(ValueError, match=r"^faults\[1\]\[0\]: Fault\('elevator', 'bias'\) "
                       + LATE_MESSAGE):
        gym.make_vec("UASFault-v0", num_envs=2, faults=[[], [LATE]])
    vec = gym.make_vec("UASFault-v0", num_envs=2, faults="none", duration=10.0)
    with pytest.raises(ValueError, match=r"^options\['faults'\]\[0\]: Fault\('elevator', "
                       r"'bias'\) starts at 120 s.*duration = 10 s"):
        vec.reset(seed=0, options={"faults": [LATE]})


def test_a_fault_just_before_the_end_and_the_paper_presets_in_short_episodes_fly() -> None:
    env = gym.make("UASFault-v0", faults=[Fault("elevator", "bias", 99.99)])
    _, info = env.reset(seed=0)
    assert info["scheduled_faults"] == (Fault("elevator", "bias", 99.99),)
    # A preset names the paper's 100 s scenario: a shorter episode flies what starts in it.
    env = gym.make("UASFault-v0", faults="paper-lock-in-place", duration=30.0)
    assert len(env.reset(seed=0)[1]["scheduled_faults"]) == 4


def test_a_scenario_refuses_a_late_fault_or_sensor_fault() -> None:
    with pytest.raises(ValueError, match=r"^Scenario 'x': faults\[0\]: Fault\('elevator', "
                       r"'bias'\) starts at 120 s.*duration = 100 s"):
        make_scenario((LATE,), 1, 100.0, name="x")
    with pytest.raises(ValueError, match=r"^Scenario 'y': sensor_faults\[0\]: SensorFault\("
                       r"'airspeed', 'stuck'\) starts at 5 s.*duration = 5 s"):
        make_scenario((), 1, 5.0, name="y",
                      sensor_faults=(SensorFault("airspeed", "stuck", 5.0),))


def test_a_suite_file_with_a_late_fault_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "late.json"
    path.write_text(json.dumps([{"faults": [{"surface": "elevator", "kind": "bias",
                                             "start": 12.0}],
                                 "seed": 1, "duration": 10.0, "turbulence": "none"}]))
    with pytest.raises(ValueError, match=r"faults\[0\].*starts at 12 s.*duration = 10 s"):
        load_suite(path)


# ----------------------------------------------------------------------------------------
# Suite files: empty ones refused, unknown fields named as unknown
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("", r"is empty: it must hold a list of scenarios"),
    ("  \n", r"is empty"),
    ("[]", r"holds no scenarios: a suite needs at least one"),
    ('{"scenarios": []}', r"holds no scenarios"),
])
def test_an_empty_suite_file_is_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "empty.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_suite(path)


def test_evaluate_exits_2_on_an_empty_suite(tmp_path: Path, evaluate: ModuleType,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "empty.json"
    path.write_text("[]")
    assert evaluate.main(["--controller", "pid", "--suite", str(path)]) == 2
    assert "holds no scenarios" in capsys.readouterr().err


def test_a_misspelt_field_is_reported_as_unknown_not_as_a_missing_one(tmp_path: Path) -> None:
    path = tmp_path / "typo.json"
    path.write_text(json.dumps([{"faults": [], "seed": 1, "duration": 2.0,
                                 "turbulance": "moderate"}]))
    with pytest.raises(ValueError) as err:
        load_suite(path)
    message = str(err.value)
    assert message.startswith("scenario 0: unknown field(s) ['turbulance']")
    assert "did you mean 'turbulence'?" in message
    assert f"allowed: {sorted(SCENARIO_FIELDS)}" in message
    assert "missing" not in message
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['colour'\]; allowed"):
        Scenario.from_dict({"faults": [], "seed": 1, "duration": 2.0, "turbulence": "none",
                            "colour": "red"})
    with pytest.raises(ValueError, match=r"missing required field\(s\) \['turbulence'\]"):
        Scenario.from_dict({"faults": [], "seed": 1, "duration": 2.0})


# ----------------------------------------------------------------------------------------
# One plant-uncertainty rule: a scenario (and train.py) accepts what the env accepts
# ----------------------------------------------------------------------------------------
def _accepted(build: Any) -> bool:
    try:
        build()
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("spread", [0.0, 0.1, 0.5, 0.6, 0.8, 0.82, 0.99, 1.0, -0.1, math.nan])
def test_scenario_and_env_accept_the_same_plant_uncertainty(spread: float) -> None:
    env = _accepted(lambda: EnvConfig(plant_uncertainty=spread))
    scenario = _accepted(lambda: make_scenario((), 1, 2.0, plant_uncertainty=spread))
    assert scenario == env
    assert env == (0.0 <= spread < 0.818)  # [0, 1) and the Aerosonde's inertia bound


def test_the_plant_uncertainty_messages_name_the_field_and_the_rule(train: ModuleType) -> None:
    with pytest.raises(ValueError, match=r"Scenario 'z': 'plant_uncertainty' = 1.0 is not one "
                       r"the env flies: .*must be in \[0, 1\)"):
        make_scenario((), 1, 2.0, name="z", plant_uncertainty=1.0)
    with pytest.raises(ValueError, match=r"'plant_uncertainty' = 0.9 .*inertia tensor.*below "
                       r"0.818"):
        make_scenario((), 1, 2.0, plant_uncertainty=0.9)
    ok = train.build_parser().parse_args(["--plant-uncertainty", "0.6", "--out", "x"])
    train.validate(ok)  # 0.5 was train.py's own limit
    bad = train.build_parser().parse_args(["--plant-uncertainty", "1.5", "--out", "x"])
    with pytest.raises(ValueError, match=r"^--plant-uncertainty 1.5: .*\[0, 1\)"):
        train.validate(bad)


# ----------------------------------------------------------------------------------------
# One name for one thing: airframe= (trim), --wind (train.py)
# ----------------------------------------------------------------------------------------
def test_trim_takes_airframe_and_params_is_deprecated() -> None:
    airframe = AerosondeParams(mass=14.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new spelling warns nothing
        new = trim(27.5, airframe=airframe)
        low, high = trim_range(200.0, airframe=airframe)
    with pytest.warns(DeprecationWarning, match=r"trim\(params=...\) is deprecated.*"
                      r"trim\(airframe=...\)"):
        old = trim(27.5, params=airframe)
    with pytest.warns(DeprecationWarning, match=r"trim_range\(params=...\) is deprecated"):
        assert trim_range(200.0, params=airframe) == (low, high)
    assert old.elevator == new.elevator != trim(27.5).elevator
    assert (low, high) != trim_range()
    with pytest.raises(TypeError, match="give the airframe once, as airframe="):
        trim(27.5, airframe=airframe, params=airframe)


def test_train_takes_wind_and_turbulence_is_deprecated(train: ModuleType) -> None:
    parse = train.build_parser().parse_args
    new = parse(["--wind", "none,moderate", "--out", "x"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        train.validate(new)
    assert train.env_config(new, 4)["wind"] == ["none", "moderate"]
    assert train.env_config(parse(["--out", "x"]), 4)["wind"] == "none"
    old = parse(["--turbulence", "none,moderate", "--out", "x"])
    with pytest.warns(DeprecationWarning, match=r"--turbulence is deprecated.*use --wind"):
        train.validate(old)
    assert train.env_config(old, 4) == train.env_config(new, 4)
    both = parse(["--wind", "none", "--turbulence", "moderate", "--out", "x"])
    with pytest.raises(ValueError, match="--turbulence is the old name of --wind"):
        train.validate(both)
    with pytest.raises(SystemExit):
        parse(["--wind", "gale", "--out", "x"])


def test_a_config_written_with_turbulence_still_builds_its_training_env(
        tmp_path: Path, train: ModuleType) -> None:
    cfg = train.env_config(train.build_parser().parse_args(
        ["--faults", "none", "--wind", "none,moderate", "--out", "x"]), 2)
    cfg["turbulence"] = cfg.pop("wind")  # as the shipped policies' configs have it
    venv = train.make_training_env(cfg, 0.99, tmp_path)
    base = venv.venv.venv.env.unwrapped  # VecNormalize > VecMonitor > SB3VecEnv
    assert [w.turbulence for w in base.wind_params] == ["none", "moderate"]
    venv.close()


# ----------------------------------------------------------------------------------------
# train.py: a run too short to show anything says so; progress in a log is a few lines
# ----------------------------------------------------------------------------------------
def test_train_warns_when_no_episode_or_checkpoint_can_be_reached(train: ModuleType) -> None:
    """The issue's case: 30,000 steps over 16 environments of 30 s episodes (PPO rounds
    up to 2,048 steps each; one episode each needs 48,000), checkpoints every 50,000."""
    hyper = train.PPOHyper()
    lines = train.shortfalls("ppo", hyper, 30_000, 16, 3000, 30.0, 50_000)
    assert len(lines) == 2 and all("\n" not in line for line in lines)
    episode, checkpoint = lines
    assert episode.startswith("train.py: warning: no episode may finish: --timesteps 30000 "
                              "over 16 environments is 2,048 steps each")
    assert "fewer than an episode's 3,000 (--episode-seconds 30)" in episode
    assert episode.endswith("one episode each needs --timesteps 48000")
    assert checkpoint.startswith("train.py: warning: no checkpoint will be written: "
                                 "--checkpoint-every 50000")
    assert checkpoint.endswith("the first needs --timesteps 50000")
    assert train.shortfalls("ppo", hyper, 48_000, 16, 3000, 30.0, 40_000) == []
    assert train.shortfalls("ppo", hyper, 48_000, 16, 3000, 30.0, 0) == []
    sac = train.shortfalls("sac", train.SACHyper(), 1000, 2, 800, 8.0, 0)
    assert len(sac) == 1 and "is 500 steps each, fewer than an episode's 800" in sac[0]


def test_training_log_reports_the_first_episode_and_ten_progress_lines(
        train: ModuleType) -> None:
    """On a stream that is not a terminal: a line at each tenth of the steps (never a
    carriage return), the first finished episode at once, the recent statistics after."""
    stream = io.StringIO()
    log = train.TrainingLog(1000, stream, True, 0.01)
    for step in range(100, 1101, 100):  # 10 vector steps of 100 env-steps each
        log.num_timesteps = step
        infos = [{}, {"episode": {"r": 90.5, "l": 300, "t": 1.0}}] if step == 400 else [{}]
        log.locals = {"infos": infos}
        assert log._on_step()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines[2].startswith("train.py: 30% (300 of 1,000 steps, ")
    assert lines[3].startswith("train.py: first episode")  # at once, before the 40 % line
    assert [line for line in lines if "first episode" in line] == [
        "train.py: first episode finished at step 400: return 90.5 over 300 steps (3 s)"]
    progress = [line for line in lines if "%" in line]
    assert [line.split("%")[0] for line in progress] == [
        f"train.py: {k}" for k in range(10, 101, 10)]
    assert progress[0].endswith("no episode finished yet")
    assert progress[-1].endswith("1 episodes, the last 1: mean return 90.5, mean length "
                                 "300 steps")
    quiet = io.StringIO()
    bar = train.TrainingLog(1000, quiet, False, 0.01)  # a terminal: SB3's bar instead
    bar.num_timesteps, bar.locals = 1000, {"infos": [{}]}
    bar._on_step()
    assert quiet.getvalue() == ""


def test_train_takes_verbose_levels(train: ModuleType) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    parse = train.build_parser().parse_args
    assert [parse([*flags, "--out", "x"]).verbose for flags in
            ([], ["-v"], ["--verbose"], ["-vv"], ["--verbose", "--verbose"])] == [0, 1, 1, 2, 2]
    venv = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    hyper = train.parse_overrides(train.PPOHyper, ["n_steps=64", "batch_size=64"])
    assert train.make_model("ppo", hyper, venv, 0, "", 2).verbose == 2
    assert inspect.signature(train.make_model).parameters["verbose"].default == 0


# ----------------------------------------------------------------------------------------
# A model trained with plain stable-baselines3 evaluates
# ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plain_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A PPO model on UASFault-v0 saved by plain SB3 (untrained: its network is what
    counts here), as ``my_model.zip``."""
    from stable_baselines3 import PPO

    folder = tmp_path_factory.mktemp("plain")
    model = PPO("MlpPolicy", gym.make("UASFault-v0", faults="none"), n_steps=64,
                batch_size=64, seed=0, device="cpu")
    model.save(folder / "my_model")
    return folder / "my_model.zip"


def _load_plain(path: Path, **kwargs: Any) -> Any:
    from agents.sb3_policy import SB3Policy

    with pytest.warns(UserWarning) as record:
        policy = SB3Policy.load(path, **kwargs)
    said = [str(w.message) for w in record if "no config.json" in str(w.message)]
    assert len(said) == 1, said  # says so once
    return policy, said[0]


def test_a_plain_sb3_model_loads_with_an_inferred_config(plain_model: Path) -> None:
    policy, said = _load_plain(plain_model)
    assert (policy.algo, policy.detector, policy.action, policy.action_mode,
            policy.sensors, policy.observation_size) == ("ppo", False, "direct",
                                                         "effective", "paper", 18)
    assert policy.config["inferred"] is True and policy.normalizer is None
    for part in ("my_model.zip: no config.json: flying it as a plain stable-baselines3 PPO "
                 "model with an inferred config: direct actions, no detector, action_mode "
                 "'effective', the 'paper' sensors, 18 observation entries, not normalised",
                 "write a config.json beside it (its keys: agents/sb3_policy.py)"):
        assert part in said
    env = gym.make("UASFault-v0", faults="none")
    obs, info = env.reset(seed=0)
    policy.reset(seed=0)
    reference, _ = policy.model.predict(obs, deterministic=True)  # SB3's own, unnormalised
    np.testing.assert_allclose(policy.act(obs, info), np.clip(reference, -1, 1), atol=1e-5)
    batch = policy.batch(2)
    batch.reset(seed=[3, 4])
    np.testing.assert_array_equal(batch.act(np.stack([obs, obs]))[1], policy.act(obs, info))


def test_a_plain_model_uses_vecnormalize_beside_it_and_a_directory_loads(
        plain_model: Path, tmp_path: Path) -> None:
    import shutil

    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copy(plain_model, folder / "model.zip")
    stats = VecNormalize(DummyVecEnv([lambda: gym.make("UASFault-v0", faults="none")]))
    stats.obs_rms.mean[:] = 1.0
    stats.save(str(folder / "vecnormalize.pkl"))
    policy, said = _load_plain(folder)
    assert "normalised by its vecnormalize.pkl" in said and policy.path == folder
    obs = np.zeros(18, dtype=np.float32)
    np.testing.assert_allclose(policy.normalize(obs), np.clip(
        -1.0 / np.sqrt(1.0 + 1e-8), -10, 10), rtol=1e-6)
    other, _ = _load_plain(plain_model, vecnormalize=folder / "vecnormalize.pkl")
    np.testing.assert_array_equal(other.normalize(obs), policy.normalize(obs))


def test_a_plain_model_of_another_size_is_said_to_need_a_config(tmp_path: Path) -> None:
    from stable_baselines3 import SAC

    from detectors import UKFBankObservation

    env = UKFBankObservation(gym.make("UASFault-v0", faults="none"))
    SAC("MlpPolicy", env, buffer_size=100, device="cpu").save(tmp_path / "sac")
    policy, said = _load_plain(tmp_path / "sac.zip")
    assert policy.algo == "sac" and policy.observation_size == 26
    assert ("26 observation entries" in said and "the paper's sensors without the detector "
            "give 18 entries, so it will refuse their observations" in said)


def test_evaluate_flies_a_plain_model(plain_model: Path) -> None:
    from agents.evaluation import _load_sb3, make_factory

    _load_sb3.cache_clear()
    with pytest.warns(UserWarning, match="no config.json"):
        factory = make_factory(f"sb3:{plain_model}")
    assert factory().observation_size == 18  # type: ignore[attr-defined]


# ----------------------------------------------------------------------------------------
# Batched controllers are built and reset like single ones
# ----------------------------------------------------------------------------------------
def test_batch_on_the_class_builds_one_with_the_defaults() -> None:
    obs, _ = gym.make("UASFault-v0", faults="none").reset(seed=0)
    rows = np.stack([obs, obs])
    from_class, from_instance = PIDAutopilot.batch(2), PIDAutopilot().batch(2)
    assert type(from_class) is BatchPIDAutopilot and from_class.num == 2
    np.testing.assert_array_equal(from_class.act(rows), from_instance.act(rows))
    small = PIDAutopilot.batch(3, sensors="small-uas")
    assert small.reader.sensors.channels == PIDAutopilot(sensors="small-uas").sensors.channels
    ftpid = FaultTolerantPID.batch(4)
    assert type(ftpid) is BatchFaultTolerantPID and ftpid.num == 4
    with pytest.raises(ValueError, match="action_mode='effective' only"):
        FaultTolerantPID.batch(2, action_mode="surfaces")
    assert PIDAutopilot.batch.__doc__ == PIDAutopilot().batch.__doc__  # type: ignore[misc]


def test_sb3_policy_batch_on_the_class_says_how() -> None:
    from agents.sb3_policy import SB3Policy

    with pytest.raises(TypeError, match=r"SB3Policy.batch\(64\) needs a trained policy.*"
                       r"SB3Policy.load\(PATH\).batch\(64\)"):
        SB3Policy.batch(64)


@pytest.mark.parametrize("make", [lambda: PIDAutopilot.batch(3),
                                  lambda: FaultTolerantPID.batch(3)],
                         ids=["pid", "ftpid"])
def test_a_batch_controller_takes_a_seed_as_a_single_one_does(make: Any) -> None:
    batch = make()
    assert isinstance(batch, BatchController)
    batch.reset(seed=7)
    batch.reset(seed=[1, None, 3])
    batch.reset(np.array([True, False, True]), seed=[1, 2, 3])
    with pytest.raises(ValueError, match=r"reset: seed must be None, an int or a list of 3 "
                       r"ints"):
        batch.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"reset: mask must be None or a bool array of shape "
                       r"\(3,\), got 7; a seed goes by keyword, reset\(seed=...\)"):
        batch.reset(7)


# ----------------------------------------------------------------------------------------
# The evaluation figure: the paired comparison, one panel per condition
# ----------------------------------------------------------------------------------------
def _flight(controller: str, scenario: str, condition: str, survived: bool,
            errors: tuple[float, float, float]) -> dict[str, Any]:
    return {"controller": controller, "scenario": scenario, "condition": condition,
            "survived": survived, "recoverable": True, "airspeed_error": errors[0],
            "altitude_error": errors[1], "roll_error": errors[2], "effort": 0.01,
            "detector": False, "false_alarms": None, "faults": [], "kinds": [],
            "detection_delay": None, "detected": None, "hours": 0.01}


def test_the_evaluation_figure_pairs_the_controllers_per_condition(
        evaluate: ModuleType, tmp_path: Path) -> None:
    """``a`` crashes in s4, ``b`` in s2: each condition's panel compares them on the
    scenarios both survive, not each on its own survivors (whose means differ)."""
    rows = [_flight("a", "s1", "none/0%", True, (0.1, 0.1, 0.1)),
            _flight("b", "s1", "none/0%", True, (0.2, 0.2, 0.2)),
            _flight("a", "s2", "none/0%", True, (0.9, 0.9, 0.9)),
            _flight("b", "s2", "none/0%", False, (5.0, 5.0, 5.0)),
            _flight("a", "s3", "moderate/10%", True, (0.3, 0.0, 0.0)),
            _flight("b", "s3", "moderate/10%", True, (0.1, 0.0, 0.0)),
            _flight("a", "s4", "moderate/10%", False, (5.0, 5.0, 5.0)),
            _flight("b", "s4", "moderate/10%", True, (0.0, 0.9, 0.0))]
    data = evaluate.figure_data(rows)
    assert list(data) == [evaluate.WHOLE_SUITE, "none/0%", "moderate/10%"]
    for scope, picked in ((evaluate.WHOLE_SUITE, rows), ("none/0%", rows[:4]),
                          ("moderate/10%", rows[4:])):
        assert data[scope]["common"] == compare_on_common(picked)
    assert data["none/0%"]["common"]["scenarios"] == 1
    paired = data[evaluate.WHOLE_SUITE]["common"]["controllers"]["a"]["tracking_error"]
    assert paired == pytest.approx((0.3 + 0.3) / 2)  # s1 and s3
    assert summarise(rows)["a"]["tracking_error"] == pytest.approx((0.3 + 2.7 + 0.3) / 3)
    assert data["moderate/10%"]["survival"] == {"a": (0.5, 1, 2), "b": (1.0, 2, 2)}
    path = tmp_path / "figure.png"
    titles = evaluate.plot(rows, path)
    assert titles == [
        "the whole suite: survival, recoverable",
        "the whole suite: tracking error on the 2\nscenarios every controller survives",
        "none/0%: survival, recoverable",
        "none/0%: tracking error on the 1\nscenarios every controller survives",
        "moderate/10%: survival, recoverable",
        "moderate/10%: tracking error on the 1\nscenarios every controller survives"]
    assert path.stat().st_size > 10_000
