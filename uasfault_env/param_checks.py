"""The type rule for numbers in arguments and parameter dataclasses, and its error.

NumPy scalars are numbers like any other (``np.float32(0.01)``, ``np.int64(2)``); bools are
not numbers here. :func:`store_floats` applies the rule to a dataclass's fields and stores
them as Python floats. The modules of the airframe, servos, sensors, task and detector
parameters import this one, and with it their kernels' numba cache keys
(:mod:`uasfault_env._numba_cache`), so it is kept apart from :mod:`uasfault_env.validation`,
the checks of the environments' arguments, and small: an edit here recompiles them.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Iterable
from typing import Any, TypeGuard

import numpy as np


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type (a ``TypeError`` and, for older callers, a
    ``ValueError``)."""


def is_real(value: object) -> TypeGuard[numbers.Real]:
    """Whether ``value`` is a real number: Python or NumPy, not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def describe(value: object) -> str:
    """``value`` for an error message: its type, and its repr when short."""
    text = repr(value)
    name = type(value).__name__
    return f"{text} ({name})" if len(text) <= 60 else f"a {name}"


def store_floats(obj: Any, names: Iterable[str] | None = None) -> None:
    """Store the dataclass ``obj``'s fields ``names`` as Python floats (frozen dataclasses
    too): each a real number (:func:`is_real`) or a tuple of them, else an
    :class:`ArgumentTypeError` naming ``Class.field``. None: every field annotated
    ``float`` or ``tuple[float, float]``. Their ranges are the caller's to check."""
    cls = type(obj).__name__
    if names is None:
        names = [f.name for f in dataclasses.fields(obj)
                 if str(f.type) in ("float", "tuple[float, float]")]
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, tuple):
            if not all(is_real(v) for v in value):
                raise ArgumentTypeError(f"{cls}.{name} must be a tuple of numbers, got "
                                        f"{describe(value)}")
            object.__setattr__(obj, name, tuple(float(v) for v in value))
        elif is_real(value):
            object.__setattr__(obj, name, float(value))
        else:
            raise ArgumentTypeError(f"{cls}.{name} must be a number, got {describe(value)}")
