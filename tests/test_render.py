"""Tests for the matplotlib renderer (uasfault_env.render)."""

from __future__ import annotations

import copy
import enum
import math
import time
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from uasfault_env.render import HeadlessRenderWarning, Renderer

D = math.radians


def make_snapshot(**overrides: Any) -> dict[str, Any]:
    """Return a complete, healthy snapshot; keyword overrides replace top-level keys."""
    snap: dict[str, Any] = {
        "time": 12.5,
        "true_state": {
            "north": 150.0,
            "east": -3.0,
            "down": -100.0,
            "u": 24.5,
            "v": 0.2,
            "w": 1.1,
            "phi": D(5.0),
            "theta": D(3.0),
            "psi": D(45.0),
            "p": 0.01,
            "q": -0.02,
            "r": 0.005,
            "airspeed": 24.6,
            "alpha": D(2.5),
            "beta": D(-0.3),
        },
        "actuators": {
            "aileron": D(4.0),
            "elevator": D(-3.0),
            "aileron_cmd": D(5.0),
            "elevator_cmd": D(-4.0),
            "aileron_left": D(4.0),
            "aileron_right": D(4.0),
            "elevator_left": D(-3.0),
            "elevator_right": D(-3.0),
            "throttle": 0.55,
        },
        "faults": {
            "aileron_left": "none",
            "aileron_right": "none",
            "elevator_left": "none",
            "elevator_right": "none",
        },
        "limits": {"aileron": D(15.0), "elevator": D(25.0)},
        "reference": {"airspeed": 25.0, "altitude": 100.0, "roll": D(10.0)},
    }
    snap.update(overrides)
    return snap


def red_pixels(img: np.ndarray) -> int:
    """Count strongly red pixels (the fault highlight colour)."""
    rgb = img.astype(np.int16)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(np.count_nonzero((r > 170) & (g < 70) & (b < 70)))


@pytest.fixture(autouse=True)
def _agg_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture
def renderer() -> Any:
    r = Renderer(320, 240)
    yield r
    r.close()


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (333, 247)])
def test_frame_shape_and_dtype(size: tuple[int, int]) -> None:
    width, height = size
    r = Renderer(width=width, height=height)
    try:
        img = r.frame(make_snapshot())
    finally:
        r.close()
    assert img.shape == (height, width, 3)
    assert img.dtype == np.uint8
    assert img.flags["C_CONTIGUOUS"]
    assert img.std() > 0  # something was drawn


def test_default_size() -> None:
    r = Renderer()
    try:
        assert r.frame(make_snapshot()).shape == (480, 640, 3)
    finally:
        r.close()


def test_invalid_size_raises() -> None:
    with pytest.raises(ValueError):
        Renderer(4, 4)


def test_frame_changes_with_roll(renderer: Renderer) -> None:
    level = renderer.frame(make_snapshot())
    banked = make_snapshot()
    banked["true_state"]["phi"] = D(30.0)
    rolled = renderer.frame(banked)
    assert np.count_nonzero(np.any(level != rolled, axis=-1)) > 500
    # Rendering is deterministic: the same snapshot gives the same frame again.
    np.testing.assert_array_equal(renderer.frame(make_snapshot()), level)


def test_frame_changes_with_pitch(renderer: Renderer) -> None:
    level = renderer.frame(make_snapshot())
    nose_up = make_snapshot()
    nose_up["true_state"]["theta"] = D(15.0)
    assert np.count_nonzero(np.any(level != renderer.frame(nose_up), axis=-1)) > 500


def test_returned_frame_is_a_copy(renderer: Renderer) -> None:
    first = renderer.frame(make_snapshot())
    kept = first.copy()
    banked = make_snapshot()
    banked["true_state"]["phi"] = D(-40.0)
    renderer.frame(banked)
    np.testing.assert_array_equal(first, kept)


@pytest.mark.parametrize(
    "surface", ["aileron_left", "aileron_right", "elevator_left", "elevator_right"]
)
def test_fault_adds_red_pixels(renderer: Renderer, surface: str) -> None:
    healthy = renderer.frame(make_snapshot())
    assert red_pixels(healthy) == 0
    faulty = make_snapshot()
    faulty["faults"][surface] = "stuck"
    img = renderer.frame(faulty)
    assert red_pixels(img) > 50
    # Back to healthy: the highlight disappears again (artists are reused).
    assert red_pixels(renderer.frame(make_snapshot())) == 0


def test_fault_on_zero_deflection_still_highlighted(renderer: Renderer) -> None:
    snap = make_snapshot()
    snap["actuators"]["elevator_right"] = 0.0
    snap["faults"]["elevator_right"] = "floating"
    assert red_pixels(renderer.frame(snap)) > 50


def test_fault_kinds_normalised(renderer: Renderer) -> None:
    class Kind(enum.Enum):
        NONE = "none"
        STUCK = "stuck"

    healthy_variants: list[Any] = [None, "", "none", "NONE", Kind.NONE, False]
    for kind in healthy_variants:
        snap = make_snapshot()
        snap["faults"]["aileron_left"] = kind
        assert red_pixels(renderer.frame(snap)) == 0, kind
    snap = make_snapshot()
    snap["faults"]["aileron_left"] = Kind.STUCK
    assert red_pixels(renderer.frame(snap)) > 50


