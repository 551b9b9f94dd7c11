"""Fly controllers through benchmark suites and score them.

:func:`evaluate` flies one controller on a list of :class:`~agents.suites.Scenario` (in
parallel processes when ``workers > 1``), one env per flight, and returns one result dict
per scenario (:func:`agents.vector_evaluation.evaluate_batched` gives the same results on
the vector env, many controllers and scenarios at once); :func:`summarise` condenses the
results per controller (:func:`summarise_by_condition`: each condition of the suites
apart); :func:`markdown_table` prints the
summaries; :func:`compare_on_common` compares tracking errors on the scenarios that every
controller survives (a paired comparison: each controller's own means are over the
flights it survives, which differ between controllers). Every number is deterministic for
the scenarios' seeds (the environment and the controller are seeded from the scenario; the
order of the scenarios and the number of workers do not matter).

Each scenario's flight: ``gym.make("UASFault-v0", faults=s.env_faults, wind=s.turbulence,
action_mode=<the controller's>, duration=s.duration, plant_uncertainty=s.plant_uncertainty
or None, sensors=s.sensors)`` (the episode lasts ``s.duration``),
wrapped in :class:`detectors.wrappers.UKFBankObservation` when ``detector=True``; then
``env.reset(seed=s.seed)``, ``controller.reset(seed=s.seed)`` and one ``controller.act``
per step until termination or the time limit. The action mode is the controller's
``action_mode`` attribute (``"effective"`` when it has none). A controller whose
``detector`` attribute is False (a policy trained without the detector) flies with the
detector as a mere observer: its observation lacks the detector's entries and its info
lacks ``"detector"``, and the flight is the same as without the wrapper (the detector
draws no random numbers and does not act), so its detection figures are still reported.

Per-scenario result fields (:data:`RESULT_FIELDS`)
    ======================  ===============================================================
    field                   meaning
    ======================  ===============================================================
    controller, scenario    names; ``seed``, ``turbulence``, ``plant_uncertainty``,
                            ``condition``, ``duration`` (s), ``faults`` (Fault keyword
                            dicts), ``kinds``, ``sensors`` (the suite's preset name)
                            copied from the scenario
    recoverable             the scenario's recoverability label
    survived                no termination before the time limit
    termination             the env's reason ("" when survived): ground, airspeed, alpha,
                            beta, roll, pitch, non_finite
    time_flown              s, until termination or the time limit
    airspeed_error          mean over the flown steps of ``|Va - Va_ref| / 3 m/s``
    altitude_error          mean of ``|h - h_ref| / 20 m``
    roll_error              mean of ``|phi - phi_ref| / 0.35 rad`` (20 deg)
    effort                  mean over steps and channels of ``|a_t - a_{t-1}|`` (normalised
                            actions, clipped to [-1, 1], ``a_0`` the trim action)
    reward                  the episode return
    detector                whether the detector flew
    detection_delay         s from the first fault's onset to the first flag of its
                            actuator (aileron or elevator) at or after it; None when never
                            flagged, or no fault, or no detector
    detected                whether that flag came (None without fault or detector)
    false_alarms            flags raised while no fault acts on that actuator
                            (:func:`detectors.metrics.evaluate`: rising edges outside every
                            fault episode and its 1 s grace), both actuators summed
    missed_detections       fault episodes without a flag (:mod:`detectors.metrics`)
    hours                   flown time in hours (for false alarms per hour)
    ======================  ===============================================================

Tracking errors use the true state (not the measurements) and the normalisers of the
reward (:class:`uasfault_env.task.TaskParams`: ``s_airspeed``, ``s_altitude``, ``s_roll``).
"""

from __future__ import annotations

import concurrent.futures
import functools
import math
import multiprocessing
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from agents.base import Controller
from agents.suites import Scenario, condition_name
from detectors.metrics import RunRecorder
from detectors.metrics import evaluate as detector_figures
from detectors.wrappers import DETECTOR_OBSERVATION, UKFBankObservation
from uasfault_env.env import UASFaultEnv
from uasfault_env.sensors import SensorSuite, suite_name
from uasfault_env.task import TaskParams

