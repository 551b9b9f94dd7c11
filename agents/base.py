"""The controller protocol every agent and the evaluation harness use."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A controller: reset at each episode, then one action per observation."""

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state (integrators, filters) for a new episode."""

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Return the next normalised action for ``observation`` and the step's ``info``."""
        ...
