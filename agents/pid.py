"""Classical successive-loop-closure autopilot for the Aerosonde (fault-blind).

Loop structures (Beard & McLain, *Small Unmanned Aircraft*, ch. 6), chosen by
:class:`PIDGains` ``lateral`` and ``longitudinal``:

================  ==========================================================================
``lateral``       loops
================  ==========================================================================
``"roll"``        roll -> aileron: PI on the task's roll reference with roll-rate damping
``"heading"``     heading -> roll command (P, limited), then the roll loop; the heading is
                  dead-reckoned from the gyros, ``psi' = (q sin phi + r cos phi) / cos theta``,
                  and held at its take-over value (the observation carries no heading)
``"sideslip"``    sideslip -> roll command (PI, limited), then the roll loop
``"paper"``       sideslip -> aileron directly (PI), no roll loop: Yang et al. (2013)
================  ==========================================================================

================  ==========================================================================
``longitudinal``  loops
================  ==========================================================================
``"altitude"``    altitude -> pitch command (PI, limited), pitch -> elevator (PD);
                  airspeed -> throttle (PI)
``"paper"``       airspeed -> elevator (PID, filtered derivative), throttle held at trim,
                  no altitude loop: Yang et al. (2013)
================  ==========================================================================

Every integrator uses conditional integration as anti-windup (it does not integrate while
its output saturates in the direction of the error), and every output is limited: surface
commands to their travel, throttle to [0, 1], roll and pitch commands to the ``max_*``
gains. Integrators start at the trim the environment reports on reset (the previous-action
entries of the first observation), so the autopilot takes over a trimmed aircraft without
a transient.

Sensors. The autopilot reads the observation by name (:class:`~agents.observation.
ObservationReader`), so it flies every sensor suite from what the suite measures:
airspeed from the pitot, altitude from the barometer (the observation's errors), roll and
pitch from the attitude channels, rates from the gyros, sideslip from the vanes or, where
there are none, the lateral accelerometer. Build it for the env's suite and action mode
with :meth:`PIDAutopilot.from_env` (or ``sensors=``; default ``"paper"``).

Action modes. In ``"effective"`` mode the action is (aileron, elevator, throttle); in
``"surfaces"`` mode the effective commands are mixed to the four physical surfaces
(aileron left = +a, right = -a; both elevator sides = e), so that the effective aileron
``(left - right) / 2`` and elevator ``(left + right) / 2`` are the commanded ones.

Presets (:meth:`PIDAutopilot.preset`):

* ``"default"``: the tuned gains of :class:`PIDGains` (roll and altitude/airspeed loops).
* ``"paper"``: the seed paper's loop structure and gains, PI sideslip -> aileron
  (kp 0.2279, ki 0.0027) and PID airspeed -> elevator (kp -0.055, ki -0.01, kd -0.1), with
  the throttle held at trim. The paper does not state its error sign; we read its gains on
  ``error = measured - reference`` with AeroSim's surface signs (positive aileron rolls left,
  positive elevator pitches nose down), the one reading in which both loops feed back
  negatively; the derivative is taken on the airspeed error through a first-order filter
  (``paper_derivative_tau`` = 0.1 s, our choice: the paper does not say).

Measured on our model, 100 s, sensor noise on, calm air unless said (2026-12-17;
``tests/test_pid.py`` checks every row within bounds):

==============================  =====================================  ====================
flight                          ``"paper"``                            ``"default"``
==============================  =====================================  ====================
nominal, seed 0                 flies; max errors 0.37 m/s, 2.2 m,     flies (< 1 m/s,
                                roll 0.7 deg                           < 5 m, < 3 deg)
``paper-floating``, seed 1      **hits the ground at 75.6 s** (roll    flies; roll <= 53 deg,
                                up to 86 deg)                          altitude within 29 m
literal sign (``reference -      **pitches past 60 deg at 14.7 s**      --
measured``), nominal
``paper-floating``, seed 0      flies, roll up to 89 deg, altitude     flies; roll <= 63 deg,
                                132 m low, airspeed 19 m/s off         altitude within 29 m
``paper-lock-in-place``, 0/1    flies, roll up to 78 deg, altitude     flies, roll <= 80 deg,
                                98 m low at 100 s                      back within 3 m
moderate turbulence, seed 1     flies, altitude off by up to 34 m      up to 9 m
==============================  =====================================  ====================

So the paper's gains stabilise the nominal cruise of our model (it starts at trim, and the
sideslip and airspeed loops are stable), but the structure holds neither altitude (no
altitude loop, throttle fixed) nor bank angle (sideslip stays near zero in a banked turn,
so nothing levels the wings after an aileron fault): it loses the aircraft in one of the
paper's own fault scenarios. The tuned ``"default"`` stays the default.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from agents.base import BatchSeed, batch_method, check_batch_seed, reset_rows
from agents.observation import ObservationReader
from uasfault_env.actuators import ActuatorParams
from uasfault_env.env import ACTION_MODES
from uasfault_env.param_checks import store_floats
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorSpec, SensorSuite
from uasfault_env.validation import check_real

#: Number of actions per action mode.
N_ACTIONS = {"effective": 3, "surfaces": 5}
#: Entries a detector wrapper (:class:`detectors.wrappers.UKFBankObservation`) appends.
DETECTOR_ENTRIES = 8
LATERAL_MODES = ("roll", "heading", "sideslip", "paper")
LONGITUDINAL_MODES = ("altitude", "paper")
PRESETS = ("default", "paper")
_ACTUATORS = ActuatorParams()


def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``."""
    return lo if x < lo else hi if x > hi else x