__all__ = [
    "CONTROLLER_SPECS",
    "RESULT_FIELDS",
    "ControllerUnavailableError",
    "common_table",
    "compare_on_common",
    "condition_of",
    "evaluate",
    "fly",
    "make_factory",
    "markdown_table",
    "summarise",
    "summarise_by_condition",
]

ControllerFactory = Callable[[], Controller]
CONTROLLER_SPECS = ("pid", "ftpid", "sb3:PATH")
"""Controller specification strings :func:`make_factory` understands."""
RESULT_FIELDS = (
    "controller", "scenario", "seed", "turbulence", "plant_uncertainty", "condition",
    "duration", "faults", "kinds", "sensors",
    "recoverable", "survived", "termination", "time_flown", "airspeed_error",
    "altitude_error", "roll_error", "effort", "reward", "detector", "detection_delay",
    "detected", "false_alarms", "missed_detections", "hours",
)
"""Keys of every per-scenario result (see the module docstring)."""
DT = 0.01
"""The environment's step, s (the default ``dt``; an episode is ``duration / DT`` steps)."""
_ACTUATOR = {"aileron": "aileron", "aileron_left": "aileron", "aileron_right": "aileron",
             "elevator": "elevator", "elevator_left": "elevator", "elevator_right": "elevator"}


# --------------------------------------------------------------------------------------------
# Controllers by name
# --------------------------------------------------------------------------------------------


class ControllerUnavailableError(RuntimeError):
    """A controller named by a spec string cannot be built here (missing module or file)."""


def _pid(sensors: str = "paper") -> Controller:
    from agents.pid import PIDAutopilot

    return PIDAutopilot(sensors=sensors)


def _ftpid(sensors: str = "paper") -> Controller:
    try:
        from agents.ftpid import FaultTolerantPID
    except ImportError as err:
        raise ControllerUnavailableError(
            f"controller 'ftpid' needs agents.ftpid.FaultTolerantPID, which cannot be "
            f"imported here: {err}") from None
    controller: Controller = FaultTolerantPID(sensors=sensors)
    return controller


@functools.lru_cache(maxsize=8)
def _load_sb3(path: str) -> Any:
    try:
        from agents.sb3_policy import SB3Policy
    except ImportError as err:
        raise ControllerUnavailableError(
            f"controller 'sb3:{path}' needs agents.sb3_policy.SB3Policy (and "
            f"stable-baselines3), which cannot be imported here: {err}") from None
    try:
        return SB3Policy.load(path)
    except OSError as err:  # a missing or unreadable file
        raise ControllerUnavailableError(f"controller 'sb3:{path}': {err}") from None


def _sb3(path: str) -> Controller:
    # Loaded once per process; every scenario resets it (the Controller protocol).
    controller: Controller = _load_sb3(path)
    return controller


def make_factory(spec: str, sensors: str = "paper") -> ControllerFactory:
    """A picklable zero-argument factory for a controller spec (:data:`CONTROLLER_SPECS`)
    flying the sensor suite ``sensors`` (a preset name).

    ``"pid"``: :class:`agents.pid.PIDAutopilot`; ``"ftpid"``:
    :class:`agents.ftpid.FaultTolerantPID` (both built for ``sensors``); ``"sb3:PATH"``:
    ``agents.sb3_policy.SB3Policy.load(PATH)`` (loaded once per process; it flies the suite
    it was trained on, which must be ``sensors``). The factory is checked by building one
    controller, so a missing module fails here, with a clear
    :class:`ControllerUnavailableError`.

    Raises:
        ValueError: on an unknown spec, or a policy trained on another suite.
        ControllerUnavailableError: when the controller's module or file is missing.
    """
    factory: ControllerFactory
    if spec == "pid":
        factory = functools.partial(_pid, sensors) if sensors != "paper" else _pid
    elif spec == "ftpid":
        factory = functools.partial(_ftpid, sensors) if sensors != "paper" else _ftpid
    elif spec.startswith("sb3:") and len(spec) > 4:
        # An absolute path: worker processes (Ray's too) may run in another directory.
        factory = functools.partial(_sb3, str(Path(spec[4:]).resolve()))
    else:
        raise ValueError(f"unknown controller {spec!r}; expected one of {CONTROLLER_SPECS}")
    check_sensors(factory(), sensors, spec)
    return factory


