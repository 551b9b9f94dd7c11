"""Tests of :class:`detectors.UKFBankVectorObservation`, the batched fault detector.

Oracle: the single-env wrapper :class:`detectors.UKFBankObservation` on a single env seeded
``s + i`` (driven as Gymnasium's NEXT_STEP autoreset drives it) must give environment i's
observations and detector outputs, across autoresets.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorWrapper

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from detectors import DecisionParams, UKFBankObservation, UKFBankVectorObservation
from detectors.decision import KIND_NAMES
from detectors.wrappers import DETECTOR_OBSERVATION
from uasfault_env.faults import FaultSampler

RANDOM: dict[str, Any] = {
    "faults": "random", "wind": "moderate",
    "sampler": FaultSampler(p_nominal=0.0, onset_range=(0.05, 0.3)),
}
SCALAR_GROUPS = ("delta_hat", "delta_std", "delta_calibrated", "residual", "fault", "fault_kind",
                 "kind_confidence", "detection_time", "onset_time", "healthy")


def actions(n_steps: int, n_envs: int, seed: int, scale: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, (n_steps, n_envs, 3)).astype(np.float32)


def fly_single(kwargs: dict[str, Any], wrapper: dict[str, Any], seed: int,
               acts: np.ndarray, limit: int) -> list[tuple[np.ndarray, dict[str, Any]]]:
    env = UKFBankObservation(gym.make("UASFault-v0", max_episode_steps=limit, **kwargs),
                             **wrapper)
    obs, info = env.reset(seed=seed)
    out = [(obs, info["detector"])]
    done = False
    for a in acts:
        if done:
            obs, info = env.reset()
            done = False
        else:
            obs, _, terminated, truncated, info = env.step(a)
            done = terminated or truncated
        out.append((obs, info["detector"]))
    return out


def fly_vector(envs: UKFBankVectorObservation, seed: int,
               acts: np.ndarray) -> list[tuple[np.ndarray, dict[str, Any]]]:
    obs, info = envs.reset(seed=seed)
    out = [(obs, info["detector"])]
    for a in acts:
        obs, _, _, _, info = envs.step(a)
        out.append((obs, info["detector"]))
    return out


def single_value(value: Any) -> Any:
    """The single wrapper's None (no detection) is NaN in the vector wrapper's arrays."""
    return math.nan if value is None else value


def assert_detector_row(vec: dict[str, Any], single: dict[str, Any], i: int, where: str) -> None:
    for group in SCALAR_GROUPS:
        for actuator, value in single[group].items():
            got, want = vec[group][actuator][i], single_value(value)
            if isinstance(want, float) and math.isnan(want):
                assert math.isnan(got), (where, group, actuator)
            else:
                assert got == want, (where, group, actuator, got, want)
            assert vec[group][f"_{actuator}"][i], (where, group)
    assert np.array_equal(vec["x_hat"][i], single["x_hat"]), where


@pytest.mark.parametrize("kwargs, wrapper, limit, steps", [
    ({**RANDOM, "substeps": 2}, {}, 25, 80),
    ({**RANDOM, "action_mode": "surfaces"}, {"replace_measurements": True}, 25, 80),
    ({"faults": "paper-floating"}, {}, 25, 80),
    # Honest conditions, long enough episodes for flags (a short warm-up) and autoresets.
    ({**RANDOM, "wind": "severe", "plant_uncertainty": 0.1, "manoeuvres": True},
     {"decision_params": DecisionParams(warmup=0.2)}, 150, 400),
    # The small UAS's suite (the bank on its sensors, each channel at its rate).
    ({**RANDOM, "sensors": "small-uas", "plant_uncertainty": 0.1, "substeps": 2},
     {"decision_params": DecisionParams(warmup=0.2)}, 100, 250),
])
def test_env_i_detects_as_the_single_wrapper_seeded_s_plus_i(
        kwargs: dict[str, Any], wrapper: dict[str, Any], limit: int, steps: int) -> None:
    n, seed = 3, 12  # autoresets in every env
    vec_env = gym.make_vec("UASFault-v0", num_envs=n, max_episode_steps=limit, **kwargs)
    envs = UKFBankVectorObservation(vec_env, **wrapper)
    n_act = vec_env.single_action_space.shape[0]
    acts = np.random.default_rng(4).uniform(-0.3, 0.3, (steps, n, n_act)).astype(np.float32)
    vec = fly_vector(envs, seed, acts)
    for i in range(n):
        single = fly_single(kwargs, wrapper, seed + i, acts[:, i], limit)
        for k, ((vo, vd), (so, sd)) in enumerate(zip(vec, single, strict=True)):
            assert np.array_equal(vo[i], so), f"env {i}, step {k}"
            assert_detector_row(vd, sd, i, f"env {i}, step {k}")
    envs.close()


def test_detects_a_preset_fault_in_every_env() -> None:
    """The paper's lock-in-place preset is flagged in each of the N environments."""
    n = 3
    envs = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=n,
                                                 faults="paper-lock-in-place"))
    obs, _ = envs.reset(seed=0)
    trim = obs[:, 15:18].copy()
    flagged = np.zeros((n, 2), dtype=bool)
    for _ in range(2600):  # 26 s: the aileron locks at 15 s, the elevator at 22 s
        obs, _, _, _, info = envs.step(trim)
        flagged |= np.stack([info["detector"]["fault"]["aileron"],
                             info["detector"]["fault"]["elevator"]], axis=1)
    assert flagged.any(axis=1).all(), flagged


