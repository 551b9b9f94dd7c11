"""Shared test helpers: :func:`fly_episode` flies one episode and returns a :class:`Flight`.

Test modules import them by name (``from conftest import Flight, fly_episode``): pytest puts this
folder on ``sys.path`` (the default "prepend" import mode, ``tests/`` has no
``__init__.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from agents import PIDAutopilot
from agents.base import Controller

#: ``perturb(k, action, obs, info) -> action``: the action applied at step ``k`` (0-based)
#: in place of the controller's ``action``, from the observation and info it acted on.
Perturb = Callable[[int, np.ndarray, np.ndarray, dict[str, Any]], np.ndarray]


@dataclass
class Flight:
    """One episode as the env returned it: ``observations[0]`` and ``infos[0]`` come from
    ``reset``, entry ``k + 1`` from step ``k``; ``actions[k]`` is what step ``k`` applied."""

    observations: list[np.ndarray]
    infos: list[dict[str, Any]]
    actions: list[np.ndarray]
    rewards: list[float]
    terminated: bool
    truncated: bool

    @property
    def info(self) -> dict[str, Any]:
        """The last info."""
        return self.infos[-1]

    @property
    def time(self) -> float:
        """Flight time at the end (s)."""
        return float(self.info["time"])

    @property
    def steps(self) -> int:
        return len(self.actions)

    def true(self, name: str) -> np.ndarray:
        """``info["true_state"][name]`` after every step, (steps,)."""
        return np.array([i["true_state"][name] for i in self.infos[1:]])

    def assert_survived(self, duration: float | None = None) -> None:
        """Not terminated; and, with ``duration`` (s), flown to that time."""
        assert not self.terminated, (
            f"terminated at {self.time:.2f} s: {self.info['termination']}")
        if duration is not None:
            assert self.time == pytest.approx(duration, abs=1e-6)


def fly_episode(env: gym.Env[np.ndarray, np.ndarray], controller: Controller | None = None, *,
        seed: int | None = 0, steps: int | None = None,
        options: dict[str, Any] | None = None, perturb: Perturb | None = None) -> Flight:
    """Reset ``env`` (with ``seed`` and ``options``) and ``controller`` (default a
    :class:`~agents.pid.PIDAutopilot`, reset with the same seed), then step until the
    episode ends or ``steps`` steps are flown."""
    controller = controller or PIDAutopilot()
    obs, info = env.reset(seed=seed, options=options)
    controller.reset(seed=seed)
    flight = Flight([obs], [info], [], [], False, False)
    k = 0
    while steps is None or k < steps:
        action = controller.act(obs, info)
        if perturb is not None:
            action = perturb(k, np.array(action, dtype=np.float64), obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        flight.observations.append(obs)
        flight.infos.append(info)
        flight.actions.append(np.array(action, copy=True))
        flight.rewards.append(float(reward))
        k += 1
        if terminated or truncated:
            flight.terminated, flight.truncated = bool(terminated), bool(truncated)
            break
    return flight
