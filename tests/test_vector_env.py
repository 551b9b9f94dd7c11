"""Contract tests for the native vector env (:class:`uasfault_env.vector_env.UASFaultVectorEnv`).

The oracles are independent of the vector env's code: the single environment seeded
``s + i`` (env i must fly its trajectory bit for bit, across autoresets), Gymnasium's own
``SyncVectorEnv`` over single envs (autoreset semantics and the info layout, key for key
and mask for mask), and Stable-Baselines3's ``DummyVecEnv`` over single envs (the SB3
adapter's conventions).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import uasfault_env
from uasfault_env.faults import PRESETS, Fault, FaultSampler, preset
from uasfault_env.simulator import PARALLEL_THRESHOLD
from uasfault_env.vector_env import UASFaultVectorEnv
from uasfault_env.wind import WindParams

#: Random faults early enough to act in a short flight, turbulence, sensor noise (default).
RANDOM: dict[str, Any] = {
    "faults": "random", "wind": "moderate",
    "sampler": FaultSampler(p_nominal=0.0, onset_range=(0.05, 0.3)),
}
#: RANDOM with every condition on: an uncertain plant and references that move early.
CONDITIONS: dict[str, Any] = {
    **RANDOM, "plant_uncertainty": 0.1,
    "manoeuvres": uasfault_env.Manoeuvres(quiet=0.1, interval_min=0.1, interval_max=0.3),
}
#: A different wind per environment: levels, and steady wind with turbulence.
WINDS = ["none", WindParams(steady_ned=(4.0, -3.0, 0.5), turbulence="severe"), "light"]


def actions(n_steps: int, n_envs: int, n_act: int, seed: int, scale: float) -> np.ndarray:
    """Random normalised actions; ``scale`` > 1 also exercises clipping and crashes."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, (n_steps, n_envs, n_act)).astype(np.float32)


def fly_single(kwargs: dict[str, Any], seed: int, acts: np.ndarray,
               max_episode_steps: int) -> list[tuple[Any, ...]]:
    """A single env (gym.make, TimeLimit) driven as SyncVectorEnv's NEXT_STEP drives it."""
    env = gym.make("UASFault-v0", max_episode_steps=max_episode_steps, **kwargs)
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    done = False
    for a in acts:
        if done:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
            done = False
        else:
            obs, reward, terminated, truncated, info = env.step(a)
            out.append((obs, reward, terminated, truncated, info))
            done = terminated or truncated
    env.close()
    return out


def fly_vector(envs: gym.vector.VectorEnv[Any, Any, Any], seed: int,
               acts: np.ndarray) -> list[tuple[Any, ...]]:
    obs, info = envs.reset(seed=seed)
    n = envs.num_envs
    out = [(obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info)]
    for a in acts:
        out.append(envs.step(a))
    return out


def assert_row_equals_single(vec: list[tuple[Any, ...]], single: list[tuple[Any, ...]],
                             i: int) -> None:
    """Row i of every vector step equals the single env's step, bit for bit."""
    assert len(vec) == len(single)
    for k, ((vo, vr, vte, vtr, vinfo), (so, sr, ste, str_, sinfo)) in enumerate(
            zip(vec, single, strict=True)):
        where = f"env {i}, step {k}"
        assert np.array_equal(vo[i], so), where
        assert vr[i] == sr and bool(vte[i]) == ste and bool(vtr[i]) == str_, where
        assert vinfo["time"][i] == sinfo["time"], where
        assert vinfo["termination"][i] == sinfo["termination"], where
        assert np.array_equal(vinfo["measurement_substeps"][i],
                              sinfo["measurement_substeps"]), where
        assert np.array_equal(vinfo["measurement"][i], sinfo["measurement"]), where
        for group in ("true_state", "actuators", "faults", "reward_terms", "references"):
            assert {key: vinfo[group][key][i] for key in sinfo[group]} == sinfo[group], \
                (where, group)
        if "scheduled_faults" in sinfo:
            assert vinfo["_scheduled_faults"][i], where
            assert vinfo["scheduled_faults"][i] == sinfo["scheduled_faults"], where
            assert vinfo["_plant"][i], where
            vp, sp = vinfo["plant"], sinfo["plant"]
            assert vp["airframe"][i] == sp["airframe"], where
            for key in ("sensor_scale", "sensor_bias"):
                assert np.array_equal(vp[key][i], sp[key]), where
            for key in ("tau", "rate"):
                assert np.array_equal(vp["actuators"][key][i], sp["actuators"][key]), where
        else:
            assert "scheduled_faults" not in vinfo or not vinfo["_scheduled_faults"][i], where
            assert "plant" not in vinfo or not vinfo["_plant"][i], where


