"""The info table (uasfault_env.info_layout) and the task's named codes.

Every info value is checked against the simulator's and the task's arrays with the layout
written out here by hand (the README's), not read from the table under test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from uasfault_env import info_layout
from uasfault_env.env import UASFaultEnv
from uasfault_env.faults import FAULT_KINDS
from uasfault_env.task import (
    TERMINATION_REASONS,
    Bound,
    Envelope,
    RewardTerm,
    RewardWeights,
    TaskParams,
    Termination,
    Weight,
)
from uasfault_env.vector_env import UASFaultVectorEnv

STATE_COLUMNS = {"north": 0, "east": 1, "down": 2, "u": 3, "v": 4, "w": 5, "phi": 6,
                 "theta": 7, "psi": 8, "p": 9, "q": 10, "r": 11}
AIR_COLUMNS = {"airspeed": 0, "alpha": 1, "beta": 2}
CHANNEL_COLUMNS = {"aileron_left": 0, "aileron_right": 1, "elevator_left": 2,
                   "elevator_right": 3, "throttle": 4}
SURFACES = ("aileron_left", "aileron_right", "elevator_left", "elevator_right")
TOP_KEYS = ["time", "true_state", "measurement", "measurement_stamp", "measurement_time",
            "measurement_substeps", "actuators", "faults", "reward_terms", "references",
            "termination", "sensor_faults"]
PAPER_CHANNELS = ("u", "v", "w", "p", "q", "r", "phi", "theta", "airspeed", "alpha", "beta",
                  "thrust", "altitude")


def expected_info(env: UASFaultEnv) -> dict[str, Any]:
    """One environment's info from its simulator and task arrays, by the written layout."""
    sim, fl = env.sim, env.flight
    x, air, pos, cmd, healthy = sim.x[0], sim.air[0], sim.pos[0], sim.cmd[0], sim.healthy[0]
    actuators: dict[str, float] = {}
    for name, j in CHANNEL_COLUMNS.items():
        actuators[name] = float(pos[j])
    for name, j in CHANNEL_COLUMNS.items():
        actuators[f"{name}_cmd"] = float(cmd[j])
    actuators |= {"aileron": 0.5 * (pos[0] - pos[1]), "elevator": 0.5 * (pos[2] + pos[3]),
                  "aileron_cmd": 0.5 * (cmd[0] - cmd[1]),
                  "elevator_cmd": 0.5 * (cmd[2] + cmd[3])}
    for j, name in enumerate(SURFACES):
        actuators[f"{name}_healthy"] = float(healthy[j])
    actuators |= {"aileron_healthy": 0.5 * (healthy[0] - healthy[1]),
                  "elevator_healthy": 0.5 * (healthy[2] + healthy[3])}
    kinds = ("none", *FAULT_KINDS)
    return {
        "time": float(sim.t[0]),
        "true_state": {**{k: float(x[j]) for k, j in STATE_COLUMNS.items()},
                       **{k: float(air[j]) for k, j in AIR_COLUMNS.items()}},
        "measurement": sim.meas_sub[0, -1].copy(),
        "measurement_stamp": np.full(13, sim.t[0]),
        "measurement_time": np.full(13, sim.t[0]),
        "measurement_substeps": sim.meas_sub[0].copy(),
        "actuators": {k: float(v) for k, v in actuators.items()},
        "faults": {s: kinds[int(sim.kinds[0, j])] for j, s in enumerate(SURFACES)},
        "reward_terms": dict(zip(("alive", "airspeed", "altitude", "roll", "effort"),
                                 fl.terms[0].tolist(), strict=True)),
        "references": dict(zip(("airspeed", "altitude", "roll"), fl.refs[0].tolist(),
                               strict=True)),
        "termination": TERMINATION_REASONS[int(fl.reason[0])],
        "sensor_faults": dict.fromkeys(PAPER_CHANNELS, "none"),
    }


