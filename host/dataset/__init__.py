"""Demonstrations for imitation learning as LeRobot datasets (format v3.0): the record
loop, LeRobot's writer behind a queue, and the replay of an episode. LeRobot itself is
the `lerobot` extra; nothing here imports it until a dataset is written or read."""

from .recorder import RecordResult, RecordSettings
from .replay import load_episode, replay
from .robot_io import RobotIO
from .session import DatasetOptions, Recording, open_io, record

__all__ = ["DatasetOptions", "RecordResult", "RecordSettings", "Recording", "RobotIO",
           "load_episode", "open_io", "record", "replay"]
