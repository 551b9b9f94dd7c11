"""The environment's ``info``: one table of its keys, and the packed row they are read from.

Every step the single environment packs one aircraft's numbers into a float64 row in one
compiled call (:func:`uasfault_env.env.pack_rows`) and builds its ``info`` from it; the
vector environment packs all N rows the same way and reads columns. :func:`info_layout`
of the suite's channels is the one table both sides derive from: the order of ``info``'s
keys, which of them are packed (their offset and width in the row) and how each value is
read back (``dtype``):

* ``"float"``: the packed number itself (a Python float in the single env's info);
* ``"kind"``: a fault kind code, read as its name in :data:`FAULT_KIND_NAMES`;
* ``"sensor_kind"``: not packed: a channel's sensor-fault kind code, from the simulator's
  codes handed to the reader, read as its name in
  :data:`~uasfault_env.sensor_faults.SENSOR_FAULT_NAMES`;
* ``"reason"``: a termination code, read as its name in
  :data:`~uasfault_env.task.TERMINATION_REASONS`;
* ``"array"``: not packed (width 0): an array handed to the reader as it is
  (``measurement``, ``measurement_stamp``, ``measurement_time``,
  ``measurement_substeps``).

The packed row is the same whatever the suite: only the unpacked ``sensor_faults``, one
entry per channel, depends on the suite's channels (:data:`INFO_LAYOUT` is the
``"paper"`` suite's table).

The packing kernel writes each :class:`Segment` at its offset (the module constants below,
``STATE``, ``AIR``, ... are those offsets); :func:`row_reader` and :func:`read_batch` turn
rows back into ``info`` by the same table.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

from uasfault_env.actuators import CHANNELS
from uasfault_env.dynamics import STATE_NAMES
from uasfault_env.faults import FAULT_KINDS, PHYSICAL_SURFACES
from uasfault_env.references import REFERENCE_NAMES
from uasfault_env.sensor_faults import SENSOR_FAULT_NAMES
from uasfault_env.sensors import SENSOR_CHANNELS
from uasfault_env.task import REWARD_TERMS, TERMINATION_REASONS

#: Fault kind names by code (0 = no fault), as ``info["faults"]`` reports them.
FAULT_KIND_NAMES = ("none", *FAULT_KINDS)
DTYPES = ("float", "kind", "sensor_kind", "reason", "array")
#: The dtypes handed to the reader rather than packed in the row.
UNPACKED = ("array", "sensor_kind")
#: The unpacked arrays of the measurement segment, in ``info``'s order.
MEASUREMENT_ARRAYS = ("measurement", "measurement_stamp", "measurement_time",
                      "measurement_substeps")


class Segment(NamedTuple):
    """Consecutive ``info`` entries: ``keys`` of the dict ``info[group]`` (``group`` None:
    ``info``'s own keys), ``offset`` of the first in the packed row, each ``width`` 1
    (0 for arrays, which are not packed), read back as ``dtype`` (one of :data:`DTYPES`)."""

    name: str
    group: str | None
    keys: tuple[str, ...]
    dtype: str
    offset: int

    @property
    def width(self) -> int:
        """Numbers this segment takes in the packed row."""
        return 0 if self.dtype in UNPACKED else len(self.keys)

    @property
    def stop(self) -> int:
        """Offset one past this segment's last number."""
        return self.offset + self.width


def _layout(*specs: tuple[str, str | None, tuple[str, ...], str]) -> tuple[Segment, ...]:
    """Segments with offsets, packed in the order given."""
    out, offset = [], 0
    for name, group, keys, dtype in specs:
        if dtype not in DTYPES:
            raise ValueError(f"segment {name}: dtype must be one of {DTYPES}, got {dtype!r}")
        segment = Segment(name, group, keys, dtype, offset)
        out.append(segment)
        offset = segment.stop
    return tuple(out)


def info_layout(channels: tuple[str, ...]) -> tuple[Segment, ...]:
    """``info``'s keys in order for a suite of ``channels``: (segment name, group, keys,
    dtype) with offsets. The group's entries of consecutive segments form one dict."""
    return _layout(*_FIXED, ("sensor_faults", "sensor_faults", channels, "sensor_kind"))


_FIXED: tuple[tuple[str, str | None, tuple[str, ...], str], ...] = (
    ("time", None, ("time",), "float"),  # s
    ("state", "true_state", STATE_NAMES, "float"),  # the 12 plant states, SI and rad
    ("air", "true_state", ("airspeed", "alpha", "beta"), "float"),  # m/s, rad, rad
    ("measurement", None, MEASUREMENT_ARRAYS, "array"),
    ("position", "actuators", CHANNELS, "float"),  # rad, throttle fraction
    ("command", "actuators", tuple(f"{c}_cmd" for c in CHANNELS), "float"),
    # the effective aileron (left - right) / 2 and elevator (left + right) / 2
    ("effective", "actuators", ("aileron", "elevator", "aileron_cmd", "elevator_cmd"),
     "float"),
    ("healthy", "actuators", tuple(f"{s}_healthy" for s in PHYSICAL_SURFACES), "float"),
    ("effective_healthy", "actuators", ("aileron_healthy", "elevator_healthy"), "float"),
    ("faults", "faults", PHYSICAL_SURFACES, "kind"),
    ("terms", "reward_terms", REWARD_TERMS, "float"),
    ("references", "references", REFERENCE_NAMES, "float"),
    ("termination", None, ("termination",), "reason"),
)
#: The ``"paper"`` suite's table.
INFO_LAYOUT = info_layout(SENSOR_CHANNELS)
SEGMENTS: Mapping[str, Segment] = {s.name: s for s in INFO_LAYOUT}
# Offsets of the segments in the packed row (compile-time constants of the packing kernel).
TIME = SEGMENTS["time"].offset
STATE = SEGMENTS["state"].offset
AIR = SEGMENTS["air"].offset
POSITION = SEGMENTS["position"].offset
COMMAND = SEGMENTS["command"].offset
EFFECTIVE = SEGMENTS["effective"].offset
HEALTHY = SEGMENTS["healthy"].offset
EFFECTIVE_HEALTHY = SEGMENTS["effective_healthy"].offset
FAULTS = SEGMENTS["faults"].offset
TERMS = SEGMENTS["terms"].offset
REFERENCES = SEGMENTS["references"].offset
TERMINATION = SEGMENTS["termination"].offset
#: Numbers in a packed row (whatever the suite).
ROW_WIDTH = SEGMENTS["termination"].stop
_KIND_ARRAY = np.array(FAULT_KIND_NAMES, dtype=object)
_SENSOR_KIND_ARRAY = np.array(SENSOR_FAULT_NAMES, dtype=object)
_REASON_ARRAY = np.array(TERMINATION_REASONS, dtype=object)


Entries = list[tuple[str | None, list[tuple[str, Segment, int]]]]


@functools.lru_cache(maxsize=16)
def _entries(channels: tuple[str, ...]) -> Entries:
    """(group, [(key, segment, offset of the key)]) in ``info``'s order (an unpacked
    segment's keys: their index in the segment)."""
    out: Entries = []
    for s in info_layout(channels):
        items = [(k, s, s.offset + j if s.width else j) for j, k in enumerate(s.keys)]
        if s.group is not None and out and out[-1][0] == s.group:
            out[-1][1].extend(items)
        elif s.group is not None:
            out.append((s.group, items))
        else:
            out.extend((None, [item]) for item in items)
    return out


@functools.lru_cache(maxsize=16)
def row_reader(channels: tuple[str, ...] = SENSOR_CHANNELS) -> Callable[..., dict[str, Any]]:
    """A function ``read(values, measurement, measurement_stamp, measurement_time,
    measurement_substeps, sensor_kinds)`` making one environment's ``info`` from a packed
    row as a list of floats (``row.tolist()``), the measurement arrays (taken as they are)
    and each channel's sensor-fault kind code (a list of ints), for a suite of
    ``channels``.

    Its source is written from :func:`info_layout`: the row unpacked into locals, then one
    dict display (three times faster to build than ``dict(zip(...))``, which matters on
    the single environment's step).
    """
    def value(key: str, segment: Segment, offset: int) -> str:
        if segment.dtype == "array":
            return key
        if segment.dtype == "kind":
            return f"_kinds[int(v{offset})]"
        if segment.dtype == "sensor_kind":
            return f"_sensor_kinds[s{offset}]"
        if segment.dtype == "reason":
            return f"_reasons[int(v{offset})]"
        return f"v{offset}"

    parts = []
    for group, items in _entries(channels):
        if group is None:
            key, segment, offset = items[0]
            parts.append(f"{key!r}: {value(key, segment, offset)}")
        else:
            inner = ", ".join(f"{k!r}: {value(k, s, o)}" for k, s, o in items)
            parts.append(f"{group!r}: {{{inner}}}")
    unpack = ", ".join(f"v{j}" for j in range(ROW_WIDTH))
    codes = ", ".join(f"s{j}" for j in range(len(channels)))
    source = (f"def read(values, {', '.join(MEASUREMENT_ARRAYS)}, sensor_kinds):\n"
              f"    ({unpack},) = values\n"
              f"    ({codes},) = sensor_kinds\n"
              f"    return {{{', '.join(parts)}}}\n")
    namespace: dict[str, Any] = {"_kinds": FAULT_KIND_NAMES, "_reasons": TERMINATION_REASONS,
                                 "_sensor_kinds": SENSOR_FAULT_NAMES}
    exec(compile(source, f"<{__name__}.row_reader>", "exec"), namespace)
    read: Callable[..., dict[str, Any]] = namespace["read"]
    return read


def read_batch(rows: np.ndarray, arrays: Mapping[str, np.ndarray], sensor_kinds: np.ndarray,
               channels: tuple[str, ...] = SENSOR_CHANNELS) -> dict[str, Any]:
    """N environments' ``info`` from (N, :data:`ROW_WIDTH`) packed rows, the measurement
    ``arrays`` (taken as given) and the (N, C) sensor-fault kind codes: every number an
    (N,) float64 array (names object arrays of str); the same keys in the same order as
    :func:`row_reader`'s."""
    columns = rows.T.copy()  # each key's (N,) values contiguous

    def value(key: str, segment: Segment, offset: int) -> Any:
        if segment.dtype == "array":
            return arrays[key]
        if segment.dtype == "kind":
            return _KIND_ARRAY[columns[offset].astype(np.int64)]
        if segment.dtype == "sensor_kind":
            return _SENSOR_KIND_ARRAY[sensor_kinds[:, offset]]
        if segment.dtype == "reason":
            return _REASON_ARRAY[columns[offset].astype(np.int64)]
        return columns[offset]

    out: dict[str, Any] = {}
    for group, items in _entries(channels):
        if group is None:
            key, segment, offset = items[0]
            out[key] = value(key, segment, offset)
        else:
            out[group] = {k: value(k, s, o) for k, s, o in items}
    return out