def sensors_of(controller: object) -> str | None:
    """The preset name of the sensor suite ``controller`` reads (its ``sensors``
    attribute: a suite or a name), or None when it does not say."""
    value = getattr(controller, "sensors", None)
    if isinstance(value, SensorSuite):
        return suite_name(value)
    return value if isinstance(value, str) else None


def check_sensors(controller: object, sensors: str, name: str) -> None:
    """``ValueError`` (naming the controller) when it reads another sensor suite than
    ``sensors``."""
    own = sensors_of(controller)
    if own is not None and own != sensors:
        raise ValueError(f"controller {name!r} reads the sensor suite {own!r}, but the "
                         f"flight flies {sensors!r}: build it for that suite (a policy "
                         f"flies the suite it was trained on)")


def needs_detector(controller: object) -> bool:
    """Whether ``controller`` cannot fly without the detector wrapper: a
    :class:`~agents.ftpid.FaultTolerantPID` (it reads ``info["detector"]``), or a
    controller whose ``detector`` attribute is True (its observation carries the
    detector's entries, e.g. an SB3 policy trained with the detector)."""
    from agents.ftpid import FaultTolerantPID

    return isinstance(controller, FaultTolerantPID) or getattr(controller, "detector",
                                                               False) is True


def check_detector(factory: ControllerFactory, detector: bool, name: str) -> None:
    """``ValueError`` (one line, naming the controller) when ``detector`` is False but
    the factory's controller needs the detector (:func:`needs_detector`)."""
    if not detector and needs_detector(factory()):
        raise ValueError(f"controller {name!r} needs the UKF-bank detector (it reads its "
                         f"outputs), so it cannot fly with detector=False (--no-detector)")


# --------------------------------------------------------------------------------------------
# One flight
# --------------------------------------------------------------------------------------------


def _make_env(scenario: Scenario, detector: bool, action_mode: str) -> gym.Env[Any, Any]:
    env: gym.Env[Any, Any] = gym.make(
        "UASFault-v0", faults=scenario.env_faults, wind=scenario.turbulence,
        action_mode=action_mode, duration=scenario.duration,
        plant_uncertainty=scenario.plant_uncertainty or None, sensors=scenario.sensors)
    if detector:
        env = UKFBankObservation(env)
    return env


def _first_detection(scenario: Scenario, times: np.ndarray,
                     flags: dict[str, np.ndarray]) -> float | None:
    """Delay (s) from the first fault's onset to its actuator's first flag at or after it."""
    if not scenario.faults or times.size == 0:
        return None
    first = min(scenario.faults, key=lambda f: f.start)
    flag = flags[_ACTUATOR[first.surface]]
    hit = np.flatnonzero(flag & (times >= first.start - 1e-9))
    if hit.size == 0:
        return None
    return max(0.0, float(times[hit[0]]) - first.start)


def fly(controller: Controller, scenario: Scenario, detector: bool = True,
        name: str = "controller") -> dict[str, Any]:
    """Fly ``controller`` through one scenario; the result dict of the module docstring."""
    task = TaskParams()
    action_mode = str(getattr(controller, "action_mode", "effective"))
    check_sensors(controller, scenario.sensors, name)
    env = _make_env(scenario, detector, action_mode)
    base = env.unwrapped
    assert isinstance(base, UASFaultEnv)
    blind = detector and getattr(controller, "detector", True) is False
    obs, info = env.reset(seed=scenario.seed)
    controller.reset(seed=scenario.seed)
    prev = np.clip(np.asarray(base.flight.trim_action, dtype=np.float64), -1.0, 1.0)
    recorder = RunRecorder() if detector else None
    err_va = err_h = err_phi = effort = reward = 0.0
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        if blind:  # the detector only observes: hide its outputs from this controller
            seen = {k: v for k, v in info.items() if k != "detector"}
            action = np.asarray(controller.act(obs[:-len(DETECTOR_OBSERVATION)], seen),
                                dtype=np.float64)
        else:
            action = np.asarray(controller.act(obs, info), dtype=np.float64)
        obs, r, terminated, truncated, info = env.step(action)
        clipped = np.clip(action, -1.0, 1.0)
        effort += float(np.mean(np.abs(clipped - prev)))
        prev = clipped
        reward += float(r)
        ts, ref = info["true_state"], info["references"]
        err_va += abs(ts["airspeed"] - ref["airspeed"]) / task.s_airspeed
        err_h += abs(-ts["down"] - ref["altitude"]) / task.s_altitude
        err_phi += abs(ts["phi"] - ref["roll"]) / task.s_roll
        steps += 1
        if recorder is not None:
            recorder.add(info)
    env.close()
    record = recorder.arrays() if recorder is not None else None
    return result(name, scenario, detector, Flight(
        steps, not terminated, str(info["termination"]) if terminated else "",
        float(info["time"]), err_va, err_h, err_phi, effort, reward), record)


