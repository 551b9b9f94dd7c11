"""The fault-detection campaign: the detector flown where aircraft fly, and scored.

A frozen, seeded campaign on the vector environment. Per condition (turbulence none /
light / moderate / severe, crossed with plant uncertainty 0 / 5 % / 10 %,
``plant_uncertainty`` of ``UASFault-v0``), the PID autopilot flies reference manoeuvres
with the detector (:class:`detectors.UKFBankVectorObservation`, its nominal model) on
board:

* fault-free flights, for false alarms: every rising edge of a flag once the detector is
  armed (after ``DecisionParams.warmup``), per flight hour of armed flight;
* fault flights (:func:`fault_scenarios`): every kind on every surface, several sizes,
  onsets and durations, single and simultaneous (the second on the other axis).

Ground truth is the environment's: the effective surfaces and where they would be if
healthy (``info["actuators"]``: ``aileron``, ``aileron_healthy``...). A fault's deviation
is the effective surface's departure from its healthy position (a fault on one side of a
pair moves the effective surface by half as much). A fault is *detectable* when the
deviation stays at or above 2 deg for at least 0.5 s within its window; it is *detected*
when its axis's flag is up at some time from its onset to ``grace`` after its end. The
detection delay runs from the first moment the deviation exceeds 1 deg (0 if the flag rose
before). Flags on an axis in a fault flight outside every fault window (and its grace)
are spurious. The kind is the detector's verdict on the fault's axis at the end of the
window (its last verdict while flagged). It is correct when it names the fault's kind or
the kind its effective surface shows (:func:`effective_kind`): the detector sees only
effective surfaces, and a lock of one side of a pair makes the effective surface follow
half the command, as a loss of effectiveness does; the confusion matrices against both
are reported.

Because the decision's statistics do not depend on its threshold, one flight gives the
ROC: the fault-free flights' alarm clusters (excursions of the statistic, merged across
gaps shorter than ``clear_time``) with their maxima, and each detectable fault's largest
statistic within its window.

The flights are independent of the machine: the campaign's seeds fix every draw.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from detectors.bank import BankParams
from detectors.decision import KIND_NAMES, DecisionParams
from detectors.vector_wrappers import UKFBankVectorObservation
from uasfault_env.faults import EFFECTIVE_SURFACES, FAULT_KINDS, Fault
from uasfault_env.wind import TURBULENCE_LEVELS

DEG = math.pi / 180.0
AXES = ("aileron", "elevator")
#: Plant uncertainties of the campaign (``plant_uncertainty`` of the env).
UNCERTAINTIES = (0.0, 0.05, 0.1)
#: Deviation (rad) from which a fault counts as visible (the delay's start) ...
VISIBLE = 1.0 * DEG
#: ... and the deviation (rad) it must hold for DETECTABLE_TIME (s) to count as detectable.
DETECTABLE = 2.0 * DEG
DETECTABLE_TIME = 0.5
#: Thresholds of the ROC.
ROC_THRESHOLDS = (2.0, 3.0, 5.0, 7.0, 10.0, 14.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0)
#: Published reference points printed beside ours.
REFERENCES = {
    "paper": "Yang et al. 2013 (simulation, still air, exact model): max estimation delay "
             "0.6 s floating, 0.7 s lock-in-place",
    "alfa": "Keipour et al. (ALFA, real flights, RLS detector): mean detection delay 2.0 s "
            "(elevator 0.36 s, aileron 3.3 s), precision and recall 88 %",
}
_SURFACES = (*EFFECTIVE_SURFACES, "aileron_left", "aileron_right", "elevator_left",
             "elevator_right")


@dataclass(frozen=True)
class Condition:
    """One flight condition: a turbulence level and a plant-uncertainty spread."""

    turbulence: str
    uncertainty: float

    @property
    def name(self) -> str:
        """``"<turbulence>/<uncertainty in %>%"``."""
        return f"{self.turbulence}/{round(100 * self.uncertainty)}%"


CONDITIONS = tuple(Condition(t, u) for t in TURBULENCE_LEVELS for u in UNCERTAINTIES)


@dataclass(frozen=True)
class CampaignSpec:
    """Sizes of the campaign (counts, s) and its seed.

    The default: per condition, 720 fault-free flights (11 armed flight hours at the 5 s
    warm-up) and 480 fault flights, each of 60 s, flown as one batch.
    """

    nominal_flights: int = 720
    fault_flights: int = 480
    duration: float = 60.0
    seed: int = 2013
    #: The sensor suite flown (a preset of :data:`uasfault_env.sensors.PRESETS`).
    sensors: str = "paper"
    conditions: tuple[Condition, ...] = CONDITIONS
    grace: float = 1.0  #: s after a fault's end in which its flag still counts

    @classmethod
    def quick(cls) -> CampaignSpec:
        """A small campaign for development (a few minutes of flight per condition)."""
        return cls(nominal_flights=48, fault_flights=120)


def fault_scenarios(count: int, duration: float, earliest: float,
                    rng: np.random.Generator) -> list[tuple[Fault, ...]]:
    """``count`` fault sets, cycling through every kind on every surface (effective and
    physical) with sizes from 1 deg up; onsets uniform in ``[earliest, duration - 10 s]``,
    windows of 3-20 s or permanent; every fifth set adds a second fault on the other axis.
    """
    if duration - 10.0 <= earliest:
        raise ValueError(f"fault flights of {duration} s leave no room for onsets after "
                         f"{earliest} s")
    out: list[tuple[Fault, ...]] = []
    cases = [(kind, surface) for kind in FAULT_KINDS for surface in _SURFACES]
    for k in range(count):
        kind, surface = cases[k % len(cases)]
        first = _fault(kind, surface, duration, earliest, rng)
        if k % 5 == 4:
            axis = "elevator" if surface.startswith("aileron") else "aileron"
            other = [s for s in _SURFACES if s.startswith(axis)]
            second = _fault(FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))],
                            other[int(rng.integers(len(other)))], duration, earliest, rng)
            out.append((first, second))
        else:
            out.append((first,))
    return out


def _fault(kind: str, surface: str, duration: float, earliest: float,
           rng: np.random.Generator) -> Fault:
    start = round(float(rng.uniform(earliest, duration - 10.0)), 2)
    length = float(rng.choice([3.0, 5.0, 10.0, 20.0, math.inf]))
    end = None if math.isinf(length) or start + length >= duration else start + length
    size = float(rng.choice([1.0, 2.0, 3.0, 5.0, 8.0])) * DEG
    sign = float(rng.choice([-1.0, 1.0]))
    params: dict[str, Any] = {}
    if kind == "lock_in_place" and rng.random() < 0.5:
        params["position"] = sign * size  # else stuck where it is at onset
    elif kind == "floating":
        params["amplitude"] = size
    elif kind == "hard_over":
        params["direction"] = int(sign)
    elif kind == "loss_of_effectiveness":
        params["effectiveness"] = float(rng.choice([0.0, 0.25, 0.5, 0.75]))
    elif kind == "bias":
        params["bias"] = sign * size
    return Fault(surface, kind, start, end, **params)


@dataclass
class _Tracker:
    """Online bookkeeping of one batch of flights (numpy over envs x axes)."""

    num: int
    dt: float
    warmup: float
    clear_time: float
    grace: float
    windows: np.ndarray  # (N, 2, 2) fault window per axis [start, end) (NaN: none)
    kinds: np.ndarray  # (N, 2) true kind code per axis (0: none)
    alive: np.ndarray = field(init=False)
    prev_flag: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.num
        self.alive = np.ones(n, dtype=np.bool_)
        self.prev_flag = np.zeros((n, 2), dtype=np.bool_)
        self.armed_time = np.zeros(n)
        self.rises_nominal = np.zeros((n, 2), dtype=np.int64)  # outside fault windows
        self.alarms: list[tuple[int, int, float]] = []  # (flight, axis, time) of those
        self.cluster_on = np.zeros((n, 2), dtype=np.bool_)
        self.cluster_max = np.zeros((n, 2))
        self.cluster_quiet = np.zeros((n, 2))
        self.cluster_maxima: list[np.ndarray] = []  # the closed clusters' maxima ...
        self.cluster_flights: list[np.ndarray] = []  # ... and their flights
        self.sq_err = np.zeros((n, 2, 2))  # per env, axis: raw, calibrated estimate
        self.sq_count = np.zeros(n, dtype=np.int64)
        self.sq_err_fault = np.zeros((n, 2))  # raw estimate, while a fault acts
        self.sq_count_fault = np.zeros((n, 2), dtype=np.int64)
        self.visible_at = np.full((n, 2), np.nan)
        self.run = np.zeros((n, 2), dtype=np.int64)
        self.detectable = np.zeros((n, 2), dtype=np.bool_)
        self.flag_at = np.full((n, 2), np.nan)
        self.g_max = np.zeros((n, 2))
        self.kind_seen = np.zeros((n, 2), dtype=np.int64)
        self.kind_final = np.zeros((n, 2), dtype=np.int64)
        self.final_done = np.zeros((n, 2), dtype=np.bool_)

    def update(self, t: float, flag: np.ndarray, g: np.ndarray, kind: np.ndarray,
               hat: np.ndarray, calibrated: np.ndarray, truth: np.ndarray,
               healthy: np.ndarray, ended: np.ndarray) -> None:
        """One sample at time ``t`` (s): flags, statistics, kinds (N, 2), the bank's and the
        calibrated estimates, true and healthy effective surfaces (N, 2, rad); ``ended``
        (N,): episodes that ended now."""
        alive = self.alive[:, None]
        armed = t >= self.warmup
        start, end = self.windows[..., 0], self.windows[..., 1]
        in_window = (t >= start) & (t < end)
        in_grace = (t >= start) & (t < end + self.grace)
        healthy_axis = ~in_grace & alive
        # False alarms: rising edges outside any fault window (and its grace).
        rise = flag & ~self.prev_flag
        if armed:
            false = rise & healthy_axis
            self.rises_nominal += false
            if false.any():
                self.alarms += [(int(i), int(j), t) for i, j in zip(*np.nonzero(false),
                                                                    strict=True)]
            self.armed_time += self.dt * self.alive
            # Alarm clusters of the statistic on healthy axes (for the ROC).
            active = (g > 0.0) & healthy_axis
            self.cluster_on |= active
            self.cluster_max = np.where(active, np.maximum(self.cluster_max, g),
                                        self.cluster_max)
            self.cluster_quiet = np.where(active, 0.0, self.cluster_quiet + self.dt)
            closed = self.cluster_on & ((self.cluster_quiet >= self.clear_time)
                                        | ~healthy_axis)
            if closed.any():
                self._close(closed)
                self.cluster_on &= ~closed
                self.cluster_max[closed] = 0.0
            quiet = healthy_axis.all(axis=1)  # no fault on either axis (fault-free flight)
            for m, est in enumerate((hat, calibrated)):
                self.sq_err[:, :, m] += np.where(quiet[:, None], (est - truth) ** 2, 0.0)
            self.sq_count += quiet
        # Faults.
        live = in_window & alive
        dev = np.abs(truth - healthy)
        newly = live & (dev > VISIBLE) & np.isnan(self.visible_at)
        self.visible_at[newly] = t
        self.run = np.where(live & (dev >= DETECTABLE), self.run + 1, 0)
        self.detectable |= self.run * self.dt >= DETECTABLE_TIME - 1e-9
        graced = in_grace & alive
        first_flag = graced & flag & np.isnan(self.flag_at)
        self.flag_at[first_flag] = t
        self.g_max = np.where(graced, np.maximum(self.g_max, g), self.g_max)
        self.kind_seen = np.where(live & flag & (kind > 0), kind, self.kind_seen)
        done = (~self.final_done) & (self.kinds > 0) & ((t >= end - 1e-9) | ended[:, None])
        self.kind_final[done] = self.kind_seen[done]
        self.final_done |= done
        self.sq_err_fault += np.where(live, (hat - truth) ** 2, 0.0)
        self.sq_count_fault += live
        self.prev_flag = flag.copy()
        self.alive &= ~ended

    def _close(self, closed: np.ndarray) -> None:
        self.cluster_maxima.append(self.cluster_max[closed].copy())
        self.cluster_flights.append(np.nonzero(closed)[0])

    def finish(self) -> None:
        """Close the open alarm clusters and the kinds of faults still active at the end."""
        if self.cluster_on.any():
            self._close(self.cluster_on)
        todo = (~self.final_done) & (self.kinds > 0)
        self.kind_final[todo] = self.kind_seen[todo]


def _windows(faults: Sequence[tuple[Fault, ...]], duration: float) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Each flight's fault window and kind per axis (N, 2, 2), (N, 2)."""
    n = len(faults)
    win = np.full((n, 2, 2), np.nan)
    kinds = np.zeros((n, 2), dtype=np.int64)
    for i, fs in enumerate(faults):
        for f in fs:
            j = 0 if f.surface.startswith("aileron") else 1
            win[i, j] = (f.start, duration + 1.0 if f.end is None else f.end)
            kinds[i, j] = f.code
    return win, kinds