def test_more_faults_more_red(renderer: Renderer) -> None:
    one = make_snapshot()
    one["faults"]["aileron_left"] = "stuck"
    two = copy.deepcopy(one)
    two["faults"]["elevator_right"] = "loss_of_effectiveness"
    assert red_pixels(renderer.frame(two)) > red_pixels(renderer.frame(one))


@pytest.mark.parametrize(
    "snap",
    [
        {},
        {"time": 0.0},
        {"true_state": {}},
        {"true_state": {"phi": 0.3}},
        {"actuators": {"throttle": 0.2}},
        {"faults": {"aileron_left": "stuck"}},
        {"faults": None, "limits": None, "reference": None},
        {"limits": {"aileron": D(20.0)}},
    ],
)
def test_missing_keys_do_not_crash(renderer: Renderer, snap: dict[str, Any]) -> None:
    img = renderer.frame(snap)
    assert img.shape == (240, 320, 3)


def test_partial_snapshots_do_not_crash(renderer: Renderer) -> None:
    snap = make_snapshot()
    del snap["reference"]
    for key in ("aileron_left", "aileron_cmd", "elevator_cmd", "throttle"):
        del snap["actuators"][key]
    for key in ("airspeed", "alpha", "down"):
        del snap["true_state"][key]
    snap["actuators"]["aileron_left_cmd"] = D(2.0)
    assert renderer.frame(snap).shape == (240, 320, 3)


def test_non_finite_and_out_of_range_values(renderer: Renderer) -> None:
    snap = make_snapshot()
    snap["true_state"]["phi"] = float("nan")
    snap["true_state"]["theta"] = float("inf")
    snap["actuators"]["aileron_left"] = D(300.0)
    snap["actuators"]["elevator_cmd"] = "bogus"
    snap["actuators"]["throttle"] = 7.0
    assert renderer.frame(snap).shape == (240, 320, 3)


def test_per_surface_command_is_used(renderer: Renderer) -> None:
    base = make_snapshot()
    explicit = make_snapshot()
    explicit["actuators"]["aileron_left_cmd"] = D(-12.0)
    assert not np.array_equal(renderer.frame(base), renderer.frame(explicit))


def test_frame_time_budget() -> None:
    r = Renderer()
    try:
        snap = make_snapshot()
        r.frame(snap)  # build
        t0 = time.perf_counter()
        n = 20
        for i in range(n):
            snap["true_state"]["phi"] = D(30.0 * math.sin(i / 3.0))
            snap["time"] = 0.01 * i
            r.frame(snap)
        per_frame = (time.perf_counter() - t0) / n
    finally:
        r.close()
    # Generous bound for slow CI machines; the target on a desktop is < 30 ms.
    assert per_frame < 0.25


def test_show_under_agg_does_not_raise() -> None:
    import matplotlib.pyplot as plt

    r = Renderer(320, 240)
    try:
        n_before = len(plt.get_fignums())
        with pytest.warns(HeadlessRenderWarning, match="rgb_array"):  # once: nothing shown
            r.show(make_snapshot())
        snap = make_snapshot()
        snap["true_state"]["phi"] = D(20.0)
        r.show(snap)
        assert len(plt.get_fignums()) == n_before + 1  # one window, reused
    finally:
        r.close()
    assert len(plt.get_fignums()) == n_before


def test_show_recreates_window_after_user_closed_it() -> None:
    import matplotlib.pyplot as plt

    r = Renderer(320, 240)
    try:
        with pytest.warns(HeadlessRenderWarning):
            r.show(make_snapshot())
        plt.close("all")
        r.show(make_snapshot())
        assert plt.get_fignums()
    finally:
        r.close()


def test_close_twice_is_safe_and_renderer_reusable() -> None:
    r = Renderer(320, 240)
    r.close()  # before anything was built
    r.frame(make_snapshot())
    with pytest.warns(HeadlessRenderWarning):
        r.show(make_snapshot())
    r.close()
    r.close()
    img = r.frame(make_snapshot())  # lazily rebuilt
    assert img.shape == (240, 320, 3)
    r.close()


def test_does_not_touch_pyplot_in_rgb_array_mode() -> None:
    import matplotlib.pyplot as plt

    plt.close("all")
    r = Renderer(320, 240)
    try:
        r.frame(make_snapshot())
        assert plt.get_fignums() == []
    finally:
        r.close()


def test_all_surfaces_faulted_with_long_kind_names(renderer: Renderer) -> None:
    snap = make_snapshot()
    snap["faults"] = {
        "aileron_left": "stuck",
        "aileron_right": "loss_of_effectiveness",
        "elevator_left": "floating",
        "elevator_right": "hard_over",
    }
    img = renderer.frame(snap)
    assert img.shape == (240, 320, 3)
    assert red_pixels(img) > 200
