"""Fault-tolerant PID: the cruise autopilot reconfigured from the fault detector's outputs.

:class:`FaultTolerantPID` flies the loops of :class:`~agents.pid.PIDAutopilot` and, every
step, reads ``info["detector"]`` of :class:`detectors.wrappers.UKFBankObservation` (fault
flags, kinds and the UKF's estimates of the effective aileron and elevator). Per effective
surface it reconfigures as follows.

=========================  =================================================================
detector says              reconfiguration
=========================  =================================================================
no fault                   the PID autopilot, unchanged
``bias``                   the estimated bias (UKF estimate - healthy-servo replica,
                           low-pass filtered) is fed forward: the command is the loop's
                           demand minus the bias
``loss_of_effectiveness``  the command is divided by the estimated effectiveness
                           (least-squares slope of estimate on healthy replica, >= 0.3)
``lock_in_place``,         the surface is *lost*. Its estimated position is trim that the
``hard_over``,             other effectors work around (below); the elevator's loop
``floating``               integrator is frozen so that it does not wind up meanwhile
=========================  =================================================================

**Elevator lost or short of authority** (effective elevator lost, or in ``"surfaces"`` mode
the healthy side saturating): pitch authority moves to the throttle. With the elevator
fixed, the pitch-moment balance fixes the angle of attack, so the airspeed settles where
the stuck elevator trims the aircraft (about 31 m/s at 0 deg, 36 m/s at +4 deg, 22 m/s at
-17 deg), and the throttle sets the flight-path angle: a PID on altitude (with climb-rate
damping from the air data, ``h' = Va (cos a cos b sin t - (sin b sin f + sin a cos b cos f)
cos t)``) drives the throttle, and the airspeed reference is given up; the throttle also
damps the phugoid on the airspeed's departure from its 10 s low-pass. The thrust line,
0.09 m above the CG on the Aerosonde, gives the throttle a nose-down pitch moment as well,
which these loops absorb. Measured (effective elevator locked from 10 s, seed 0; the PID,
holding 27.5 m/s on the throttle, dives into the ground): locked at 0 / +2 / +4 deg, PID
ground at 79.7 / 63.6 / 49.9 s; FTPID flies 100 s, lowest 6.5 / 28.7 / 48.9 m below the
reference (+4 deg trims at 36 m/s with the throttle at 0.98: no margin to climb back).

**Unloading bank** (while the throttle holds the altitude). An elevator stuck nose up of
the cruise's trim holds a higher angle of attack: at the cruise's airspeed the wing then
lifts more than the weight (nearly twice at the -25 deg stop, which trims only at 19.8
m/s), the aircraft zooms, and the throttle cannot stop it; the climb bleeds the airspeed
below the envelope's 15 m/s within 4 s. The roll command then gets a bank of
``unload_gain`` rad per rad of flight-path angle above ``unload_gamma`` (from the climb
rate above; limited to ``max_unload_bank``), on the side the aircraft banks when it
starts: the excess lift turns the aircraft instead of lifting it, the airspeed decays to
where the stuck elevator trims level flight, the climb stops and the wings come level.
Measured (both elevator sides hard over to -25 deg from 10 s, seed 0, in either action
mode; ``tests/test_ftpid.py``): without the bank the airspeed leaves the envelope at 13.5
s; with it the FTPID flies 100 s, banked up to 53 deg, lowest airspeed 17.0 m/s, ending
wings level at 19.9 m/s. On the
``validation`` suite (2026-12-22) the bank saves 2 of its 3 recoverable scenarios of this
family (the third keeps 10 % of aileron effectiveness: no roll authority), 76 of 81
recoverable against 74, at a paired tracking cost of +0.001 on the 80 both survive (gain 3
with the bank from 3, 5 or 8 deg and gain 5 from 5 or 8 deg saved the same two, gain 2 one;
8 deg cost the least).

**Aileron lost** (effective aileron, or both sides): there is no other roll effector in
this plant (no rudder; the elevator enters the aerodynamics only as the effective
elevator). The roll loop integrates on (its anti-windup stops it at the travel limit): a
verdict of "lost" can be wrong for the aileron's loop (a hard-over of one side looks like
floating while it runs, and the other side still rolls the aircraft; holding the
integrator then lost a scenario the fault-blind PID survives). The controller can back
off the pitch command to ``backoff_pitch`` above the take-over pitch, stopping the
altitude integrator, to accept altitude loss rather than pull in a bank.
Measured (effective aileron locked at +2 deg from 10 s, permanent, seed 0): nothing saves
the aircraft; it spirals in, the PID at 34.0 s, the FTPID at 34.0 s without the pitch
back-off and at 32.1 s / 31.5 s with it limited to 5 / 2 deg; so the default is no pitch
back-off. Under ``paper-lock-in-place`` (10 s aileron locks) both fly on.

**Reallocation in ``"surfaces"`` mode.** The detector estimates only effective
deflections, so the failed *side* is inferred: while a surface is flagged lost and its
side is unknown, the controller adds a probe ``d`` (square wave of ``probe_amplitude``
and ``probe_period``, for ``probe_window``) on the surface pair's *null* channel, which
has no aerodynamic effect in this plant: common-mode aileron ``(left + right)/2`` and
differential elevator ``(left - right)/2``. A healthy pair keeps its effective
deflection; with the left side stuck the effective estimate moves by ``-d/2`` (less the
loop's reaction), with the right side stuck by ``+d/2``, with both stuck not at all. The
statistic ``k = 2 slope(estimate on d) - slope(healthy replica on d)`` (least squares,
mean and linear trend removed) cancels the closed loop's reaction: ``k`` is about -1 for
a stuck left side, +1 for the right and 0 for both. The stuck side's position is then
``2 * estimate - healthy side`` (aileron: ``left - right = 2 a``) from a replica of the
healthy side's servo, updated every step (so a floating side is tracked too), and the
healthy side alone is commanded to produce the demanded effective deflection.

What reallocation can and cannot do in this plant: the aerodynamics (:mod:`uasfault_env.
aerodynamics`) see only the effective aileron and elevator, so a healthy side can restore
the loop gain and the trim of its pair, but never more authority than its own travel:
with one side stuck at ``s`` the pair's effective range is ``[(s - limit)/2,
(s + limit)/2]`` (elevator; aileron likewise with the sign). A fault-blind controller that
saturates both sides reaches the same range, at half the loop gain. Differential elevator
is *not* a roll effector here, and common-mode aileron is not a pitch effector; no
cross-axis reallocation exists. In ``"effective"`` mode there is no side to reallocate to.

The detector's residual compares the estimate with a healthy-servo replica driven by the
commands, so the controller never commands a lost surface to its stuck position (that would
hide the fault and make the flag clear); the lost surface keeps receiving the loop's demand,
and when the fault ends the surface follows it again, the flag clears and the controller
returns to the nominal loops bumplessly (integrators re-initialised at the current trim).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from agents.base import BatchSeed, batch_method, reset_rows
from agents.pid import BatchPIDAutopilot, PIDAutopilot, PIDGains, clip
from uasfault_env.actuators import ActuatorParams
from uasfault_env.param_checks import store_floats
from uasfault_env.portable_linalg import lstsq
from uasfault_env.sensors import SensorSpec

#: Detector kinds after which a surface no longer follows its command.
LOST_KINDS = ("lock_in_place", "hard_over", "floating")
SURFACES = ("aileron", "elevator")
SIDES = ("left", "right", "both")
_DEG = math.pi / 180.0


class MissingDetectorError(ValueError):
    """The controller was given an ``info`` without the detector's ``"detector"`` entry."""