def assert_info_equal(a: dict[str, Any], b: dict[str, Any], path: str = "info") -> None:
    """Same keys (masks included) and the same values, recursively."""
    assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
    for key in a:
        va, vb = a[key], b[key]
        if isinstance(va, dict):
            assert_info_equal(va, vb, f"{path}[{key!r}]")
        elif key == "final_obs":
            assert [None if x is None else x.tolist() for x in va] == \
                   [None if x is None else x.tolist() for x in vb], path
        else:
            va, vb = np.asarray(va), np.asarray(vb)
            assert va.shape == vb.shape, (path, key, va.shape, vb.shape)
            if va.dtype == object or vb.dtype == object:
                assert va.tolist() == vb.tolist(), (path, key)
            else:
                assert va.dtype == vb.dtype and np.array_equal(va, vb), (path, key)


# ----------------------------------------------------------------------------------------
# Registration and spaces
# ----------------------------------------------------------------------------------------


def test_make_vec_builds_the_native_vector_env() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3)
    assert isinstance(envs, UASFaultVectorEnv)
    assert isinstance(envs, gym.vector.VectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.max_episode_steps == 10_000  # duration 100 s of 0.01 s steps
    assert gym.spec("UASFault-v0").max_episode_steps is None
    assert envs.sim.num == 3
    assert envs.spec is not None and envs.spec.id == "UASFault-v0"
    envs.close()


@pytest.mark.parametrize("action_mode, n_act", [("effective", 3), ("surfaces", 5)])
def test_spaces_are_the_single_envs_batched(action_mode: str, n_act: int) -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=4, action_mode=action_mode)
    single = uasfault_env.UASFaultEnv(action_mode=action_mode)
    assert envs.single_action_space == single.action_space
    assert envs.single_observation_space == single.observation_space
    assert envs.action_space.shape == (4, n_act)
    assert envs.observation_space.shape == (4, 15 + n_act)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 15 + n_act) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    envs.close()


# ----------------------------------------------------------------------------------------
# Env i is the single env seeded s + i, bit for bit, across autoresets
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, scale", [
    ({**RANDOM, "substeps": 2}, 1.0),  # random faults, turbulence, noise, sub-steps
    ({**RANDOM, "action_mode": "surfaces"}, 1.5),  # crashes and clipping too
    ({"faults": "paper-floating", "noise": True, "dt": 0.02}, 0.3),
    ({**CONDITIONS, "substeps": 2}, 1.0),  # uncertain plants, manoeuvres
])
def test_env_i_flies_the_single_env_seeded_s_plus_i(kwargs: dict[str, Any],
                                                      scale: float) -> None:
    n, seed, limit, steps = 3, 17, 23, 90  # several truncation autoresets per env
    envs = gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit, **kwargs)
    n_act = envs.single_action_space.shape[0]
    acts = actions(steps, n, n_act, seed=1, scale=scale)
    vec = fly_vector(envs, seed, acts)
    ended = np.array([np.logical_or(s[2], s[3]) for s in vec])
    assert ended.sum(axis=0).min() >= 3, "every env should have had autoresets"
    for i in range(n):
        assert_row_equals_single(vec, fly_single(kwargs, seed + i, acts[:, i], limit), i)
    envs.close()


def test_per_env_wind_env_i_flies_the_single_env_with_its_wind() -> None:
    n, seed, limit, steps = 3, 5, 31, 80
    kwargs = {**CONDITIONS, "faults": "random"}
    envs = gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit, wind=WINDS,
                        **{k: v for k, v in kwargs.items() if k != "wind"})
    assert envs.unwrapped.wind_params == (WindParams(), WINDS[1],  # type: ignore[attr-defined]
                                          WindParams(turbulence="light"))
    acts = actions(steps, n, 3, seed=6, scale=1.0)
    vec = fly_vector(envs, seed, acts)
    for i in range(n):
        single = {**kwargs, "wind": WINDS[i]}
        assert_row_equals_single(vec, fly_single(single, seed + i, acts[:, i], limit), i)
    gusts = np.array([[s[4]["true_state"]["airspeed"][i] for i in range(n)] for s in vec])
    assert np.ptp(gusts[:20, 0]) < np.ptp(gusts[:20, 1])  # still air is stiller than severe
    envs.close()


