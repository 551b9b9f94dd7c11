"""The environment's configuration object (uasfault_env.config.EnvConfig)."""

from __future__ import annotations

import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from uasfault_env.config import EnvConfig
from uasfault_env.env import FlightBatch, UASFaultEnv
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorParams
from uasfault_env.task import TaskParams
from uasfault_env.vector_env import UASFaultVectorEnv
from uasfault_env.wind import WindParams


def fly(env: gym.Env, steps: int = 150, seed: int = 4) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(obs[15:18])
        out.append(obs)
    return out


def test_defaults_are_the_documented_ones() -> None:
    cfg = EnvConfig()
    assert (cfg.action_mode, cfg.faults, cfg.noise, cfg.dt, cfg.substeps, cfg.duration) == (
        "effective", "random", True, 0.01, 1, 100.0)
    assert cfg.airframe == AerosondeParams() and cfg.task == TaskParams()
    assert cfg.wind == WindParams() and cfg.manoeuvres is None
    assert cfg.sensor_params == SensorParams() and not cfg.plant_uncertainty.enabled


def test_keywords_and_a_ready_config_fly_the_same() -> None:
    kwargs = {"faults": "paper-floating", "wind": "moderate", "plant_uncertainty": 0.1,
              "substeps": 2, "dt": 0.005}
    cfg = EnvConfig(**kwargs)  # type: ignore[arg-type]
    by_keywords = gym.make("UASFault-v0", **kwargs)
    by_config = gym.make("UASFault-v0", config=cfg)
    assert by_keywords.unwrapped.config == cfg  # type: ignore[attr-defined]
    for a, b in zip(fly(by_keywords), fly(by_config), strict=True):
        assert np.array_equal(a, b)
    vec = UASFaultVectorEnv(2, config=cfg)
    obs, _ = vec.reset(seed=4)
    assert np.array_equal(obs[0], fly(by_config, steps=0)[0])


def test_keywords_replace_the_fields_of_a_config() -> None:
    cfg = EnvConfig(wind="light", duration=20.0)
    env = UASFaultEnv(config=cfg, noise=False, duration=30.0)
    assert env.config.wind == WindParams(turbulence="light")
    assert env.duration == 30.0 and env.episode_steps == 3000
    assert env.sensor_params == SensorParams.noiseless()
    explicit = SensorParams(u=0.5)
    assert EnvConfig.build(EnvConfig(sensors=explicit), noise=False).sensor_params == explicit
    assert cfg.duration == 20.0  # the given config is left as it was


def test_the_envs_attributes_read_the_config() -> None:
    task = TaskParams(airspeed=30.0)
    env = UASFaultEnv(task=task, substeps=3, wind="severe")
    assert env.task is task and env.config.task is task
    assert env.dt == pytest.approx(0.03) and env.flight.control_dt == env.dt
    assert env.airframe == AerosondeParams() and env.wind_params.turbulence == "severe"
    assert np.linalg.norm(env.trim_point.state[3:6]) == pytest.approx(30.0)  # u, v, w
    assert env.sim is env.flight.sim
    vec = UASFaultVectorEnv(2, wind=["light", None])
    assert vec.wind_params == (WindParams(turbulence="light"), WindParams())
    with pytest.raises(AttributeError):
        env.task = TaskParams()  # type: ignore[misc]


def test_frozen_and_picklable() -> None:
    cfg = EnvConfig(faults=["none", "paper-floating"], wind=("light", "none"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.dt = 0.02  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert cfg.faults == ("none", "paper-floating")
    env = gym.make("UASFault-v0", config=EnvConfig(faults="none"))
    assert env.spec is not None
    again = gym.make(env.spec)
    assert again.unwrapped.config == env.unwrapped.config  # type: ignore[attr-defined]


@pytest.mark.parametrize(("kwargs", "error", "words"), [
    ({"dt": 0.5}, ValueError, "dt"),
    ({"dt": "0.01"}, TypeError, "dt"),
    ({"substeps": 0}, ValueError, "substeps"),
    ({"duration": -1.0}, ValueError, "duration"),
    ({"action_mode": "direct"}, ValueError, "action_mode"),
    ({"noise": "no"}, TypeError, "noise"),
    ({"task": {}}, TypeError, "task"),
    ({"airframe": "x"}, TypeError, "airframe"),
    ({"wind": "gale"}, ValueError, "wind"),
    ({"wind": ["light", "gale"]}, ValueError, "wind[1]"),
    ({"faults": "paper-nothing"}, ValueError, "faults"),
    ({"faults": ["none", "x"]}, ValueError, "faults[1]"),
    ({"manoeuvres": "yes"}, ValueError, "manoeuvres"),
    ({"colour": "red"}, TypeError, "colour"),
])
def test_errors_name_the_field(kwargs: dict[str, object], error: type[Exception],
                               words: str) -> None:
    with pytest.raises(error, match=words.replace("[", r"\[")):
        EnvConfig.build(**kwargs)


def test_per_environment_lists_only_for_the_vector_env() -> None:
    cfg = EnvConfig(wind=("light", "none"))
    with pytest.raises(ValueError, match=r"gym\.make_vec"):
        UASFaultEnv(config=cfg)
    with pytest.raises(ValueError, match="faults must be"):
        UASFaultEnv(config=EnvConfig(faults=["none", "none"]))
    with pytest.raises(ValueError, match="num_envs=3"):
        UASFaultVectorEnv(3, config=cfg)
    with pytest.raises(ValueError, match="num_envs=3"):
        FlightBatch(3, cfg)
    with pytest.raises(TypeError, match="config must be an EnvConfig"):
        UASFaultEnv(config={"dt": 0.01})  # type: ignore[arg-type]
