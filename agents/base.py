"""The controller protocol every agent and the evaluation harness use."""

from __future__ import annotations

from collections.abc import Mapping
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


@runtime_checkable
class BatchController(Protocol):
    """A controller's batched form for N environments of a vector env: row i of
    :meth:`act` is the single controller's action on environment i (``Controller.batch``
    builds one where a controller has it)."""

    num: int

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Start new episodes in the rows of ``mask`` ((N,) bool; all when None)."""

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The next normalised actions (N, A) for observations (N, D) and the vector
        env's ``info``."""
        ...