@pytest.mark.parametrize("wind, match", [
    (["none", "light"], "num_envs=3"),
    (["none", "gale", "light"], r"wind\[1\]"),
    (["none", 3.0, "light"], r"wind\[1\]"),
])
def test_bad_per_env_wind_raises(wind: list[Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make_vec("UASFault-v0", num_envs=3, wind=wind)
    with pytest.raises(ValueError, match="make_vec"):
        gym.make("UASFault-v0", wind=["none"])


def test_terminations_autoreset_like_the_single_env() -> None:
    """Held full deflections crash; each crash is followed by a reset episode."""
    n, seed, steps = 3, 4, 560
    envs = gym.make_vec("UASFault-v0", num_envs=n, **RANDOM)
    held = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], np.float32)
    acts = held + actions(steps, n, 3, seed=2, scale=0.2)
    vec = fly_vector(envs, seed, acts)
    crashes = np.sum([s[2] for s in vec], axis=0)
    assert (crashes >= 1).all() and crashes.sum() >= n + 2, crashes
    for i in range(n):
        assert_row_equals_single(vec, fly_single(RANDOM, seed + i, acts[:, i], 10_000), i)
    envs.close()


def test_parallel_simulator_path_matches_single_envs() -> None:
    """From PARALLEL_THRESHOLD aircraft on the simulator runs threaded chunks."""
    n, seed, limit, steps = PARALLEL_THRESHOLD + 3, 100, 20, 45
    envs = gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit, **RANDOM)
    acts = actions(steps, n, 3, seed=3, scale=1.0)
    vec = fly_vector(envs, seed, acts)
    for i in (0, n // 2, n - 1):
        assert_row_equals_single(vec, fly_single(RANDOM, seed + i, acts[:, i], limit), i)
    envs.close()


# ----------------------------------------------------------------------------------------
# Gymnasium's SyncVectorEnv as the oracle for autoreset semantics and the info layout
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("conditions", [RANDOM, CONDITIONS])
def test_same_outputs_and_info_layout_as_sync_vector_env(mode: AutoresetMode,
                                                         conditions: dict[str, Any]) -> None:
    n, seed, limit, steps = 3, 8, 9, 30
    kwargs = {**conditions, "substeps": 2}
    native = gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit,
                          autoreset_mode=mode, **kwargs)
    sync = gym.make_vec("UASFault-v0", num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": mode}, max_episode_steps=limit,
                        **kwargs)
    assert isinstance(sync, SyncVectorEnv)
    assert native.metadata["autoreset_mode"] is mode
    acts = actions(steps, n, 3, seed=5, scale=1.0)
    a, b = native.reset(seed=seed), sync.reset(seed=seed)
    assert np.array_equal(a[0], b[0])
    assert_info_equal(a[1], b[1])
    for k in range(steps):
        ra, rb = native.step(acts[k]), sync.step(acts[k])
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), k
        assert_info_equal(ra[4], rb[4], f"step {k}")
    native.close()
    sync.close()


def test_next_step_autoreset_ignores_the_action_and_returns_the_reset() -> None:
    limit = 5
    envs = [gym.make_vec("UASFault-v0", num_envs=2, max_episode_steps=limit, **RANDOM)
            for _ in range(2)]
    first = [e.reset(seed=3)[0] for e in envs]
    for _ in range(limit):
        out = [e.step(np.zeros((2, 3), np.float32)) for e in envs]
    assert out[0][3].all() and not out[0][2].any()  # truncated at the limit, not terminated
    # The autoreset step: different actions, same reset observation.
    r0 = envs[0].step(np.zeros((2, 3), np.float32))
    r1 = envs[1].step(np.ones((2, 3), np.float32))
    assert np.array_equal(r0[0], r1[0])
    assert not r0[2].any() and not r0[3].any() and (r0[1] == 0.0).all()
    assert (r0[4]["time"] == 0.0).all() and r0[4]["_scheduled_faults"].all()
    terms = r0[4]["reward_terms"]
    assert all((terms[t] == 0.0).all() for t in uasfault_env.task.REWARD_TERMS)
    # The second episode differs from the first (the generator moved on).
    assert not np.array_equal(r0[0], first[0])
    for e in envs:
        e.close()


