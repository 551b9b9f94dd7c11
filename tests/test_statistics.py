"""Bootstrap intervals and paired differences against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.statistics import bootstrap_interval, over_seeds, paired_difference, seed_report


def test_exact_bootstrap_of_two_values() -> None:
    """[0, 1]: the 4 resamples have means 0, 0.5, 0.5, 1 (probabilities 1/4, 1/2, 1/4);
    CDF 0.25, 0.75, 1."""
    assert bootstrap_interval([0.0, 1.0]) == (0.0, 1.0)
    assert bootstrap_interval([0.0, 1.0], level=0.5) == (0.0, 0.5)  # quantiles 0.25, 0.75
    assert bootstrap_interval([0.0, 1.0], level=0.4) == (0.5, 0.5)  # quantiles 0.3, 0.7


def test_exact_bootstrap_of_three_values() -> None:
    """[0, 0, 3]: the mean is the number k of 3s drawn, k ~ Binomial(3, 1/3):
    P = 8/27, 12/27, 6/27, 1/27, CDF 0.296, 0.741, 0.963, 1."""
    assert bootstrap_interval([0.0, 0.0, 3.0]) == (0.0, 3.0)  # 0.975 > 26/27 = 0.963
    assert bootstrap_interval([0.0, 0.0, 3.0], level=0.9) == (0.0, 2.0)  # 0.95 < 0.963
    assert bootstrap_interval([0.0, 0.0, 3.0], level=0.5) == (0.0, 2.0)  # 0.75 > 0.741
    assert bootstrap_interval([3.0, 0.0, 0.0], level=0.3) == (1.0, 1.0)  # 0.35, 0.65


def test_monte_carlo_bootstrap_matches_the_binomial() -> None:
    """200 values, half ones: a resample's mean is Binomial(200, 1/2) / 200, whose 2.5 %
    and 97.5 % quantiles are 86/200 and 114/200 (scipy.stats.binom.ppf)."""
    from scipy.stats import binom

    values = [0.0, 1.0] * 100
    lo, hi = bootstrap_interval(values, resamples=40_000, seed=1)
    assert lo == pytest.approx(binom.ppf(0.025, 200, 0.5) / 200, abs=1 / 200 + 1e-12)
    assert hi == pytest.approx(binom.ppf(0.975, 200, 0.5) / 200, abs=1 / 200 + 1e-12)
    assert bootstrap_interval(values, seed=1) == bootstrap_interval(values, seed=1)


def test_bad_samples_are_refused() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        bootstrap_interval([])
    with pytest.raises(ValueError, match="finite"):
        bootstrap_interval([1.0, math.nan])
    with pytest.raises(ValueError, match="level"):
        bootstrap_interval([1.0], level=95)


def _row(scenario: str, survived: bool, error: float, condition: str = "none/0%",
         recoverable: bool = True) -> dict:
    """A result as agents.evaluation writes it (only the fields the figures read)."""
    return {"controller": "x", "scenario": scenario, "survived": survived,
            "recoverable": recoverable, "condition": condition, "turbulence": "none",
            "airspeed_error": error, "altitude_error": 0.0, "roll_error": 0.0,
            "effort": 0.0, "detector": False, "false_alarms": None, "faults": [],
            "detection_delay": None, "detected": None, "hours": 0.0, "kinds": [],
            "missed_detections": None}


def test_paired_difference_uses_the_scenarios_both_survive() -> None:
    learned = [_row("a", True, 0.5), _row("b", True, 0.9), _row("c", False, 9.0)]
    ftpid = [_row("a", True, 0.7), _row("b", False, 0.1), _row("c", True, 0.2)]
    assert paired_difference(learned, ftpid) == (pytest.approx(-0.2), 1)


def test_seed_report_by_hand() -> None:
    """Two seeds, two conditions; every figure written out."""
    per_seed = {
        0: [_row("a", True, 0.4), _row("b", False, 1.0),
            _row("c", True, 0.6, "moderate/10%")],
        1: [_row("a", True, 0.2), _row("b", True, 0.4),
            _row("c", True, 1.0, "moderate/10%")],
    }
    ftpid = [_row("a", True, 0.5), _row("b", True, 0.5), _row("c", True, 0.8,
                                                                "moderate/10%")]
    report = seed_report(per_seed, ftpid)
    assert report["seeds"] == [0, 1]
    survival = report["all"]["survival_rate_recoverable"]
    assert survival["values"] == [2 / 3, 1.0] and survival["mean"] == pytest.approx(5 / 6)
    assert (survival["low"], survival["high"]) == (2 / 3, 1.0)  # resample means 2/3, 5/6, 1
    tracking = report["all"]["tracking_error"]
    assert tracking["values"] == pytest.approx([0.5, 0.5 + 1 / 30])  # (0.4+0.6)/2, 1.6/3
    paired = report["all"]["paired_tracking_difference"]
    # seed 0: a -0.1, c -0.2 -> -0.15; seed 1: a -0.3, b -0.1, c +0.2 -> -0.0667.
    assert paired["values"] == pytest.approx([-0.15, -0.2 / 3])
    assert report["all"]["paired_scenarios"] == [2, 3]
    still = report["conditions"]["none/0%"]
    assert still["survival_rate_recoverable"]["values"] == [0.5, 1.0]
    assert still["paired_tracking_difference"]["values"] == pytest.approx([-0.1, -0.2])
    rough = report["conditions"]["moderate/10%"]
    assert rough["tracking_error"]["values"] == [0.6, 1.0]
    assert over_seeds([1.0, 3.0]).mean == 2.0
    with pytest.raises(ValueError, match="at least one"):
        seed_report({})
    np.testing.assert_array_equal(seed_report(per_seed)["all"]["tracking_error"]["values"],
                                  tracking["values"])
