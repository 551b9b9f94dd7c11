"""The fault-detection campaign: the detector flown where aircraft fly, and scored on
flights that no tuning touched.

A frozen, seeded campaign on the vector environment. Per condition (turbulence none /
light / moderate / severe, crossed with plant uncertainty 0 / 5 % / 10 %,
``plant_uncertainty`` of the env), the PID autopilot flies reference manoeuvres with the
detector (:class:`detectors.UKFBankVectorObservation`, its nominal model, the suite's data
sheet) on a sensor suite (``CampaignSpec.sensors``, ``small-uas`` by default):

* fault-free flights, for false alarms: every rising edge of a flag once the detector is
  armed (after ``DecisionParams.warmup``), per hour of armed flight, with its 95 % Poisson
  upper bound; ``headline_hours`` of them in the :data:`HEADLINE` conditions,
  ``other_hours`` in the others, a ``long_share`` of those hours in flights of
  ``long_duration`` (which exercise the calibration's forgetting; batched across
  turbulence levels);
* surface-fault flights (:func:`fault_scenarios`): every kind on every surface, sizes from
  0.5 to 6 deg, onsets at t = 0, within the first 5 s, and later, single and simultaneous
  (the second on the other axis);
* sensor-fault flights (:func:`sensor_fault_scenarios`): the suite's pitot biased or
  stuck, its GNSS out, a gyro's bias stepping, a vane's (where it has vanes); no surface
  fault, so that any surface flag in their window is the sensor fault blamed on a
  surface.

Ground truth is the environment's: the effective surfaces and where they would be if
healthy (``info["actuators"]``: ``aileron``, ``aileron_healthy``...). A fault's deviation
is the effective surface's departure from its healthy position (a fault on one side of a
pair moves the effective surface by half as much). Its **size** is the largest deviation
that it holds for :data:`HOLD` s within its window (on the grid :data:`SIZE_EDGES`); it
is **visible** from the first moment its deviation reaches the lesser of :data:`VISIBLE`
and half its size (the delay's start). A fault is **detected** when its axis's flag rises
at some time from its onset to ``grace`` after its end; a flag already up at the onset is
a false alarm (spurious: in a fault flight), not a detection. Flags on an axis of a fault
flight outside every fault window (and its grace) are spurious too. The kind is the
detector's verdict on the fault's axis at the end of the window (its last verdict while
flagged); it is scored against the kind the effective surface shows
(:func:`effective_kind`: the detector sees only effective surfaces), the physical kind's
score reported beside it.

Because the decision's statistics do not depend on its threshold, one flight gives the
ROC: the fault-free flights' alarm clusters (excursions of the statistic, merged across
gaps shorter than ``clear_time``) with their maxima, and each detectable fault's largest
statistic within its window.

**Seeds.** The detector's defaults were chosen on campaigns of :data:`TUNING_SEED`; the
report flies :data:`REPORTING_SEED` (``CampaignSpec``'s default), whose flights no tuning
touched: the fault scenarios are drawn from the seed, every environment's seed is
``seed * SEED_STRIDE + batch * BATCH_STRIDE + i``, so two campaigns of different seeds
share no flight. The flights are independent of the machine.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from detectors.bank import BankParams
from detectors.decision import KIND_NAMES, DecisionParams
from detectors.vector_wrappers import UKFBankVectorObservation
from uasfault_env.faults import EFFECTIVE_SURFACES, FAULT_KINDS, Fault
from uasfault_env.sensor_faults import SensorFault
from uasfault_env.sensors import PRESETS
from uasfault_env.wind import TURBULENCE_LEVELS

DEG = math.pi / 180.0
AXES = ("aileron", "elevator")
#: Plant uncertainties of the campaign (``plant_uncertainty`` of the env).
UNCERTAINTIES = (0.0, 0.05, 0.1)
#: Deviation (rad) from which a fault counts as visible (the delay's start; or half its
#: size, if smaller) ...
VISIBLE = 1.0 * DEG
#: ... and how long (s) a deviation must hold to count towards the fault's size.
HOLD = 0.5
#: The grid (rad) on which sizes are measured, and the bins of the detectability curves
#: (a fault of size s falls in the last edge <= s).
SIZE_EDGES = tuple(d * DEG for d in (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0))
#: The deviations (rad) at which a fault may become visible: VISIBLE, or half a size edge.
_LEVELS = np.unique(np.minimum(VISIBLE, 0.5 * np.asarray(SIZE_EDGES)))
#: Thresholds of the ROC.
ROC_THRESHOLDS = (2.0, 3.0, 5.0, 7.0, 10.0, 14.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0)
#: Onsets before this (s) count as early (present from t = 0, or during the first seconds).
EARLY = 5.0
#: Seeds: the detector's defaults were tuned on campaigns of the first; reports fly the
#: second. An environment's seed is ``seed * SEED_STRIDE + batch * BATCH_STRIDE + i``.
TUNING_SEED, REPORTING_SEED = 2013, 2027
SEED_STRIDE, BATCH_STRIDE = 10_000_000, 100_000
#: Published reference points printed beside ours.
REFERENCES = {
    "paper": "Yang et al. 2013 (simulation, still air, exact model, the paper's sensors): "
             "max estimation delay 0.6 s floating, 0.7 s lock-in-place",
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
#: The conditions whose figures head the results (and fly ``headline_hours``).
HEADLINE = (Condition("moderate", 0.1), Condition("severe", 0.1), Condition("none", 0.1),
            Condition("none", 0.0))


@dataclass(frozen=True)
class CampaignSpec:
    """Sizes of the campaign (hours, counts, s), its sensors and its seed.

    The default: fault-free flights of 20 armed hours in each headline condition and 5 in
    the others, a tenth of them in flights of 20 minutes; 300 surface-fault and 60
    sensor-fault flights of 60 s per condition; the reporting seed.
    """

    sensors: str = "small-uas"
    seed: int = REPORTING_SEED
    conditions: tuple[Condition, ...] = CONDITIONS
    headline_hours: float = 20.0
    other_hours: float = 5.0
    long_share: float = 0.1
    long_duration: float = 1200.0
    duration: float = 60.0
    fault_flights: int = 300
    sensor_fault_flights: int = 60
    grace: float = 1.0  #: s after a fault's end in which its flag still counts

    def __post_init__(self) -> None:
        if self.sensors not in PRESETS:
            raise ValueError(f"CampaignSpec.sensors must be one of {sorted(PRESETS)}, got "
                             f"{self.sensors!r}")
        if not 0.0 <= self.long_share < 1.0:
            raise ValueError(f"CampaignSpec.long_share must be in [0, 1), got "
                             f"{self.long_share!r}")
        if self.duration - 10.0 <= EARLY:
            raise ValueError(f"CampaignSpec.duration must exceed {EARLY + 10.0} s, got "
                             f"{self.duration!r}")

    @classmethod
    def quick(cls, **changes: Any) -> CampaignSpec:
        """A small campaign for development (about a minute of flight per condition)."""
        return replace(cls(headline_hours=0.5, other_hours=0.25, long_share=0.0,
                           fault_flights=60, sensor_fault_flights=12), **changes)

    def hours(self, condition: Condition) -> float:
        """Armed hours of fault-free flight in ``condition``."""
        return self.headline_hours if condition in HEADLINE else self.other_hours

    def flights(self, condition: Condition, warmup: float) -> tuple[int, int]:
        """Fault-free flights in ``condition``: short (``duration``) and long
        (``long_duration``), for its hours at a warm-up of ``warmup`` s."""
        seconds = 3600.0 * self.hours(condition)
        long = (math.ceil(self.long_share * seconds / (self.long_duration - warmup))
                if self.long_share > 0.0 else 0)
        short = math.ceil((seconds - long * (self.long_duration - warmup))
                          / (self.duration - warmup))
        return max(short, 0), long


def env_seed(seed: int, batch: int) -> int:
    """The seed of batch ``batch``'s first environment (the others: ``+ i``)."""
    return seed * SEED_STRIDE + batch * BATCH_STRIDE


