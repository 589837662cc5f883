"""The AhaRobot as a LeRobot robot (`--robot.type=aharobot`), simulated or real."""

from .aharobot import AhaRobot
from .config_aharobot import AhaRobotConfig

__all__ = ["AhaRobot", "AhaRobotConfig"]
