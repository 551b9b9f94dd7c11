"""Matplotlib renderer for the uasfault Gymnasium environment.

The environment hands the renderer a plain ``snapshot`` dictionary describing the
current step (see :class:`Renderer`). Two render modes are supported:

* ``"rgb_array"``: :meth:`Renderer.frame` draws the snapshot on an off-screen Agg canvas
  (no pyplot global state) and returns an ``(height, width, 3)`` ``uint8`` array.
* ``"human"``: :meth:`Renderer.show` displays the same image in a pyplot window and
  pumps the GUI event loop without blocking. Under a non-interactive backend (e.g. Agg,
  which matplotlib picks on a machine without a display) it only draws, and warns once
  (:class:`HeadlessRenderWarning`) that nothing is shown.

For speed the figure and all artists are created once. Static content (axes, scales,
limit markers, labels) is rendered a single time into a cached background; each frame
restores that background and redraws only the dynamic ("animated") artists, i.e. blitting
on the Agg canvas.
"""

from __future__ import annotations

import enum
import math
import os
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.text import Text
from matplotlib.transforms import blended_transform_factory

if TYPE_CHECKING:
    from matplotlib.typing import ColorType

__all__ = ["FAULT_COLOR", "SURFACES", "Renderer"]

FAULT_COLOR = (0.86, 0.08, 0.08)
"""RGB colour (0..1) used to highlight faulted surfaces."""

SKY_COLOR = (0.33, 0.62, 0.90)
GROUND_COLOR = (0.55, 0.36, 0.17)
SYMBOL_COLOR = (1.0, 0.85, 0.0)
AILERON_COLOR = (0.12, 0.47, 0.71)
ELEVATOR_COLOR = (0.17, 0.63, 0.17)
THROTTLE_COLOR = (0.45, 0.35, 0.65)
REFERENCE_COLOR = (0.0, 0.85, 0.85)

# (actuator key, label, surface family, is physical surface)
SURFACES: tuple[tuple[str, str, str, bool], ...] = (
    ("aileron_left", "Ail L", "aileron", True),
    ("aileron_right", "Ail R", "aileron", True),
    ("aileron", "Ail eff", "aileron", False),
    ("elevator_left", "Elev L", "elevator", True),
    ("elevator_right", "Elev R", "elevator", True),
    ("elevator", "Elev eff", "elevator", False),
)
"""Bars of the surface chart, left to right."""

_BAR_X = (0.0, 1.0, 2.0, 3.5, 4.5, 5.5)
_BAR_WIDTH = 0.56
_CMD_WIDTH = 0.78
_DEFAULT_LIMITS_RAD = {"aileron": math.radians(15.0), "elevator": math.radians(25.0)}
_HEALTHY_NAMES = {"", "none", "healthy", "nominal", "ok", "no_fault", "nofault"}
_NON_INTERACTIVE_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


class HeadlessRenderWarning(UserWarning):
    """``render_mode="human"`` under a non-interactive matplotlib backend: no window."""


def headless_message(backend: str) -> str:
    """What :meth:`Renderer.show` warns under the non-interactive ``backend``."""
    display = ("no DISPLAY or WAYLAND_DISPLAY is set, "
               if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) else "")
    return (f"render_mode='human' shows nothing here: matplotlib's backend is {backend!r}, "
            f"which is non-interactive ({display}so no window can open). Run where a "
            f"display is available with an interactive backend (e.g. MPLBACKEND=TkAgg or "
            f"QtAgg), or use render_mode='rgb_array' and save or show the frames yourself.")

# Attitude indicator geometry: unit circle, PITCH_SCALE display units per radian of pitch.
_PITCH_SCALE = 1.0 / math.radians(40.0)
_LADDER_DEG = (-30, -25, -20, -15, -10, -5, 5, 10, 15, 20, 25, 30)
_BANK_TICKS_DEG = (-60, -45, -30, -20, -10, 0, 10, 20, 30, 45, 60)
# Flight data table rows: (label, unit).
_ROWS: tuple[tuple[str, str], ...] = (
    ("time", "s"),
    ("airspeed", "m/s"),
    ("alt", "m"),
    ("alpha", "deg"),
    ("beta", "deg"),
    ("roll", "deg"),
    ("pitch", "deg"),
    ("heading", "deg"),
    ("p", "deg/s"),
    ("q", "deg/s"),
    ("r", "deg/s"),
)