def test_truncates_exactly_at_max_episode_steps_or_at_duration() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=2, faults="none", max_episode_steps=12)
    obs, _ = envs.reset(seed=0)
    trim = obs[:, 15:].copy()
    for k in range(1, 13):
        _, _, terminated, truncated, info = envs.step(trim)
        assert not terminated.any()
        assert (truncated == (k == 12)).all(), k
    assert info["time"] == pytest.approx(12 * 0.01)
    envs.close()
    unlimited = UASFaultVectorEnv(2, faults="none", max_episode_steps=None, duration=0.5)
    obs, _ = unlimited.reset(seed=0)
    for k in range(1, 51):
        _, _, terminated, truncated, _ = unlimited.step(obs[:, 15:])
        assert truncated.tolist() == [k == 50] * 2 and not terminated.any()


def test_direct_construction_lasts_the_default_duration() -> None:
    assert UASFaultVectorEnv(1).max_episode_steps == uasfault_env.MAX_EPISODE_STEPS == 10_000


def test_disabled_autoreset_needs_a_masked_reset() -> None:
    envs = UASFaultVectorEnv(2, faults="none", max_episode_steps=3,
                             autoreset_mode=AutoresetMode.DISABLED)
    obs, _ = envs.reset(seed=0)
    a = obs[:, 15:].copy()
    for _ in range(3):
        envs.step(a)
    with pytest.raises(RuntimeError, match="reset_mask"):
        envs.step(a)
    obs, info = envs.reset(options={"reset_mask": np.array([True, True])})
    assert (info["time"] == 0.0).all()
    envs.step(obs[:, 15:])


# ----------------------------------------------------------------------------------------
# Info
# ----------------------------------------------------------------------------------------


def test_info_arrays_masks_and_reward_terms() -> None:
    n, k = 4, 3
    envs = gym.make_vec("UASFault-v0", num_envs=n, substeps=k, **RANDOM)
    _, info = envs.reset(seed=1)
    assert info["_scheduled_faults"].all()
    assert all(isinstance(f, tuple) for f in info["scheduled_faults"])
    _, reward, _, _, info = envs.step(actions(1, n, 3, 0, 1.0)[0])
    assert "scheduled_faults" not in info
    assert info["time"].shape == (n,) and info["measurement"].shape == (n, 13)
    assert info["measurement_substeps"].shape == (n, k, 13)
    assert np.array_equal(info["measurement_substeps"][:, -1], info["measurement"])
    assert np.array_equal(info["measurement_stamp"], np.repeat(info["time"][:, None], 13, 1))
    for group in ("true_state", "actuators", "faults", "reward_terms", "references"):
        for key, value in info[group].items():
            if not key.startswith("_"):
                assert value.shape == (n,), (group, key)
                assert info[group][f"_{key}"].all(), (group, key)
    for key in info:
        if not key.startswith("_"):
            assert info[f"_{key}"].dtype == np.bool_ and info[f"_{key}"].all(), key
    terms = np.stack([info["reward_terms"][t] for t in uasfault_env.task.REWARD_TERMS])
    np.testing.assert_allclose(terms.sum(axis=0), reward, rtol=0, atol=1e-12)
    assert set(info["termination"].tolist()) <= set(uasfault_env.task.TERMINATION_REASONS)
    # Arrays handed out are copies: the next step does not change them.
    snapshot = info["true_state"]["north"].copy()
    envs.step(actions(1, n, 3, 1, 1.0)[0])
    assert np.array_equal(info["true_state"]["north"], snapshot)
    envs.close()


def test_render_rgb_array_gives_a_frame_per_env() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=2, render_mode="rgb_array")
    envs.reset(seed=0)
    frames = envs.render()
    assert frames is not None and len(frames) == 2
    assert all(f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 for f in frames)
    envs.close()