def fly_batch(condition: Condition, faults: Sequence[tuple[Fault, ...]], duration: float,
              seed: int, bank_params: BankParams | None, decision_params: DecisionParams,
              grace: float, progress: Callable[[int], None] | None = None,
              sensors: str = "paper") -> _Tracker:
    """Fly one batch of flights (one per fault set; empty sets are fault-free) under the
    PID autopilot with the detector on the suite ``sensors``, and return their
    bookkeeping."""
    from agents.pid import BatchPIDAutopilot

    n = len(faults)
    steps = round(duration / 0.01)
    env = gym.make_vec("UASFault-v0", num_envs=n, faults=[list(f) for f in faults],
                       wind=condition.turbulence, plant_uncertainty=condition.uncertainty,
                       manoeuvres=True, duration=duration, max_episode_steps=steps,
                       sensors=sensors)
    vec = UKFBankVectorObservation(env, bank_params=bank_params,
                                   decision_params=decision_params)
    base = env.unwrapped
    sim = base.sim  # type: ignore[attr-defined]
    windows, kinds = _windows(faults, duration)
    track = _Tracker(n, sim.dt, decision_params.warmup, decision_params.clear_time, grace,
                     windows, kinds)
    pilot = BatchPIDAutopilot(n, sensors=sensors)
    obs, _ = vec.reset(seed=seed)
    dec, bank = vec.decision, vec.bank
    for k in range(1, steps + 1):
        obs, _, terminated, truncated, _ = vec.step(pilot.act(obs))
        pos, healthy = sim.pos, sim.healthy
        truth = np.stack([0.5 * (pos[:, 0] - pos[:, 1]), 0.5 * (pos[:, 2] + pos[:, 3])], 1)
        ideal = np.stack([0.5 * (healthy[:, 0] - healthy[:, 1]),
                          0.5 * (healthy[:, 2] + healthy[:, 3])], 1)
        track.update(k * sim.dt, dec.flag, np.maximum(dec.g_pos, dec.g_neg), dec.kind,
                     bank.delta_hat, bank.delta_hat - dec.offset, truth, ideal,
                     terminated | truncated)
        if progress is not None and k % 100 == 0:
            progress(100 * n)
        if not track.alive.any():
            break
    track.finish()
    vec.close()
    return track


