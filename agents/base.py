"""The controller protocol every agent and the evaluation harness use, and the batched form.

A :class:`Controller` flies one environment; its batched form, a :class:`BatchController`
built by ``controller.batch(num)``, flies N environments of a vector env, row i as the
single controller would on environment i. Both are reset the same way: ``reset(seed=...)``
(the batched form also takes a mask of the rows to reset, and a seed per row).
``batch`` is a :class:`batch_method`: on an instance it batches that controller, on the
class it batches one built with the class's defaults (``PIDAutopilot.batch(64)`` is
``PIDAutopilot().batch(64)``; keywords go to the constructor).
"""

from __future__ import annotations

import functools
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, Protocol, TypeVar, overload, runtime_checkable

import numpy as np

#: A ``reset`` seed of a batched controller: None, one for every row, or one per row.
BatchSeed = int | Sequence[int | None] | None

_B = TypeVar("_B", covariant=True)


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

    def reset(self, mask: np.ndarray | None = None, *, seed: BatchSeed = None) -> None:
        """Start new episodes in the rows of ``mask`` ((N,) bool; all when None).
        ``seed`` is accepted as the single controller's is (an int, or one per row as the
        vector env's ``reset`` takes them); a controller that draws nothing ignores it."""

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The next normalised actions (N, A) for observations (N, D) and the vector
        env's ``info``."""
        ...


def reset_rows(mask: object, num: int, who: str) -> slice | np.ndarray:
    """The rows a batched controller's ``reset(mask)`` resets: all (a slice) for None,
    else ``mask`` as an (N,) bool array; ``ValueError`` naming ``who`` otherwise."""
    if mask is None:
        return slice(None)
    rows = np.asarray(mask)
    if rows.shape != (num,) or rows.dtype != np.bool_:
        raise ValueError(f"{who}.reset: mask must be None or a bool array of shape ({num},), "
                         f"got {mask!r}; a seed goes by keyword, reset(seed=...)")
    return rows


def _is_seed(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def check_batch_seed(seed: object, num: int, who: str) -> None:
    """``ValueError`` naming ``who`` unless ``seed`` is None, an int or N ints or None."""
    if seed is None or _is_seed(seed):
        return
    if (isinstance(seed, Sequence) and not isinstance(seed, str) and len(seed) == num
            and all(s is None or _is_seed(s) for s in seed)):
        return
    raise ValueError(f"{who}.reset: seed must be None, an int or a list of {num} ints "
                     f"(or None), got {seed!r}")


class batch_method(Generic[_B]):
    """A ``batch(num)`` method that works on the class as on an instance.

    ``controller.batch(num)`` calls the method on that controller; ``Class.batch(num,
    **kwargs)`` calls it on ``Class(**kwargs)``, a controller with the class's defaults,
    so that a batched controller is built as a single one is. ``from_class``, when given,
    replaces that class call (for a controller that cannot be built from defaults, to
    raise an error saying how to build it).
    """

    def __init__(self, build: Callable[[Any, int], _B],
                 from_class: Callable[..., _B] | None = None) -> None:
        self._build = build
        self._from_class = from_class
        self.__doc__ = build.__doc__
        self.__name__ = getattr(build, "__name__", "batch")
        self.__wrapped__ = build

    @overload
    def __get__(self, obj: None, owner: type[Any]) -> Callable[..., _B]: ...

    @overload
    def __get__(self, obj: object, owner: type[Any] | None = None) -> Callable[[int], _B]: ...

    def __get__(self, obj: object, owner: type[Any] | None = None) -> Callable[..., _B]:
        if obj is not None:
            return types.MethodType(self._build, obj)
        cls = owner

        def from_class(num: int, **kwargs: Any) -> _B:
            if self._from_class is not None:
                return self._from_class(cls, num, **kwargs)
            assert cls is not None
            return self._build(cls(**kwargs), num)

        functools.update_wrapper(from_class, self._build)
        return from_class