# ----------------------------------------------------------------------------------------
# Seeding, reset options, faults
# ----------------------------------------------------------------------------------------


def test_reset_seed_reproduces_and_seed_lists_work() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3, **RANDOM)
    acts = actions(40, 3, 3, 0, 1.0)
    a = fly_vector(envs, 21, acts)
    fly_vector(envs, 99, acts[:5])
    b = fly_vector(envs, 21, acts)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b, strict=True))
    obs, _ = envs.reset(seed=[21, 22, 23])
    assert np.array_equal(obs, a[0][0])
    obs, _ = envs.reset(seed=[23, None, 21])
    assert np.array_equal(obs[0], a[0][0][2]) and np.array_equal(obs[2], a[0][0][0])
    with pytest.raises(ValueError, match="num_envs=3"):
        envs.reset(seed=[1, 2])
    envs.close()


def test_environments_are_independent() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3, **RANDOM)
    obs, info = envs.reset(seed=0)
    assert not np.array_equal(obs[0], obs[1])
    assert len({repr(f) for f in info["scheduled_faults"]}) == 3


def test_reset_mask_resets_only_masked_envs_like_an_unseeded_reset() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3, **RANDOM)
    acts = actions(10, 3, 3, 0, 1.0)
    envs.reset(seed=30)
    for a in acts:
        before, *_ = envs.step(a)
    mask = np.array([False, True, False])
    obs, info = envs.reset(options={"reset_mask": mask})
    assert np.array_equal(obs[[0, 2]], before[[0, 2]])
    assert info["_time"].tolist() == mask.tolist() and info["time"][1] == 0.0
    assert info["_scheduled_faults"].tolist() == mask.tolist()
    single = gym.make("UASFault-v0", **RANDOM)
    single.reset(seed=31)
    for a in acts[:, 1]:
        single.step(a)
    assert np.array_equal(obs[1], single.reset()[0])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.zeros(3, bool)})
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": [True, False, True]})


def test_per_env_fault_specs() -> None:
    lock = [Fault("elevator_left", "lock_in_place", 0.0, position=0.1)]
    envs = gym.make_vec("UASFault-v0", num_envs=3, faults=["none", "paper-floating", lock])
    _, info = envs.reset(seed=0)
    assert info["scheduled_faults"].tolist() == [(), preset("paper-floating"), tuple(lock)]
    _, _, _, _, info = envs.step(np.zeros((3, 3), np.float32))
    assert info["faults"]["elevator_left"].tolist() == ["none", "none", "lock_in_place"]
    with pytest.raises(ValueError, match="num_envs=3"):
        gym.make_vec("UASFault-v0", num_envs=3, faults=["none", "random"])
    with pytest.raises(ValueError, match=r"faults\[1\]"):
        gym.make_vec("UASFault-v0", num_envs=2, faults=["none", "no-such-preset"])


def test_reset_option_faults_override_for_one_episode_only() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=2, faults="none", max_episode_steps=2)
    _, info = envs.reset(seed=0, options={"faults": "paper-lock-in-place"})
    assert info["scheduled_faults"].tolist() == [preset("paper-lock-in-place")] * 2
    a = np.zeros((2, 3), np.float32)
    for _ in range(2):
        envs.step(a)
    _, _, _, _, info = envs.step(a)  # autoreset: the constructor's spec again
    assert info["scheduled_faults"].tolist() == [(), ()]


@pytest.mark.parametrize("kwargs, match", [
    ({"num_envs": 0}, "num_envs"),
    ({"num_envs": 2.0}, "num_envs"),
    ({"autoreset_mode": "sometimes"}, "autoreset_mode"),
    ({"max_episode_steps": 0}, "max_episode_steps"),
    ({"render_mode": "human"}, "render_mode"),
    ({"faults": "no-such-preset"}, "unknown preset"),
    ({"faults": [Fault("aileron", "bias", 0.0)] * 5}, "faults"),
    ({"action_mode": "joystick"}, "action_mode"),
    ({"dt": 0.5}, "dt"),
    ({"substeps": 0}, "substeps"),
    ({"duration": math.inf}, "duration"),
    ({"wind": "hurricane"}, "wind"),
])
def test_bad_arguments_raise(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        UASFaultVectorEnv(**{"num_envs": 2, **kwargs})


def test_bad_actions_options_and_order_raise() -> None:
    envs = UASFaultVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="reset_mask"):  # a masked reset needs a full one
        envs.reset(options={"reset_mask": np.array([True, False])})
    envs.reset(seed=0)
    for bad in (np.zeros(3), np.zeros((2, 4)), np.zeros((3, 3)),
                np.array([[0.0, math.nan, 0.0], [0.0, 0.0, 0.0]]),
                np.array([[0.0, 0.0, 0.0], [math.inf, 0.0, 0.0]])):
        with pytest.raises(ValueError, match="action"):
            envs.step(bad)
    with pytest.raises(ValueError, match="unknown keys"):
        envs.reset(options={"wind": "light"})
    with pytest.raises(ValueError, match="unknown preset"):
        envs.reset(options={"faults": "nope"})
    envs.step(np.zeros((2, 3)))  # still usable