def same(a: object, b: object) -> bool:
    """Equal keys in equal order, equal values of equal types (arrays element-wise)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.dtype == b.dtype and np.array_equal(a, b))
    return type(a) is type(b) and a == b


def expected_reason(ts: dict[str, float], task: TaskParams) -> str:
    """The termination reason by the documented rules, in their order."""
    if not all(math.isfinite(v) for v in ts.values()):
        return "non_finite"
    if ts["down"] > 0.0:
        return "ground"
    if not 15.0 <= ts["airspeed"] <= 50.0:
        return "airspeed"
    if not -0.1 <= ts["alpha"] <= 0.3:
        return "alpha"
    if not -0.5 <= ts["beta"] <= 0.5:
        return "beta"
    if abs(ts["phi"]) > task.max_roll:
        return "roll"
    if abs(ts["theta"]) > task.max_pitch:
        return "pitch"
    return ""


def test_table_is_contiguous_and_covers_the_documented_keys() -> None:
    offset = 0
    for segment in info_layout.INFO_LAYOUT:
        assert segment.offset == offset, segment
        assert segment.width == (0 if segment.dtype in ("array", "sensor_kind")
                                 else len(segment.keys))
        offset += segment.width
    assert info_layout.ROW_WIDTH == offset == 1 + 15 + 20 + 4 + 5 + 3 + 1
    top: list[str] = []
    for segment in info_layout.INFO_LAYOUT:
        names = [segment.group] if segment.group is not None else list(segment.keys)
        top += [n for n in names if n not in top]
    assert top == TOP_KEYS


def test_named_codes_keep_their_values() -> None:
    assert [int(t) for t in Termination] == list(range(8))
    assert TERMINATION_REASONS == ("", "ground", "airspeed", "alpha", "beta", "roll",
                                   "pitch", "non_finite")
    assert [t.name.lower() for t in RewardTerm] == ["alive", "airspeed", "altitude", "roll",
                                                    "effort"]
    task = TaskParams(alive_bonus=2.0, w_roll=0.7, s_altitude=11.0, max_pitch=0.9)
    w = task.weights()
    assert isinstance(w, RewardWeights)
    assert (w.alive_bonus, w.w_roll, w.s_altitude, w.w_effort) == (2.0, 0.7, 11.0, 0.1)
    e = task.envelope((15.0, 50.0), (-0.1, 0.3), (-0.5, 0.5))
    assert isinstance(e, Envelope)
    assert (e.airspeed_min, e.alpha_max, e.beta_min, e.max_pitch) == (15.0, 0.3, -0.5, 0.9)
    # The kernel reads them as arrays, by the index names of the same fields.
    assert [m.name.lower() for m in Weight] == list(RewardWeights._fields)
    assert [m.name.lower() for m in Bound] == list(Envelope._fields)
    assert [int(m) for m in Weight] == [int(m) for m in Bound] == list(range(8))


@pytest.mark.parametrize("substeps", [1, 3])
def test_every_info_key_read_from_the_table_equals_the_simulator_state(substeps: int
                                                                       ) -> None:
    """On a flown episode with faults, wind and manoeuvres, until it crashes: the info of
    every step equals the arrays it is read from, and the reason follows the rules."""
    env = UASFaultEnv(faults="paper-floating", wind="moderate", manoeuvres=True,
                      dt=0.01 / substeps, substeps=substeps)
    obs, info = env.reset(seed=5)
    assert same({k: v for k, v in info.items()
                 if k not in ("scheduled_faults", "scheduled_sensor_faults", "plant")},
                expected_info(env))
    action = obs[15:18].copy()
    kinds_seen, terminated, k = set(), False, 0
    while not terminated:
        k += 1
        if k == 2500:  # past the floating onset (20 s): dive to end the episode
            action = np.array([0.6, 1.0, -1.0], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        assert same(info, expected_info(env)), k
        assert info["termination"] == expected_reason(info["true_state"], env.task)
        assert reward == sum(info["reward_terms"].values())
        kinds_seen |= set(info["faults"].values())
    assert info["termination"] != ""
    assert "floating" in kinds_seen


def test_vector_info_columns_equal_the_simulator_arrays() -> None:
    envs = UASFaultVectorEnv(3, faults="paper-lock-in-place", wind="light")
    obs, _ = envs.reset(seed=2)
    for _ in range(2100):  # past the lock's onset
        obs, _, _, _, info = envs.step(obs[:, 15:18])
    sim, fl = envs.sim, envs.flight
    for k, j in STATE_COLUMNS.items():
        assert np.array_equal(info["true_state"][k], sim.x[:, j])
    for k, j in CHANNEL_COLUMNS.items():
        assert np.array_equal(info["actuators"][k], sim.pos[:, j])
        assert np.array_equal(info["actuators"][f"{k}_cmd"], sim.cmd[:, j])
    assert np.array_equal(info["actuators"]["elevator_healthy"],
                          0.5 * (sim.healthy[:, 2] + sim.healthy[:, 3]))
    kinds = np.array(("none", *FAULT_KINDS), dtype=object)
    for j, s in enumerate(SURFACES):
        assert info["faults"][s].tolist() == kinds[sim.kinds[:, j]].tolist()
    assert "lock_in_place" in {k for v in info["faults"].values() for k in v.tolist()}
    assert np.array_equal(info["reward_terms"]["effort"], fl.terms[:, 4])
    assert np.array_equal(info["references"]["altitude"], fl.refs[:, 1])
    assert np.array_equal(info["time"], sim.t)
    assert info["termination"].tolist() == [TERMINATION_REASONS[c] for c in fl.reason]
