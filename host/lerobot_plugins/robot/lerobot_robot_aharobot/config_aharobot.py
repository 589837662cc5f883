"""`--robot.type=aharobot` options (draccus fields: `--robot.simulated=false`, ...)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig

ROBOT_TYPE = "aharobot"


@RobotConfig.register_subclass(ROBOT_TYPE)
@dataclass
class AhaRobotConfig(RobotConfig):
    # The whole robot simulated in this process (four boards' firmware and the base), or
    # the real one: every board found on the serial ports (or `ports`).
    simulated: bool = True
    sim_speed: float = 1.0  # simulated seconds per wall second (1: real time)
    ports: list[str] | None = None  # the boards' serial ports (default: probe them)
    can_channel: str | None = None  # the real base's CAN channel (none: no base)
    can_interface: str = "socketcan"
    # Cameras: on the simulated robot its rendered head and wrist views; on the real one
    # webcams, name -> cv2.VideoCapture index or path (e.g. {head: 0}).
    sim_cameras: bool = True
    webcams: dict[str, str] = field(default_factory=dict)
    camera_width: int = 320
    camera_height: int = 240
    frame_rate_hz: int = 30  # telemetry is asked for at twice this rate
