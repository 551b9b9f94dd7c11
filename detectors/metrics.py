"""Detector figures from any recorded run: delays, false alarms, isolation, accuracy.

Record a flight with :class:`RunRecorder` (from the env's and the wrapper's ``info``),
then :func:`evaluate` it. Definitions (per effective actuator, aileron and elevator):

* **fault episode**: a maximal interval where the true deflection differs from the
  healthy actuator's (the env's ground truth: its realised servos driven by the same
  commands, ``info["actuators"]["aileron_healthy"]``...) by more than
  ``fault_tol`` (1 deg), gaps shorter than ``merge_gap`` merged.
* **detection delay**: from an episode's start to the first raised flag in
  ``[start, end + grace]``; an episode with none is a **missed detection**.
* **false alarm**: a flag raised while no fault acts on that actuator (ground truth) and
  outside every episode of it (each with its grace period); reported per flight hour.
* **isolation accuracy**: among detected episodes, the fraction in which the other
  actuator raised no flag without an episode of its own.
* **kind accuracy**: among detected episodes, the fraction whose most frequent
  classified kind while flagged equals the most frequent true kind.
* **estimation delay**: the longest interval, after the initial transient, in which the
  estimate stays more than ``estimate_tol`` (0.5 deg) from the true deflection: the time
  from a change of the true deflection to the estimate coming within tolerance.
* **initial transient**: the first time from which the estimates of both surfaces stay
  within ``estimate_tol`` for ``settle_hold`` seconds.
* **state spreads**: standard deviation of the estimation error and of the estimates of
  ``u v w p q r phi theta`` (the paper's Table I does not say which it reports).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from detectors.decision import KIND_NAMES

STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta")
ACTUATORS = ("aileron", "elevator")
_SIDES = {"aileron": ("aileron_left", "aileron_right"),
          "elevator": ("elevator_left", "elevator_right")}
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class MetricParams:
    """Tolerances of the figure definitions (rad, s)."""

    fault_tol: float = 1.0 * _DEG
    estimate_tol: float = 0.5 * _DEG
    merge_gap: float = 0.5
    grace: float = 1.0
    settle_hold: float = 1.0


@dataclass
class RunRecorder:
    """Collects one flight, step by step, from the env's and the wrapper's ``info``."""

    rows: dict[str, list[Any]] = field(default_factory=lambda: {k: [] for k in (
        "time", "true", "hat", "std", "healthy", "flag", "kind", "true_kind", "x_true",
        "x_hat", "x_meas")})

    def add(self, info: dict[str, Any]) -> None:
        """Record one step's ``info`` (needs ``info["detector"]``)."""
        det, act, ts = info["detector"], info["actuators"], info["true_state"]
        r = self.rows
        r["time"].append(info["time"])
        r["true"].append([act[a] for a in ACTUATORS])
        r["hat"].append([det["delta_hat"][a] for a in ACTUATORS])
        r["std"].append([det["delta_std"][a] for a in ACTUATORS])
        r["healthy"].append([act[f"{a}_healthy"] for a in ACTUATORS])
        r["flag"].append([det["fault"][a] for a in ACTUATORS])
        r["kind"].append([KIND_NAMES.index(det["fault_kind"][a]) for a in ACTUATORS])
        r["true_kind"].append([_true_kind(info["faults"], a) for a in ACTUATORS])
        r["x_true"].append([ts[s] for s in STATES])
        r["x_hat"].append(det["x_hat"].tolist())
        r["x_meas"].append(info["measurement"][:8].tolist())

    def arrays(self) -> dict[str, np.ndarray]:
        """The record as arrays (time-major)."""
        return {k: np.asarray(v) for k, v in self.rows.items()}


def _true_kind(faults: dict[str, str], actuator: str) -> int:
    kinds = [faults[s] for s in _SIDES[actuator] if faults[s] != "none"]
    return KIND_NAMES.index(kinds[0]) if kinds else 0


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [a, b) of the True runs of a boolean array."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True))


def fault_episodes(t: np.ndarray, true: np.ndarray, healthy: np.ndarray,
                   params: MetricParams) -> list[tuple[float, float]]:
    """(start, end) times (s) where |true - healthy| > fault_tol, short gaps merged."""
    runs = _runs(np.abs(true - healthy) > params.fault_tol)
    episodes: list[tuple[float, float]] = []
    for a, b in runs:
        start, end = float(t[a]), float(t[b - 1])
        if episodes and start - episodes[-1][1] < params.merge_gap:
            episodes[-1] = (episodes[-1][0], end)
        else:
            episodes.append((start, end))
    return episodes


def initial_transient(t: np.ndarray, error: np.ndarray, params: MetricParams) -> float:
    """First time (s) from which all columns of |error| stay within tolerance for a hold."""
    ok = np.all(np.abs(error) <= params.estimate_tol, axis=1)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    hold = max(1, round(params.settle_hold / dt))
    for a, b in _runs(ok):
        if b - a >= hold or b == ok.size:
            return float(t[a]) - float(t[0]) + dt
    return math.inf


def estimation_delay(t: np.ndarray, error: np.ndarray, after: float,
                     params: MetricParams) -> float:
    """Longest time (s) after ``after`` with |error| > estimate_tol (0 if never)."""
    mask = (np.abs(error) > params.estimate_tol) & (t > after)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return max((float(t[b - 1] - t[a]) + dt for a, b in _runs(mask)), default=0.0)


def evaluate(record: dict[str, np.ndarray], params: MetricParams | None = None) -> dict[str, Any]:
    """All figures of one recorded flight (see the module docstring)."""
    p = params or MetricParams()
    t = record["time"]
    duration_h = (float(t[-1] - t[0]) + float(np.median(np.diff(t)))) / 3600.0
    err = record["hat"] - record["true"]
    settle = initial_transient(t, err, p)
    # Absolute time half a sample before the first settled sample (the record starts one
    # sample after the reset), so that comparisons with it are clear of rounding.
    dt = float(np.median(np.diff(t)))
    settled_at = float(t[0]) - 1.5 * dt + settle
    out: dict[str, Any] = {"initial_transient": settle, "duration": duration_h * 3600.0}
    episodes_all = {a: fault_episodes(t, record["true"][:, j], record["healthy"][:, j], p)
                    for j, a in enumerate(ACTUATORS)}
    for j, a in enumerate(ACTUATORS):
        flag = record["flag"][:, j].astype(bool)
        rises = np.flatnonzero(flag & ~np.r_[False, flag[:-1]])
        episodes = episodes_all[a]
        other = 1 - j
        other_flag = record["flag"][:, other].astype(bool)
        other_eps = episodes_all[ACTUATORS[other]]
        delays, missed, isolated, kind_ok = [], 0, 0, 0
        for start, end in episodes:
            inside = (t >= start) & (t <= end + p.grace)
            hit = np.flatnonzero(inside & flag)
            if hit.size == 0:
                missed += 1
                continue
            delays.append(max(0.0, float(t[hit[0]]) - start))
            stray = inside & other_flag & ~_covered(t, other_eps, p.grace)
            isolated += int(not stray.any())
            flagged = inside & flag
            got = np.bincount(record["kind"][flagged, j], minlength=len(KIND_NAMES))
            truth = np.bincount(record["true_kind"][inside, j], minlength=len(KIND_NAMES))
            truth[0] = 0
            kind_ok += int(np.argmax(got) == np.argmax(truth))
        covered = _covered(t, episodes, p.grace) | _covered_mask(
            t, record["true_kind"][:, j] > 0, p.grace)
        false_alarms = int(np.sum(~covered[rises]))
        detected = len(delays)
        active = record["true_kind"][:, j] > 0
        out[a] = {
            "episodes": len(episodes),
            "detection_delays": delays,
            "max_detection_delay": max(delays, default=math.nan),
            "missed": missed,
            "false_alarms": false_alarms,
            "false_alarms_per_hour": false_alarms / duration_h,
            "isolation_accuracy": isolated / detected if detected else math.nan,
            "kind_accuracy": kind_ok / detected if detected else math.nan,
            "estimation_delay": estimation_delay(t, err[:, j], settled_at, p),
            "rms_error_faulty": (float(np.sqrt(np.mean(err[active, j] ** 2)))
                                 if active.any() else math.nan),
            "rms_error": float(np.sqrt(np.mean(err[t > settled_at, j] ** 2))),
        }
    after = t > settled_at
    x_err = record["x_hat"][after] - record["x_true"][after]
    m_err = record["x_meas"][after] - record["x_true"][after]
    out["states"] = {
        s: {"error_std": float(x_err[:, k].std()), "estimate_std": float(
            record["x_hat"][after, k].std()), "measurement_error_std": float(m_err[:, k].std()),
            "error_rms": float(np.sqrt(np.mean(x_err[:, k] ** 2)))}
        for k, s in enumerate(STATES)}
    return out


def _covered(t: np.ndarray, episodes: list[tuple[float, float]], grace: float) -> np.ndarray:
    """Mask of samples inside any episode or within ``grace`` after its end."""
    mask = np.zeros(t.shape, dtype=bool)
    for start, end in episodes:
        mask |= (t >= start) & (t <= end + grace)
    return mask


def _covered_mask(t: np.ndarray, mask: np.ndarray, grace: float) -> np.ndarray:
    """``mask`` extended by ``grace`` seconds after the end of each of its runs."""
    out = mask.copy()
    for _, b in _runs(mask):
        out |= (t >= t[b - 1]) & (t <= t[b - 1] + grace)
    return out