# --- scenarios --------------------------------------------------------------------------
def fault_scenarios(count: int, duration: float, rng: np.random.Generator
                    ) -> list[tuple[Fault, ...]]:
    """``count`` fault sets, cycling through every kind on every surface (effective and
    physical) with sizes from 0.5 to 6 deg; a sixth of the onsets at t = 0, a sixth
    within the first :data:`EARLY` s, the rest uniform in ``[EARLY, duration - 10 s]``;
    windows of 3-20 s or permanent; every fifth set adds a second fault on the other axis.
    """
    out: list[tuple[Fault, ...]] = []
    cases = [(kind, surface) for kind in FAULT_KINDS for surface in _SURFACES]
    for k in range(count):
        kind, surface = cases[k % len(cases)]
        first = _fault(kind, surface, duration, k % 6, rng)
        if k % 5 == 4:
            axis = "elevator" if surface.startswith("aileron") else "aileron"
            other = [s for s in _SURFACES if s.startswith(axis)]
            second = _fault(FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))],
                            other[int(rng.integers(len(other)))], duration, 2, rng)
            out.append((first, second))
        else:
            out.append((first,))
    return out


def _fault(kind: str, surface: str, duration: float, slot: int,
           rng: np.random.Generator) -> Fault:
    if slot == 0:
        start = 0.0
    elif slot == 1:
        start = round(float(rng.uniform(0.01, EARLY)), 2)
    else:
        start = round(float(rng.uniform(EARLY, duration - 10.0)), 2)
    length = float(rng.choice([3.0, 5.0, 10.0, 20.0, math.inf]))
    end = None if math.isinf(length) or start + length >= duration else start + length
    size = float(rng.choice([0.5, 1.0, 2.0, 3.0, 4.0, 6.0])) * DEG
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


