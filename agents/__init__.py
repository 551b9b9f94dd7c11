"""Controllers that fly ``UASFault-v0``: one protocol, classical, fault-tolerant, learned.

``SB3Policy`` (stable-baselines3, the ``rl`` extra) is imported on first use, so that
``import agents`` does not need torch.
"""

from typing import Any

from agents.base import Controller
from agents.ftpid import FaultTolerantPID, FTParams, MissingDetectorError
from agents.pid import PIDAutopilot, PIDGains

__all__ = ["Controller", "FTParams", "FaultTolerantPID", "MissingDetectorError",
           "PIDAutopilot", "PIDGains", "SB3Policy"]


def __getattr__(name: str) -> Any:
    if name == "SB3Policy":
        from agents.sb3_policy import SB3Policy

        return SB3Policy
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
