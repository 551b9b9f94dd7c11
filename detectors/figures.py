"""Figure pieces for recorded detector runs, in the style of the seed paper's Figs. 3-6.

Shared by ``scripts/reproduce_paper.py`` (the paper's figures) and
``scripts/fly_scenarios.py --plot`` (one figure per scenario flown). Figures are drawn on
matplotlib's Agg canvas without pyplot, so that nothing here depends on the backend or
opens a window. Angles are given in rad and drawn in degrees.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

#: Colours of the shaded spans: the true fault windows and the detector's flags.
FAULT_COLOUR = "0.6"
FLAG_COLOUR = "orange"


def subplots(rows: int, cols: int, figsize: tuple[float, float],
             **kwargs: Any) -> tuple[Figure, np.ndarray]:
    """A figure on the Agg canvas and its grid of axes (always a 2-D array), shared x."""
    fig = Figure(figsize=figsize)
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False, **kwargs)
    return fig, np.asarray(axes)


def save(fig: Figure, path: Path, dpi: int = 110,
         rect: tuple[float, float, float, float] | None = None) -> None:
    """Lay ``fig`` out tightly (within ``rect``, figure fractions: room for a figure
    legend) and write it to ``path`` (format from the suffix)."""
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=dpi)


def shade(ax: Axes, t: np.ndarray, mask: np.ndarray, colour: str, alpha: float,
          label: str) -> None:
    """Shade the full height of ``ax`` where ``mask`` is true (nothing if it never is)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.any():
        ax.fill_between(t, 0, 1, where=mask, color=colour, alpha=alpha,
                        transform=ax.get_xaxis_transform(), label=label, lw=0)


def draw_surface(ax: Axes, t: np.ndarray, true: np.ndarray, hat: np.ndarray,
                 flag: np.ndarray, *, std: np.ndarray | None = None,
                 healthy: np.ndarray | None = None, command: np.ndarray | None = None,
                 fault: np.ndarray | None = None) -> None:
    """One surface's panel (deg against s): the true deflection and the detector's
    estimate, its flags shaded; optionally the estimate's +/-2 sigma band (``std``), the
    healthy actuator's deflection (``healthy``, the env's ``*_healthy`` ground truth), the
    command and the true fault windows (``fault``, a mask)."""
    if fault is not None:
        shade(ax, t, fault, FAULT_COLOUR, 0.25, "Fault active")
    if command is not None:
        ax.plot(t, np.degrees(command), color="0.55", ls=":", lw=0.7, label="Commanded")
    if healthy is not None:
        ax.plot(t, np.degrees(healthy), color="tab:blue", lw=0.9, label="Healthy")
    if std is not None:
        ax.fill_between(t, np.degrees(hat - 2.0 * std), np.degrees(hat + 2.0 * std),
                        color="red", alpha=0.2, lw=0, label="Estimate ±2σ")
    ax.plot(t, np.degrees(true), "k-", lw=1.2, label="True")
    ax.plot(t, np.degrees(hat), "r--", lw=1.0, label="Estimated")
    shade(ax, t, flag, FLAG_COLOUR, 0.2, "Fault flag")
    ax.grid(alpha=0.3)