# ----------------------------------------------------------------------------------------
# Structure: one batched simulator call per step, per-env work only on resets
# ----------------------------------------------------------------------------------------


def test_one_simulator_call_per_step_and_no_per_env_work_in_steady_steps(
        monkeypatch: pytest.MonkeyPatch) -> None:
    envs = UASFaultVectorEnv(64, faults="none", max_episode_steps=3)
    obs, _ = envs.reset(seed=0)
    calls = {"step": 0, "reset": 0}
    sim_step, reset_aircraft = envs.sim.step, envs.flight.reset_aircraft

    def counting_step() -> None:
        calls["step"] += 1
        sim_step()

    def counting_reset(*args: Any, **kwargs: Any) -> tuple[Fault, ...]:
        calls["reset"] += 1
        return reset_aircraft(*args, **kwargs)

    monkeypatch.setattr(envs.sim, "step", counting_step)
    monkeypatch.setattr(envs.flight, "reset_aircraft", counting_reset)
    a = obs[:, 15:].copy()
    for _ in range(3):
        envs.step(a)
    assert calls == {"step": 3, "reset": 0}
    envs.step(a)  # the autoreset step resets every env, once each
    assert calls == {"step": 4, "reset": 64}


# ----------------------------------------------------------------------------------------
# Stable-Baselines3
# ----------------------------------------------------------------------------------------


def test_sb3_adapter_matches_dummy_vec_env_of_single_envs() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.sb3_vec import SB3VecEnv

    n, limit = 3, 7
    ours = SB3VecEnv(gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit,
                                  **RANDOM))
    ref = DummyVecEnv([lambda: gym.make("UASFault-v0", max_episode_steps=limit, **RANDOM)
                       for _ in range(n)])
    assert ours.seed(5) == ref.seed(5) == [5, 6, 7]
    assert np.array_equal(ours.reset(), ref.reset())
    done_seen = 0
    for k, a in enumerate(actions(40, n, 3, seed=9, scale=2.0)):
        oa, ra, da, ia = ours.step(a)
        ob, rb, db, ib = ref.step(a)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and ra.dtype == rb.dtype, k
        assert np.array_equal(da, db), k
        for x, y in zip(ia, ib, strict=True):
            assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"], k
            assert ("terminal_observation" in x) == ("terminal_observation" in y), k
            if "terminal_observation" in y:
                done_seen += 1
                assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
    assert done_seen >= 2 * n
    ours.close()
    ref.close()


@pytest.mark.slow
@pytest.mark.training
def test_ppo_trains_on_the_vector_env_and_the_detector() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from agents.sb3_vec import SB3VecEnv
    from detectors import UKFBankVectorObservation

    for envs in (gym.make_vec("UASFault-v0", num_envs=4, max_episode_steps=50),
                 UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=4,
                                                       max_episode_steps=50))):
        venv = SB3VecEnv(envs)
        model = PPO("MlpPolicy", venv, n_steps=64, seed=0, device="cpu")
        model.learn(256)
        assert model.num_timesteps == 256
        obs = venv.reset()
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (4, 3)
        venv.close()


def test_presets_all_accepted() -> None:
    envs = UASFaultVectorEnv(len(PRESETS), faults=sorted(PRESETS))
    _, info = envs.reset(seed=0)
    assert info["scheduled_faults"].tolist() == [preset(p) for p in sorted(PRESETS)]