class PeriodMismatchError(ValueError):
    """A controller runs at another period than the environment steps."""


def period_error(who: str, dt: float, step: float) -> PeriodMismatchError:
    """The error of a controller running at ``dt`` (s) on an env stepping ``step`` (s)."""
    return PeriodMismatchError(
        f"{who} runs at dt={dt:g} s but the environment steps {step:g} s (from "
        f"info['time']); build it with dt=env.unwrapped.dt (the env's control step, "
        f"dt * substeps)")


@dataclass(frozen=True)
class PIDGains:
    """Loop structure and gains (SI units, rad; outputs in rad of effective surface or
    throttle fraction). Signs follow the package convention: positive aileron rolls right,
    positive elevator pitches the nose down. Errors are ``reference - measured`` except in
    the ``"paper"`` loops (see the module docstring)."""

    lateral: str = "roll"  #: one of :data:`LATERAL_MODES`
    longitudinal: str = "altitude"  #: one of :data:`LONGITUDINAL_MODES`
    # Roll -> aileron.
    kp_roll: float = 0.6  #: rad aileron per rad roll error
    ki_roll: float = 0.2  #: rad aileron per rad s
    kd_roll: float = 0.02  #: rad aileron per rad/s roll rate
    max_roll_command: float = math.radians(30.0)  #: rad, limit of the outer lateral loops
    # Heading -> roll command (lateral "heading").
    kp_heading: float = 1.0  #: rad roll per rad heading error
    # Sideslip -> roll command (lateral "sideslip").
    kp_sideslip: float = 1.0  #: rad roll per rad sideslip
    ki_sideslip: float = 0.2  #: rad roll per rad s
    # Pitch -> elevator, altitude -> pitch command.
    kp_pitch: float = 1.0  #: rad elevator per rad pitch error
    kd_pitch: float = 0.25  #: rad elevator per rad/s pitch rate
    kp_altitude: float = 0.01  #: rad pitch per m
    ki_altitude: float = 0.002  #: rad pitch per m s
    max_pitch_command: float = math.radians(15.0)  #: rad, about the take-over pitch
    # Airspeed -> throttle.
    kp_airspeed: float = 0.08  #: throttle per m/s
    ki_airspeed: float = 0.03  #: throttle per m s
    # The paper's loops (Yang et al. 2013), on error = measured - reference, AeroSim signs.
    kp_paper_sideslip: float = 0.2279  #: rad aileron (AeroSim sign) per rad sideslip
    ki_paper_sideslip: float = 0.0027  #: rad aileron per rad s
    kp_paper_airspeed: float = -0.055  #: rad elevator per m/s
    ki_paper_airspeed: float = -0.01  #: rad elevator per m
    kd_paper_airspeed: float = -0.1  #: rad elevator per m/s^2
    paper_derivative_tau: float = 0.1  #: s, first-order filter on the airspeed derivative
    #: Read the paper's gains on ``reference - measured`` instead (positive feedback here).
    paper_literal_sign: bool = False
    dt: float = 0.01  #: controller period, s (the environment's step)

    def __post_init__(self) -> None:
        store_floats(self)
        if not isinstance(self.paper_literal_sign, (bool, np.bool_)):
            raise ValueError(f"PIDGains.paper_literal_sign must be True or False, "
                             f"got {self.paper_literal_sign!r}")
        if self.lateral not in LATERAL_MODES:
            raise ValueError(f"PIDGains.lateral must be one of {LATERAL_MODES}, "
                             f"got {self.lateral!r}")
        if self.longitudinal not in LONGITUDINAL_MODES:
            raise ValueError(f"PIDGains.longitudinal must be one of {LONGITUDINAL_MODES}, "
                             f"got {self.longitudinal!r}")
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"PIDGains.dt must be a finite time > 0 s, got {self.dt!r}")
        if not self.paper_derivative_tau >= 0.0:
            raise ValueError("PIDGains.paper_derivative_tau must be >= 0 s, "
                             f"got {self.paper_derivative_tau!r}")

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> PIDGains:
        """Gains of a named preset (:data:`PRESETS`), with field ``overrides``."""
        if name == "default":
            return cls(**overrides)
        if name == "paper":
            return cls(**{"lateral": "paper", "longitudinal": "paper", **overrides})
        raise ValueError(f"unknown PID preset {name!r}; known presets: {PRESETS}")


