"""``scripts/fly_scenarios.py``: its command line, ``--plot`` and the shared figure pieces
(:mod:`detectors.figures`)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import matplotlib.image
import numpy as np
import pytest

from detectors.figures import draw_surface, subplots

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fly_scenarios_script",
                                                  ROOT / "scripts" / "fly_scenarios.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("argv", "needle"), [
    (["--duration", "0"], "--duration"),
    (["--duration", "-3"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--duration", "ten"], "--duration"),
    (["--scenario", "paper-stuck"], "--scenario"),
])
def test_bad_arguments_exit_2_naming_the_option(script: ModuleType, argv: list[str],
                                                needle: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        script.parse_args(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_plot_that_is_a_file_exits_2(script: ModuleType, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "figure.png"
    target.write_text("")
    with pytest.raises(SystemExit) as exc:
        script.parse_args(["--plot", str(target)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--plot must be a directory" in err and "figure.png" in err


def test_defaults_fly_both_paper_scenarios_for_100_s(script: ModuleType) -> None:
    args = script.parse_args([])
    assert (args.scenario, args.duration, args.plot) == (None, 100.0, None)
    assert script.SCENARIOS == ("paper-floating", "paper-lock-in-place")


def test_the_detector_watching_does_not_change_the_flight(script: ModuleType) -> None:
    plain = script.fly("paper-lock-in-place", 3, True, duration=1.0)
    watched = script.fly("paper-lock-in-place", 3, True, duration=1.0, detector=True)
    assert plain.keys() < watched.keys()
    for key, values in plain.items():
        np.testing.assert_array_equal(watched[key], values, err_msg=key)
    assert watched["hat"].shape == watched["std"].shape == (100, 2)


def test_draw_surface_draws_every_piece_in_degrees() -> None:
    t = np.linspace(0.0, 1.0, 11)
    true = np.full(11, math.radians(2.0))
    _fig, axes = subplots(1, 1, figsize=(4, 3))
    ax = axes[0, 0]
    draw_surface(ax, t, true, true + 0.001, t > 0.5, std=np.full(11, 0.001),
                 healthy=np.zeros(11), command=np.zeros(11), fault=t > 0.4)
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["Fault active", "Commanded", "Healthy", "Estimate ±2σ", "True",
                      "Estimated", "Fault flag"]
    line = next(li for li in ax.get_lines() if li.get_label() == "True")
    np.testing.assert_allclose(np.asarray(line.get_ydata()), 2.0)


def test_draw_surface_without_flags_or_options_draws_two_lines() -> None:
    t = np.linspace(0.0, 1.0, 11)
    _fig, axes = subplots(1, 1, figsize=(4, 3))
    draw_surface(axes[0, 0], t, np.zeros(11), np.zeros(11), np.zeros(11))
    assert axes[0, 0].get_legend_handles_labels()[1] == ["True", "Estimated"]


def test_plot_writes_one_png_per_scenario(script: ModuleType, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "figures"  # created by the script
    script.main(["--scenario", "paper-lock-in-place", "--duration", "16",
                 "--plot", str(out)])
    printed = capsys.readouterr().out
    assert [p.name for p in out.iterdir()] == ["paper-lock-in-place.png"]
    image = matplotlib.image.imread(out / "paper-lock-in-place.png")
    assert image.ndim == 3 and image.shape[0] > 500 and image.shape[1] > 800
    assert image.std() > 0.05  # drawn, not blank
    assert f"figure: {out / 'paper-lock-in-place.png'}" in printed
    # The first aileron lock (from 15 s) is flown; the later windows are not reached.
    assert printed.count("not reached") == 3
    assert "flew 16.0 s" in printed
