"""The robot as a dataset sees it: the state vector (every robot joint, the base's
odometry), the action vector (the commanded targets, the base's commanded twist), and
the cameras. Used by the recorder, the replay and the LeRobot robot plugin alike, so
a dataset recorded either way has the same features.

State names: the robot joints connected ("left.lift", "left.shoulder", ...,
"left.gripper", "head.pan", "head.tilt"; rad or m), then with a base "base.x",
"base.y" (m), "base.theta" (rad), "base.v" (m/s), "base.w" (rad/s) from its odometry.
Action names: the same robot joints (their commanded targets), then "base.v", "base.w"
(the commanded twist).
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .frames import CameraSet
from .telemetry import LatestTelemetry

if TYPE_CHECKING:
    from ..cameras import FrameSource
    from ..kinematics import Description
    from ..robot import Robot

BASE_STATE = ("base.x", "base.y", "base.theta", "base.v", "base.w")
BASE_ACTION = ("base.v", "base.w")


def joint_names(robot: Robot) -> list[str]:
    """The robot joints a dataset carries: every connected one but the base's wheels
    (the base is its odometry and twist)."""
    return [name for name in robot.joints if not name.startswith("base.")]


def described_names(description: Description, base: bool) -> tuple[list[str], list[str]]:
    """State and action names of the whole robot of `description` (every board connected),
    known before connecting."""
    joints = [name for name in description.drives() if not name.startswith("base.")]
    return ([*joints, *(BASE_STATE if base else ())], [*joints, *(BASE_ACTION if base else ())])


class RobotIO:
    """State, action and images of a robot for a dataset; `send` commands an action."""

    def __init__(self, robot: Robot, frame_rate_hz: float,
                 cameras: Mapping[str, FrameSource] | None = None) -> None:
        self.robot = robot
        self.frame_period_s = 1.0 / frame_rate_hz
        self.joints = joint_names(robot)
        self.has_base = robot.base is not None
        self.state_names = [*self.joints, *(BASE_STATE if self.has_base else ())]
        self.action_names = [*self.joints, *(BASE_ACTION if self.has_base else ())]
        self.telemetry = LatestTelemetry(robot, frame_rate_hz)
        self.cameras = CameraSet(cameras or {})
        self._lock = threading.Lock()
        self._commanded: dict[str, float] = {}
        self._twist = (0.0, 0.0)
        self._base_running = False
        if not self.telemetry.wait_all():
            missing = sorted(set(robot.boards) - set(self.telemetry.states().keys()))
            raise TimeoutError(f"no telemetry from {', '.join(missing) or 'a board'}")

    # -- reading ---------------------------------------------------------------------
    def state(self) -> dict[str, float]:
        """The newest measured state by name (no waiting: the last TELEMETRY of each board)."""
        positions = self.telemetry.positions()
        out = {name: float(positions[name]) for name in self.joints}
        if self.has_base:
            assert self.robot.base is not None
            odometry = self.robot.base.odometry()
            out.update(zip(BASE_STATE, (odometry.pose.x, odometry.pose.y, odometry.pose.theta,
                                        odometry.v, odometry.w), strict=True))  # fmt: skip
        return out

    def action(self, commanded: Mapping[str, float] | None = None) -> dict[str, float]:
        """The action by name: `commanded` targets (the last ones sent through `send`
        by default); a joint never commanded holds its measured position."""
        with self._lock:
            targets = dict(self._commanded if commanded is None else commanded)
            twist = self._twist
        missing = [n for n in self.joints if n not in targets]
        if missing:
            positions = self.telemetry.positions()
            targets.update({n: positions[n] for n in missing})
        out = {name: float(targets[name]) for name in self.joints}
        if self.has_base:
            out.update(zip(BASE_ACTION, twist, strict=True))
        return out

    def add_cameras(self, cameras: Mapping[str, FrameSource], paced: bool = False) -> None:
        """More cameras (e.g. simulated views fed by `telemetry.positions`); `paced`: read
        once per frame period (a rendered view answers at once), else as they deliver."""
        self.cameras.add(cameras, self.frame_period_s if paced else 0.0)

    def images(self) -> dict[str, np.ndarray]:
        return {name: frame.image for name, frame in self.cameras.latest().items()}

    def vector(self, values: Mapping[str, float], names: list[str]) -> np.ndarray:
        return np.array([values[n] for n in names], dtype=np.float32)

    # -- commanding ------------------------------------------------------------------
    def note_twist(self, v: float, w: float) -> None:
        """The base's commanded twist, when another part (the teleop session) sent it."""
        with self._lock:
            self._twist = (float(v), float(w))

    def note_targets(self, targets: Mapping[str, float]) -> None:
        with self._lock:
            self._commanded.update({k: float(v) for k, v in targets.items()})

    def send(self, action: Mapping[str, float]) -> dict[str, float]:
        """Joint targets of `action` as one stream sample to the boards (not waiting), its
        twist to the base; returns what was sent."""
        targets = {n: float(action[n]) for n in self.joints if n in action}
        if targets:
            self.robot.stream(targets)
        self.note_targets(targets)
        sent: dict[str, float] = dict(targets)
        if self.has_base and all(n in action for n in BASE_ACTION):
            v, w = (float(action[n]) for n in BASE_ACTION)
            if self._base_running or v or w:
                self.robot.drive(v, w)
                self._base_running = True
            self.note_twist(v, w)
            sent.update({"base.v": v, "base.w": w})
        return sent

    def close(self) -> None:
        self.cameras.close()
        self.telemetry.close()


class RecordingArms:
    """The teleop session's robot (`aharobot.teleop.robot_arms.RobotArms`) with every
    base twist it sends noted in the RobotIO, so the recorded action carries it."""

    def __init__(self, arms: Any, io: RobotIO) -> None:
        self._arms = arms
        self._io = io

    def drive(self, v: float, w: float) -> None:
        self._arms.drive(v, w)
        self._io.note_twist(v, w)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._arms, name)