def sensor_fault_scenarios(count: int, sensors: str, duration: float,
                           rng: np.random.Generator) -> list[SensorFault]:
    """``count`` sensor faults of the suite ``sensors``, cycling through: the pitot
    biased by -3 m/s and stuck, the GNSS velocity out (where carried), the pitch and roll
    gyros' biases stepping by 1 deg/s, the angle-of-attack vane stepping by 2 deg (where
    carried); onsets uniform in ``[EARLY, duration - 20 s]``, windows of 10 s."""
    channels = PRESETS[sensors].channels
    cases: list[tuple[str, str, dict[str, float]]] = [
        ("airspeed", "bias", {"bias": -3.0}), ("airspeed", "stuck", {}),
        ("q", "bias", {"bias": 1.0 * DEG}), ("p", "bias", {"bias": 1.0 * DEG})]
    if "gnss_v_north" in channels:
        cases.append(("gnss_v_north", "dropout", {}))
    if "alpha" in channels and sensors != "paper":
        cases.append(("alpha", "bias", {"bias": 2.0 * DEG}))
    out = []
    for k in range(count):
        channel, kind, params = cases[k % len(cases)]
        start = round(float(rng.uniform(EARLY, duration - 20.0)), 2)
        out.append(SensorFault(channel, kind, start, start + 10.0, **params))
    return out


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


# --- bookkeeping ------------------------------------------------------------------------
@dataclass
class Tracker:
    """Online bookkeeping of one batch of flights (numpy over envs x axes).

    ``windows`` (N, 2, 2): per flight and axis the window ``[start, end)`` of its surface
    fault (NaN: none), or of its sensor fault on both axes (``sensor`` True: no surface
    fault, any flag in it is the sensor fault blamed on a surface); ``kinds`` (N, 2) the
    true kind code per axis (0: none).
    """

    num: int
    dt: float
    warmup: float
    clear_time: float
    grace: float
    windows: np.ndarray
    kinds: np.ndarray
    sensor: np.ndarray
    alive: np.ndarray = field(init=False)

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
        self.held = np.zeros((n, 2, len(SIZE_EDGES)))  # how long each edge has held (s)
        self.size = np.zeros((n, 2))  # the largest edge held for HOLD s
        # When the deviation first reached each of the levels a fault may become visible
        # at (VISIBLE, or half a size edge below twice it).
        self.reached_at = np.full((n, 2, len(_LEVELS)), np.nan)
        self.prev_grace = np.zeros((n, 2), dtype=np.bool_)
        self.flag_at_onset = np.zeros((n, 2), dtype=np.bool_)
        self.flag_at = np.full((n, 2), np.nan)
        self.g_max = np.zeros((n, 2))
        self.kind_seen = np.zeros((n, 2), dtype=np.int64)
        self.kind_final = np.zeros((n, 2), dtype=np.int64)
        self.final_done = np.zeros((n, 2), dtype=np.bool_)
        self.sensor_flagged = np.zeros(n, dtype=np.bool_)
        self.visible_at = np.full((n, 2), np.nan)

    def update(self, t: float, flag: np.ndarray, g: np.ndarray, kind: np.ndarray,
               hat: np.ndarray, calibrated: np.ndarray, truth: np.ndarray,
               healthy: np.ndarray, ended: np.ndarray) -> None:
        """One sample at time ``t`` (s): flags, statistics, kinds (N, 2), the bank's and the
        calibrated estimates, true and healthy effective surfaces (N, 2, rad); ``ended``
        (N,): episodes that ended now."""
        alive = self.alive[:, None]
        armed = t >= self.warmup
        start, end = self.windows[..., 0], self.windows[..., 1]
        surface = ~self.sensor[:, None]
        in_window = (t >= start) & (t < end) & surface
        in_grace = (t >= start) & (t < end + self.grace) & surface
        sensed = (t >= start) & (t < end + self.grace) & ~surface
        healthy_axis = ~in_grace & ~sensed & alive
        rise = flag & ~self.prev_flag
        # A flag already up when a fault starts is a false alarm (counted as it rose),
        # not the fault's detection.
        onset = in_grace & alive & ~self.prev_grace
        self.prev_grace = in_grace
        self.flag_at_onset |= onset & self.prev_flag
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
        # Sensor faults blamed on a surface: any rising flag in their window.
        self.sensor_flagged |= (rise & sensed).any(axis=1)
        # Surface faults.
        live = in_window & alive
        dev = np.abs(truth - healthy)
        edges = np.asarray(SIZE_EDGES)
        self.held = np.where(live[..., None] & (dev[..., None] >= edges),
                             self.held + self.dt, 0.0)
        held = self.held >= HOLD - 1e-9
        reached = np.where(held, edges, 0.0).max(axis=2)
        self.size = np.maximum(self.size, reached)
        first = live[..., None] & (dev[..., None] >= _LEVELS) & np.isnan(self.reached_at)
        self.reached_at[first] = t
        graced = in_grace & alive & ~self.flag_at_onset
        first_flag = graced & rise & np.isnan(self.flag_at)
        self.flag_at[first_flag] = t
        self.g_max = np.where(in_grace & alive, np.maximum(self.g_max, g), self.g_max)
        self.kind_seen = np.where(live & flag & (kind > 0), kind, self.kind_seen)
        done = (~self.final_done) & (self.kinds > 0) & ((t >= end - 1e-9) | ended[:, None])
        self.kind_final[done] = self.kind_seen[done]
        self.final_done |= done
        self.prev_flag = flag.copy()
        self.alive &= ~ended

    def _close(self, closed: np.ndarray) -> None:
        self.cluster_maxima.append(self.cluster_max[closed].copy())
        self.cluster_flights.append(np.nonzero(closed)[0])

    def finish(self) -> None:
        """Close the open alarm clusters and the kinds of faults still active at the end;
        work out when each fault became visible (its deviation first reached the lesser of
        :data:`VISIBLE` and half its size)."""
        if self.cluster_on.any():
            self._close(self.cluster_on)
        todo = (~self.final_done) & (self.kinds > 0)
        self.kind_final[todo] = self.kind_seen[todo]
        level = np.minimum(VISIBLE, 0.5 * self.size)
        pick = np.argmin(np.abs(level[..., None] - _LEVELS), axis=2)
        at = np.take_along_axis(self.reached_at, pick[..., None], axis=2)[..., 0]
        self.visible_at = np.where(self.size > 0.0, at, np.nan)


