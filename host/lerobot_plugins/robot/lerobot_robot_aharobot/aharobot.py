"""`AhaRobot`: aharobot.Robot behind LeRobot's Robot interface. The observation is the
state vector of aharobot.dataset (every robot joint, the base's odometry) and the camera
images; the action is the joint targets and the base's twist, so lerobot-record writes
the same features as `aha teleop record`."""

from __future__ import annotations

from typing import Any

from aharobot.dataset.robot_io import RobotIO, described_names
from aharobot.dataset.session import open_io
from aharobot.kinematics import load
from lerobot.robots.robot import Robot as LeRobotRobot

from .config_aharobot import ROBOT_TYPE, AhaRobotConfig

# The AhaRobots connected in this process, newest last: the RoboPilot teleoperator maps
# the handles from the measured arms of the robot it drives.
CONNECTED: list[AhaRobot] = []


class AhaRobot(LeRobotRobot):
    config_class = AhaRobotConfig
    name = ROBOT_TYPE

    def __init__(self, config: AhaRobotConfig) -> None:
        super().__init__(config)
        self.config = config
        has_base = config.simulated or config.can_channel is not None
        self.state_names, self.action_names = described_names(load(), has_base)
        if config.simulated:
            names = ("head", "left_wrist", "right_wrist") if config.sim_cameras else ()
        else:
            names = tuple(config.webcams)
        self.cameras: dict[str, tuple[int, int, int]] = {
            n: (config.camera_height, config.camera_width, 3) for n in names}  # fmt: skip
        self.robot: Any = None
        self.io: RobotIO | None = None

    @property
    def observation_features(self) -> dict:
        return {**{n: float for n in self.state_names}, **self.cameras}

    @property
    def action_features(self) -> dict:
        return {n: float for n in self.action_names}

    @property
    def is_connected(self) -> bool:
        return self.io is not None

    @property
    def is_calibrated(self) -> bool:
        return True  # the boards keep their joint calibration (`aha calibrate`)

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def connect(self, calibrate: bool = True) -> None:
        from aharobot import Robot

        c = self.config
        if c.simulated:
            robot = Robot.simulated(speed=c.sim_speed)
        else:
            base = None
            if c.can_channel:
                from aharobot.base import Base

                base = Base.open(c.can_interface, c.can_channel)
            robot = Robot.connect(c.ports, base=base)
        try:
            robot.enable()
            cameras = None
            if not c.simulated:
                from aharobot.cameras import Webcam

                cameras = {n: Webcam(int(d) if d.isdigit() else d, n, c.camera_width,
                                     c.camera_height) for n, d in c.webcams.items()}  # fmt: skip
            size = (c.camera_width, c.camera_height) if c.sim_cameras else None
            io = open_io(robot, c.frame_rate_hz, cameras, size)
            if io.state_names != self.state_names:
                missing = sorted(set(self.state_names) - set(io.state_names))
                io.close()
                raise ConnectionError(f"AhaRobot: not connected: {', '.join(missing)}")
        except BaseException:
            robot.close()
            raise
        self.robot, self.io = robot, io
        CONNECTED.append(self)

    def get_observation(self) -> dict[str, Any]:
        if self.io is None:
            raise ConnectionError("AhaRobot is not connected")
        return {**self.io.state(), **self.io.images()}

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        if self.io is None:
            raise ConnectionError("AhaRobot is not connected")
        return self.io.send({k: float(v) for k, v in action.items()})

    def disconnect(self) -> None:
        if self in CONNECTED:
            CONNECTED.remove(self)
        io, robot, self.io, self.robot = self.io, self.robot, None, None
        if io is not None:
            io.close()
        if robot is not None:
            robot.close()
