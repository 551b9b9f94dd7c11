"""Fly suites on the native vector environment: every (controller, scenario) flight of a
batch in one ``UASFault-v0`` vector env, each controller in its batched form.

:func:`evaluate_batched` gives the per-scenario results of
:func:`agents.evaluation.evaluate` (the same dicts, bit for bit: ``tests/test_batch.py``)
for several controllers at once. The flights that share an action mode, a duration, a
plant uncertainty and a sensor suite (the vector env's settings) fly together, at most
``batch`` of them per vector env: ``gym.make_vec("UASFault-v0", num_envs=n, faults=[...],
wind=[...], sensors=...)`` with each row's scenario faults and turbulence, wrapped in
:class:`detectors.UKFBankVectorObservation`, reset with each row's scenario seed (row i
flies the single env seeded ``seed_i``: :mod:`uasfault_env.vector_env`). Each controller
flies its rows through ``controller.batch(rows)`` (:class:`agents.base.BatchController`)
and sees the observation and the ``time`` and ``detector`` entries of the vector info for
its rows (a controller whose ``detector`` attribute is False sees neither the detector's
observation entries nor its info, as in :func:`agents.evaluation.fly`). A row's flight
ends at its first termination or truncation; the batch steps on until every row has ended
(ended rows fly on with zero actions, and are not counted).

The detector's figures of a flight come from :func:`detectors.metrics.evaluate` on the
row's record; the reported ones (false alarms, missed detections, first detection) need
only the surfaces, flags and kinds, so the state channels of the record (``std``,
``x_true``, ``x_hat``, ``x_meas``) are left at zero.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents.base import BatchController, Controller
from agents.campaign import Executor
from agents.evaluation import (
    ControllerFactory,
    Flight,
    check_detector,
    check_sensors,
    make_factory,
    result,
)
from agents.statistics import seed_report
from agents.suites import Scenario, load_suite
from detectors import UKFBankVectorObservation
from detectors.decision import KIND_NAMES
from detectors.wrappers import DETECTOR_OBSERVATION
from uasfault_env.task import TaskParams

__all__ = ["DEFAULT_BATCH", "Chunk", "batched", "evaluate_batched", "evaluate_seeds",
           "fly_chunk", "plan"]

DEFAULT_BATCH = 512
"""Most flights in one vector env (memory: about 18 kB per env and 62 B per env-step of
record)."""
_KIND_CODE = {name: i for i, name in enumerate(KIND_NAMES)}
_SIDES = {"aileron": ("aileron_left", "aileron_right"),
          "elevator": ("elevator_left", "elevator_right")}
_ACTUATORS = ("aileron", "elevator")


def batched(controller: Controller, num: int) -> BatchController:
    """``controller.batch(num)``, or ``ValueError`` naming the controller when it has no
    batched form."""
    make = getattr(controller, "batch", None)
    if make is None:
        raise ValueError(f"controller {type(controller).__name__} has no batched form "
                         f"(a batch(num) method); fly it one env at a time (batch=None)")
    out: BatchController = make(num)
    return out


@dataclass(frozen=True)
class _Row:
    """One flight of a batch: which controller flies which scenario."""

    controller: str
    index: int  #: position of the scenario in the suite
    scenario: Scenario


def _codes(kinds: np.ndarray) -> np.ndarray:
    """Kind names (object array) -> indices of :data:`detectors.decision.KIND_NAMES`."""
    return np.fromiter(map(_KIND_CODE.__getitem__, kinds), dtype=np.int8, count=kinds.size)


def _true_kinds(faults: Mapping[str, np.ndarray], actuator: str) -> np.ndarray:
    """The ground-truth kind code of an actuator per env, as
    :class:`detectors.metrics.RunRecorder` records it (the left side's when faulty, else
    the right side's)."""
    left, right = (_codes(np.asarray(faults[s])) for s in _SIDES[actuator])
    out: np.ndarray = np.where(left > 0, left, right)
    return out


class _Record:
    """The detector's channels of every row, step by step (time-major arrays)."""

    def __init__(self, steps: int, num: int) -> None:
        self.time = np.zeros((steps, num))
        self.true = np.zeros((steps, num, 2))
        self.hat = np.zeros((steps, num, 2))
        self.healthy = np.zeros((steps, num, 2))
        self.flag = np.zeros((steps, num, 2), dtype=np.bool_)
        self.kind = np.zeros((steps, num, 2), dtype=np.int8)
        self.true_kind = np.zeros((steps, num, 2), dtype=np.int8)

    def add(self, t: int, info: dict[str, Any]) -> None:
        det, act = info["detector"], info["actuators"]
        self.time[t] = info["time"]
        for j, a in enumerate(_ACTUATORS):
            self.true[t, :, j] = act[a]
            self.hat[t, :, j] = det["delta_hat"][a]
            self.healthy[t, :, j] = act[f"{a}_healthy"]
            self.flag[t, :, j] = det["fault"][a]
            self.kind[t, :, j] = _codes(det["fault_kind"][a])
            self.true_kind[t, :, j] = _true_kinds(info["faults"], a)

    def row(self, i: int, steps: int) -> dict[str, np.ndarray]:
        """Row ``i``'s first ``steps`` steps, as :meth:`RunRecorder.arrays` gives them."""
        zeros2, zeros8 = np.zeros((steps, 2)), np.zeros((steps, 8))
        return {"time": self.time[:steps, i], "true": self.true[:steps, i],
                "hat": self.hat[:steps, i], "std": zeros2,
                "healthy": self.healthy[:steps, i], "flag": self.flag[:steps, i],
                "kind": self.kind[:steps, i], "true_kind": self.true_kind[:steps, i],
                "x_true": zeros8, "x_hat": zeros8, "x_meas": zeros8}


@dataclass(frozen=True)
class Chunk:
    """The flights of one vector env: rows sorted by controller, all of one action mode,
    duration, plant uncertainty and sensor suite; picklable (for worker processes and Ray
    tasks)."""

    factories: Mapping[str, ControllerFactory]
    rows: tuple[_Row, ...]
    detector: bool
    action_mode: str


def fly_chunk(chunk: Chunk) -> list[dict[str, Any]]:
    """Fly a chunk's rows in one vector env; their results, in row order."""
    rows, detector, action_mode = chunk.rows, chunk.detector, chunk.action_mode
    n = len(rows)
    first = rows[0].scenario
    envs: Any = gym.make_vec("UASFault-v0", num_envs=n, action_mode=action_mode,
                             faults=[r.scenario.env_faults for r in rows],
                             wind=[r.scenario.turbulence for r in rows],
                             duration=first.duration,
                             plant_uncertainty=first.plant_uncertainty or None,
                             sensors=first.sensors)
    if detector:
        envs = UKFBankVectorObservation(envs)
    base = envs.unwrapped
    parts: list[tuple[slice, BatchController, bool]] = []
    start = 0
    for name in dict.fromkeys(r.controller for r in rows):
        count = sum(r.controller == name for r in rows)
        one = chunk.factories[name]()
        blind = detector and getattr(one, "detector", True) is False
        parts.append((slice(start, start + count), batched(one, count), blind))
        start += count
    task = TaskParams()
    obs, info = envs.reset(seed=[r.scenario.seed for r in rows])
    for rows_c, ctrl, _ in parts:  # seeded as the single path seeds its controller
        ctrl.reset(seed=[r.scenario.seed for r in rows[rows_c]])
    record = _Record(base.max_episode_steps + 1, n) if detector else None
    width = base.single_action_space.shape[0]
    prev = np.clip(np.tile(np.asarray(base.flight.trim_action, dtype=np.float64), (n, 1)),
                   -1.0, 1.0)
    sums = {k: np.zeros(n) for k in ("va", "h", "phi", "effort", "reward")}
    steps = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=np.bool_)
    survived = np.zeros(n, dtype=np.bool_)
    termination = [""] * n
    time_flown = np.zeros(n)
    cut = len(DETECTOR_OBSERVATION)
    t = 0  # the step's index: every row started at the same reset
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        while alive.any():
            actions = np.zeros((n, width), dtype=np.float32)
            for rows_c, ctrl, blind in parts:
                seen: dict[str, Any] = {"time": info["time"][rows_c]}
                if detector and not blind:
                    seen["detector"] = _Rows(info["detector"], rows_c)
                o = obs[rows_c, :-cut] if blind else obs[rows_c]
                actions[rows_c] = ctrl.act(o, seen)
            actions[~alive] = 0.0
            obs, rewards, terminated, truncated, info = envs.step(actions)
            clipped = np.clip(actions.astype(np.float64), -1.0, 1.0)
            ts, ref = info["true_state"], info["references"]
            for key, value in (
                    ("effort", np.mean(np.abs(clipped - prev), axis=1)),
                    ("reward", rewards),
                    ("va", np.abs(ts["airspeed"] - ref["airspeed"]) / task.s_airspeed),
                    ("h", np.abs(-ts["down"] - ref["altitude"]) / task.s_altitude),
                    ("phi", np.abs(ts["phi"] - ref["roll"]) / task.s_roll)):
                sums[key] += np.where(alive, value, 0.0)
            prev = clipped
            if record is not None:
                record.add(t, info)
            t += 1
            steps += alive
            ended = alive & (terminated | truncated)
            for i in np.flatnonzero(ended).tolist():
                survived[i] = not terminated[i]
                termination[i] = str(info["termination"][i]) if terminated[i] else ""
                time_flown[i] = float(info["time"][i])
            alive &= ~ended
    envs.close()
    out = []
    for i, r in enumerate(rows):
        flight = Flight(int(steps[i]), bool(survived[i]), termination[i],
                        float(time_flown[i]), float(sums["va"][i]), float(sums["h"][i]),
                        float(sums["phi"][i]), float(sums["effort"][i]),
                        float(sums["reward"][i]))
        rec = record.row(i, int(steps[i])) if record is not None else None
        out.append(result(r.controller, r.scenario, detector, flight, rec))
    return out