@dataclass(frozen=True)
class Flight:
    """What one flight accumulated, step by step (sums over its ``steps`` steps)."""

    steps: int
    survived: bool
    termination: str  #: the env's reason, "" when survived
    time_flown: float  #: s
    airspeed_error: float  #: sum of |Va - Va_ref| / s_airspeed
    altitude_error: float  #: sum of |h - h_ref| / s_altitude
    roll_error: float  #: sum of |phi - phi_ref| / s_roll
    effort: float  #: sum of mean |a_t - a_{t-1}|
    reward: float  #: the episode return


def result(name: str, scenario: Scenario, detector: bool, flight: Flight,
           record: Mapping[str, np.ndarray] | None) -> dict[str, Any]:
    """The result dict of the module docstring for one flight; ``record``: the detector's
    run (:class:`detectors.metrics.RunRecorder` arrays) when it flew."""
    n = max(flight.steps, 1)
    out: dict[str, Any] = {
        "controller": name,
        "scenario": scenario.name,
        "seed": scenario.seed,
        "turbulence": scenario.turbulence,
        "plant_uncertainty": scenario.plant_uncertainty,
        "condition": scenario.condition,
        "duration": scenario.duration,
        "faults": [f.to_dict() for f in scenario.faults],
        "kinds": list(scenario.kinds),
        "sensors": scenario.sensors,
        "recoverable": scenario.recoverable,
        "survived": flight.survived,
        "termination": flight.termination,
        "time_flown": flight.time_flown,
        "airspeed_error": flight.airspeed_error / n,
        "altitude_error": flight.altitude_error / n,
        "roll_error": flight.roll_error / n,
        "effort": flight.effort / n,
        "reward": flight.reward,
        "detector": detector,
        "detection_delay": None,
        "detected": None,
        "false_alarms": None,
        "missed_detections": None,
        "hours": flight.time_flown / 3600.0,
    }
    if record is not None and flight.steps >= 2:
        with warnings.catch_warnings():  # empty slices of figures not reported here
            warnings.simplefilter("ignore", RuntimeWarning)
            figures = detector_figures(dict(record))
        out["false_alarms"] = int(sum(figures[a]["false_alarms"] for a in ("aileron",
                                                                          "elevator")))
        out["missed_detections"] = int(sum(figures[a]["missed"] for a in ("aileron",
                                                                         "elevator")))
        flags = {a: record["flag"][:, j].astype(bool)
                 for j, a in enumerate(("aileron", "elevator"))}
        delay = _first_detection(scenario, record["time"], flags)
        out["detection_delay"] = delay
        out["detected"] = None if not scenario.faults else delay is not None
    return out


def _fly_task(factory: ControllerFactory, scenario: Scenario, detector: bool,
              name: str) -> dict[str, Any]:
    return fly(factory(), scenario, detector, name)


def _factory_name(factory: ControllerFactory | str) -> str:
    if isinstance(factory, str):
        return factory
    if isinstance(factory, functools.partial):
        args = ",".join(map(str, factory.args))
        return f"{getattr(factory.func, '__name__', 'controller')}:{args}"
    return str(getattr(factory, "__name__", type(factory).__name__))