def test_observation_space_and_info_layout() -> None:
    n = 4
    envs = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=n))
    width = 18 + len(DETECTOR_OBSERVATION)
    assert envs.single_observation_space.shape == (width,)
    assert envs.observation_space.shape == (n, width)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (n, width) and obs.dtype == np.float32
    assert info["_detector"].all()
    obs, _, _, _, info = envs.step(obs[:, 15:18])
    det = info["detector"]
    assert det["x_hat"].shape == (n, 8) and det["_x_hat"].all()
    for group in SCALAR_GROUPS:
        for actuator in ("aileron", "elevator"):
            assert det[group][actuator].shape == (n,)
    assert np.array_equal(obs[:, 18:20], np.stack([det["delta_hat"]["aileron"],
                                                   det["delta_hat"]["elevator"]], 1)
                          .astype(np.float32))
    for actuator in ("aileron", "elevator"):
        assert set(det["fault_kind"][actuator].tolist()) <= set(KIND_NAMES)
        assert det["fault"][actuator].dtype == np.bool_
        # No detection yet: the single wrapper's None is NaN here.
        assert np.isnan(det["detection_time"][actuator]).all()


def test_masked_reset_reinitialises_exactly_those_filters() -> None:
    n = 3
    envs = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=n, **RANDOM))
    obs, _ = envs.reset(seed=2)
    for a in actions(20, n, seed=0):
        obs, *_ = envs.step(a)
    states = envs.bank.states.copy()
    covs = envs.bank.covariances.copy()
    mask = np.array([False, True, False])
    new_obs, info = envs.reset(options={"reset_mask": mask})
    assert info["_detector"].tolist() == mask.tolist()
    keep = [0, 1, 4, 5]  # filters 2i, 2i + 1 of envs 0 and 2
    assert np.array_equal(envs.bank.states[keep], states[keep])
    assert np.array_equal(envs.bank.covariances[keep], covs[keep])
    assert np.array_equal(new_obs[[0, 2]], obs[[0, 2]])
    # Env 1's filters start from its reset sample, as a fresh single wrapper's do.
    single = UKFBankObservation(gym.make("UASFault-v0", **RANDOM))
    single.reset(seed=3)
    for a in actions(20, n, seed=0)[:, 1]:
        single.step(a)
    single_obs, _ = single.reset()
    assert np.array_equal(new_obs[1], single_obs)
    assert np.array_equal(envs.bank.states[[2, 3]], single.bank.states)


def test_autoreset_reinitialises_only_the_envs_that_reset() -> None:
    n = 2
    limits = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=n,
                                                   max_episode_steps=4, **RANDOM))
    obs, _ = limits.reset(seed=0)
    calls: list[int] = []
    bank_reset = limits.bank.reset

    def spy(index: int, *args: Any) -> None:
        calls.append(index)
        bank_reset(index, *args)

    limits.bank.reset = spy  # type: ignore[method-assign]
    a = obs[:, 15:18].copy()
    for _ in range(4):
        limits.step(a)
    assert calls == []
    limits.step(a)  # every env truncated at step 4: all reset now
    assert calls == [0, 1]
    limits.step(a)
    assert calls == [0, 1]


class _CorruptRow(VectorWrapper):
    """Make env 0's measurements non-finite from a given step on (a diverged aircraft)."""

    def __init__(self, env: gym.vector.VectorEnv[Any, Any, Any], after: int) -> None:
        super().__init__(env)
        self.after, self.count = after, 0

    def step(self, actions: Any) -> Any:
        obs, r, te, tr, info = self.env.step(actions)
        self.count += 1
        if self.count > self.after:
            info["measurement_substeps"][0] = np.nan
        return obs, r, te, tr, info


def test_a_non_finite_env_does_not_stop_or_change_the_others() -> None:
    n, steps = 3, 30
    acts = actions(steps, n, seed=1)
    clean = fly_vector(UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=n,
                                                             **RANDOM)), 5, acts)
    broken_env = UKFBankVectorObservation(_CorruptRow(gym.make_vec("UASFault-v0", num_envs=n,
                                                                   **RANDOM), after=10))
    broken = fly_vector(broken_env, 5, acts)
    for (co, _), (bo, bd) in zip(clean, broken, strict=True):
        assert np.array_equal(co[1:], bo[1:])
        assert np.isfinite(bd["x_hat"]).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"engine": "kalman"}, "engine"),
    ({"replace_measurements": 1}, "replace_measurements"),
])
def test_bad_arguments_raise(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=2), **kwargs)


def test_needs_the_uasfault_vector_env_in_a_supported_autoreset_mode() -> None:
    with pytest.raises(ValueError, match="UASFault-v0 vector environment"):
        UKFBankVectorObservation(gym.make_vec("CartPole-v1", num_envs=2))
    with pytest.raises(ValueError, match="autoreset_mode"):
        UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=2,
                                              autoreset_mode=AutoresetMode.SAME_STEP))


def test_records_constructor_arguments() -> None:
    envs = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=2),
                                    replace_measurements=True)
    assert envs._saved_kwargs["replace_measurements"] is True  # RecordConstructorArgs


def test_observations_of_a_wrong_shape_raise() -> None:
    """The compiled read-out writes by index: a wrong shape must stop before it."""
    env = UKFBankVectorObservation(gym.make_vec("UASFault-v0", num_envs=3))
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="observations must have shape"):
        env.observations(obs)  # the wrapper's own (longer) observations, not the env's