def _windows(faults: Sequence[tuple[Fault, ...] | SensorFault], duration: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each flight's fault window and kind per axis (N, 2, 2), (N, 2), and whether it is a
    sensor fault's (N,)."""
    n = len(faults)
    win = np.full((n, 2, 2), np.nan)
    kinds = np.zeros((n, 2), dtype=np.int64)
    sensor = np.zeros(n, dtype=np.bool_)
    for i, fs in enumerate(faults):
        if isinstance(fs, SensorFault):
            win[i] = (fs.start, duration + 1.0 if fs.end is None else fs.end)
            sensor[i] = True
            continue
        for f in fs:
            j = 0 if f.surface.startswith("aileron") else 1
            win[i, j] = (f.start, duration + 1.0 if f.end is None else f.end)
            kinds[i, j] = f.code
    return win, kinds, sensor


def fly_batch(turbulence: str | Sequence[str], uncertainty: float,
              faults: Sequence[tuple[Fault, ...] | SensorFault], duration: float, seed: int,
              sensors: str, bank_params: BankParams | None, decision_params: DecisionParams,
              grace: float, progress: Callable[[int], None] | None = None) -> Tracker:
    """Fly one batch of flights (one per fault set or sensor fault; empty sets are
    fault-free; ``turbulence`` one level or one per flight) under the PID autopilot with
    the detector, and return their bookkeeping."""
    from agents.pid import BatchPIDAutopilot

    n = len(faults)
    steps = round(duration / 0.01)
    specs = [[f] if isinstance(f, SensorFault) else list(f) for f in faults]
    wind = turbulence if isinstance(turbulence, str) else list(turbulence)
    env = gym.make_vec("UASFault-v1", num_envs=n, faults=specs, wind=wind,
                       plant_uncertainty=uncertainty, manoeuvres=True, duration=duration,
                       max_episode_steps=steps, sensors=sensors)
    vec = UKFBankVectorObservation(env, bank_params=bank_params,
                                   decision_params=decision_params)
    base = env.unwrapped
    sim = base.sim  # type: ignore[attr-defined]
    windows, kinds, sensor = _windows(faults, duration)
    track = Tracker(n, sim.dt, decision_params.warmup, decision_params.clear_time, grace,
                    windows, kinds, sensor)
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


# --- scores -----------------------------------------------------------------------------
def poisson_upper(count: int, exposure: float, level: float = 0.95) -> float:
    """The one-sided ``level`` upper confidence bound of a Poisson rate seen ``count``
    times in ``exposure`` (the rate per unit of exposure): the mean ``m`` whose
    ``P(X <= count) = 1 - level``, by bisection, over ``exposure``."""
    if exposure <= 0.0:
        return math.inf

    def cdf(mean: float) -> float:
        term = total = math.exp(-mean)
        for k in range(1, count + 1):
            term *= mean / k
            total += term
        return total

    lo, hi = 0.0, count + 10.0 * math.sqrt(count + 1.0) + 10.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cdf(mid) > 1.0 - level:
            lo = mid
        else:
            hi = mid
    return hi / exposure


def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None


def _rms_deg(sq: np.ndarray, count: np.ndarray) -> dict[str, float]:
    """Per axis, the RMS (deg) of squared errors summed per flight ``sq`` (n, 2) over
    their sample counts ``count`` (n, 2)."""
    total, n = sq.sum(axis=0), np.maximum(count.sum(axis=0), 1)
    return {a: math.degrees(math.sqrt(float(total[j]) / float(n[j])))
            for j, a in enumerate(AXES)}


def _detected_share(rows: list[dict[str, Any]], least: float) -> tuple[int, float | None]:
    """How many faults of size >= ``least`` (deg), and the share of them detected."""
    pool = [r for r in rows if r["size_deg"] >= least - 1e-9]
    return len(pool), (sum(r["detected"] for r in pool) / len(pool) if pool else None)


def curve(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Detected share and delays per size bin (:data:`SIZE_EDGES`, deg)."""
    edges = [round(math.degrees(e), 6) for e in SIZE_EDGES]
    out = []
    for k, lo in enumerate(edges):
        hi = edges[k + 1] if k + 1 < len(edges) else math.inf
        pool = [r for r in rows if lo - 1e-9 <= r["size_deg"] < hi - 1e-9]
        delays = np.array([r["delay"] for r in pool if r["delay"] is not None])
        out.append({"size_from_deg": lo, "size_to_deg": hi if hi < math.inf else None,
                    "faults": len(pool),
                    "detected": (sum(r["detected"] for r in pool) / len(pool)
                                 if pool else None),
                    "delay_median": _percentile(delays, 50.0),
                    "delay_p95": _percentile(delays, 95.0)})
    return out


def score(condition: Condition, parts: Sequence[tuple[Tracker, int, Sequence[Any]]],
          threshold: float) -> dict[str, Any]:
    """A condition's figures from its batches: per batch, its tracker, how many of its
    first flights are fault-free, and the fault sets or sensor faults of the others."""
    hours = fault_hours = 0.0
    false_alarms = spurious = 0
    rows: list[dict[str, Any]] = []
    sensor_rows: list[dict[str, Any]] = []
    nominal_maxima: list[np.ndarray] = []
    sq = np.zeros((0, 2, 2))
    sq_count = np.zeros(0, dtype=np.int64)
    events: list[dict[str, Any]] = []
    for b, (track, n_nominal, faults) in enumerate(parts):
        nom, flt = slice(0, n_nominal), slice(n_nominal, None)
        hours += float(track.armed_time[nom].sum()) / 3600.0
        fault_hours += float(track.armed_time[flt].sum()) / 3600.0
        false_alarms += int(track.rises_nominal[nom].sum())
        spurious += int(track.rises_nominal[flt].sum())
        sq = np.concatenate([sq, track.sq_err[nom]])
        sq_count = np.concatenate([sq_count, track.sq_count[nom]])
        events += [{"batch": b, "flight": i, "axis": AXES[j], "time": t}
                   for i, j, t in track.alarms if i < n_nominal]
        if track.cluster_maxima:
            maxima = np.concatenate(track.cluster_maxima)
            nominal_maxima.append(maxima[np.concatenate(track.cluster_flights) < n_nominal])
        for f_index, fs in enumerate(faults):
            i = n_nominal + f_index
            if isinstance(fs, SensorFault):
                sensor_rows.append({"channel": fs.channel, "kind": fs.kind,
                                    "start": fs.start, "end": fs.end,
                                    "surface_flag": bool(track.sensor_flagged[i])})
                continue
            for fault in fs:
                j = 0 if fault.surface.startswith("aileron") else 1
                flagged = not math.isnan(track.flag_at[i, j])
                visible = not math.isnan(track.visible_at[i, j])
                rows.append({
                    "flight": f_index, "batch": b, "surface": fault.surface,
                    "kind": fault.kind, "effective_kind": effective_kind(fault),
                    "start": fault.start, "end": fault.end, "parameters": fault.parameters,
                    "size_deg": round(math.degrees(float(track.size[i, j])), 6),
                    "visible_at": track.visible_at[i, j] if visible else None,
                    "detected": flagged and visible,
                    "flag_at_onset": bool(track.flag_at_onset[i, j]),
                    "delay": max(track.flag_at[i, j] - track.visible_at[i, j], 0.0)
                    if flagged and visible else None,
                    "statistic_max": float(track.g_max[i, j]),
                    "reported_kind": KIND_NAMES[track.kind_final[i, j]] if flagged else None,
                })
    sized = [r for r in rows if r["size_deg"] > 0.0]
    later = [r for r in sized if r["start"] >= EARLY]
    early = [r for r in sized if r["start"] < EARLY]
    caught = [r for r in rows if r["detected"]]
    confusion = np.zeros((len(FAULT_KINDS), len(KIND_NAMES)), dtype=np.int64)
    physical = np.zeros_like(confusion)
    for r in caught:
        col = KIND_NAMES.index(r["reported_kind"])
        confusion[FAULT_KINDS.index(r["effective_kind"]), col] += 1
        physical[FAULT_KINDS.index(r["kind"]), col] += 1
    maxima = np.concatenate(nominal_maxima) if nominal_maxima else np.zeros(0)
    detectable = [r for r in later if r["size_deg"] >= 2.0 - 1e-9]
    roc = [{"threshold": h,
            "false_alarms_per_hour": float((maxima > h).sum()) / max(hours, 1e-12),
            "detected": float(np.mean([r["statistic_max"] > h for r in detectable]))
            if detectable else None} for h in ROC_THRESHOLDS]
    delays = np.array([r["delay"] for r in later if r["detected"] and r["size_deg"] >= 2.0
                       and r["delay"] is not None])
    n2, det2 = _detected_share(later, 2.0)
    n3, det3 = _detected_share(later, 3.0)
    early_kinds = {}
    for kinds, name in ((("floating", "hard_over", "loss_of_effectiveness"), "moving"),
                        (("lock_in_place", "bias"), "still")):
        pool = [r for r in early if r["size_deg"] >= 3.0 - 1e-9
                and r["effective_kind"] in kinds]
        within = [r for r in pool if r["detected"] and r["delay"] is not None
                  and r["delay"] <= 2.0]
        early_kinds[name] = {"faults": len(pool),
                             "detected_within_2s": len(within) / len(pool) if pool else None}
    by_sensor: dict[str, dict[str, Any]] = {}
    for r in sensor_rows:
        entry = by_sensor.setdefault(f"{r['channel']}:{r['kind']}", {"faults": 0,
                                                                    "surface_flags": 0})
        entry["faults"] += 1
        entry["surface_flags"] += r["surface_flag"]
    n_caught = max(len(caught), 1)
    return {
        "condition": condition.name,
        "turbulence": condition.turbulence,
        "uncertainty": condition.uncertainty,
        "threshold": threshold,
        "armed_flight_hours": hours,
        "false_alarms": false_alarms,
        "false_alarms_per_hour": false_alarms / max(hours, 1e-12),
        "false_alarms_upper_95": poisson_upper(false_alarms, hours),
        "spurious_alarms_in_fault_flights": spurious,
        "spurious_per_hour": spurious / max(fault_hours, 1e-12),
        "faults": len(rows),
        "detected_2deg": det2, "faults_2deg": n2,
        "detected_3deg": det3, "faults_3deg": n3,
        "delay_median": _percentile(delays, 50.0),
        "delay_p95": _percentile(delays, 95.0),
        "curve": curve(later),
        "early_curve": curve(early),
        "early": early_kinds,
        "sensor_faults": len(sensor_rows),
        "sensor_surface_flag_fraction": (sum(r["surface_flag"] for r in sensor_rows)
                                         / len(sensor_rows) if sensor_rows else None),
        "sensor_faults_by_kind": by_sensor,
        "kind_correct_fraction": float(np.trace(confusion[:, 1:])) / n_caught,
        "kind_physical_fraction": float(np.trace(physical[:, 1:])) / n_caught,
        "confusion": {"rows": list(FAULT_KINDS), "columns": list(KIND_NAMES),
                      "counts": confusion.tolist(), "physical_counts": physical.tolist()},
        "rms_nominal_deg": _rms_deg(sq[:, :, 0], np.repeat(sq_count[:, None], 2, 1)),
        "rms_calibrated_deg": _rms_deg(sq[:, :, 1], np.repeat(sq_count[:, None], 2, 1)),
        "roc": roc,
        "false_alarm_events": events,
        "fault_records": rows,
        "sensor_fault_records": sensor_rows,
    }


class _Progress:
    """Progress on stderr: a line each tenth of the env-steps flown (a log stays
    readable), with the time taken and the time to go."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.done, self.label, self.start = total, 0, label, time.time()
        self.shown = 0

    def __call__(self, steps: int) -> None:
        self.done += steps
        tenth = int(10 * self.done / max(self.total, 1))
        if tenth > self.shown:
            self.shown = tenth
            elapsed = time.time() - self.start
            frac = self.done / self.total
            sys.stderr.write(f"{self.label}: {100 * frac:3.0f} % in {elapsed:.0f} s, "
                             f"{elapsed / frac - elapsed:.0f} s to go\n")
            sys.stderr.flush()


def run_campaign(spec: CampaignSpec | None = None, bank_params: BankParams | None = None,
                 decision_params: DecisionParams | None = None,
                 progress: bool = True) -> dict[str, Any]:
    """Fly the campaign and return its figures (JSON-ready), one entry per condition."""
    spec = spec or CampaignSpec()
    dp = decision_params or DecisionParams()
    rng = np.random.default_rng(spec.seed)
    faults = fault_scenarios(spec.fault_flights, spec.duration, rng)
    sensor_faults = sensor_fault_scenarios(spec.sensor_fault_flights, spec.sensors,
                                           spec.duration, rng)
    counts = {c: spec.flights(c, dp.warmup) for c in spec.conditions}
    short_steps = round(spec.duration / 0.01)
    total = sum((n + len(faults) + len(sensor_faults)) * short_steps
                for n, _ in counts.values())
    total += sum(m for _, m in counts.values()) * round(spec.long_duration / 0.01)
    bar = _Progress(total, f"fdi campaign ({spec.sensors})") if progress else None
    parts: dict[Condition, list[tuple[Tracker, int, Sequence[Any]]]] = {
        c: [] for c in spec.conditions}
    started = time.time()
    batch = 0
    for condition in spec.conditions:
        n_short, _ = counts[condition]
        flights: list[tuple[Fault, ...] | SensorFault] = [()] * n_short
        flights += [*faults, *sensor_faults]
        batch += 1
        track = fly_batch(condition.turbulence, condition.uncertainty, flights,
                          spec.duration, env_seed(spec.seed, batch), spec.sensors,
                          bank_params, dp, spec.grace, bar)
        parts[condition].append((track, n_short, [*faults, *sensor_faults]))
    # Long flights, batched across turbulence levels for each plant uncertainty.
    for uncertainty in sorted({c.uncertainty for c in spec.conditions}):
        group = [(c, k) for c in spec.conditions if c.uncertainty == uncertainty
                 for k in range(counts[c][1])]
        if not group:
            continue
        batch += 1
        track = fly_batch([c.turbulence for c, _ in group], uncertainty, [()] * len(group),
                          spec.long_duration, env_seed(spec.seed, batch), spec.sensors,
                          bank_params, dp, spec.grace, bar)
        for condition in {c for c, _ in group}:
            rows = np.array([c == condition for c, _ in group])
            parts[condition].append((_subset(track, rows), int(rows.sum()), []))
    results = [score(c, parts[c], dp.threshold) for c in spec.conditions]
    return {"spec": {**asdict(spec), "conditions": [c.name for c in spec.conditions]},
            "decision": asdict(dp), "bank": asdict(bank_params or BankParams()),
            "elapsed_s": time.time() - started, "references": REFERENCES,
            "conditions": results}


def _subset(track: Tracker, rows: np.ndarray) -> Tracker:
    """The bookkeeping of the flights ``rows`` (N,) of a batch of fault-free flights."""
    out = Tracker(int(rows.sum()), track.dt, track.warmup, track.clear_time, track.grace,
                  track.windows[rows], track.kinds[rows], track.sensor[rows])
    for name in ("armed_time", "rises_nominal", "sq_err", "sq_count"):
        setattr(out, name, getattr(track, name)[rows])
    index = np.cumsum(rows) - 1
    out.alarms = [(int(index[i]), j, t) for i, j, t in track.alarms if rows[i]]
    for maxima, flights in zip(track.cluster_maxima, track.cluster_flights, strict=True):
        keep = rows[flights]
        if keep.any():
            out.cluster_maxima.append(maxima[keep])
            out.cluster_flights.append(index[flights[keep]])
    out.visible_at = np.full((out.num, 2), np.nan)
    return out


# --- reports ----------------------------------------------------------------------------
def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


def markdown_table(report: dict[str, Any]) -> str:
    """The campaign's figures as a markdown table, with the reference points."""
    sensors = report["spec"].get("sensors", "paper")
    lines = [f"Sensors: `{sensors}`; seed {report['spec']['seed']}.", "",
             "| condition | armed h | false alarms / h (95 % upper) | spurious / h | "
             "detected >= 3 deg | >= 2 deg | median / p95 delay (s) | early faults "
             "within 2 s (moving / still) | sensor faults flagged on a surface | kind "
             "correct (effective; physical) | RMS ail / ele (deg), calibrated |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in report["conditions"]:
        early = r["early"]
        lines.append(
            f"| {r['condition']} | {r['armed_flight_hours']:.1f} | "
            f"{r['false_alarms_per_hour']:.2f} ({r['false_alarms']}; "
            f"{r['false_alarms_upper_95']:.2f}) | {r['spurious_per_hour']:.2f} | "
            f"{_pct(r['detected_3deg'])} of {r['faults_3deg']} | "
            f"{_pct(r['detected_2deg'])} of {r['faults_2deg']} | "
            f"{_fmt(r['delay_median'], 3)} / {_fmt(r['delay_p95'], 3)} | "
            f"{_pct(early['moving']['detected_within_2s'])} / "
            f"{_pct(early['still']['detected_within_2s'])} | "
            f"{_pct(r['sensor_surface_flag_fraction'])} of {r['sensor_faults']} | "
            f"{_pct(r['kind_correct_fraction'])}; {_pct(r['kind_physical_fraction'])} | "
            f"{r['rms_nominal_deg']['aileron']:.2f} / {r['rms_nominal_deg']['elevator']:.2f}"
            f", {r['rms_calibrated_deg']['aileron']:.2f} / "
            f"{r['rms_calibrated_deg']['elevator']:.2f} |")
    lines += ["", "Reference points: " + "; ".join(report["references"].values()) + "."]
    return "\n".join(lines)


def draw_roc_and_sizes(conds: Sequence[dict[str, Any]], axes: Any) -> None:
    """On two axes, per condition of a report: the ROC (false alarms per hour against the
    detected share of faults >= 2 deg, as the threshold moves) and the detected share
    against the fault's size."""
    for r in conds:
        pts = [(p["false_alarms_per_hour"], p["detected"]) for p in r["roc"]
               if p["detected"] is not None]
        if pts:
            fa, pd = zip(*pts, strict=True)
            axes[0].plot(np.maximum(fa, 1e-2), pd, marker=".", label=r["condition"])
        sizes = [(c["size_from_deg"], c["detected"]) for c in r["curve"]
                 if c["detected"] is not None]
        if sizes:
            s, d = zip(*sizes, strict=True)
            axes[1].plot(s, d, marker="o", label=r["condition"])
    axes[0].set_xscale("log")
    axes[0].set_xlabel("false alarms per flight hour (0 drawn at 0.01)")
    axes[0].set_ylabel("detected share (faults >= 2 deg)")
    axes[0].set_title("ROC as the CUSUM threshold moves")
    axes[1].set_xlabel("fault size: deviation held for 0.5 s (deg, bin's lower edge)")
    axes[1].set_ylabel("detected share")
    axes[1].set_title("detectability against fault size")
    for ax in axes:
        ax.legend(fontsize=6, ncol=2)


def draw_conditions(conds: Sequence[dict[str, Any]], axes: Any, fig: Any) -> None:
    """On two axes of ``fig``, the false alarms per hour and the median delay over the
    grid of turbulence and plant uncertainty."""
    levels = sorted({r["turbulence"] for r in conds}, key=TURBULENCE_LEVELS.index)
    spreads = sorted({r["uncertainty"] for r in conds})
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


def write_report(report: dict[str, Any], folder: Path) -> list[Path]:
    """Write ``campaign.json``, ``table.md`` and PNG figures into ``folder``: the ROC, the
    detected share against the fault's size per condition, false alarms and delays over
    the conditions, and the kind confusion in moderate turbulence with 10 % uncertainty."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / "campaign.json", folder / "table.md"]
    paths[0].write_text(json.dumps(report, indent=1))
    paths[1].write_text(markdown_table(report) + "\n")
    conds = report["conditions"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    draw_roc_and_sizes(conds, axes)
    fig.tight_layout()
    paths.append(folder / "roc.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    draw_conditions(conds, axes, fig)
    fig.tight_layout()
    paths.append(folder / "conditions.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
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
        ax.set_ylabel("kind the effective surface shows")
        ax.set_title(f"kind confusion, {r['condition']}")
        fig.tight_layout()
        paths.append(folder / "confusion.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths
