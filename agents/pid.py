"""Classical successive-loop-closure autopilot for the Aerosonde (fault-blind).

Loops (Beard & McLain, *Small Unmanned Aircraft*, ch. 6, with gains tuned on this model):

* roll -> aileron: PI on roll error with rate damping;
* pitch -> elevator: PD on pitch error (inner loop); altitude -> pitch command: PI;
* airspeed -> throttle: PI.

Integrators use conditional integration (no integration while the output saturates in
the direction of the error) as anti-windup, and start at the trim the environment reports
on reset (the previous-action entries of the first observation), so the autopilot takes
over a trimmed aircraft without a transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uasfault_env.env import OBSERVATION_NAMES

_IDX = {name: i for i, name in enumerate(OBSERVATION_NAMES)}
_ACTION = len(OBSERVATION_NAMES)  # first previous-action entry


@dataclass(frozen=True)
class PIDGains:
    """Loop gains (SI units, rad; outputs in rad of effective surface or throttle fraction)."""

    kp_roll: float = 0.6  #: rad aileron per rad roll error
    ki_roll: float = 0.2  #: rad aileron per rad s
    kd_roll: float = 0.02  #: rad aileron per rad/s roll rate
    kp_pitch: float = 1.0  #: rad elevator per rad pitch error
    kd_pitch: float = 0.25  #: rad elevator per rad/s pitch rate
    kp_altitude: float = 0.01  #: rad pitch per m
    ki_altitude: float = 0.002  #: rad pitch per m s
    max_pitch_command: float = math.radians(15.0)  #: rad
    kp_airspeed: float = 0.08  #: throttle per m/s
    ki_airspeed: float = 0.03  #: throttle per m s
    dt: float = 0.01  #: controller period, s (the environment's step)


class PIDAutopilot:
    """Fault-blind cruise autopilot: holds airspeed, altitude and roll from the observation.

    Works in the environment's ``"effective"`` action mode (aileron, elevator, throttle).

    Example:
        >>> import gymnasium as gym, uasfault_env
        >>> env = gym.make("UASFault-v0", faults="none")
        >>> pilot = PIDAutopilot()
        >>> obs, info = env.reset(seed=0); pilot.reset()
        >>> obs, *_ = env.step(pilot.act(obs, info))
    """

    def __init__(self, gains: PIDGains | None = None, aileron_limit: float = math.radians(15.0),
                 elevator_limit: float = math.radians(25.0)) -> None:
        self.gains = gains or PIDGains()
        self.aileron_limit = aileron_limit
        self.elevator_limit = elevator_limit
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Clear the integrators; they are re-initialised from the first observation."""
        self._started = False
        self._i_roll = 0.0
        self._i_altitude = 0.0
        self._i_airspeed = 0.0
        self._pitch_trim = 0.0
        self._elevator_trim = 0.0

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Normalised ``[aileron, elevator, throttle]`` for this observation."""
        g = self.gains
        obs = np.asarray(observation, dtype=np.float64)
        phi, theta = obs[_IDX["phi"]], obs[_IDX["theta"]]
        p, q = obs[_IDX["p"]], obs[_IDX["q"]]
        e_roll = -obs[_IDX["roll_error"]]
        e_alt = -obs[_IDX["altitude_error"]]
        e_va = -obs[_IDX["airspeed_error"]]
        if not self._started:
            self._start(obs)

        # Airspeed -> throttle (PI).
        thr_raw = self._i_airspeed + g.kp_airspeed * e_va
        throttle = min(max(thr_raw, 0.0), 1.0)
        if throttle == thr_raw or (throttle > thr_raw) == (e_va > 0):
            self._i_airspeed += g.ki_airspeed * e_va * g.dt
        # Altitude -> pitch command (PI), pitch -> elevator (PD).
        theta_raw = self._pitch_trim + self._i_altitude + g.kp_altitude * e_alt
        theta_cmd = min(max(theta_raw, -g.max_pitch_command), g.max_pitch_command)
        if theta_cmd == theta_raw:
            self._i_altitude += g.ki_altitude * e_alt * g.dt
        # Positive elevator pitches the nose down, hence the signs.
        ele_raw = self._elevator_trim - g.kp_pitch * (theta_cmd - theta) + g.kd_pitch * q
        elevator = min(max(ele_raw, -self.elevator_limit), self.elevator_limit)
        # Roll -> aileron (PI + rate damping).
        ail_raw = self._i_roll + g.kp_roll * e_roll - g.kd_roll * p
        aileron = min(max(ail_raw, -self.aileron_limit), self.aileron_limit)
        if aileron == ail_raw or (aileron > ail_raw) == (e_roll > 0):
            self._i_roll += g.ki_roll * e_roll * g.dt
        del phi
        return np.array([aileron / self.aileron_limit, elevator / self.elevator_limit,
                         2.0 * throttle - 1.0], dtype=np.float32)

    def _start(self, obs: np.ndarray) -> None:
        """Take over at the environment's trim (previous action of the reset observation)."""
        a = obs[_ACTION:_ACTION + 3]
        self._i_roll = float(a[0]) * self.aileron_limit
        self._elevator_trim = float(a[1]) * self.elevator_limit
        self._i_airspeed = 0.5 * (float(a[2]) + 1.0)
        self._pitch_trim = float(obs[_IDX["theta"]])
        self._started = True
