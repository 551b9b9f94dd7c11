"""Reference manoeuvres (:mod:`uasfault_env.references`) in ``UASFault-v0``.

The oracles: the schedule as the module docstring defines it (a quiet period, then one
reference per change, stepping within its range, at intervals within the bounds), the
seeding contract (the references child of ``np.random.default_rng(seed)``), the
observation and reward formulas of the env docstring and :mod:`uasfault_env.task`
evaluated on the *current* reference, and the flight of the default PID autopilot.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import fly_episode

import uasfault_env
from uasfault_env import Manoeuvres, TaskParams
from uasfault_env.env import UASFaultEnv

DEG = math.pi / 180.0
BASE = np.array([27.5, 200.0, 0.0])  #: the task's default references


@pytest.mark.parametrize("kwargs, match", [
    ({"quiet": -1.0}, "quiet"), ({"interval_min": 0.0}, "interval_min"),
    ({"interval_max": 2.0}, "interval_max"), ({"altitude_step": math.nan}, "altitude_step"),
    ({"bank": math.pi / 2}, "bank"), ({"bank": "30"}, "bank"),
    ({"airspeed_range": (31.0, 24.0)}, "airspeed_range"),
    ({"airspeed_range": [24.0, 31.0]}, "airspeed_range"),
    ({"airspeed_range": None, "altitude_step": 0.0, "bank": 0.0}, "enable"),
])
def test_bad_manoeuvres_raise_naming_the_field(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Manoeuvres(**kwargs)


@pytest.mark.parametrize("value, match", [
    ("yes", "manoeuvres"), (1, "manoeuvres"),
    (Manoeuvres(airspeed_range=(16.0, 20.0)), r"airspeed_range.*elevator"),  # beyond travel
    (Manoeuvres(altitude_step=250.0), "altitude_step"),  # below the ground
])
def test_bad_manoeuvres_argument_raises(value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("UASFault-v0", manoeuvres=value)
    with pytest.raises(ValueError, match=match):
        gym.make_vec("UASFault-v0", num_envs=2, manoeuvres=value)


def test_schedule_follows_its_definition() -> None:
    m = Manoeuvres()
    changed: list[int] = []
    for seed in range(200):
        s = m.schedule(np.random.default_rng(seed), BASE, 100.0)
        assert s.times[0] == m.quiet and s.times[-1] < 100.0
        gaps = np.diff(s.times)
        assert ((gaps >= m.interval_min) & (gaps <= m.interval_max)).all()
        assert len(s.times) <= m.capacity(100.0)
        previous = BASE
        for values in s.values:
            moved = np.flatnonzero(values != previous)
            assert len(moved) <= 1  # one reference per change (it may redraw its value)
            changed.extend(moved.tolist())
            previous = values
        assert ((s.values[:, 0] >= 24.0) & (s.values[:, 0] <= 31.0)).all()
        assert (np.abs(s.values[:, 1] - 200.0) <= 30.0).all()
        assert (np.abs(s.values[:, 2]) <= 30.0 * DEG).all()
    counts = np.bincount(changed, minlength=3) / len(changed)
    np.testing.assert_allclose(counts, 1 / 3, atol=0.03)  # each reference equally often
    only_roll = Manoeuvres(altitude_step=0.0, airspeed_range=None)
    s = only_roll.schedule(np.random.default_rng(0), BASE, 100.0)
    assert (s.values[:, :2] == BASE[:2]).all() and np.abs(s.values[:, 2]).max() > 10 * DEG


def test_episode_schedule_comes_from_the_references_child_of_the_seed() -> None:
    task = TaskParams(altitude_spread=20.0)
    env = UASFaultEnv(faults="none", manoeuvres=True, task=task)
    _, info = env.reset(seed=5)
    ref_rng = np.random.default_rng(5).spawn(3)[0]
    base = task.sample_references(ref_rng)
    expected = Manoeuvres().schedule(ref_rng, base, env.duration)
    got = env.reference_schedule
    assert got is not None
    assert np.array_equal(got.times, expected.times)
    assert np.array_equal(got.values, expected.values)
    assert info["references"] == dict(zip(("airspeed", "altitude", "roll"), base.tolist(),
                                          strict=True))
    env.reset(seed=5)
    assert np.array_equal(env.reference_schedule.times, got.times)  # type: ignore[union-attr]
    env.reset(seed=6)
    assert not np.array_equal(env.reference_schedule.times, got.times)  # type: ignore[union-attr]


def test_default_is_off() -> None:
    env = UASFaultEnv(faults="none")
    _, info = env.reset(seed=0)
    assert env.manoeuvres is None and env.reference_schedule is None
    obs = env.reset(seed=0)[0]
    for _ in range(1000):
        obs, _, _, _, info = env.step(obs[15:18])
    assert info["references"] == {"airspeed": 27.5, "altitude": 200.0, "roll": 0.0}


def test_observation_reward_and_info_follow_the_current_reference() -> None:
    m = Manoeuvres(quiet=1.0, interval_min=1.0, interval_max=2.0)
    task = TaskParams()
    env = UASFaultEnv(faults="none", noise=False, manoeuvres=m, task=task)
    obs, info = env.reset(seed=3)
    schedule = env.reference_schedule
    assert schedule is not None
    seen = set()
    for _ in range(1500):
        obs, reward, terminated, _, info = env.step(obs[15:18])
        assert not terminated
        t = info["time"]
        k = np.searchsorted(schedule.times, t + 1e-9) - 1  # the latest change at or before t
        ref = BASE if k < 0 else schedule.values[k]
        refs = info["references"]
        assert [refs["airspeed"], refs["altitude"], refs["roll"]] == ref.tolist(), t
        seen.add(tuple(ref))
        ts = info["true_state"]
        m_alt = info["measurement_substeps"][-1, 12]
        expected_obs = [ts["airspeed"] - ref[0], m_alt - ref[1], ts["phi"] - ref[2]]
        np.testing.assert_allclose(obs[12:15], np.float32(expected_obs), rtol=1e-6,
                                   atol=1e-5)
        terms = info["reward_terms"]
        for name, err, scale, weight in (
                ("airspeed", ts["airspeed"] - ref[0], task.s_airspeed, task.w_airspeed),
                ("altitude", -ts["down"] - ref[1], task.s_altitude, task.w_altitude),
                ("roll", ts["phi"] - ref[2], task.s_roll, task.w_roll)):
            assert terms[name] == pytest.approx(-weight * min((err / scale) ** 2, 1.0),
                                                abs=1e-12)
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
    assert len(seen) >= 8  # the references moved, again and again


def test_pid_flies_the_default_manoeuvres_in_moderate_turbulence() -> None:
    """60 s, nominal plant, moderate turbulence: the PID survives with margin inside the
    validity box, follows every bank change within 2 s (to 5 deg: the gusts roll it by a
    few), and closes most of most altitude and airspeed steps before the next change (its
    climb is power-limited, about 3.5 m/s at full throttle at 27.5 m/s, so a 30 m step can
    take longer than its segment lasts)."""
    closed: dict[int, list[float]] = {0: [], 1: []}
    for seed in range(5):
        env = gym.make("UASFault-v0", faults="none", wind="moderate", manoeuvres=True)
        flight = fly_episode(env, seed=seed, steps=6000)
        flight.assert_survived(60.0)
        schedule = env.unwrapped.reference_schedule  # type: ignore[attr-defined]
        times = np.array([i["time"] for i in flight.infos[1:]])
        a = np.column_stack([times, flight.true("airspeed"), -flight.true("down"),
                             flight.true("phi"), flight.true("alpha"), flight.true("theta")])
        assert a[:, 1].min() > 20.0 and a[:, 4].max() < 0.2  # airspeed m/s, alpha rad
        assert np.abs(a[:, 3]).max() < 40 * DEG and np.abs(a[:, 5]).max() < 25 * DEG
        previous = BASE
        for k, t in enumerate(schedule.times[schedule.times < 60.0]):
            new = schedule.values[k]
            c = int(np.argmax(new != previous))
            step = new[c] - previous[c]
            previous = new
            end = min(schedule.times[k + 1] if k + 1 < len(schedule.times) else 60.0, 60.0)
            i0, i1 = np.searchsorted(a[:, 0], [t - 1e-9, end - 1e-9]) - [0, 1]
            if c == 2 and t + 2.0 < 60.0:  # roll: 2 s on, within 5 deg of the reference
                i2 = np.searchsorted(a[:, 0], t + 2.0)
                assert abs(a[i2, 3] - new[2]) < 5 * DEG, (seed, t)
            elif c < 2 and abs(step) > (2.0, 15.0)[c] and end - t >= 4.0:
                closed[c].append((a[i1, 1 + c] - a[i0, 1 + c]) / step)
    for c, fractions in closed.items():
        assert len(fractions) >= 3 and np.median(fractions) > 0.5, (c, fractions)


def test_vector_env_manoeuvres_are_per_env_and_follow_in_one_call() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3, faults="none", manoeuvres=True)
    envs.reset(seed=40)
    schedules = envs.unwrapped.reference_schedules  # type: ignore[attr-defined]
    for i in range(3):
        single = UASFaultEnv(faults="none", manoeuvres=True)
        single.reset(seed=40 + i)
        assert np.array_equal(single.reference_schedule.times,  # type: ignore[union-attr]
                              schedules[i].times)
    assert not np.array_equal(schedules[0].times, schedules[1].times)
    assert uasfault_env.Manoeuvres is Manoeuvres