def detector_outputs(info: object, who: str, wrap: str) -> Mapping[str, Any]:
    """``info["detector"]``, or :class:`MissingDetectorError` saying that ``who`` needs
    it and what to ``wrap``."""
    det = info.get("detector") if isinstance(info, Mapping) else None
    if not isinstance(det, Mapping) or "fault" not in det:
        raise MissingDetectorError(f"{who} needs the fault detector's outputs in "
                                   f"info['detector']: wrap {wrap}")
    return det


def unload_bank(climb: float, va: float, params: FTParams) -> float:
    """The unloading bank's size (rad, >= 0) at a ``climb`` rate (m/s) and airspeed ``va``
    (m/s): ``unload_gain`` per rad of flight-path angle above ``unload_gamma``, limited."""
    gamma = math.asin(clip(climb / va, -1.0, 1.0)) if va > 0.0 else 0.0
    return clip(params.unload_gain * (gamma - params.unload_gamma), 0.0,
                params.max_unload_bank)


@dataclass(frozen=True)
class FTParams:
    """Reconfiguration settings of :class:`FaultTolerantPID` (SI units, rad; our design)."""

    # Altitude -> throttle, when the elevator is lost or short of authority.
    kp_altitude_throttle: float = 0.03  #: throttle per m
    ki_altitude_throttle: float = 0.003  #: throttle per m s
    kd_altitude_throttle: float = 0.15  #: throttle per m/s of climb rate
    #: throttle per m/s of airspeed above its low-pass (phugoid damping)
    kv_airspeed_throttle: float = 0.15
    airspeed_tau: float = 10.0  #: s, low-pass on the airspeed for the phugoid damping
    # Unloading bank, when the elevator is lost or short of authority (0 gain: none).
    unload_gain: float = 3.0  #: rad of bank per rad of flight-path angle above unload_gamma
    unload_gamma: float = 8.0 * _DEG  #: rad, the flight-path angle the bank starts above
    max_unload_bank: float = 60.0 * _DEG  #: rad, the bank's limit
    # Back-off when the aileron is lost.
    #: rad, largest pitch command above the take-over pitch while roll is lost (15 deg, the
    #: nominal limit, i.e. no back-off: smaller values measured no better, see module docs)
    backoff_pitch: float = 15.0 * _DEG
    # Estimates.
    estimate_tau: float = 0.3  #: s, low-pass time constant on bias and stuck positions
    min_effectiveness: float = 0.3  #: floor of the effectiveness estimate
    # Side identification (surfaces mode).
    probe_amplitude: float = 2.0 * _DEG  #: rad, null-channel probe on each side
    probe_period: float = 0.5  #: s, square-wave period
    probe_window: float = 2.0  #: s of probing before the side is decided
    side_slope: float = 0.5  #: |side statistic| above which a side is named (else both)
    #: Fraction of the travel beyond which the healthy side counts as saturated.
    saturation_fraction: float = 0.98

    def __post_init__(self) -> None:
        store_floats(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"FTParams.{f.name} must be a finite number >= 0, "
                                 f"got {value!r}")
        if not 0.0 < self.min_effectiveness <= 1.0:
            raise ValueError("FTParams.min_effectiveness must be in (0, 1], "
                             f"got {self.min_effectiveness!r}")
        if self.probe_period <= 0.0 or self.probe_window < self.probe_period:
            raise ValueError("FTParams.probe_period must be > 0 s and probe_window >= "
                             f"probe_period, got {self.probe_period!r}, "
                             f"{self.probe_window!r}")