def _as_float(value: Any) -> float | None:
    """Convert ``value`` to a finite float, or ``None`` if impossible/non-finite."""
    if value is None:
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        return None
    return out if math.isfinite(out) else None


def _get(mapping: Any, key: str) -> float | None:
    """Fetch ``mapping[key]`` as a finite float, tolerating a missing mapping or key."""
    if not isinstance(mapping, Mapping):
        return None
    return _as_float(mapping.get(key))


def _fault_name(kind: Any) -> str | None:
    """Normalise a fault descriptor; returns ``None`` for a healthy surface."""
    if kind is None or kind is False:
        return None
    if isinstance(kind, enum.Enum):
        kind = kind.value if isinstance(kind.value, str) else kind.name
    name = str(kind).strip()
    if name.lower() in _HEALTHY_NAMES:
        return None
    return name


def _short_kind(kind: str, max_len: int = 10) -> str:
    """Upper-case fault label for a bar; long multi-word kinds become initials (LOE)."""
    words = [w for w in kind.replace("-", "_").replace(" ", "_").split("_") if w]
    if len(kind) > max_len and len(words) > 1:
        return "".join(w[0] for w in words).upper()
    return kind.upper()[: max_len + 2]


def _rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate ``(N, 2)`` points counter-clockwise by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T


def _fmt(value: float | None, fmt: str) -> str:
    """Format ``value`` or return a placeholder when missing."""
    return "--" if value is None else format(value, fmt)


