"""The RoboPilot handles as a LeRobot teleoperator (`--teleop.type=robopilot`)."""

from .config_robopilot import RoboPilotConfig
from .robopilot import RoboPilot

__all__ = ["RoboPilot", "RoboPilotConfig"]