def evaluate(controller_factory: ControllerFactory | str, scenarios: Iterable[Scenario],
             detector: bool = True, workers: int = 1,
             name: str | None = None) -> list[dict[str, Any]]:
    """Fly one controller through every scenario; one result dict each, in scenario order.

    Args:
        controller_factory: a zero-argument callable returning a fresh
            :class:`~agents.base.Controller` (picklable, e.g. a class or a module-level
            function, when ``workers > 1``), or a spec string for :func:`make_factory`.
        scenarios: the suite (see :mod:`agents.suites`).
        detector: wrap the env in the UKF-bank detector (its delay and false alarms are
            reported); fault-tolerant controllers need it.
        workers: processes; > 1 flies scenarios in parallel (``spawn`` start method).
        name: the controller's name in the results (default: the spec string or the
            factory's ``__name__``).

    Raises:
        ValueError: if ``workers`` < 1, a scenario is not a :class:`Scenario`, or the
            controller needs the detector and ``detector`` is False (:func:`check_detector`).
    """
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    suite = list(scenarios)
    for s in suite:
        if not isinstance(s, Scenario):
            raise ValueError(f"scenarios must be Scenario objects, got {s!r}")
    label = name or _factory_name(controller_factory)
    factory = (make_factory(controller_factory) if isinstance(controller_factory, str)
               else controller_factory)
    check_detector(factory, detector, label)
    if workers == 1 or len(suite) <= 1:
        return [_fly_task(factory, s, detector, label) for s in suite]
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(suite)),
                                                mp_context=context) as pool:
        futures = [pool.submit(_fly_task, factory, s, detector, label) for s in suite]
        return [f.result() for f in futures]


# --------------------------------------------------------------------------------------------
# Summaries
# --------------------------------------------------------------------------------------------


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _rate(flags: Sequence[bool]) -> float | None:
    return float(np.mean(flags)) if flags else None