class Renderer:
    """Draws environment snapshots: attitude indicator, flight data and surface chart.

    The ``snapshot`` accepted by :meth:`frame` and :meth:`show` is a plain dictionary::

        {
            "time": float,                       # s
            "true_state": {"north", "east", "down", "u", "v", "w", "phi", "theta",
                           "psi", "p", "q", "r", "airspeed", "alpha", "beta"},  # SI, rad
            "actuators": {"aileron", "elevator", "aileron_cmd", "elevator_cmd",
                          "aileron_left", "aileron_right", "elevator_left",
                          "elevator_right", "throttle",
                          # optional per-surface commands:
                          "aileron_left_cmd", ...},       # rad, throttle in 0..1
            "faults": {"aileron_left": kind or "none", ...},
            "limits": {"aileron": rad, "elevator": rad},
            "reference": {"airspeed": m/s, "altitude": m, "roll": rad},  # optional
        }

    Every key is optional; missing values are shown as ``--`` or simply not drawn. If a
    per-surface command (e.g. ``"aileron_left_cmd"``) is absent, the effective command of
    its family (``"aileron_cmd"``) is shown instead, i.e. the physical surfaces are assumed
    to share the sign convention of the effective deflection.

    Args:
        width: Frame width in pixels.
        height: Frame height in pixels.
        dpi: Resolution used to convert pixels to figure inches (affects font scale only).

    Raises:
        ValueError: If ``width`` or ``height`` is smaller than 16 pixels.
    """

    def __init__(self, width: int = 640, height: int = 480, dpi: float = 100.0) -> None:
        if int(width) < 16 or int(height) < 16:
            raise ValueError(f"frame size must be at least 16x16 pixels, got {width}x{height}")
        self.width = int(width)
        self.height = int(height)
        self.dpi = float(dpi)
        self._built = False
        self._human_fig: Any = None
        self._human_image: Any = None
        self._warned_headless = False

    # ------------------------------------------------------------------ public API
    def frame(self, snapshot: Mapping[str, Any]) -> np.ndarray:
        """Render ``snapshot`` off-screen.

        Args:
            snapshot: Step snapshot as described in the class docstring.

        Returns:
            Image array of shape ``(height, width, 3)`` and dtype ``uint8``.
        """
        if not self._built:
            self._build()
        self._update(snapshot if isinstance(snapshot, Mapping) else {})
        canvas = self._canvas
        canvas.restore_region(self._background)
        for artist in self._animated:
            self._fig.draw_artist(artist)
        buf = np.asarray(canvas.buffer_rgba())
        return self._fit(buf[:, :, :3])

    def show(self, snapshot: Mapping[str, Any]) -> None:
        """Display ``snapshot`` in a pyplot window (``render_mode="human"``).

        Non-blocking: the GUI event loop is pumped briefly with ``plt.pause``. Under a
        non-interactive backend such as Agg the figure is only drawn.

        Args:
            snapshot: Step snapshot as described in the class docstring.
        """
        import matplotlib
        import matplotlib.pyplot as plt

        image = self.frame(snapshot)
        fig = self._human_fig
        if fig is None or not plt.fignum_exists(fig.number):
            fig = plt.figure(figsize=(self.width / self.dpi, self.height / self.dpi), dpi=self.dpi)
            manager = getattr(fig.canvas, "manager", None)
            if manager is not None:
                try:
                    manager.set_window_title("uasfault")
                except Exception:  # pragma: no cover - backend specific
                    pass
            ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._human_image = ax.imshow(image, interpolation="nearest", aspect="auto")
            self._human_fig = fig
        else:
            self._human_image.set_data(image)

        backend = str(matplotlib.get_backend()).lower()
        if backend in _NON_INTERACTIVE_BACKENDS:
            if not self._warned_headless:
                self._warned_headless = True
                warnings.warn(headless_message(backend), HeadlessRenderWarning, stacklevel=2)
            fig.canvas.draw()
            return
        fig.canvas.draw_idle()
        plt.pause(0.001)

    def close(self) -> None:
        """Release the off-screen figure and close the human window; safe to call twice.

        The renderer can still be used afterwards; it rebuilds its figure lazily.
        """
        if self._human_fig is not None:
            import matplotlib.pyplot as plt

            try:
                plt.close(self._human_fig)
            except Exception:  # pragma: no cover - GUI teardown is best effort
                pass
        self._human_fig = None
        self._human_image = None
        if self._built:
            self._fig.clear()
            del self._fig, self._canvas, self._background, self._animated
        self._built = False

    def __del__(self) -> None:  # pragma: no cover - interpreter-shutdown dependent
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        """Create the figure, static background and reusable artists."""
        fig = Figure(figsize=(self.width / self.dpi, self.height / self.dpi), dpi=self.dpi)
        fig.patch.set_facecolor("white")
        self._fig = fig
        self._canvas = FigureCanvasAgg(fig)
        self._font = max(4.5, 9.0 * min(self.width / 640.0, self.height / 480.0))
        self._animated: list[Any] = []

        self._build_attitude(fig.add_axes((0.01, 0.42, 0.48, 0.56)))
        self._build_text(fig)
        self._build_surfaces(fig.add_axes((0.075, 0.10, 0.79, 0.29)))
        self._build_throttle(fig.add_axes((0.915, 0.10, 0.035, 0.29)))

        # Animated artists are skipped by canvas.draw(): this renders the background only.
        self._canvas.draw()
        self._background = self._canvas.copy_from_bbox(fig.bbox)
        self._built = True

    def _anim(self, artist: Any) -> Any:
        """Mark ``artist`` as dynamic and register it for per-frame redraw."""
        artist.set_animated(True)
        self._animated.append(artist)
        return artist

    def _build_attitude(self, ax: Axes) -> None:
        """Artificial horizon: rotating sky/ground split, pitch ladder, bank scale."""
        ax.set_xlim(-1.18, 1.18)
        ax.set_ylim(-1.18, 1.18)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.add_patch(Circle((0.0, 0.0), 1.0, facecolor=SKY_COLOR, edgecolor="none"))
        clip = Circle((0.0, 0.0), 1.0, transform=ax.transData)
        self._att_clip = clip

        # Bank scale ticks on the rim (static, fixed to the instrument case).
        for deg in _BANK_TICKS_DEG:
            a = math.radians(90.0 - deg)
            r0 = 1.0 if deg % 30 == 0 else 1.04
            ax.plot(
                [r0 * math.cos(a), 1.12 * math.cos(a)],
                [r0 * math.sin(a), 1.12 * math.sin(a)],
                color="0.2",
                lw=1.2 if deg % 30 == 0 else 0.8,
            )

        self._ground = self._anim(
            Polygon(
                np.zeros((4, 2)),
                closed=True,
                facecolor=GROUND_COLOR,
                edgecolor="white",
                linewidth=1.5,
            )
        )
        ax.add_patch(self._ground)
        self._ground.set_clip_path(clip)

        self._ladder = self._anim(LineCollection([], colors="white", linewidths=1.0))
        ax.add_collection(self._ladder)
        self._ladder.set_clip_path(clip)

        self._rim = self._anim(
            Circle((0.0, 0.0), 1.0, facecolor="none", edgecolor="0.15", linewidth=2.0)
        )
        ax.add_patch(self._rim)

        # Bank pointer (rotates with the horizon) and optional roll reference marker.
        self._bank_tri = np.array([[0.0, 0.99], [-0.05, 0.89], [0.05, 0.89]])
        self._bank_ptr = self._anim(
            Polygon(self._bank_tri, closed=True, facecolor="white", edgecolor="0.1", lw=0.8)
        )
        ax.add_patch(self._bank_ptr)
        self._ref_tri = np.array([[0.0, 1.03], [-0.055, 1.15], [0.055, 1.15]])
        self._ref_ptr = self._anim(
            Polygon(self._ref_tri, closed=True, facecolor=REFERENCE_COLOR, edgecolor="0.1", lw=0.8)
        )
        ax.add_patch(self._ref_ptr)

        # Fixed aircraft symbol, drawn on top of the moving horizon.
        wings = (
            ([-0.62, -0.22, -0.12], [0.0, 0.0, -0.08]),
            ([0.62, 0.22, 0.12], [0.0, 0.0, -0.08]),
        )
        for xs, ys in wings:
            line = Line2D(xs, ys, color=SYMBOL_COLOR, lw=3.0, solid_capstyle="round")
            ax.add_line(self._anim(line))
        ax.add_line(self._anim(Line2D([0.0], [0.0], color=SYMBOL_COLOR, marker="o", ms=4.0)))

    def _build_text(self, fig: Figure) -> None:
        """Flight data table (static labels/units, dynamic values) and fault summary.

        Only the numbers are dynamic artists: glyph rasterisation dominates the frame
        time, so labels and units live in the cached background.
        """
        fs = self._font
        top, x0 = 0.965, 0.52
        fig.text(x0, top, "Flight data", fontsize=fs * 1.1, fontweight="bold", va="top")
        row0 = top - 0.06
        kw: dict[str, Any] = {
            "fontsize": fs,
            "family": "monospace",
            "va": "top",
            "linespacing": 1.25,
        }
        fig.text(x0, row0, "\n".join(label for label, _unit in _ROWS), ha="left", **kw)
        fig.text(0.835, row0, "\n".join(unit for _label, unit in _ROWS), ha="left", **kw)
        fig.text(0.825, row0 + 0.035, "value", ha="right", color="0.4", **kw)
        fig.text(0.985, row0 + 0.035, "ref", ha="right", color="0.4", **kw)
        self._value_text = self._anim(
            Text(0.825, row0, "", ha="right", multialignment="right", **kw)
        )
        self._ref_text = self._anim(
            Text(0.985, row0, "", ha="right", multialignment="right", color="0.3", **kw)
        )
        self._fault_text = self._anim(
            Text(x0, 0.445, "", fontsize=fs * 0.8, family="monospace", va="bottom", ha="left")
        )
        for t in (self._value_text, self._ref_text, self._fault_text):
            fig.add_artist(t)

    def _build_surfaces(self, ax: Axes) -> None:
        """Bar chart of surface deflections with commanded outlines and limits."""
        fs = self._font
        lim_deg = max(math.degrees(v) for v in _DEFAULT_LIMITS_RAD.values())
        ax.set_xlim(_BAR_X[0] - 0.6, _BAR_X[-1] + 0.6)
        ax.set_ylim(-1.25 * lim_deg, 1.25 * lim_deg)
        ax.set_xticks([])
        ax.tick_params(axis="y", labelsize=fs * 0.85)
        ax.set_ylabel("[deg]", fontsize=fs * 0.9, labelpad=1.0)
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.grid(axis="y", color="0.88", lw=0.6)
        ax.set_axisbelow(True)
        self._surf_ax = ax
        below = blended_transform_factory(ax.transData, ax.transAxes)

        self._bars: list[Rectangle] = []
        self._cmd_boxes: list[Rectangle] = []
        self._limit_lines: list[Line2D] = []
        self._names: list[Text] = []
        self._labels: list[str] = []
        self._fault_labels: list[Text] = []
        self._base_colors: list[ColorType] = []
        for x, (_key, label, family, physical) in zip(_BAR_X, SURFACES, strict=True):
            base = AILERON_COLOR if family == "aileron" else ELEVATOR_COLOR
            color: ColorType = base if physical else (*base, 0.55)
            self._base_colors.append(color)
            bar = Rectangle((x - _BAR_WIDTH / 2, 0.0), _BAR_WIDTH, 0.0, facecolor=color)
            ax.add_patch(self._anim(bar))
            self._bars.append(bar)
            box = Rectangle(
                (x - _CMD_WIDTH / 2, 0.0),
                _CMD_WIDTH,
                0.0,
                fill=False,
                edgecolor="black",
                linewidth=1.3,
                linestyle="--",
            )
            ax.add_patch(self._anim(box))
            self._cmd_boxes.append(box)
            lim_line = Line2D([], [], color="0.15", lw=1.6)
            ax.add_line(self._anim(lim_line))
            self._limit_lines.append(lim_line)
            # Static black name in the background; a red overlay (white box hides the
            # black one) is drawn only while the surface is faulted.
            name_kw: dict[str, Any] = {
                "transform": below,
                "fontsize": fs * 0.9,
                "ha": "center",
                "va": "top",
                "clip_on": False,
            }
            ax.text(x, -0.03, label, **name_kw)
            name = Text(
                x,
                -0.03,
                "",
                color=FAULT_COLOR,
                fontweight="bold",
                bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.0},
                **name_kw,
            )
            ax.add_artist(self._anim(name))
            self._names.append(name)
            self._labels.append(label)
            flabel = Text(
                x,
                0.97,
                "",
                transform=below,
                fontsize=fs * 0.85,
                ha="center",
                va="top",
                color=FAULT_COLOR,
                fontweight="bold",
            )
            ax.add_artist(self._anim(flabel))
            self._fault_labels.append(flabel)

        legend_handles = [
            Rectangle((0, 0), 1, 1, facecolor="0.6"),
            Rectangle((0, 0), 1, 1, fill=False, edgecolor="black", linestyle="--"),
            Line2D([], [], color="0.15", lw=1.6),
        ]
        ax.legend(
            legend_handles,
            ["true", "cmd", "±limit"],
            loc="lower left",
            fontsize=fs * 0.75,
            ncols=3,
            frameon=False,
            borderaxespad=0.2,
            handlelength=1.2,
        )

    def _build_throttle(self, ax: Axes) -> None:
        """Vertical throttle bar in 0..1."""
        fs = self._font
        ax.set_xlim(0.0, 1.0)
        ax.set_ylim(0.0, 1.0)
        ax.set_xticks([])
        ax.set_yticks([0.0, 0.5, 1.0])
        ax.tick_params(axis="y", labelsize=fs * 0.75, labelleft=False, labelright=True)
        below = blended_transform_factory(ax.transAxes, ax.transAxes)
        ax.text(0.5, 1.03, "thr", transform=below, ha="center", va="bottom", fontsize=fs * 0.9)
        self._thr_bar = self._anim(Rectangle((0.1, 0.0), 0.8, 0.0, facecolor=THROTTLE_COLOR))
        ax.add_patch(self._thr_bar)
        self._thr_text = self._anim(
            Text(
                0.5,
                -0.03,
                "",
                transform=below,
                ha="center",
                va="top",
                fontsize=fs * 0.85,
                clip_on=False,
            )
        )
        ax.add_artist(self._thr_text)

    # ------------------------------------------------------------------ per-frame update
    def _update(self, snap: Mapping[str, Any]) -> None:
        """Push snapshot values into the artists."""
        state = snap.get("true_state") or {}
        act = snap.get("actuators") or {}
        faults = snap.get("faults") or {}
        limits = snap.get("limits") or {}
        ref = snap.get("reference") or {}
        if not isinstance(faults, Mapping):
            faults = {}

        self._update_attitude(state, ref)
        self._update_text(_as_float(snap.get("time")), state, ref, faults)
        self._update_surfaces(act, faults, limits)
        thr = _get(act, "throttle")
        self._thr_bar.set_height(0.0 if thr is None else min(max(thr, 0.0), 1.0))
        self._thr_text.set_text("--" if thr is None else f"{100.0 * thr:.0f}%")

    def _update_attitude(self, state: Any, ref: Any) -> None:
        phi = _get(state, "phi") or 0.0
        theta = _get(state, "theta") or 0.0
        theta = min(max(theta, -math.pi / 2), math.pi / 2)
        off = -theta * _PITCH_SCALE
        ground = np.array([[-4.0, off], [4.0, off], [4.0, off - 8.0], [-4.0, off - 8.0]])
        self._ground.set_xy(_rotate(ground, phi))

        segs = []
        for deg in _LADDER_DEG:
            y = off + math.radians(deg) * _PITCH_SCALE
            if abs(y) > 1.2:
                continue
            half = 0.26 if deg % 10 == 0 else 0.13
            segs.append(_rotate(np.array([[-half, y], [half, y]]), phi))
        self._ladder.set_segments(segs)

        self._bank_ptr.set_xy(_rotate(self._bank_tri, phi))
        ref_roll = _get(ref, "roll")
        if ref_roll is None:
            self._ref_ptr.set_visible(False)
        else:
            self._ref_ptr.set_visible(True)
            self._ref_ptr.set_xy(_rotate(self._ref_tri, ref_roll))

    def _update_text(
        self, time: float | None, state: Any, ref: Any, faults: Mapping[str, Any]
    ) -> None:
        deg = math.degrees(1.0)
        airspeed = _get(state, "airspeed")
        if airspeed is None:
            uvw = [_get(state, k) for k in ("u", "v", "w")]
            if all(c is not None for c in uvw):
                airspeed = math.sqrt(sum(c * c for c in uvw if c is not None))
        down = _get(state, "down")
        altitude = None if down is None else -down

        state_rows = {
            "alpha": ("alpha", deg),
            "beta": ("beta", deg),
            "roll": ("phi", deg),
            "pitch": ("theta", deg),
            "heading": ("psi", deg),
            "p": ("p", deg),
            "q": ("q", deg),
            "r": ("r", deg),
        }
        ref_rows = {"airspeed": ("airspeed", 1.0), "alt": ("altitude", 1.0), "roll": ("roll", deg)}
        values, refs = [], []
        for label, _unit in _ROWS:
            if label == "time":
                value = time
            elif label == "airspeed":
                value = airspeed
            elif label == "alt":
                value = altitude
            else:
                key, scale = state_rows[label]
                raw = _get(state, key)
                value = None if raw is None else raw * scale
            values.append(_fmt(value, ".2f"))
            if label in ref_rows:
                key, scale = ref_rows[label]
                raw = _get(ref, key)
                refs.append("" if raw is None else f"{raw * scale:.1f}")
            else:
                refs.append("")
        self._value_text.set_text("\n".join(values))
        self._ref_text.set_text("\n".join(refs).rstrip("\n") or "")

        active = []
        for key, label, _family, physical in SURFACES:
            if physical:
                kind = _fault_name(faults.get(key))
                if kind is not None:
                    active.append(f"{label}: {kind}")
        if active:
            pairs = ["  ".join(active[i : i + 2]) for i in range(0, len(active), 2)]
            self._fault_text.set_text("FAULT\n" + "\n".join(pairs))
            self._fault_text.set_color(FAULT_COLOR)
            self._fault_text.set_fontweight("bold")
        else:
            self._fault_text.set_text("faults: none")
            self._fault_text.set_color("0.25")
            self._fault_text.set_fontweight("normal")

    def _update_surfaces(self, act: Any, faults: Mapping[str, Any], limits: Any) -> None:
        ylo, yhi = self._surf_ax.get_ylim()
        for i, (x, (key, _label, family, physical)) in enumerate(
            zip(_BAR_X, SURFACES, strict=True)
        ):
            true = _get(act, key)
            bar = self._bars[i]
            bar.set_visible(true is not None)
            if true is not None:
                bar.set_height(min(max(math.degrees(true), ylo), yhi))

            cmd = _get(act, f"{key}_cmd")
            if cmd is None and physical:
                cmd = _get(act, f"{family}_cmd")
            box = self._cmd_boxes[i]
            box.set_visible(cmd is not None)
            if cmd is not None:
                box.set_height(min(max(math.degrees(cmd), ylo), yhi))

            limit = _get(limits, family)
            if limit is None:
                limit = _DEFAULT_LIMITS_RAD[family]
            lim = min(abs(math.degrees(limit)), yhi)
            hw = _CMD_WIDTH / 2 + 0.03
            self._limit_lines[i].set_data(
                [x - hw, x + hw, np.nan, x - hw, x + hw], [lim, lim, np.nan, -lim, -lim]
            )

            kind = _fault_name(faults.get(key)) if physical else None
            if kind is None:
                bar.set_facecolor(self._base_colors[i])
                self._names[i].set_text("")
                self._fault_labels[i].set_text("")
            else:
                bar.set_facecolor(FAULT_COLOR)
                self._names[i].set_text(self._labels[i])
                self._fault_labels[i].set_text(_short_kind(kind))

    def _fit(self, rgb: np.ndarray) -> np.ndarray:
        """Copy ``rgb`` into an array of exactly ``(height, width, 3)`` (guards rounding)."""
        h, w = rgb.shape[:2]
        if (h, w) == (self.height, self.width):
            return np.ascontiguousarray(rgb, dtype=np.uint8).copy()
        out = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
        hh, ww = min(h, self.height), min(w, self.width)
        out[:hh, :ww] = rgb[:hh, :ww]
        return out
