"""The fault gate: when a learned residual may act on top of its base controller.

A residual policy (:mod:`agents.residual`) with a gate acts only while the detector flags a
fault; in healthy flight the base flies alone, exactly. A :class:`FaultGate` can admit
fewer faults:

- ``kinds``: faults of some kinds (say ``("hard_over",)``, which the fault-tolerant PID
  cannot compensate). The gate opens while a flagged actuator's kind is one of them or not
  yet named, and shuts once the detector names another (a bias, a loss of effectiveness),
  which the base's reconfiguration handles.
- ``surfaces``: faults of some effective surfaces (say ``("aileron",)``: the residual acts
  through an aileron's faults and leaves an elevator's to the base).
- ``exclusive``: the gate also shuts while the detector flags a fault it does not admit,
  even beside one it does: a second fault left to the base hands the whole flight back to
  the base (say an elevator hard-over after an aileron's, where the base's
  reconfiguration flies with every surface at its stop and a residual can only undo it).

The gate reads the detector's flags from the end of the observation
(:data:`detectors.wrappers.DETECTOR_OBSERVATION`) and, with ``kinds``, the kinds the
detector names in ``info["detector"]["fault_kind"]``. In a policy's config it is the
``env`` entries ``gate``, ``gate_kinds``, ``gate_surfaces`` and ``gate_exclusive``
(:func:`gate_config`, :func:`gate_from_config`).

Example (the recommended shipped policy's gate; ``ResidualPIDAction(env, base="ftpid",
gate=gate)`` flies a residual under it)::

    >>> import numpy as np
    >>> from agents.gate import FLAG_COLUMNS, FaultGate
    >>> from detectors.wrappers import DETECTOR_OBSERVATION
    >>> gate = FaultGate(kinds=("hard_over", "lock_in_place"), surfaces=("aileron",),
    ...                  exclusive=True)
    >>> obs = np.zeros(12 + len(DETECTOR_OBSERVATION), dtype=np.float32)
    >>> obs[FLAG_COLUMNS[0]] = 1.0  # the detector flags the aileron
    >>> info = {"detector": {"fault_kind": {"aileron": "hard_over", "elevator": "none"}}}
    >>> bool(gate.open(obs, info))
    True
    >>> obs[FLAG_COLUMNS[1]] = 1.0  # ... and the elevator too: the FTPID flies alone
    >>> bool(gate.open(obs, info))
    False
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from detectors.decision import KIND_NAMES
from detectors.wrappers import ACTUATORS, DETECTOR_OBSERVATION
from uasfault_env.faults import FAULT_KINDS

#: The detector's two fault flags, as columns counted from the observation's end.
FLAG_COLUMNS = [DETECTOR_OBSERVATION.index(f"{s}_fault") - len(DETECTOR_OBSERVATION)
                for s in ACTUATORS]
#: The detector's kind of a flagged fault before it names one.
UNNAMED_KIND = KIND_NAMES[0]


def detector_flags(observation: np.ndarray) -> np.ndarray:
    """Whether the detector flags a fault (aileron or elevator) in an observation that
    ends with its entries (:data:`detectors.wrappers.DETECTOR_OBSERVATION`): a bool, or
    (N,) bools for (N, D) observations."""
    obs = np.asarray(observation)
    return np.asarray((obs[..., FLAG_COLUMNS] > 0.5).any(axis=-1))


def _names(names: object, allowed: tuple[str, ...], field: str,
           what: str) -> tuple[str, ...] | None:
    if names is None:
        return None
    if not (isinstance(names, (list, tuple)) and names and len(set(names)) == len(names)
            and all(isinstance(k, str) and k in allowed for k in names)):
        raise ValueError(f"FaultGate: {field} must be None or distinct {what} from "
                         f"{allowed}, got {names!r}")
    return tuple(names)


@dataclass(frozen=True)
class FaultGate:
    """Which flagged faults open the gate (module docstring).

    Attributes:
        kinds: fault kinds (names of :data:`uasfault_env.faults.FAULT_KINDS`) it opens
            for, besides a fault not yet named; None: any kind.
        surfaces: effective surfaces (``"aileron"``, ``"elevator"``) whose faults open it;
            None: both.
        exclusive: shut while a flagged fault is one it does not admit (needs ``kinds``
            or ``surfaces``, else every flagged fault is admitted).

    Raises:
        ValueError: on names outside those allowed, repeated or empty, or ``exclusive``
            that is not a bool or narrows nothing.
    """

    kinds: tuple[str, ...] | None = None
    surfaces: tuple[str, ...] | None = None
    exclusive: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "kinds", _names(self.kinds, FAULT_KINDS, "kinds",
                                                 "fault kinds"))
        object.__setattr__(self, "surfaces", _names(self.surfaces, ACTUATORS, "surfaces",
                                                    "effective surfaces"))
        if not isinstance(self.exclusive, bool):
            raise ValueError(f"FaultGate: exclusive must be True or False, got "
                             f"{self.exclusive!r}")
        if self.exclusive and self.kinds is None and self.surfaces is None:
            raise ValueError("FaultGate: exclusive shuts the gate on faults it does not "
                             "admit: give kinds or surfaces too")

    def open(self, observation: np.ndarray,
             info: Mapping[str, Any] | None = None) -> np.ndarray:
        """Whether the residual may act: a bool, or (N,) bools for (N, D) observations.

        Raises:
            ValueError: with ``kinds``, when ``info`` lacks the detector's ``fault_kind``.
        """
        if self.kinds is None and self.surfaces is None:
            return detector_flags(observation)
        flags = np.asarray(observation)[..., FLAG_COLUMNS] > 0.5
        admitted = [flags[..., j] & (self.surfaces is None or s in self.surfaces)
                    for j, s in enumerate(ACTUATORS)]
        if self.kinds is not None:
            named = (info or {}).get("detector", {}).get("fault_kind")
            if named is None:
                raise ValueError("FaultGate with kinds reads info['detector']['fault_kind']:"
                                 " pass the detector's info with the observation")
            allowed = (UNNAMED_KIND, *self.kinds)
            admitted = [a & np.isin(np.asarray(named[s]), allowed)
                        for a, s in zip(admitted, ACTUATORS, strict=True)]
        opened = np.logical_or.reduce(admitted)
        if self.exclusive:
            opened = opened & ~np.logical_or.reduce(
                [flags[..., j] & ~a for j, a in enumerate(admitted)])
        return np.asarray(opened)


def check_gate(gate: object, who: str) -> FaultGate | None:
    """``gate`` as a :class:`FaultGate` (True: the plain gate) or None (False, None: no
    gate); ``ValueError`` otherwise."""
    if gate is None or gate is False:
        return None
    if gate is True:
        return FaultGate()
    if isinstance(gate, FaultGate):
        return gate
    raise ValueError(f"{who}: gate must be True, False, None or a FaultGate, got {gate!r}")


def gate_config(gate: FaultGate | None) -> dict[str, Any]:
    """The config's ``env`` entries for ``gate`` (JSON-serialisable)."""
    if gate is None:
        return {"gate": False, "gate_kinds": None, "gate_surfaces": None,
                "gate_exclusive": False}
    return {"gate": True,
            "gate_kinds": None if gate.kinds is None else list(gate.kinds),
            "gate_surfaces": None if gate.surfaces is None else list(gate.surfaces),
            "gate_exclusive": gate.exclusive}