def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None


def effective_kind(fault: Fault) -> str:
    """The kind of fault the effective surface shows: the fault's own for a fault of both
    sides of a pair (but a loss of all effectiveness, which holds the surface at 0, is a
    lock); for one side, the effective surface follows half the command plus an offset
    (a loss of effectiveness) when that side locks, runs hard over or loses
    effectiveness, and keeps a bias or a floating motion."""
    if fault.surface in EFFECTIVE_SURFACES:
        if fault.kind == "loss_of_effectiveness" and fault.parameters["effectiveness"] == 0:
            return "lock_in_place"
        return fault.kind
    if fault.kind in ("bias", "floating"):
        return fault.kind
    return "loss_of_effectiveness"


def _rms_deg(sq: np.ndarray, count: np.ndarray) -> dict[str, float]:
    """Per axis, the RMS (deg) of squared errors summed per flight ``sq`` (n, 2) over
    their sample counts ``count`` (n, 2)."""
    total, n = sq.sum(axis=0), np.maximum(count.sum(axis=0), 1)
    return {a: math.degrees(math.sqrt(float(total[j]) / float(n[j])))
            for j, a in enumerate(AXES)}


def score(condition: Condition, track: _Tracker, n_nominal: int,
          faults: Sequence[tuple[Fault, ...]], threshold: float) -> dict[str, Any]:
    """A condition's figures from its flights: the first ``n_nominal`` fault-free, then one
    per fault set of ``faults``."""
    nom, flt = slice(0, n_nominal), slice(n_nominal, None)
    hours = float(track.armed_time[nom].sum()) / 3600.0
    fault_hours = float(track.armed_time[flt].sum()) / 3600.0
    false_alarms = int(track.rises_nominal[nom].sum())
    spurious = int(track.rises_nominal[flt].sum())
    rows: list[dict[str, Any]] = []
    for f_index, fs in enumerate(faults):
        i = n_nominal + f_index
        for fault in fs:
            j = 0 if fault.surface.startswith("aileron") else 1
            flagged = not math.isnan(track.flag_at[i, j])
            visible = not math.isnan(track.visible_at[i, j])
            rows.append({
                "flight": f_index, "surface": fault.surface, "kind": fault.kind,
                "effective_kind": effective_kind(fault), "start": fault.start,
                "end": fault.end, "parameters": fault.parameters,
                "visible_at": track.visible_at[i, j] if visible else None,
                "detectable": bool(track.detectable[i, j]),
                "detected": flagged,
                "delay": max(track.flag_at[i, j] - track.visible_at[i, j], 0.0)
                if flagged and visible else None,
                "statistic_max": float(track.g_max[i, j]),
                "reported_kind": KIND_NAMES[track.kind_final[i, j]] if flagged else None,
            })
    detectable = [r for r in rows if r["detectable"]]
    detected = [r for r in detectable if r["detected"]]
    delays = np.array([r["delay"] for r in detected if r["delay"] is not None])
    caught = [r for r in rows if r["detected"]]
    confusion = np.zeros((len(FAULT_KINDS), len(KIND_NAMES)), dtype=np.int64)
    physical = np.zeros_like(confusion)
    correct = 0
    for r in caught:
        col = KIND_NAMES.index(r["reported_kind"])
        confusion[FAULT_KINDS.index(r["effective_kind"]), col] += 1
        physical[FAULT_KINDS.index(r["kind"]), col] += 1
        correct += r["reported_kind"] in (r["kind"], r["effective_kind"])
    if track.cluster_maxima:
        maxima = np.concatenate(track.cluster_maxima)
        nominal_maxima = maxima[np.concatenate(track.cluster_flights) < n_nominal]
    else:
        nominal_maxima = np.zeros(0)
    roc = [{"threshold": h,
            "false_alarms_per_hour": float((nominal_maxima > h).sum()) / max(hours, 1e-12),
            "detected": float(np.mean([r["statistic_max"] > h for r in detectable]))
            if detectable else None} for h in ROC_THRESHOLDS]
    by_kind = {name: {"detectable": sum(r["kind"] == name for r in detectable),
                      "detected": sum(r["kind"] == name for r in detected)}
               for name in FAULT_KINDS}
    n_det = len(detectable)
    both = np.repeat(track.sq_count[:, None], 2, axis=1)
    return {
        "condition": condition.name,
        "turbulence": condition.turbulence,
        "uncertainty": condition.uncertainty,
        "threshold": threshold,
        "nominal_flights": n_nominal,
        "armed_flight_hours": hours,
        "false_alarms": false_alarms,
        "false_alarms_per_hour": false_alarms / max(hours, 1e-12),
        "fault_flights": len(faults),
        "faults": len(rows),
        "spurious_alarms_in_fault_flights": spurious,
        "spurious_per_hour": spurious / max(fault_hours, 1e-12),
        "detectable": n_det,
        "detected": len(detected),
        "detected_fraction": len(detected) / n_det if n_det else None,
        "missed_fraction": 1.0 - len(detected) / n_det if n_det else None,
        "visible_faults": sum(r["visible_at"] is not None for r in rows),
        "delay_median": _percentile(delays, 50.0),
        "delay_p95": _percentile(delays, 95.0),
        "delay_mean": float(delays.mean()) if delays.size else None,
        "precision": len(caught) / max(len(caught) + spurious, 1),
        "recall": len(detected) / n_det if n_det else None,
        "kind_correct_fraction": correct / max(len(caught), 1),
        "kind_effective_fraction": float(np.trace(confusion[:, 1:])) / max(len(caught), 1),
        "kind_physical_fraction": float(np.trace(physical[:, 1:])) / max(len(caught), 1),
        "confusion": {"rows": list(FAULT_KINDS), "columns": list(KIND_NAMES),
                      "counts": confusion.tolist(), "physical_counts": physical.tolist()},
        "by_kind": by_kind,
        "rms_nominal_deg": _rms_deg(track.sq_err[nom, :, 0], both[nom]),
        "rms_calibrated_deg": _rms_deg(track.sq_err[nom, :, 1], both[nom]),
        "rms_faulty_deg": _rms_deg(track.sq_err_fault[flt], track.sq_count_fault[flt]),
        "roc": roc,
        "false_alarm_events": [{"flight": i, "axis": AXES[j], "time": t}
                               for i, j, t in track.alarms if i < n_nominal],
        "spurious_events": [{"flight": i - n_nominal, "axis": AXES[j], "time": t}
                            for i, j, t in track.alarms if i >= n_nominal],
        "fault_records": rows,
    }


