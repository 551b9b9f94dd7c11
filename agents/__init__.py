"""Controllers that fly ``UASFault-v0``: the protocol, classical PID, and more to come."""

from agents.base import Controller
from agents.pid import PIDAutopilot, PIDGains

__all__ = ["Controller", "PIDAutopilot", "PIDGains"]