def summarise(results: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per controller (in order of appearance), the figures of the suite.

    ``scenarios``; ``survival_rate`` overall, ``survival_rate_recoverable`` on the
    recoverable scenarios (``recoverable`` of them) and ``survival_rate_unrecoverable``;
    ``airspeed_error``, ``altitude_error``, ``roll_error``, ``tracking_error`` (their
    sum) and ``effort``: means over the survived scenarios (a crash shortens the
    averaging window, so crashed flights would not be comparable); ``detection_delay``
    (mean over detected faulty scenarios, s), ``detection_rate`` (detected / faulty
    scenarios), ``false_alarms_per_hour`` (all false alarms over all flown hours),
    ``missed_detections`` (total); ``survival_by_kind`` (each kind: survival rate of the
    scenarios with a fault of that kind; ``"nominal"`` for none). Missing figures (no
    detector, nothing survived) are None.
    """
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in results:
        groups.setdefault(str(r["controller"]), []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for controller, rows in groups.items():
        alive = [r for r in rows if r["survived"]]
        rec = [r["survived"] for r in rows if r["recoverable"]]
        unrec = [r["survived"] for r in rows if not r["recoverable"]]
        with_det = [r for r in rows if r["detector"] and r["false_alarms"] is not None]
        faulty = [r for r in with_det if r["faults"]]
        delays = [r["detection_delay"] for r in faulty if r["detection_delay"] is not None]
        hours = sum(r["hours"] for r in with_det)
        by_kind: dict[str, list[bool]] = {}
        for r in rows:
            for kind in r["kinds"] or ["nominal"]:
                by_kind.setdefault(kind, []).append(bool(r["survived"]))
        out[controller] = {
            "scenarios": len(rows),
            "survival_rate": _rate([r["survived"] for r in rows]),
            "recoverable": len(rec),
            "survival_rate_recoverable": _rate(rec),
            "survival_rate_unrecoverable": _rate(unrec),
            "airspeed_error": _mean([r["airspeed_error"] for r in alive]),
            "altitude_error": _mean([r["altitude_error"] for r in alive]),
            "roll_error": _mean([r["roll_error"] for r in alive]),
            "tracking_error": _mean([_tracking(r) for r in alive]),
            "effort": _mean([r["effort"] for r in alive]),
            "detection_delay": _mean(delays),
            "detection_rate": _rate([r["detected"] for r in faulty]),
            "false_alarms_per_hour": (sum(r["false_alarms"] for r in with_det) / hours
                                      if hours > 0 else None),
            "missed_detections": (sum(r["missed_detections"] for r in with_det)
                                  if with_det else None),
            "survival_by_kind": {k: _rate(v) for k, v in sorted(by_kind.items())},
        }
    return out


def summarise_by_condition(results: Iterable[Mapping[str, Any]],
                           ) -> dict[str, dict[str, dict[str, Any]]]:
    """:func:`summarise` of each condition apart (``condition`` of the results, e.g.
    ``"none/0%"``, ``"moderate/10%"``; results without one count as their turbulence on
    the nominal plant), conditions sorted by name."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in results:
        groups.setdefault(condition_of(r), []).append(r)
    return {c: summarise(rows) for c, rows in sorted(groups.items())}


def condition_of(result: Mapping[str, Any]) -> str:
    """A result's condition (files written before issue 14 lack the field)."""
    return str(result.get("condition") or condition_name(
        str(result["turbulence"]), float(result.get("plant_uncertainty", 0.0))))


def _tracking(result: Mapping[str, Any]) -> float:
    """Sum of a result's three normalised tracking errors."""
    return float(result["airspeed_error"] + result["altitude_error"] + result["roll_error"])


_ERRORS = ("airspeed_error", "altitude_error", "roll_error")


def compare_on_common(results: Iterable[Mapping[str, Any]],
                      recoverable_only: bool = False) -> dict[str, Any]:
    """Tracking errors of every controller on the scenarios they all survive.

    Returns ``{"scenarios": n, "controllers": {name: {"airspeed_error", "altitude_error",
    "roll_error", "tracking_error", "effort"}}}``: means over the ``n`` scenarios (by
    name) that every controller in ``results`` flew and survived (only the recoverable
    ones with ``recoverable_only``); the figures are None when ``n`` is 0.
    """
    rows = list(results)
    by_controller: dict[str, dict[str, Mapping[str, Any]]] = {}
    for r in rows:
        by_controller.setdefault(str(r["controller"]), {})[str(r["scenario"])] = r
    names = list(by_controller)
    common: set[str] | None = None
    for flights in by_controller.values():
        alive = {s for s, r in flights.items()
                 if r["survived"] and (r["recoverable"] or not recoverable_only)}
        common = alive if common is None else common & alive
    shared = sorted(common or ())
    out: dict[str, Any] = {"scenarios": len(shared), "controllers": {}}
    for name in names:
        picked = [by_controller[name][s] for s in shared]
        figures = {k: _mean([r[k] for r in picked]) for k in _ERRORS}
        figures["tracking_error"] = _mean([_tracking(r) for r in picked])
        figures["effort"] = _mean([r["effort"] for r in picked])
        out["controllers"][name] = figures
    return out


def common_table(comparison: Mapping[str, Any]) -> str:
    """A markdown table of :func:`compare_on_common`'s output."""
    lines = [f"Tracking on the {comparison['scenarios']} scenarios every controller survives:",
             "",
             "| controller | airspeed err | altitude err | roll err | tracking err (sum) "
             "| effort |",
             "|" + " --- |" * 6]
    for name, f in comparison["controllers"].items():
        lines.append(f"| {name} | {_fmt(f['airspeed_error'], '.3f')} "
                     f"| {_fmt(f['altitude_error'], '.3f')} | {_fmt(f['roll_error'], '.3f')} "
                     f"| {_fmt(f['tracking_error'], '.3f')} | {_fmt(f['effort'], '.4f')} |")
    return "\n".join(lines)


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return format(value, spec)


def markdown_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """A markdown table of :func:`summarise`'s output, one row per controller."""
    head = ("| controller | scenarios | survival | survival (recoverable) | airspeed err "
            "| altitude err | roll err | tracking err | effort | detection delay (s) "
            "| detected | false alarms / h |")
    rule = "|" + " --- |" * 12
    lines = [head, rule]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['scenarios']} | {_fmt(s['survival_rate'], '.1%')} "
            f"| {_fmt(s['survival_rate_recoverable'], '.1%')} ({s['recoverable']}) "
            f"| {_fmt(s['airspeed_error'], '.3f')} | {_fmt(s['altitude_error'], '.3f')} "
            f"| {_fmt(s['roll_error'], '.3f')} | {_fmt(s['tracking_error'], '.3f')} "
            f"| {_fmt(s['effort'], '.4f')} "
            f"| {_fmt(s['detection_delay'], '.2f')} | {_fmt(s['detection_rate'], '.0%')} "
            f"| {_fmt(s['false_alarms_per_hour'], '.1f')} |")
    return "\n".join(lines)