class _Progress:
    """A one-line text progress bar on stderr (env-steps flown of the total)."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.done, self.label, self.start = total, 0, label, time.time()

    def __call__(self, steps: int) -> None:
        self.done += steps
        frac = self.done / self.total
        elapsed = time.time() - self.start
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  "
                         f"{elapsed:5.0f} s, {eta:4.0f} s to go ")
        sys.stderr.flush()

    def close(self) -> None:
        sys.stderr.write("\n")


def run_campaign(spec: CampaignSpec | None = None, bank_params: BankParams | None = None,
                 decision_params: DecisionParams | None = None,
                 progress: bool = True) -> dict[str, Any]:
    """Fly the campaign and return its figures (JSON-ready), one entry per condition."""
    spec = spec or CampaignSpec()
    dp = decision_params or DecisionParams()
    steps = round(spec.duration / 0.01)
    flights = spec.nominal_flights + spec.fault_flights
    bar = _Progress(len(spec.conditions) * flights * steps, "fdi campaign") if progress \
        else None
    faults = fault_scenarios(spec.fault_flights, spec.duration, dp.warmup + 5.0,
                             np.random.default_rng(spec.seed))
    sets: list[tuple[Fault, ...]] = [()] * spec.nominal_flights + faults
    results = []
    started = time.time()
    for c, condition in enumerate(spec.conditions):
        track = fly_batch(condition, sets, spec.duration, spec.seed + 100_000 * (c + 1),
                          bank_params, dp, spec.grace, bar, spec.sensors)
        results.append(score(condition, track, spec.nominal_flights, faults, dp.threshold))
    if bar is not None:
        bar.close()
    return {"spec": {**asdict(spec), "conditions": [c.name for c in spec.conditions]},
            "decision": asdict(dp), "bank": asdict(bank_params or BankParams()),
            "elapsed_s": time.time() - started, "references": REFERENCES,
            "conditions": results}


# --- reports ----------------------------------------------------------------------------
def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown_table(report: dict[str, Any]) -> str:
    """The campaign's figures as a markdown table, with the reference points."""
    lines = ["| condition | armed h | false alarms / h | spurious / h (fault flights) | "
             "detected (>= 2 deg for 0.5 s) | median delay (s) | p95 delay (s) | "
             "kind correct (effective / physical) | RMS ail / ele (deg), calibrated |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in report["conditions"]:
        det = r["detected_fraction"]
        lines.append(
            f"| {r['condition']} | {r['armed_flight_hours']:.1f} | "
            f"{r['false_alarms_per_hour']:.2f} ({r['false_alarms']}) | "
            f"{r['spurious_per_hour']:.2f} | "
            f"{'-' if det is None else f'{100 * det:.1f} %'} of {r['detectable']} | "
            f"{_fmt(r['delay_median'], 3)} | {_fmt(r['delay_p95'], 3)} | "
            f"{100 * r['kind_correct_fraction']:.0f} % ({100 * r['kind_effective_fraction']:.0f}"
            f" / {100 * r['kind_physical_fraction']:.0f}) | "
            f"{r['rms_nominal_deg']['aileron']:.2f} / {r['rms_nominal_deg']['elevator']:.2f}"
            f", {r['rms_calibrated_deg']['aileron']:.2f} / "
            f"{r['rms_calibrated_deg']['elevator']:.2f} |")
    lines += ["", "Reference points: " + "; ".join(report["references"].values()) + "."]
    return "\n".join(lines)


def write_report(report: dict[str, Any], folder: Path) -> list[Path]:
    """Write ``campaign.json``, ``table.md`` and PNG figures into ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / "campaign.json", folder / "table.md"]
    paths[0].write_text(json.dumps(report, indent=1))
    paths[1].write_text(markdown_table(report) + "\n")
    conds = report["conditions"]
    # ROC per condition.
    fig, ax = plt.subplots(figsize=(7, 5))
    for r in conds:
        pts = [(p["false_alarms_per_hour"], p["detected"]) for p in r["roc"]
               if p["detected"] is not None]
        if pts:
            fa, pd = zip(*pts, strict=True)
            ax.plot(np.maximum(fa, 1e-2), pd, marker=".", label=r["condition"])
    ax.set_xscale("log")
    ax.set_xlabel("false alarms per flight hour (0 drawn at 0.01)")
    ax.set_ylabel("detected fraction (deviation >= 2 deg for 0.5 s)")
    ax.set_title("ROC as the CUSUM threshold moves")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    paths.append(folder / "roc.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    # False alarms and median delays over turbulence x uncertainty.
    levels = sorted({r["turbulence"] for r in conds}, key=TURBULENCE_LEVELS.index)
    spreads = sorted({r["uncertainty"] for r in conds})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, title in ((axes[0], "false_alarms_per_hour", "false alarms per hour"),
                           (axes[1], "delay_median", "median detection delay (s)")):
        grid = np.full((len(spreads), len(levels)), np.nan)
        for r in conds:
            v = r[key]
            grid[spreads.index(r["uncertainty"]), levels.index(r["turbulence"])] = (
                np.nan if v is None else v)
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, _fmt(None if np.isnan(v) else float(v)), ha="center",
                    va="center", color="w")
        ax.set_xticks(range(len(levels)), levels)
        ax.set_yticks(range(len(spreads)), [f"{round(100 * s)} %" for s in spreads])
        ax.set_xlabel("turbulence")
        ax.set_ylabel("plant uncertainty")
        ax.set_title(title)
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    paths.append(folder / "conditions.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    # Kind confusion, for each condition with detections (moderate / 10 % first).
    pick = [r for r in conds if r["condition"] == "moderate/10%"] or conds[:1]
    for r in pick:
        counts = np.array(r["confusion"]["counts"])
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.imshow(counts, cmap="Blues")
        for (i, j), v in np.ndenumerate(counts):
            ax.text(j, i, str(v), ha="center", va="center")
        ax.set_xticks(range(counts.shape[1]), r["confusion"]["columns"], rotation=30)
        ax.set_yticks(range(counts.shape[0]), r["confusion"]["rows"])
        ax.set_xlabel("detector's kind")
        ax.set_ylabel("true kind")
        ax.set_title(f"kind confusion, {r['condition']}")
        fig.tight_layout()
        paths.append(folder / "confusion.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths
