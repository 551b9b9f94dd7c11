"""Controllers that fly ``UASFault-v0``: one protocol, classical and fault-tolerant PID."""

from agents.base import Controller
from agents.ftpid import FaultTolerantPID, FTParams, MissingDetectorError
from agents.pid import PIDAutopilot, PIDGains

__all__ = ["Controller", "FTParams", "FaultTolerantPID", "MissingDetectorError",
           "PIDAutopilot", "PIDGains"]