class _Surface:
    """What the controller believes about one effective surface (aileron or elevator)."""

    def __init__(self) -> None:
        self.mode = "healthy"  # "healthy" | "bias" | "loe" | "lost"
        self.hat = 0.0  # filtered effective estimate (rad)
        self.bias = 0.0  # filtered estimate - healthy (rad)
        self.shh = self.sh = 0.0  # effectiveness regression sums (forgetting)
        self.effectiveness = 1.0
        self.side: str | None = None  # "left" | "right" | "both" once identified
        self.stuck = 0.0  # stuck side's position (rad), surfaces mode
        self.probe_t = 0.0  # s of probing so far
        self.probe: list[tuple[float, float, float]] = []  # (probe, estimate, healthy)
        self.side_statistic = math.nan  # see FaultTolerantPID._identify_side
        self.short = 0.0  # s the allocation has been saturated


class FaultTolerantPID(PIDAutopilot):
    """Cruise autopilot that reconfigures from ``info["detector"]`` (see the module docs).

    The environment must be wrapped in :class:`detectors.wrappers.UKFBankObservation`;
    :meth:`act` raises :class:`MissingDetectorError` otherwise.

    Args:
        gains: the nominal loops (default: the tuned ``"default"`` PID preset).
        action_mode: the environment's action mode, ``"effective"`` or ``"surfaces"``.
        params: reconfiguration settings.
        actuators: the environment's servo parameters (for the per-side servo replica).
        dt: the controller's period (s), the environment's ``env.unwrapped.dt``; None keeps
            ``gains.dt`` (0.01 s by default). Checked as :class:`~agents.pid.PIDAutopilot`
            checks it.
        sensors: the environment's sensor suite, as :class:`~agents.pid.PIDAutopilot`
            reads it (the climb rate from the air data with vanes, else from the GNSS).

    Attributes (read after :meth:`act`, for logging): ``status`` maps each surface to its
    mode (``"healthy"``, ``"bias"``, ``"loe"``, ``"lost"``) and, when known, failed side;
    ``throttle_for_altitude`` says whether the throttle holds the altitude;
    ``unload_bank`` is the bank (rad, positive right) added to the roll command.

    Example:
        >>> import gymnasium as gym, uasfault_env
        >>> from detectors.wrappers import UKFBankObservation
        >>> env = UKFBankObservation(gym.make("UASFault-v0", faults="none"))
        >>> pilot = FaultTolerantPID()
        >>> obs, info = env.reset(seed=0); pilot.reset()
        >>> obs, *_ = env.step(pilot.act(obs, info))
        >>> pilot.status["elevator"]
        ('healthy', None)
    """

    def __init__(self, gains: PIDGains | None = None, action_mode: str = "effective",
                 params: FTParams | None = None,
                 actuators: ActuatorParams | None = None, dt: float | None = None,
                 sensors: SensorSpec = None) -> None:
        self.params = params or FTParams()
        self.actuators = actuators or ActuatorParams()
        act = self.actuators
        super().__init__(gains, action_mode=action_mode, aileron_limit=act.aileron_limit,
                         elevator_limit=act.elevator_limit, dt=dt, sensors=sensors)
        if self.gains.longitudinal != "altitude" or self.gains.lateral == "paper":
            raise ValueError("FaultTolerantPID reconfigures the altitude/airspeed and roll "
                             "loops; the 'paper' loop structure is not supported")
        self.reader.require(type(self).__name__, climb=True)

    @classmethod
    def from_env(cls, env: Any, gains: PIDGains | None = None, **kwargs: Any) -> Any:
        """A controller for ``env`` (possibly wrapped): its action mode, control step,
        servos and sensor suite, with ``gains`` and the other keywords."""
        base = env.unwrapped
        settings = {"action_mode": base.action_mode, "dt": base.dt,
                    "actuators": base.actuator_params, "sensors": base.sensors}
        return cls(gains, **{**settings, **kwargs})

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._s = {name: _Surface() for name in SURFACES}
        self.throttle_for_altitude = False
        self._i_throttle = 0.0
        self._va_lp = 0.0
        self.unload_bank = 0.0  # rad, the bank added to the roll command
        self._unload_side = 0.0  # +1 right, -1 left while unloading, else 0
        self._servo = np.zeros(4)  # per-side servo replica (rad)
        self._prev_cmd = np.zeros(4)  # last per-side commands (rad)
        self._t = 0.0

    @batch_method
    def batch(self, num: int) -> BatchFaultTolerantPID:
        """This controller's batched form for ``num`` environments (fresh beliefs and
        loops): row i of its actions equals this controller's on environment i. On the
        class, ``FaultTolerantPID.batch(num, **kwargs)`` is
        ``FaultTolerantPID(**kwargs).batch(num)`` (:class:`~agents.base.batch_method`).

        Raises:
            ValueError: unless the action mode is ``"effective"`` (the side identification
                of ``"surfaces"`` mode has no batched form) and the loops the default.
        """
        return BatchFaultTolerantPID(num, self.gains, self.params, self.actuators,
                                     self.action_mode, sensors=self.sensors)

    @property
    def status(self) -> dict[str, tuple[str, str | None]]:
        """Each surface's reconfiguration mode and identified failed side."""
        return {name: (s.mode, s.side) for name, s in self._s.items()}

    # --- protocol -------------------------------------------------------------------
    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The next normalised action, reconfigured from ``info["detector"]``."""
        det = detector_outputs(info, "FaultTolerantPID", "the environment in "
                               "detectors.wrappers.UKFBankObservation, e.g. "
                               "UKFBankObservation(gym.make('UASFault-v0', ...))")
        if not self._period_checked:
            self.check_period(info)
        obs = self._check(observation)
        if not self._started:
            self._start(obs)
            self._init_replica(obs)
        self._t += self.gains.dt
        self._update_beliefs(det)
        aileron, elevator, throttle = self._reconfigured_commands(obs)
        action = self._allocate_tolerant(aileron, elevator, throttle)
        self._advance_replica(action)
        return action

    # --- beliefs ----------------------------------------------------------------------
    def _update_beliefs(self, det: Mapping[str, Any]) -> None:
        p, dt = self.params, self.gains.dt
        a = dt / (p.estimate_tau + dt)
        for name, s in self._s.items():
            hat = float(det["delta_calibrated"][name])
            healthy = float(det["healthy"][name])
            kind = det["fault_kind"][name] if det["fault"][name] else "none"
            mode = ("lost" if kind in LOST_KINDS else "bias" if kind == "bias"
                    else "loe" if kind == "loss_of_effectiveness" else "healthy")
            if s.mode == "lost" and det["fault"][name]:
                # Latched while flagged: a saturated or still surface can look like a
                # bias to the classifier, but it does not follow its command.
                mode = "lost"
            if mode != s.mode:
                if s.mode == "lost" or mode == "healthy":
                    self._recover(name)
                if mode == "lost" and s.mode != "lost":
                    s.side, s.probe_t, s.probe = None, 0.0, []
                    s.hat = hat
                s.mode = mode
            s.hat += a * (hat - s.hat)
            if mode == "bias":
                s.bias += a * ((hat - healthy) - s.bias)
            else:
                s.bias = 0.0
            if mode == "loe":
                s.shh = (1 - a) * s.shh + a * hat * healthy
                s.sh = (1 - a) * s.sh + a * healthy * healthy
                if s.sh > (1.0 * _DEG) ** 2:
                    s.effectiveness = clip(s.shh / s.sh, p.min_effectiveness, 1.0)
            else:
                s.shh = s.sh = 0.0
                s.effectiveness = 1.0
            if mode == "lost" and self.action_mode == "surfaces":
                self._identify_side(name, s, hat, healthy)

    def _identify_side(self, name: str, s: _Surface, hat: float, healthy: float) -> None:
        """Probe the null channel until the failed side is known; track the stuck side."""
        p = self.params
        if s.side is None:
            s.probe.append((self._probe_value(s), hat, healthy))
            s.probe_t += self.gains.dt
            if s.probe_t >= p.probe_window - 1e-9:
                d, y, h = (np.array(c) for c in zip(*s.probe, strict=True))
                # Slopes on the probe with a mean and a linear trend removed (the
                # aircraft is manoeuvring meanwhile).
                t = np.arange(d.size, dtype=np.float64)
                design = np.column_stack([np.ones_like(t), t, d])
                coef = lstsq(design, np.column_stack([y, h]))
                # Loop-invariant side statistic: -1 left stuck, +1 right, 0 both.
                k = 2.0 * float(coef[2, 0]) - float(coef[2, 1])
                s.side_statistic = k
                s.side = ("left" if k < -p.side_slope else "right"
                          if k > p.side_slope else "both")
                s.probe = []
        if s.side in ("left", "right"):
            # The healthy side's replica position and the effective estimate give the
            # stuck side: elevator (L + R)/2, aileron (L - R)/2.
            if name == "elevator":
                other = self._servo[3] if s.side == "left" else self._servo[2]
                s.stuck = 2.0 * hat - other
            else:
                s.stuck = (2.0 * hat + self._servo[1] if s.side == "left"
                           else self._servo[0] - 2.0 * hat)

    def _probe_value(self, s: _Surface) -> float:
        p = self.params
        phase = (s.probe_t % p.probe_period) / p.probe_period
        return p.probe_amplitude * (1.0 if phase < 0.5 else -1.0)

    def _recover(self, name: str) -> None:
        """Bumpless return of a surface's loops to nominal after a fault clears."""
        s = self._s[name]
        s.side, s.probe, s.probe_t, s.short = None, [], 0.0, 0.0

    # --- loops ------------------------------------------------------------------------
    def _reconfigured_commands(self, obs: np.ndarray) -> tuple[float, float, float]:
        p = self.params
        ail, ele = self._s["aileron"], self._s["elevator"]
        aileron_lost = ail.mode == "lost" and (self.action_mode == "effective"
                                               or ail.side == "both")
        elevator_lost = ele.mode == "lost" and (self.action_mode == "effective"
                                                or ele.side == "both")
        elevator_short = ele.mode == "lost" and (elevator_lost or ele.side is None
                                                 or ele.short > 0.5)
        # Longitudinal: altitude -> pitch -> elevator as nominal (integrator frozen while
        # the elevator is lost or roll is lost: back-off), throttle on airspeed or altitude.
        theta_cmd = self.pitch_command(obs, integrate=not (elevator_short or aileron_lost))
        if aileron_lost:
            theta_cmd = min(theta_cmd, self._pitch_trim + p.backoff_pitch)
        elevator = self.pitch_loop(obs, theta_cmd)
        if elevator_short and not self.throttle_for_altitude:
            self.throttle_for_altitude = True
            self._i_throttle = self._i_airspeed
            self._va_lp = float(obs[self._idx["airspeed"]])
        elif not elevator_short and self.throttle_for_altitude:
            self.throttle_for_altitude = False
            self._i_airspeed = self._i_throttle
            # Re-trim the pitch loop where the aircraft now flies.
            self._i_altitude = float(obs[self._idx["theta"]]) - self._pitch_trim
        va, phi = float(obs[self._idx["airspeed"]]), float(obs[self._idx["phi"]])
        if self.throttle_for_altitude:
            climb = self.reader.climb(obs)
            throttle = self._altitude_throttle(obs, climb)
            bank = unload_bank(climb, va, p)
        else:
            throttle = self.airspeed_loop(obs)
            bank = 0.0
        # The bank's side is the aircraft's when it starts, held until it ends.
        if bank == 0.0:
            self._unload_side = 0.0
        elif self._unload_side == 0.0:
            self._unload_side = 1.0 if phi >= 0.0 else -1.0
        self.unload_bank = self._unload_side * bank
        # The roll integrator runs on while the aileron is lost (its anti-windup bounds it):
        # no other effector rolls the aircraft, and a verdict of "lost" may be wrong (one
        # side still works, or a hard-over still runs), when holding it loses the aircraft.
        aileron = self.lateral_loops(obs, self.unload_bank)
        # Feed forward bias and effectiveness.
        for name, s in (("aileron", ail), ("elevator", ele)):
            lim = self.aileron_limit if name == "aileron" else self.elevator_limit
            value = aileron if name == "aileron" else elevator
            if s.mode == "bias":
                value = clip(value - s.bias, -lim, lim)
            elif s.mode == "loe":
                value = clip(value / s.effectiveness, -lim, lim)
            if name == "aileron":
                aileron = value
            else:
                elevator = value
        return aileron, elevator, throttle

    def _altitude_throttle(self, obs: np.ndarray, climb: float) -> float:
        """Altitude -> throttle (PID with damping on the ``climb`` rate, m/s)."""
        p, dt = self.params, self.gains.dt
        e_alt = -float(obs[self._idx["altitude_error"]])
        va = obs[self._idx["airspeed"]]
        self._va_lp += dt / (p.airspeed_tau + dt) * (va - self._va_lp)
        raw = (self._i_throttle + p.kp_altitude_throttle * e_alt
               - p.kd_altitude_throttle * climb - p.kv_airspeed_throttle * (va - self._va_lp))
        throttle = clip(raw, 0.0, 1.0)
        if throttle == raw or (throttle > raw) == (e_alt > 0):
            self._i_throttle += p.ki_altitude_throttle * e_alt * dt
        return throttle

    # --- allocation -----------------------------------------------------------------
    def _allocate_tolerant(self, aileron: float, elevator: float,
                           throttle: float) -> np.ndarray:
        if self.action_mode == "effective":
            return self.allocate(aileron, elevator, throttle)
        la, le = self.aileron_limit, self.elevator_limit
        ail, ele = self._s["aileron"], self._s["elevator"]
        a_l, a_r = aileron, -aileron
        e_l = e_r = elevator
        if ail.mode == "lost":
            if ail.side is None:
                d = self._probe_value(ail)
                a_l, a_r = aileron + d, -aileron + d
            elif ail.side == "left":  # (stuck - R)/2 = a
                a_r = ail.stuck - 2.0 * aileron
            elif ail.side == "right":  # (L - stuck)/2 = a
                a_l = 2.0 * aileron + ail.stuck
            need = a_r if ail.side == "left" else a_l
            ail.short = (ail.short + self.gains.dt
                         if ail.side in ("left", "right")
                         and abs(need) > self.params.saturation_fraction * la else 0.0)
        if ele.mode == "lost":
            if ele.side is None:
                d = self._probe_value(ele)
                e_l, e_r = elevator + d, elevator - d
            elif ele.side == "left":  # (stuck + R)/2 = e
                e_r = 2.0 * elevator - ele.stuck
            elif ele.side == "right":
                e_l = 2.0 * elevator - ele.stuck
            need = e_r if ele.side == "left" else e_l
            ele.short = (ele.short + self.gains.dt
                         if ele.side in ("left", "right")
                         and abs(need) > self.params.saturation_fraction * le else 0.0)
        cmd = np.array([clip(a_l, -la, la), clip(a_r, -la, la), clip(e_l, -le, le),
                        clip(e_r, -le, le)])
        self._prev_cmd = cmd
        out = np.empty(5, dtype=np.float32)
        out[:4] = cmd / np.array([la, la, le, le])
        out[4] = 2.0 * throttle - 1.0
        return np.clip(out, -1.0, 1.0)

    # --- per-side servo replica -------------------------------------------------------
    def _init_replica(self, obs: np.ndarray) -> None:
        if self.action_mode == "surfaces":
            a = obs[self._action:self._action + 4]
            lim = np.array([self.aileron_limit, self.aileron_limit,
                            self.elevator_limit, self.elevator_limit])
            self._servo = a * lim
            self._prev_cmd = self._servo.copy()

    def _advance_replica(self, action: np.ndarray) -> None:
        """The healthy servo response to this step's per-side commands (for the stuck-side
        estimate): first-order lag and rate limit of :class:`ActuatorParams`."""
        if self.action_mode != "surfaces":
            return
        act, dt = self.actuators, self.gains.dt
        gain = 1.0 - math.exp(-dt / act.tau_surface) if act.tau_surface > 0 else 1.0
        step = np.clip(gain * (self._prev_cmd - self._servo), -act.rate_surface * dt,
                       act.rate_surface * dt)
        self._servo = self._servo + step