class _Rows(Mapping[str, Any]):
    """The rows of a (nested) vector info dict, without its ``_key`` masks, each array
    sliced when read (a controller reads a few of the detector's many entries)."""

    def __init__(self, tree: Mapping[str, Any], rows: slice) -> None:
        self._tree = tree
        self._rows = rows

    def __getitem__(self, key: str) -> Any:
        if key.startswith("_"):
            raise KeyError(key)
        value = self._tree[key]
        return _Rows(value, self._rows) if isinstance(value, Mapping) else value[self._rows]

    def __iter__(self) -> Iterator[str]:
        return (k for k in self._tree if not k.startswith("_"))

    def __len__(self) -> int:
        return sum(1 for _ in self)


def plan(factories: Mapping[str, ControllerFactory], scenarios: Iterable[Scenario],
         detector: bool = True, batch: int = DEFAULT_BATCH, parallel: int = 1,
         ) -> list[Chunk]:
    """The vector envs that fly every controller through every scenario (module
    docstring): flights grouped by action mode, duration, plant uncertainty and sensor
    suite, a group
    split into chunks of equal size, at most ``batch`` flights each and at least
    ``parallel`` chunks in all when the groups are fewer (for as many workers).

    Raises:
        ValueError: on a bad ``batch``, a scenario that is not a :class:`Scenario`, a
            controller without a batched form, one that needs the detector when
            ``detector`` is False, or one built for another sensor suite than a
            scenario's.
    """
    for name, value in (("batch", batch), ("parallel", parallel)):
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    suite = list(scenarios)
    for s in suite:
        if not isinstance(s, Scenario):
            raise ValueError(f"scenarios must be Scenario objects, got {s!r}")
    groups: dict[tuple[str, float, float, str], list[_Row]] = {}
    for name, factory in factories.items():
        check_detector(factory, detector, name)
        one = factory()
        batched(one, 1)
        mode = str(getattr(one, "action_mode", "effective"))
        for k, s in enumerate(suite):
            check_sensors(one, s.sensors, name)
            groups.setdefault((mode, s.duration, s.plant_uncertainty, s.sensors), []).append(
                _Row(name, k, s))
    chunks = []
    per_group = -(-parallel // max(len(groups), 1))
    for (mode, *_), rows in groups.items():
        pieces = min(max(-(-len(rows) // batch), per_group), len(rows))
        size = -(-len(rows) // pieces)
        chunks += [Chunk(dict(factories), tuple(rows[a:a + size]), detector, mode)
                   for a in range(0, len(rows), size)]
    return chunks


def evaluate_batched(factories: Mapping[str, ControllerFactory], scenarios: Iterable[Scenario],
                     detector: bool = True, batch: int = DEFAULT_BATCH,
                     executor: Executor | None = None, parallel: int = 1,
                     ) -> list[dict[str, Any]]:
    """Fly every controller through every scenario on vector envs (module docstring).

    Args:
        factories: name -> zero-argument factory of a controller with a batched form
            (``batch(num)``; picklable when the executor runs elsewhere); its
            ``action_mode`` attribute, ``"effective"`` by default, picks the env's.
        scenarios: the suite.
        detector: fly the UKF-bank detector (fault-tolerant controllers need it).
        batch: most flights per vector env (>= 1).
        executor: how the chunks (:func:`plan`) are flown, one :func:`fly_chunk` each:
            None in this process, or an :func:`agents.campaign.make_executor` (worker
            processes, Ray); the results do not depend on it.
        parallel: at least this many chunks (the executor's workers), as :func:`plan`.

    Returns:
        :func:`agents.evaluation.evaluate`'s result dicts, controller by controller (in
        the mapping's order), each in scenario order.

    Raises:
        ValueError: as :func:`plan`.
    """
    suite = list(scenarios)
    chunks = plan(factories, suite, detector, batch, parallel)
    done: dict[tuple[str, int], dict[str, Any]] = {}
    flown = (executor(fly_chunk, chunks) if executor is not None
             else [fly_chunk(c) for c in chunks])
    for chunk, results in zip(chunks, flown, strict=True):
        for r, res in zip(chunk.rows, results, strict=True):
            done[(r.controller, r.index)] = res
    return [done[(name, k)] for name in factories for k in range(len(suite))]


def evaluate_seeds(out: Path, seeds: Sequence[int], suite_name: str,
                   executor: Executor | None, parallel: int) -> dict[str, Any]:
    """Fly the policy of each training seed (``out/seed-K``, as ``scripts/train.py
    --seeds`` writes them) and the ``FaultTolerantPID`` on ``suite_name`` (batched, the
    vector envs run by ``executor``, at least ``parallel`` of them); write
    ``seed-K/evaluation-SUITE.json`` and return the :func:`agents.statistics.seed_report`
    against the fault-tolerant PID."""
    suite = load_suite(suite_name)
    factories = {f"seed-{k}": make_factory(f"sb3:{out / f'seed-{k}'}") for k in seeds}
    factories["ftpid"] = make_factory("ftpid")
    results = evaluate_batched(factories, suite, executor=executor, parallel=parallel)
    per_seed = {k: [r for r in results if r["controller"] == f"seed-{k}"] for k in seeds}
    for k, rows in per_seed.items():
        (out / f"seed-{k}" / f"evaluation-{Path(suite_name).stem}.json").write_text(
            json.dumps(rows, indent=1) + "\n")
    reference = [r for r in results if r["controller"] == "ftpid"]
    return seed_report(per_seed, reference)
