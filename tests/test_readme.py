"""The README's usage example runs as printed (from the repository root)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _usage_block(index: int = 0) -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Use", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) > index, "README's Use section lacks a python block"
    return str(blocks[index])


@pytest.mark.slow
def test_readme_usage_example_runs(monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {}
    exec(compile(_usage_block(), "README.md", "exec"), namespace)
    printed = capsys.readouterr().out
    assert "lock_in_place" in printed  # the paper preset's faults, then the detector's view
    assert "aileron" in printed
    assert namespace["terminated"] is False
    assert os.path.isdir("agents/policies/ppo_residual_ftpid")


def test_readme_conditions_example_runs() -> None:
    namespace: dict[str, object] = {}
    exec(compile(_usage_block(1), "README.md", "exec"), namespace)
    info = namespace["info"]
    assert isinstance(info, dict) and "elevator_healthy" in info["actuators"]
    assert namespace["vec"].num_envs == 3  # type: ignore[attr-defined]


@pytest.mark.slow
def test_readme_video_example_runs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The recording example, shortened to 1 s of flight, writes its mp4."""
    pytest.importorskip("moviepy", reason="the video extra is not installed")
    code = _usage_block(2)
    assert "duration=30.0" in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code.replace("duration=30.0", "duration=1.0"), "README.md", "exec"), {})
    video = tmp_path / "results" / "video" / "paper-lock-in-place-episode-0.mp4"
    assert video.is_file() and video.stat().st_size > 10_000