#: Belief codes of :class:`BatchFaultTolerantPID` (the ``mode`` of :class:`_Surface`).
_HEALTHY, _BIAS, _LOE, _LOST = 0, 1, 2, 3
#: The belief a flagged surface of each detector kind takes (as in ``_update_beliefs``).
_BELIEF = {"none": _HEALTHY, "bias": _BIAS, "loss_of_effectiveness": _LOE,
           **dict.fromkeys(LOST_KINDS, _LOST)}


class BatchFaultTolerantPID(BatchPIDAutopilot):
    """:class:`FaultTolerantPID` in ``"effective"`` action mode for N environments at once:
    row i of :meth:`act` is, bit for bit, what a :class:`FaultTolerantPID` would return on
    environment i (the same arithmetic in the same order, on arrays; the climb rate's
    trigonometry through :mod:`math`, as the single controller computes it). For suites
    flown on the vector environment behind :class:`detectors.UKFBankVectorObservation`.

    Args:
        num: number of environments N.
        gains, params, actuators: as :class:`FaultTolerantPID` (the default loops only).
        action_mode: ``"effective"`` only (``ValueError`` otherwise).
        dt, sensors: the controller's period (s) and sensor suite, as
            :class:`FaultTolerantPID`.
    """

    def __init__(self, num: int, gains: PIDGains | None = None,
                 params: FTParams | None = None, actuators: ActuatorParams | None = None,
                 action_mode: str = "effective", dt: float | None = None,
                 sensors: SensorSpec = None) -> None:
        if action_mode != "effective":
            raise ValueError(f"BatchFaultTolerantPID flies action_mode='effective' only (the "
                             f"side identification of 'surfaces' mode is per environment), "
                             f"got {action_mode!r}")
        one = FaultTolerantPID(gains, action_mode, params, actuators, dt, sensors)  # validates
        super().__init__(num, one.gains, action_mode, one.aileron_limit, one.elevator_limit,
                         sensors=one.sensors)
        self.params = one.params
        self.actuators = one.actuators
        self._mode = np.zeros((2, num), dtype=np.int8)  # aileron, elevator: _HEALTHY...
        self._bias = np.zeros((2, num))  # filtered estimate - healthy (rad)
        self._shh = np.zeros((2, num))  # effectiveness regression sums (forgetting)
        self._sh = np.zeros((2, num))
        self._effectiveness = np.ones((2, num))
        self._throttle_for_altitude = np.zeros(num, dtype=np.bool_)
        self._i_throttle = np.zeros(num)
        self._va_lp = np.zeros(num)
        self._unload_side = np.zeros(num)  # +1 right, -1 left while unloading, else 0

    def reset(self, mask: np.ndarray | None = None, *, seed: BatchSeed = None) -> None:
        """Clear the beliefs and loops of the environments in ``mask`` (all when None);
        ``seed`` as :meth:`BatchPIDAutopilot.reset` takes it (nothing is drawn)."""
        super().reset(mask, seed=seed)
        rows = reset_rows(mask, self.num, type(self).__name__)
        self._mode[:, rows] = _HEALTHY
        self._bias[:, rows] = 0.0
        self._shh[:, rows] = 0.0
        self._sh[:, rows] = 0.0
        self._effectiveness[:, rows] = 1.0
        self._throttle_for_altitude[rows] = False
        self._i_throttle[rows] = 0.0
        self._va_lp[rows] = 0.0
        self._unload_side[rows] = 0.0

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The next normalised actions (N, 3), reconfigured from the vector env's
        ``info["detector"]`` (:class:`MissingDetectorError` without it)."""
        det = detector_outputs(info, "BatchFaultTolerantPID", "the vector environment in "
                               "detectors.UKFBankVectorObservation")
        col = self._take_over(observations, info)
        self._update_beliefs(det)
        return self._reconfigured(col)

    def _update_beliefs(self, det: Mapping[str, Any]) -> None:
        """:meth:`FaultTolerantPID._update_beliefs` on arrays (effective mode)."""
        p, dt = self.params, self.gains.dt
        a = dt / (p.estimate_tau + dt)
        threshold = (1.0 * _DEG) ** 2
        for j, name in enumerate(SURFACES):
            hat = np.asarray(det["delta_calibrated"][name], dtype=np.float64)
            healthy = np.asarray(det["healthy"][name], dtype=np.float64)
            flag = np.asarray(det["fault"][name], dtype=np.bool_)
            code = np.fromiter(map(_BELIEF.__getitem__, det["fault_kind"][name]),
                               dtype=np.int8, count=self.num)
            mode = np.where(flag, code, _HEALTHY).astype(np.int8)
            mode[(self._mode[j] == _LOST) & flag] = _LOST  # latched while flagged
            self._mode[j] = mode
            bias = mode == _BIAS
            self._bias[j] = np.where(bias, self._bias[j] + a * ((hat - healthy) - self._bias[j]),
                                     0.0)
            loe = mode == _LOE
            shh = np.where(loe, (1 - a) * self._shh[j] + a * hat * healthy, 0.0)
            sh = np.where(loe, (1 - a) * self._sh[j] + a * healthy * healthy, 0.0)
            known = loe & (sh > threshold)
            ratio = np.divide(shh, sh, out=np.ones(self.num), where=known)
            estimate = np.minimum(np.maximum(ratio, p.min_effectiveness), 1.0)
            self._effectiveness[j] = np.where(
                loe, np.where(known, estimate, self._effectiveness[j]), 1.0)
            self._shh[j], self._sh[j] = shh, sh

    def _reconfigured(self, col: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`FaultTolerantPID._reconfigured_commands` and the allocation, on arrays."""
        p = self.params
        aileron_lost = self._mode[0] == _LOST
        elevator_lost = self._mode[1] == _LOST
        theta_cmd = self._pitch_command(col, ~(elevator_lost | aileron_lost))
        theta_cmd = np.where(aileron_lost,
                             np.minimum(theta_cmd, self._pitch_trim + p.backoff_pitch),
                             theta_cmd)
        elevator = self._pitch_loop(col, theta_cmd)
        tfa = self._throttle_for_altitude
        enter = elevator_lost & ~tfa
        self._i_throttle[enter] = self._i_airspeed[enter]
        self._va_lp[enter] = col["airspeed"][enter]
        leave = ~elevator_lost & tfa
        self._i_airspeed[leave] = self._i_throttle[leave]
        # Re-trim the pitch loop where the aircraft now flies.
        self._i_altitude[leave] = col["theta"][leave] - self._pitch_trim[leave]
        self._throttle_for_altitude = tfa = elevator_lost.copy()
        throttle = self._airspeed_loop(col, ~tfa)
        bank = np.zeros(self.num)
        if tfa.any():
            rows = np.flatnonzero(tfa)
            climb = self.reader.climbs(col, rows)
            throttle[rows] = self._altitude_throttle(col, rows, np.array(climb))
            bank[rows] = [unload_bank(c, v, p)
                          for c, v in zip(climb, col["airspeed"][rows].tolist(), strict=True)]
        # The bank's side is the aircraft's when it starts, held until it ends.
        side = self._unload_side
        start = (bank != 0.0) & (side == 0.0)
        side[start] = np.where(col["phi"][start] >= 0.0, 1.0, -1.0)
        side[bank == 0.0] = 0.0
        aileron = self._roll_loop(col, side * bank)
        commands = []
        for j, (value, lim) in enumerate(((aileron, self.aileron_limit),
                                          (elevator, self.elevator_limit))):
            mode = self._mode[j]
            biased = np.minimum(np.maximum(value - self._bias[j], -lim), lim)
            scaled = np.minimum(np.maximum(value / self._effectiveness[j], -lim), lim)
            commands.append(np.where(mode == _BIAS, biased,
                                     np.where(mode == _LOE, scaled, value)))
        return self._allocate(commands[0], commands[1], throttle)

    def _altitude_throttle(self, col: dict[str, np.ndarray], rows: np.ndarray,
                           climb: np.ndarray) -> np.ndarray:
        """:meth:`FaultTolerantPID._altitude_throttle` for ``rows`` (indices) climbing at
        ``climb`` (m/s)."""
        p, dt = self.params, self.gains.dt
        e_alt = -col["altitude_error"][rows]
        va = col["airspeed"][rows]
        va_lp = self._va_lp[rows] + dt / (p.airspeed_tau + dt) * (va - self._va_lp[rows])
        self._va_lp[rows] = va_lp
        raw = (self._i_throttle[rows] + p.kp_altitude_throttle * e_alt
               - p.kd_altitude_throttle * climb - p.kv_airspeed_throttle * (va - va_lp))
        throttle = np.minimum(np.maximum(raw, 0.0), 1.0)
        ok = (throttle == raw) | ((throttle > raw) == (e_alt > 0))
        self._i_throttle[rows] += np.where(ok, p.ki_altitude_throttle * e_alt * dt, 0.0)
        out: np.ndarray = throttle
        return out
