"""Recording an episode with Gymnasium's ``RecordVideo`` (the ``video`` extra: moviepy)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

import uasfault_env  # noqa: F401  (registers the env)
from agents import PIDAutopilot

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("moviepy") is None,
    reason="moviepy is not installed (pip install -e '.[video]'): RecordVideo needs it")

DURATION = 2.0  # s of flight


@pytest.mark.slow
def test_record_video_writes_an_mp4_of_every_frame(tmp_path: Path) -> None:
    env = gym.make("UASFault-v0", render_mode="rgb_array", faults="paper-lock-in-place",
                   duration=DURATION)
    fps = round(1.0 / env.unwrapped.dt)  # type: ignore[attr-defined]
    folder = tmp_path / "video"  # RecordVideo warns when its folder already exists
    # Without fps=..., RecordVideo takes the env's render_fps: real time.
    env = RecordVideo(env, video_folder=str(folder), episode_trigger=lambda e: True)
    pilot = PIDAutopilot()
    obs, info = env.reset(seed=0)
    pilot.reset(seed=0)
    steps, done = 0, False
    while not done:
        obs, _, terminated, truncated, info = env.step(pilot.act(obs, info))
        steps += 1
        done = terminated or truncated
    env.close()
    assert steps == round(DURATION * fps) and not terminated
    videos = sorted(folder.glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    assert videos[0].stat().st_size > 10_000
    imageio = pytest.importorskip("imageio")
    reader = imageio.get_reader(videos[0])
    try:
        meta = reader.get_meta_data()
        frames = reader.count_frames()
        first = np.asarray(reader.get_data(0))
    finally:
        reader.close()
    assert meta["fps"] == fps
    assert frames == steps + 1  # the reset's frame, then one per step
    assert first.shape == (480, 640, 3)
    assert first.std() > 1.0  # a picture, not a blank frame
