"""Trim: steady, wings-level, constant-airspeed flight of the plant.

A trim is *feasible* when the plant's equilibrium has its throttle in [0, 1], its elevator
within the travel of :class:`~uasfault_env.actuators.ActuatorParams` (``elevator_limit``,
+/-25 deg), its angle of attack within the airframe's ``alpha_range`` (-0.1..0.3 rad) and
its airspeed within the airframe's ``airspeed_range`` (15-50 m/s): the aerodynamic model's
validity box. :func:`trim` refuses other airspeeds with :class:`TrimError`, naming the
feasible range, which :func:`trim_range` computes from the same physics. For the default
Aerosonde in level flight at 200 m it is about 19.9 to 36.6 m/s: below it the elevator
would need more than its travel (-34.9 deg at 18 m/s), above it the throttle more than 1.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from uasfault_env.actuators import ActuatorParams
from uasfault_env.params import AerosondeParams
from uasfault_env.steady import ALPHA, ELEVATOR, THROTTLE, wings_level

#: Resolution of :func:`trim_range`'s search (m/s).
RANGE_RESOLUTION = 0.01


class TrimError(RuntimeError, ValueError):
    """No feasible trim (see the module docstring) at the requested airspeed.

    A ``RuntimeError`` (what :func:`trim` raised before) and a ``ValueError`` (a reference
    that cannot be flown is a bad argument)."""


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition.

    Attributes:
        state: the 13 plant states (12 rigid-body states, then shaft speed in rad/s).
        aileron, elevator: effective surface deflections (rad).
        throttle: throttle fraction in [0, 1].
        thrust: propeller thrust (N).
        alpha: angle of attack (rad).
        residual: largest absolute derivative of the dynamic states (u..r and shaft speed).
    """

    state: np.ndarray
    aileron: float
    elevator: float
    throttle: float
    thrust: float
    alpha: float
    residual: float


def _airframe_argument(who: str, airframe: AerosondeParams | None,
                       params: AerosondeParams | None) -> AerosondeParams | None:
    """``airframe``, or the deprecated ``params=`` spelling of it (with a
    ``DeprecationWarning``); ``TypeError`` when both are given."""
    if params is None:
        return airframe
    if airframe is not None:
        raise TypeError(f"{who}: give the airframe once, as airframe= (params= is its old "
                        f"name)")
    warnings.warn(f"{who}(params=...) is deprecated and will be removed in the next "
                  f"release: use {who}(airframe=...), as everywhere else",
                  DeprecationWarning, stacklevel=3)
    return params


def trim(airspeed: float = 27.5, altitude: float = 200.0, flight_path_angle: float = 0.0,
         airframe: AerosondeParams | None = None, heading: float = 0.0,
         actuators: ActuatorParams | None = None, *,
         params: AerosondeParams | None = None) -> TrimPoint:
    """Trim the plant for steady wings-level flight in still air.

    Solves for angle of attack, elevator, throttle and shaft speed
    (:func:`uasfault_env.steady.wings_level`: Newton's method with a central-difference
    Jacobian, a backtracking line search, throttle kept in [0, 1]) so that u', w', q' and
    omega' vanish; the symmetric airframe then has v' = p' = r' = 0 with zero aileron and
    sideslip.

    Args:
        airspeed: true airspeed (m/s).
        altitude: altitude above the ground/sea level (m).
        flight_path_angle: climb angle (rad), positive up.
        airframe: the airframe; the default Aerosonde when None.
        heading: initial heading psi (rad).
        actuators: the servos whose elevator travel bounds the trim (default
            :class:`ActuatorParams`, +/-25 deg).
        params: the old name of ``airframe`` (deprecated: a ``DeprecationWarning``;
            removed in the next release).

    Returns:
        The trim point. Raises :class:`TrimError` (a ``RuntimeError`` and a
        ``ValueError``) when no feasible trim exists at ``airspeed`` (module docstring);
        its message names the feasible airspeed range (:func:`trim_range`).
    """
    for name, value in (("airspeed", airspeed), ("altitude", altitude),
                        ("flight_path_angle", flight_path_angle), ("heading", heading)):
        if not math.isfinite(value):
            raise ValueError(f"trim: {name} must be finite, got {value}")
    if airspeed <= 0.0:
        raise ValueError(f"trim: airspeed must be > 0 m/s, got {airspeed}")
    if abs(flight_path_angle) >= 0.5:
        raise ValueError("trim: flight_path_angle must be within (-0.5, 0.5) rad")
    airframe = _airframe_argument("trim", airframe, params)
    airframe = AerosondeParams() if airframe is None else airframe
    servos = ActuatorParams() if actuators is None else actuators
    tp, problem = _solve(airspeed, altitude, flight_path_angle, airframe, heading, servos)
    if problem:
        lo, hi = _trim_range(altitude, flight_path_angle, airframe, servos)
        feasible = ("no airspeed trims" if lo is None
                    else f"the feasible airspeeds are {lo:.1f} to {hi:.1f} m/s")
        raise TrimError(
            f"trim: airspeed {airspeed} m/s cannot be trimmed at altitude {altitude} m, "
            f"flight path angle {flight_path_angle} rad: {problem}; at this altitude and "
            f"flight path angle {feasible} (throttle in [0, 1], elevator within +/-"
            f"{math.degrees(servos.elevator_limit):.1f} deg, alpha within "
            f"{airframe.alpha_range} rad, airspeed within {airframe.airspeed_range} m/s)")
    assert tp is not None
    return tp


def _solve(airspeed: float, altitude: float, flight_path_angle: float,
           airframe: AerosondeParams, heading: float,
           servos: ActuatorParams) -> tuple[TrimPoint | None, str]:
    """The trim and ``""``, or why it is not feasible (then the trim may be None)."""
    v, x, thrust, out = wings_level(airspeed, altitude, flight_path_angle, heading,
                                    airframe.kernel())
    alpha, elevator, throttle = v[ALPHA], v[ELEVATOR], v[THROTTLE]
    worst = float(np.max(np.abs(out[3:])))
    if worst > 1e-6 or not 0.0 <= throttle <= 1.0:
        return None, (f"no equilibrium with the throttle in [0, 1] (residual {worst:.2e}, "
                      f"throttle {throttle:.3f})")
    tp = TrimPoint(state=x, aileron=0.0, elevator=float(elevator), throttle=float(throttle),
                   thrust=thrust, alpha=float(alpha), residual=worst)
    lo, hi = airframe.airspeed_range
    if not lo <= airspeed <= hi:
        return tp, f"outside the airframe's airspeed_range {airframe.airspeed_range} m/s"
    if abs(tp.elevator) > servos.elevator_limit:
        return tp, (f"the elevator would need {math.degrees(tp.elevator):.1f} deg, beyond "
                    f"its travel of +/-{math.degrees(servos.elevator_limit):.1f} deg")
    a_lo, a_hi = airframe.alpha_range
    if not a_lo <= tp.alpha <= a_hi:
        return tp, (f"alpha would be {tp.alpha:.3f} rad, outside the airframe's "
                    f"alpha_range {airframe.alpha_range} rad")
    return tp, ""


def trim_range(altitude: float = 200.0, flight_path_angle: float = 0.0,
               airframe: AerosondeParams | None = None,
               actuators: ActuatorParams | None = None, *,
               params: AerosondeParams | None = None) -> tuple[float | None, float | None]:
    """The feasible airspeeds (m/s) of wings-level trim at ``altitude`` (m) and
    ``flight_path_angle`` (rad) of ``airframe`` (default the Aerosonde) within the travel
    of ``actuators``: ``(low, high)``, rounded inwards to 0.1 m/s, or ``(None, None)``
    when none is feasible (module docstring: throttle, elevator travel, alpha and
    airspeed limits). ``params`` is the old name of ``airframe`` (deprecated: a
    ``DeprecationWarning``; removed in the next release).

    Found by bisection (to :data:`RANGE_RESOLUTION`) from a feasible airspeed on both
    sides, so it assumes the feasible airspeeds form one interval (they do for the
    Aerosonde: the elevator and alpha bound it below, the throttle above). Cached.
    """
    airframe = _airframe_argument("trim_range", airframe, params)
    return _trim_range(altitude, flight_path_angle,
                       AerosondeParams() if airframe is None else airframe,
                       ActuatorParams() if actuators is None else actuators)


@functools.lru_cache(maxsize=32)
def _trim_range(altitude: float, flight_path_angle: float, airframe: AerosondeParams,
                servos: ActuatorParams) -> tuple[float | None, float | None]:
    """:func:`trim_range` on resolved arguments (cached)."""

    def ok(va: float) -> bool:
        return not _solve(va, altitude, flight_path_angle, airframe, 0.0, servos)[1]

    lo, hi = airframe.airspeed_range
    seed = next((va for va in (27.5, *np.linspace(lo, hi, 15)) if lo <= va <= hi and ok(va)),
                None)
    if seed is None:
        return None, None

    def edge(good: float, bad: float) -> float:
        if ok(bad):
            return bad
        while abs(bad - good) > RANGE_RESOLUTION:
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(mid) else (good, mid)
        return good

    low, high = edge(seed, lo), edge(seed, hi)
    return math.ceil(low * 10.0 - 1e-9) / 10.0, math.floor(high * 10.0 + 1e-9) / 10.0
