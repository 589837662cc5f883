"""Cameras as frame sources: the robot's head and wrist cameras simulated from its joint
positions (`SimulatedCamera`, `robot_cameras`), and webcams (`Webcam`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .simulated import SimulatedCamera, camera_pose
from .source import CAMERA_NAMES, FrameSource
from .webcam import CameraError, Webcam

if TYPE_CHECKING:
    from ..robot import Robot


def robot_cameras(robot: Robot, width: int = 320, height: int = 240) -> dict[str, FrameSource]:
    """The head and both wrist cameras, rendered from `robot.positions()` at each read."""
    return {name: SimulatedCamera(name, robot.positions, robot.description, width, height)
            for name in CAMERA_NAMES}  # fmt: skip


__all__ = ["CAMERA_NAMES", "CameraError", "FrameSource", "SimulatedCamera", "Webcam",
           "camera_pose", "robot_cameras"]  # fmt: skip
