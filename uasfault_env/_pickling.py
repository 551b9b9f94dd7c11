"""Copies (pickle, deepcopy) that keep NumPy views attached to the arrays they view.

Pickle and deepcopy copy an array that is a view as an array of its own: the link to the
array it views is lost, so after a copy writes to one no longer show in the other. An
object that keeps views as attributes (a packed buffer and named views of its parts, for
compiled kernels that take the buffer) would then fly on with frozen read-outs.

:func:`keep_views` registers classes whose instances may hold such views: a copy of one
records which attributes view which other attribute's array (offset, shape, strides) and
rebuilds those views on the copied arrays. It needs no knowledge of the class's layout, so
a view added later is kept too. Only views of arrays held by the same object are kept (a
view of another object's array is copied as an array, as before).
"""

from __future__ import annotations

import copyreg
from typing import Any

import numpy as np

#: (base attribute, byte offset, shape, strides, dtype) per view attribute.
ViewMap = dict[str, tuple[str, int, tuple[int, ...], tuple[int, ...], str]]


def _address(a: np.ndarray) -> int:
    address: int = a.__array_interface__["data"][0]
    return address


def array_views(state: dict[str, Any]) -> ViewMap:
    """The attributes of ``state`` that are views into another attribute's array (one that
    owns its memory, C-contiguous), with where they sit in it."""
    owners = {k: v for k, v in state.items() if isinstance(v, np.ndarray)
              and v.base is None and v.flags.c_contiguous and v.nbytes > 0}
    out: ViewMap = {}
    for key, v in state.items():
        if not isinstance(v, np.ndarray) or v.base is None or v.nbytes == 0:
            continue
        start = _address(v)
        for name, owner in owners.items():
            lo = _address(owner)
            if lo <= start < lo + owner.nbytes and np.shares_memory(v, owner):
                out[key] = (name, start - lo, v.shape, v.strides, v.dtype.str)
                break
    return out


def rebuild_views(obj: object, views: ViewMap) -> None:
    """Set ``obj``'s view attributes from ``views`` (:func:`array_views`) on its arrays."""
    for key, (name, offset, shape, strides, dtype) in views.items():
        owner = getattr(obj, name)
        setattr(obj, key, np.ndarray(shape, dtype=np.dtype(dtype), buffer=owner,
                                     offset=offset, strides=strides))


def _restore(cls: type[Any], state: dict[str, Any], views: ViewMap) -> object:
    obj = object.__new__(cls)
    obj.__dict__.update(state)
    rebuild_views(obj, views)
    return obj


def _reduce(obj: object) -> tuple[Any, ...]:
    state = dict(obj.__dict__)
    views = array_views(state)
    for key in views:
        del state[key]
    return _restore, (type(obj), state, views)


def keep_views(*classes: type) -> None:
    """Make pickle and deepcopy of instances of ``classes`` keep their array views (module
    docstring). The classes must keep their state in ``__dict__``, define no
    ``__reduce__``/``__getstate__`` of their own and hold no reference to themselves."""
    for cls in classes:
        copyreg.pickle(cls, _reduce)
