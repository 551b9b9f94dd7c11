"""Figures over training seeds: means, 95 % bootstrap intervals, paired differences.

A learned controller is reported over its training seeds (issue 14: at least 5): for
each seed the suite's recoverable survival and tracking error (as
:func:`agents.evaluation.summarise` computes them), then their mean over the seeds and a
percentile bootstrap interval of that mean; and the paired difference of its tracking
error against a reference controller (the fault-tolerant PID) on the scenarios both
survive, per seed, with the same mean and interval over the seeds.

The bootstrap is exact when the sample is small: the n^n resamples of n <= 6 values
(5 seeds: 3125) are enumerated, each equally likely, so the interval has no Monte Carlo
error; larger samples draw ``resamples`` resamples from ``np.random.default_rng(seed)``.
Either way the interval's ends are the ``(1 - level) / 2`` and ``(1 + level) / 2``
quantiles of the resampled means by the inverted empirical CDF (the smallest mean whose
cumulative probability reaches the level; NumPy's ``method="inverted_cdf"``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from agents.evaluation import condition_of, summarise

__all__ = ["EXACT_MAX", "SeedStatistic", "bootstrap_interval", "over_seeds",
           "paired_difference", "seed_report"]

EXACT_MAX = 6
"""Largest sample whose bootstrap distribution is enumerated exactly (6^6 resamples)."""


def _check_level(level: float) -> float:
    if not (isinstance(level, (int, float)) and 0.0 < level < 1.0):
        raise ValueError(f"level must be a probability in (0, 1), got {level!r}")
    return float(level)


def bootstrap_interval(values: Sequence[float], level: float = 0.95,
                       resamples: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (module docstring).

    Raises:
        ValueError: on an empty sample, a non-finite value, ``level`` outside (0, 1) or
            ``resamples`` < 1.
    """
    x = np.asarray(values, dtype=np.float64)
    level = _check_level(level)
    if x.ndim != 1 or x.size == 0 or not np.isfinite(x).all():
        raise ValueError(f"values must be a non-empty sequence of finite numbers, got "
                         f"{values!r}")
    if not (isinstance(resamples, int) and resamples >= 1):
        raise ValueError(f"resamples must be an int >= 1, got {resamples!r}")
    n = x.size
    if n <= EXACT_MAX:
        index = np.array(list(itertools.product(range(n), repeat=n)), dtype=np.int64)
    else:
        index = np.random.default_rng(seed).integers(n, size=(resamples, n))
    means = x[index].mean(axis=1)
    lo, hi = np.quantile(means, [(1.0 - level) / 2.0, (1.0 + level) / 2.0],
                         method="inverted_cdf")
    return float(lo), float(hi)


@dataclass(frozen=True)
class SeedStatistic:
    """A figure over training seeds: its mean, bootstrap interval and per-seed values."""

    mean: float
    low: float
    high: float
    values: tuple[float, ...]
    level: float = 0.95

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        out = asdict(self)
        out["values"] = list(self.values)
        return out


def over_seeds(values: Iterable[float], level: float = 0.95, seed: int = 0) -> SeedStatistic:
    """Mean and :func:`bootstrap_interval` of one figure's per-seed values."""
    v = tuple(float(x) for x in values)
    lo, hi = bootstrap_interval(v, level, seed=seed)
    return SeedStatistic(float(np.mean(v)), lo, hi, v, level)


def _tracking(r: Mapping[str, Any]) -> float:
    return float(r["airspeed_error"] + r["altitude_error"] + r["roll_error"])


def paired_difference(results: Sequence[Mapping[str, Any]],
                      reference: Sequence[Mapping[str, Any]]) -> tuple[float, int]:
    """Mean over the scenarios both survive of the tracking error (the sum of the three
    normalised errors) of ``results`` minus that of ``reference`` (negative: ``results``
    tracks better), and the number of those scenarios (the mean is NaN when none)."""
    ref = {str(r["scenario"]): r for r in reference}
    diffs = [_tracking(r) - _tracking(ref[str(r["scenario"])]) for r in results
             if r["survived"] and str(r["scenario"]) in ref and ref[str(r["scenario"])][
                 "survived"]]
    return (float(np.mean(diffs)) if diffs else math.nan), len(diffs)


def seed_report(per_seed: Mapping[int, Sequence[Mapping[str, Any]]],
                reference: Sequence[Mapping[str, Any]] | None = None,
                level: float = 0.95) -> dict[str, Any]:
    """The figures of one recipe over its training seeds, on the whole suite and on each
    condition apart.

    Args:
        per_seed: training seed -> that seed's per-scenario results (one controller's
            :func:`agents.evaluation.evaluate` output).
        reference: the reference controller's results on the same suite (e.g. the
            ``FaultTolerantPID``), for the paired differences; None: none.
        level: the intervals' coverage.

    Returns:
        ``{"seeds": [...], "all": figures, "conditions": {condition: figures}}``, each
        ``figures`` holding ``survival_rate_recoverable`` and ``tracking_error``
        (:class:`SeedStatistic` dicts) and, with a reference, ``paired_tracking_difference``
        (a :class:`SeedStatistic` dict) with ``paired_scenarios`` (per seed).

    Raises:
        ValueError: when fewer than one seed is given or a seed has no figure.
    """
    if not per_seed:
        raise ValueError("seed_report needs the results of at least one training seed")
    seeds = sorted(per_seed)
    conditions = sorted({condition_of(r) for rows in per_seed.values() for r in rows})

    def figures(keep: str | None) -> dict[str, Any]:
        def pick(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
            return [r for r in rows if keep is None or condition_of(r) == keep]

        survival, tracking, paired, counts = [], [], [], []
        for s in seeds:
            rows = pick(per_seed[s])
            (summary,) = summarise(rows).values()
            if summary["survival_rate_recoverable"] is None or summary[
                    "tracking_error"] is None:
                raise ValueError(f"seed {s}: no recoverable or no survived scenario "
                                 f"({keep or 'all conditions'})")
            survival.append(summary["survival_rate_recoverable"])
            tracking.append(summary["tracking_error"])
            if reference is not None:
                d, k = paired_difference(rows, pick(reference))
                paired.append(d)
                counts.append(k)
        out: dict[str, Any] = {
            "survival_rate_recoverable": over_seeds(survival, level).as_dict(),
            "tracking_error": over_seeds(tracking, level).as_dict()}
        if reference is not None:
            out["paired_tracking_difference"] = over_seeds(paired, level).as_dict()
            out["paired_scenarios"] = counts
        return out

    return {"seeds": seeds, "all": figures(None),
            "conditions": {c: figures(c) for c in conditions}}