def gate_from_config(env: Mapping[str, Any], who: str) -> FaultGate | None:
    """The gate of a config's ``env`` entries (:func:`gate_config`; the narrowing entries
    may be absent, as in configs older than them).

    Raises:
        ValueError: naming ``who``, when ``gate`` is not a bool, a narrowing entry is set
            without ``gate``, or an entry is invalid (:class:`FaultGate`).
    """
    gate = env.get("gate", False)
    if not isinstance(gate, bool):
        raise ValueError(f"{who}: gate must be true or false, got {gate!r}")
    narrowing = {key: env.get(f"gate_{key}") for key in ("kinds", "surfaces", "exclusive")}
    if not gate:
        for key, value in narrowing.items():
            if value not in (None, False):
                raise ValueError(f"{who}: gate_{key} narrows the fault gate: set gate true "
                                 f"too")
        return None
    exclusive = narrowing["exclusive"]
    return named_gate(narrowing["kinds"], narrowing["surfaces"],
                      False if exclusive is None else exclusive,
                      {key: f"{who}: gate_{key}" for key in narrowing})


def named_gate(kinds: object, surfaces: object, exclusive: object,
               names: Mapping[str, str]) -> FaultGate:
    """``FaultGate(kinds, surfaces, exclusive)``; its ``ValueError`` starts with
    ``names[field]`` (a config entry's or a command-line flag's name) of the field at
    fault (``"kinds"``, ``"surfaces"`` or ``"exclusive"``)."""
    for field, value in (("kinds", kinds), ("surfaces", surfaces)):
        try:  # each alone first, so that the error names the one at fault
            FaultGate(**{field: value})  # type: ignore[arg-type]
        except ValueError as err:
            raise ValueError(f"{names[field]}: {err}") from None
    try:
        return FaultGate(kinds, surfaces, exclusive)  # type: ignore[arg-type]
    except ValueError as err:
        raise ValueError(f"{names['exclusive']}: {err}") from None
