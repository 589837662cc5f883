"""`RoboPilot`: the handle-to-arm mapping (aharobot.teleop: clutch, workspace, IK, pedals,
safety holds) as a LeRobot teleoperator. It drives the AhaRobot connected in this
process (`--robot.type=aharobot`): the mapping reads that robot's measured arms, and the
targets it would send become the action LeRobot hands to the robot's `send_action`.

The action: every robot joint's target (the arms' streamed joints, the grippers and the
head tilt as the mapping sets them, the rest held at their last targets) and the base's
twist, the AhaRobot's action features.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from aharobot.dataset.robot_io import described_names
from aharobot.kinematics import load
from lerobot.teleoperators.teleoperator import Teleoperator

from .config_robopilot import TELEOP_TYPE, RoboPilotConfig


class ActionRobot:
    """The robot the mapping's RobotArms sees: reads go to the AhaRobot's robot, the
    targets it would stream are kept as the next action instead (LeRobot sends them);
    an e-stop goes to the robot at once."""

    def __init__(self, robot: Any) -> None:
        self._robot = robot
        self.targets: dict[str, float] = {}
        self.twist = (0.0, 0.0)

    def stream(self, targets: Mapping[str, float], *, one_shot: bool = False) -> None:
        for name, q in targets.items():
            board, info = self._robot.joint(name)
            board.check_target(info.name, q)
        self.targets.update({k: float(v) for k, v in targets.items()})

    def drive(self, v: float, w: float) -> None:
        self.twist = (float(v), float(w))

    def estop(self) -> list[str]:
        return self._robot.estop()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)


class RoboPilot(Teleoperator):
    config_class = RoboPilotConfig
    name = TELEOP_TYPE

    def __init__(self, config: RoboPilotConfig) -> None:
        super().__init__(config)
        self.config = config
        # the whole robot's until the connected AhaRobot's are known
        self.action_names = described_names(load(), True)[1]
        self.joints = [n for n in self.action_names if n not in ("base.v", "base.w")]
        self._robot: ActionRobot | None = None
        self._session: Any = None
        self._source: Any = None  # handle poses and pedals at time t
        self._start = 0.0

    @property
    def action_features(self) -> dict:
        return {n: float for n in self.action_names}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._source is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def connect(self, calibrate: bool = True) -> None:
        """Open the handles' source; bind to the AhaRobot now if it is connected already
        (lerobot-record connects the robot first), else at the first action
        (lerobot-teleoperate connects the teleoperator first)."""
        from lerobot_robot_aharobot.aharobot import CONNECTED

        self._source = self._open_source()
        if CONNECTED:
            self._bind()

    def _bind(self) -> None:
        from aharobot.dataset.pilot import teleop_session
        from aharobot.teleop.robot_arms import RobotArms, working_pose
        from lerobot_robot_aharobot.aharobot import CONNECTED

        if not CONNECTED:
            raise ConnectionError("RoboPilot drives an AhaRobot in this process: connect "
                                  "one (--robot.type=aharobot)")  # fmt: skip
        driven = CONNECTED[-1]
        robot = driven.robot
        self.action_names = list(driven.action_names)
        robot.move(working_pose(robot))  # the mapping starts with the arms in front
        self._robot = ActionRobot(robot)
        self._robot.targets.update(robot.positions(self.joints))
        self._session = teleop_session(RobotArms(self._robot), robot)
        self._session.pedals.precise = self.config.precise
        self._start = time.monotonic()

    def _open_source(self) -> Any:
        from aharobot.dataset.pilot import LiveHandles, ThreadedPedals, TrajectoryHandles
        from aharobot.teleop.pedals import LinePedals

        c = self.config
        pedals = ThreadedPedals(LinePedals(open(c.pedals))) if c.pedals else None  # noqa: SIM115
        if c.trajectory is not None:
            from pathlib import Path

            from aharobot.teleop.trajectory import read_trajectory

            return TrajectoryHandles(read_trajectory(Path(c.trajectory)), pedals)
        if c.intrinsics is None:
            raise ValueError("RoboPilot: give --teleop.trajectory, or --teleop.intrinsics "
                             "for a camera watching the handles")  # fmt: skip
        return LiveHandles(c.camera, c.intrinsics, c.handle, c.left_first_id, pedals)

    def get_action(self) -> dict[str, float]:
        if self._source is None:
            raise ConnectionError("RoboPilot is not connected")
        if self._session is None:
            self._bind()
        assert self._robot is not None
        t = time.monotonic() - self._start
        handles, pedals = self._source.at(t)
        self._session.step(t, handles, pedals)
        twist = dict(zip(("base.v", "base.w"), self._robot.twist, strict=True))
        values = {**self._robot.targets, **twist}
        return {n: values[n] for n in self.action_names}

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        pass

    def disconnect(self) -> None:
        if self._source is not None:
            self._source.close()
        self._session = self._robot = self._source = None
