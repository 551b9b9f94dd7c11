"""Checks of the environments' and wrappers' constructor arguments, in one place.

Every check raises an error that names the field and says what is allowed. A wrong *type*
raises :class:`~uasfault_env.param_checks.ArgumentTypeError`, which is both a ``TypeError``
and a ``ValueError`` (so that callers catching the ``ValueError`` these checks raised
before keep working); a value of the right type out of range raises ``ValueError``. NumPy
scalars are numbers like any other (``np.float32(0.01)``, ``np.int64(2)``); bools are not
numbers here (:mod:`uasfault_env.param_checks`, which also checks the parameter
dataclasses).

No compiled kernels live here, so an edit does not invalidate numba's cache of the
kernels (only of the modules that import this one).
"""

from __future__ import annotations

import math
import numbers
from typing import Any, TypeVar

import numpy as np

from uasfault_env.param_checks import ArgumentTypeError, describe, is_real

__all__ = ["ArgumentTypeError", "check_actions", "check_bool", "check_choice", "check_int",
           "check_optional", "check_real"]

T = TypeVar("T")


def check_real(value: object, field: str, *, low: float | None = None,
               high: float | None = None, low_open: bool = True, unit: str = "") -> float:
    """``value`` as a float: a finite real number (Python or NumPy, not bool) in the
    interval given by ``low`` and ``high`` (``low`` excluded when ``low_open``, ``high``
    included); else an error naming ``field``."""
    lo = "" if low is None else f"{'(' if low_open else '['}{low:g}"
    hi = "" if high is None else f"{high:g}]"
    where = (f" in {lo or '(-inf'}, {hi or 'inf)'}" if low is not None or high is not None
             else "")
    want = f"{field} must be a finite number{where}{' ' + unit if unit else ''}"
    if not is_real(value):
        raise ArgumentTypeError(f"{want}, got {describe(value)}")
    x = float(value)
    if not math.isfinite(x) or (low is not None and (x <= low if low_open else x < low)) \
            or (high is not None and x > high):
        raise ValueError(f"{want}, got {value!r}")
    return x


def check_int(value: object, field: str, *, low: int = 1) -> int:
    """``value`` as an int: an integer (Python or NumPy, not bool) >= ``low``."""
    want = f"{field} must be an integer >= {low}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ArgumentTypeError(f"{want}, got {describe(value)}")
    if int(value) < low:
        raise ValueError(f"{want}, got {value!r}")
    return int(value)


def check_bool(value: object, field: str) -> bool:
    """``value`` as a bool: True or False (or a NumPy bool), nothing else."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"{field} must be True or False, got {describe(value)}")
    return bool(value)


def check_optional(value: T | None, cls: type[T], field: str, default: str) -> T | None:
    """``value`` unless it is neither None nor a ``cls`` (an error naming ``field``, the
    class and what None means, ``default``). An empty dict or other falsy stand-in is
    refused like any other wrong type: it does not mean the default."""
    if value is not None and not isinstance(value, cls):
        article = "an" if cls.__name__[0] in "AEIOU" else "a"
        raise ArgumentTypeError(f"{field} must be {article} {cls.__name__} or None "
                                f"({default}), got {describe(value)}")
    return value


def check_choice(value: object, field: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{field} must be one of {choices}, got {describe(value)}")
    if value not in choices:
        raise ValueError(f"{field} must be one of {choices}, got {value!r}")
    return value


def check_actions(actions: object, shape: tuple[int, ...], mode: str) -> np.ndarray:
    """``actions`` as float64 of exactly ``shape``: numbers (int, unsigned or float
    arrays or lists), not strings, bools or objects; else ``ValueError`` (wrong shape) or
    :class:`ArgumentTypeError` (not numbers).

    (NaN and inf are refused by :meth:`uasfault_env.env.FlightBatch.apply`.)
    """
    raw: Any = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
    if raw.dtype.kind not in "iuf":
        raise ArgumentTypeError(f"action must be an array of numbers ({mode} mode, shape "
                                f"{shape}), got dtype {raw.dtype}")
    a = np.asarray(raw, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} ({mode} mode), got {a.shape}")
    return a