class PIDAutopilot:
    """Fault-blind cruise autopilot: holds airspeed, altitude and roll from the observation.

    Args:
        gains: loop structure and gains (default: the tuned ``"default"`` preset).
        action_mode: the environment's action mode, ``"effective"`` or ``"surfaces"``.
        aileron_limit, elevator_limit: travel of each surface (rad), the environment's
            :class:`~uasfault_env.actuators.ActuatorParams` limits by default.
        dt: the controller's period (s), the environment's control step
            ``env.unwrapped.dt``; None keeps ``gains.dt`` (0.01 s by default, the
            default environment's step).
        sensors: the environment's sensor suite (a preset name, a ``SensorSuite`` or a
            ``SensorParams``; None: ``"paper"``), whose observation it reads by name.
        airframe: the model of the sideslip estimate from the accelerometers (suites
            without vanes; default the nominal Aerosonde).

    The observation may carry a detector's entries after the environment's (as from
    :class:`detectors.wrappers.UKFBankObservation`); they are ignored here. An
    observation of another length than the suite's raises ``ValueError`` naming the
    suite it was built for.

    The period is checked against the environment's: on the first step of an episode
    whose ``info["time"]`` has advanced, :meth:`act` raises :class:`PeriodMismatchError`
    unless it advanced by ``gains.dt``.

    Example:
        >>> import gymnasium as gym, uasfault_env
        >>> env = gym.make("UASFault-v0", faults="none")
        >>> pilot = PIDAutopilot()
        >>> obs, info = env.reset(seed=0); pilot.reset()
        >>> obs, *_ = env.step(pilot.act(obs, info))
        >>> PIDAutopilot.preset("paper", action_mode="surfaces").gains.lateral
        'paper'
        >>> v1 = gym.make("UASFault-v1", faults="none")
        >>> PIDAutopilot.from_env(v1).sensors.gnss_velocity.rate
        5.0
    """

    def __init__(self, gains: PIDGains | None = None, action_mode: str = "effective",
                 aileron_limit: float = _ACTUATORS.aileron_limit,
                 elevator_limit: float = _ACTUATORS.elevator_limit,
                 dt: float | None = None, sensors: SensorSpec = None,
                 airframe: AerosondeParams | None = None) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        for name, value in (("aileron_limit", aileron_limit),
                            ("elevator_limit", elevator_limit)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite angle > 0 rad, got {value!r}")
        self.gains = gains or PIDGains()
        if dt is not None:
            self.gains = replace(self.gains, dt=check_real(dt, "dt", low=0.0, unit="s"))
        self.action_mode = action_mode
        self.n_actions = N_ACTIONS[action_mode]
        self.aileron_limit = aileron_limit
        self.elevator_limit = elevator_limit
        self.airframe = airframe
        self.reader = ObservationReader(sensors, action_mode, airframe)
        if self.gains.lateral in ("sideslip", "paper"):
            self.reader.require(type(self).__name__, sideslip=True)
        self._idx = self.reader.index
        self._action = self.reader.action
        self.reset()

    @property
    def sensors(self) -> SensorSuite:
        """The sensor suite whose observation this autopilot reads."""
        return self.reader.sensors

    @classmethod
    def from_env(cls, env: Any, gains: PIDGains | None = None, **kwargs: Any) -> Any:
        """An autopilot for ``env`` (a ``UASFault`` env, single or vector, possibly
        wrapped): its action mode, control step, travel limits and sensor suite, with
        ``gains`` and the other keywords of the constructor."""
        base = env.unwrapped
        acts = base.actuator_params
        settings = {"action_mode": base.action_mode, "dt": base.dt,
                    "aileron_limit": acts.aileron_limit,
                    "elevator_limit": acts.elevator_limit, "sensors": base.sensors}
        return cls(gains, **{**settings, **kwargs})

    @classmethod
    def preset(cls, name: str = "default", **kwargs: Any) -> PIDAutopilot:
        """An autopilot with the gains of preset ``name`` (``"default"`` or ``"paper"``);
        ``kwargs`` go to the constructor."""
        return cls(PIDGains.preset(name), **kwargs)

    @batch_method
    def batch(self, num: int) -> BatchPIDAutopilot:
        """This autopilot's batched form for ``num`` environments (fresh loops), row i of
        whose actions equals this autopilot's on environment i; ``ValueError`` unless it
        flies the ``"default"`` loop structure. On the class, ``PIDAutopilot.batch(num,
        **kwargs)`` is ``PIDAutopilot(**kwargs).batch(num)``
        (:class:`~agents.base.batch_method`)."""
        return BatchPIDAutopilot(num, self.gains, self.action_mode, self.aileron_limit,
                                 self.elevator_limit, sensors=self.sensors,
                                 airframe=self.airframe)

    def with_gains(self, **overrides: Any) -> PIDAutopilot:
        """A fresh autopilot of the same kind with some gains replaced."""
        return type(self)(replace(self.gains, **overrides), action_mode=self.action_mode,
                          aileron_limit=self.aileron_limit,
                          elevator_limit=self.elevator_limit, sensors=self.sensors,
                          airframe=self.airframe)

    # --- protocol -------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Clear the loops' states; they are re-initialised from the first observation."""
        self._started = False
        self._i_roll = 0.0  # aileron integrator (rad), includes the aileron trim
        self._i_lateral = 0.0  # sideslip integrator (rad roll, or rad aileron for "paper")
        self._heading = 0.0  # dead-reckoned heading since take-over (rad)
        self._i_altitude = 0.0  # pitch-command integrator (rad)
        self._i_airspeed = 0.0  # throttle integrator, includes the trim throttle
        self._i_paper_airspeed = 0.0  # paper elevator integrator (rad)
        self._va_prev = math.nan
        self._d_airspeed = 0.0  # filtered airspeed-error derivative (m/s^2)
        self._pitch_trim = 0.0
        self._aileron_trim = 0.0
        self._elevator_trim = 0.0
        self._throttle_trim = 0.0
        self._time: float | None = None  # info["time"] of the episode's first act (s)
        self._period_checked = False

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The next normalised action (``"effective"``: aileron, elevator, throttle;
        ``"surfaces"``: the four surfaces, then throttle)."""
        if not self._period_checked:
            self.check_period(info)
        obs = self._check(observation)
        if not self._started:
            self._start(obs)
        aileron, elevator, throttle = self.commands(obs)
        return self.allocate(aileron, elevator, throttle)

    def check_period(self, info: object) -> None:
        """Raise :class:`PeriodMismatchError` if ``info["time"]`` (s) advanced since the
        previous call by other than ``gains.dt``; checks once per episode (after
        :meth:`reset`), silently skipped when the info carries no time."""
        t = info.get("time") if isinstance(info, dict) else None
        if not isinstance(t, (float, int)):
            return
        if self._time is not None and t > self._time:
            self._period_checked = True
            step = t - self._time
            if abs(step - self.gains.dt) > 1e-9 * max(1.0, step):
                raise period_error(type(self).__name__, self.gains.dt, step)
        self._time = float(t)

    # --- loops ----------------------------------------------------------------------
    def commands(self, obs: np.ndarray) -> tuple[float, float, float]:
        """Effective aileron and elevator (rad) and throttle (fraction), limited."""
        if self.gains.longitudinal == "paper":
            elevator, throttle = self._paper_longitudinal(obs)
        else:
            theta_cmd = self.pitch_command(obs)
            elevator = self.pitch_loop(obs, theta_cmd)
            throttle = self.airspeed_loop(obs)
        aileron = self.lateral_loops(obs)
        return aileron, elevator, throttle

    def lateral_loops(self, obs: np.ndarray, bank: float = 0.0) -> float:
        """Effective aileron (rad) from the lateral loops; ``bank`` (rad) is added to the
        roll loop's command after the outer loops' limit (a fault-tolerant manoeuvre's,
        see :class:`~agents.ftpid.FaultTolerantPID`; not with the ``"paper"`` loops)."""
        g = self.gains
        i = self._idx
        phi, theta = obs[i["phi"]], obs[i["theta"]]
        q, r = obs[i["q"]], obs[i["r"]]
        roll_ref = phi - obs[i["roll_error"]]
        if g.lateral == "paper":
            return self._paper_lateral(self.reader.sideslip(obs))
        if g.lateral == "heading":
            self._heading += g.dt * (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
            roll_cmd = clip(roll_ref - g.kp_heading * self._heading,
                            -g.max_roll_command, g.max_roll_command)
        elif g.lateral == "sideslip":
            e_beta = -self.reader.sideslip(obs)
            raw = roll_ref + self._i_lateral + g.kp_sideslip * e_beta
            roll_cmd = clip(raw, -g.max_roll_command, g.max_roll_command)
            if roll_cmd == raw or (roll_cmd > raw) == (e_beta > 0):
                self._i_lateral += g.ki_sideslip * e_beta * g.dt
        else:
            roll_cmd = roll_ref
        return self.roll_loop(obs, roll_cmd + bank)

    def roll_loop(self, obs: np.ndarray, roll_cmd: float, integrate: bool = True) -> float:
        """Roll -> effective aileron (PI + rate damping), limited to the travel."""
        g = self.gains
        e_roll = roll_cmd - obs[self._idx["phi"]]
        raw = self._i_roll + g.kp_roll * e_roll - g.kd_roll * obs[self._idx["p"]]
        lim = self.aileron_limit
        aileron = clip(raw, -lim, lim)
        if integrate and (aileron == raw or (aileron > raw) == (e_roll > 0)):
            self._i_roll += g.ki_roll * e_roll * g.dt
        return aileron

    def pitch_command(self, obs: np.ndarray, integrate: bool = True) -> float:
        """Altitude -> pitch command (PI about the take-over pitch), limited (rad)."""
        g = self.gains
        e_alt = -obs[self._idx["altitude_error"]]
        raw = self._pitch_trim + self._i_altitude + g.kp_altitude * e_alt
        lim = g.max_pitch_command
        theta_cmd = clip(raw, self._pitch_trim - lim, self._pitch_trim + lim)
        if integrate and theta_cmd == raw:
            self._i_altitude += g.ki_altitude * e_alt * g.dt
        return theta_cmd

    def pitch_loop(self, obs: np.ndarray, theta_cmd: float) -> float:
        """Pitch -> effective elevator (PD), limited. Positive elevator pitches nose down."""
        g = self.gains
        raw = (self._elevator_trim - g.kp_pitch * (theta_cmd - obs[self._idx["theta"]])
               + g.kd_pitch * obs[self._idx["q"]])
        return clip(raw, -self.elevator_limit, self.elevator_limit)

    def airspeed_loop(self, obs: np.ndarray, integrate: bool = True) -> float:
        """Airspeed -> throttle (PI), limited to [0, 1]."""
        g = self.gains
        e_va = -obs[self._idx["airspeed_error"]]
        raw = self._i_airspeed + g.kp_airspeed * e_va
        throttle = clip(raw, 0.0, 1.0)
        if integrate and (throttle == raw or (throttle > raw) == (e_va > 0)):
            self._i_airspeed += g.ki_airspeed * e_va * g.dt
        return throttle

    def _paper_lateral(self, beta: float) -> float:
        g = self.gains
        e = -beta if g.paper_literal_sign else beta  # the paper's: measured - reference
        # AeroSim's aileron rolls left when positive: ours is its negative.
        raw = self._aileron_trim - (self._i_lateral + g.kp_paper_sideslip * e)
        lim = self.aileron_limit
        aileron = clip(raw, -lim, lim)
        if aileron == raw or (aileron > raw) == (g.ki_paper_sideslip * e < 0):
            self._i_lateral += g.ki_paper_sideslip * e * g.dt
        return aileron

    def _paper_longitudinal(self, obs: np.ndarray) -> tuple[float, float]:
        g = self.gains
        e = obs[self._idx["airspeed_error"]]  # measured - reference
        if g.paper_literal_sign:
            e = -e
        if math.isnan(self._va_prev):
            self._va_prev = e
        rate = (e - self._va_prev) / g.dt
        self._va_prev = e
        a = g.dt / (g.paper_derivative_tau + g.dt)
        self._d_airspeed += a * (rate - self._d_airspeed)
        raw = (self._elevator_trim + self._i_paper_airspeed + g.kp_paper_airspeed * e
               + g.kd_paper_airspeed * self._d_airspeed)
        lim = self.elevator_limit
        elevator = clip(raw, -lim, lim)
        if elevator == raw or (elevator > raw) == (g.ki_paper_airspeed * e > 0):
            self._i_paper_airspeed += g.ki_paper_airspeed * e * g.dt
        return elevator, self._throttle_trim

    # --- allocation -----------------------------------------------------------------
    def allocate(self, aileron: float, elevator: float, throttle: float) -> np.ndarray:
        """Normalised action for effective commands (mixed to the sides in ``"surfaces"``)."""
        a = aileron / self.aileron_limit
        e = elevator / self.elevator_limit
        t = 2.0 * throttle - 1.0
        if self.action_mode == "effective":
            return np.clip(np.array([a, e, t], dtype=np.float32), -1.0, 1.0)
        return np.clip(np.array([a, -a, e, e, t], dtype=np.float32), -1.0, 1.0)

    def trim_from_action(self, action: np.ndarray) -> tuple[float, float, float]:
        """Effective aileron, elevator (rad) and throttle of a normalised action."""
        a = np.asarray(action, dtype=np.float64)
        if self.action_mode == "effective":
            ail, ele, thr = a[0], a[1], a[2]
        else:
            ail, ele, thr = 0.5 * (a[0] - a[1]), 0.5 * (a[2] + a[3]), a[4]
        return (float(ail) * self.aileron_limit, float(ele) * self.elevator_limit,
                0.5 * (float(thr) + 1.0))

    def _check(self, observation: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.reader.check(observation, DETECTOR_ENTRIES,
                                            type(self).__name__)
        return out

    def _start(self, obs: np.ndarray) -> None:
        """Take over at the environment's trim (previous action of the reset observation)."""
        ail, ele, thr = self.trim_from_action(obs[self._action:self._action + self.n_actions])
        self._aileron_trim = self._i_roll = ail
        self._elevator_trim = ele
        self._throttle_trim = self._i_airspeed = thr
        self._pitch_trim = float(obs[self._idx["theta"]])
        self._started = True


class BatchPIDAutopilot:
    """:class:`PIDAutopilot` with the ``"default"`` loop structure (roll; altitude and
    airspeed) for N environments at once: row i of :meth:`act` is, bit for bit, what a
    :class:`PIDAutopilot` would return for observation row i (the same arithmetic in the
    same order, on arrays). For campaigns on the vector environment.

    Args:
        num: number of environments N.
        gains: as :class:`PIDAutopilot`; ``lateral`` must be ``"roll"`` and
            ``longitudinal`` ``"altitude"``.
        action_mode, aileron_limit, elevator_limit, dt, sensors, airframe: as
            :class:`PIDAutopilot`.

    :meth:`act` takes the vector env's ``info`` optionally; given it, the period is checked
    against ``info["time"]`` as :class:`PIDAutopilot` does.
    """

    def __init__(self, num: int, gains: PIDGains | None = None, action_mode: str = "effective",
                 aileron_limit: float = _ACTUATORS.aileron_limit,
                 elevator_limit: float = _ACTUATORS.elevator_limit,
                 dt: float | None = None, sensors: SensorSpec = None,
                 airframe: AerosondeParams | None = None) -> None:
        one = PIDAutopilot(gains, action_mode, aileron_limit, elevator_limit, dt, sensors,
                           airframe)  # validates
        if one.gains.lateral != "roll" or one.gains.longitudinal != "altitude":
            raise ValueError("BatchPIDAutopilot flies the default loops only: gains.lateral "
                             "must be 'roll' and gains.longitudinal 'altitude', got "
                             f"{one.gains.lateral!r}, {one.gains.longitudinal!r}")
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        self.num = num
        self.gains = one.gains
        self.action_mode = action_mode
        self.n_actions = one.n_actions
        self.aileron_limit = aileron_limit
        self.elevator_limit = elevator_limit
        self.reader = one.reader
        self._idx = one.reader.index
        self._action = one.reader.action
        self._started = np.zeros(num, dtype=np.bool_)
        self._i_roll = np.zeros(num)
        self._i_altitude = np.zeros(num)
        self._i_airspeed = np.zeros(num)
        self._pitch_trim = np.zeros(num)
        self._elevator_trim = np.zeros(num)
        self._time: np.ndarray | None = None  # the info["time"] of the previous act (s)
        self._period_checked = False

    def reset(self, mask: np.ndarray | None = None, *, seed: BatchSeed = None) -> None:
        """Clear the loops of the environments in ``mask`` ((N,) bool; all when None); they
        take over again from their next observation. ``seed`` (an int, or one per row) is
        accepted as :meth:`PIDAutopilot.reset`'s is; the loops draw nothing."""
        check_batch_seed(seed, self.num, type(self).__name__)
        rows = reset_rows(mask, self.num, type(self).__name__)
        self._started[rows] = False

    def act(self, observations: np.ndarray,
            info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The next normalised actions (N, A) for the observations (N, D) (D as
        :class:`PIDAutopilot` accepts); ``info``, the vector env's, to check the period."""
        col = self._take_over(observations, info)
        every = np.ones(self.num, dtype=np.bool_)
        theta_cmd = self._pitch_command(col, every)
        elevator = self._pitch_loop(col, theta_cmd)
        throttle = self._airspeed_loop(col, every)
        aileron = self._roll_loop(col)
        return self._allocate(aileron, elevator, throttle)

    # --- the loops of PIDAutopilot on arrays (the same arithmetic, in the same order) ----
    def _take_over(self, observations: np.ndarray,
                   info: Mapping[str, Any] | None) -> dict[str, np.ndarray]:
        """Check the period and the shape, take over new rows; the observation's columns
        by name (float64)."""
        if info is not None and not self._period_checked:
            self._check_period(info)
        obs = self.reader.check(observations, DETECTOR_ENTRIES, type(self).__name__,
                                batch=self.num)
        new = ~self._started
        if new.any():
            self._start(obs, new)
        return {name: obs[:, i] for name, i in self._idx.items()}

    def _pitch_command(self, col: dict[str, np.ndarray], integrate: np.ndarray) -> np.ndarray:
        """Altitude -> pitch command (PI about the take-over pitch), limited (rad); the
        integrator runs in the rows of ``integrate``."""
        g = self.gains
        e_alt = -col["altitude_error"]
        raw = self._pitch_trim + self._i_altitude + g.kp_altitude * e_alt
        lim = g.max_pitch_command
        theta_cmd = np.minimum(np.maximum(raw, self._pitch_trim - lim), self._pitch_trim + lim)
        self._i_altitude += np.where(integrate & (theta_cmd == raw),
                                     g.ki_altitude * e_alt * g.dt, 0.0)
        out: np.ndarray = theta_cmd
        return out

    def _pitch_loop(self, col: dict[str, np.ndarray], theta_cmd: np.ndarray) -> np.ndarray:
        """Pitch -> effective elevator (PD), limited (rad)."""
        g = self.gains
        raw = (self._elevator_trim - g.kp_pitch * (theta_cmd - col["theta"])
               + g.kd_pitch * col["q"])
        out: np.ndarray = np.minimum(np.maximum(raw, -self.elevator_limit), self.elevator_limit)
        return out

    def _airspeed_loop(self, col: dict[str, np.ndarray], integrate: np.ndarray) -> np.ndarray:
        """Airspeed -> throttle (PI), limited to [0, 1]; integrates in ``integrate``."""
        g = self.gains
        e_va = -col["airspeed_error"]
        raw = self._i_airspeed + g.kp_airspeed * e_va
        throttle = np.minimum(np.maximum(raw, 0.0), 1.0)
        ok = integrate & ((throttle == raw) | ((throttle > raw) == (e_va > 0)))
        self._i_airspeed += np.where(ok, g.ki_airspeed * e_va * g.dt, 0.0)
        out: np.ndarray = throttle
        return out

    def _roll_loop(self, col: dict[str, np.ndarray], bank: float | np.ndarray = 0.0) -> np.ndarray:
        """Roll -> effective aileron (PI + rate damping) on the task's roll reference plus
        ``bank`` (rad, per row or one for all), as :meth:`PIDAutopilot.lateral_loops`."""
        g = self.gains
        roll_cmd = col["phi"] - col["roll_error"] + bank
        e_roll = roll_cmd - col["phi"]
        raw = self._i_roll + g.kp_roll * e_roll - g.kd_roll * col["p"]
        aileron = np.minimum(np.maximum(raw, -self.aileron_limit), self.aileron_limit)
        ok = (aileron == raw) | ((aileron > raw) == (e_roll > 0))
        self._i_roll += np.where(ok, g.ki_roll * e_roll * g.dt, 0.0)
        out: np.ndarray = aileron
        return out

    def _allocate(self, aileron: np.ndarray, elevator: np.ndarray,
                  throttle: np.ndarray) -> np.ndarray:
        """Normalised actions (N, A) for effective commands, as
        :meth:`PIDAutopilot.allocate`."""
        a = aileron / self.aileron_limit
        e = elevator / self.elevator_limit
        t = 2.0 * throttle - 1.0
        cols = [a, e, t] if self.action_mode == "effective" else [a, -a, e, e, t]
        return np.clip(np.stack(cols, axis=1).astype(np.float32), -1.0, 1.0)

    def _check_period(self, info: Mapping[str, Any]) -> None:
        """:meth:`PIDAutopilot.check_period` on the vector env's (N,) ``info["time"]``:
        checked on the first environments whose time advanced since the previous call."""
        t = info.get("time")
        if not (isinstance(t, np.ndarray) and t.shape == (self.num,)):
            return
        if self._time is not None:
            step = t - self._time
            moved = step > 0.0
            if moved.any():
                self._period_checked = True
                worst = step[moved][np.argmax(np.abs(step[moved] - self.gains.dt))]
                if abs(worst - self.gains.dt) > 1e-9 * max(1.0, worst):
                    raise period_error(type(self).__name__, self.gains.dt, float(worst))
        self._time = t.astype(np.float64, copy=True)

    def _start(self, obs: np.ndarray, rows: np.ndarray) -> None:
        """Take over rows at the environment's trim (as :meth:`PIDAutopilot._start`)."""
        a = obs[rows, self._action:self._action + self.n_actions]
        if self.action_mode == "effective":
            ail, ele, thr = a[:, 0], a[:, 1], a[:, 2]
        else:
            ail, ele, thr = 0.5 * (a[:, 0] - a[:, 1]), 0.5 * (a[:, 2] + a[:, 3]), a[:, 4]
        self._i_roll[rows] = ail * self.aileron_limit
        self._elevator_trim[rows] = ele * self.elevator_limit
        self._i_airspeed[rows] = 0.5 * (thr + 1.0)
        self._pitch_trim[rows] = obs[rows, self._idx["theta"]]
        self._i_altitude[rows] = 0.0
        self._started[rows] = True
