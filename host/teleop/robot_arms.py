"""The teleoperation mapping's robot (`ArmRobot`) over the real robot API, `aharobot.Robot`
(its boards, simulated or real): arm joint targets as streams (`Robot.stream`, so each
board's command watchdog holds the arm if the loop stops), the grippers and the head tilt
as one-shot targets when they change, a hold as one-shot targets at the last streamed
ones (the stream ends quietly, the arm stays there), the base through `Robot.drive`.

    with Robot.simulated() as robot:
        robot.enable()
        arms = RobotArms(robot)
        mappings = {side: ArmMapping(side, robot.arm(side), arms) for side in SIDES}
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .standin import SIDES, start_pose

if TYPE_CHECKING:
    from ..robot import Robot

# Closure 0 (open) .. 1 (closed) spans the gripper joint's configured limits, q_min open:
# the finger travel per servo angle is not published (calibrate the limits on the build).
GRIPPER = "gripper"
HEAD_TILT = "head.tilt"
RESEND_RAD = 1e-4  # a gripper or head target that changed less than this is not sent again


def working_pose(robot: Robot) -> dict[str, float]:
    """Joint targets of both arms at the stand-in's start pose (`standin.start_pose`): the
    tools in front of the robot, well inside every limit, where the mapping starts."""
    targets = {}
    for side in SIDES:
        arm = robot.arm(side)
        q = arm.ik(start_pose(side))
        targets.update({f"{side}.{n}": float(v) for n, v in zip(arm.names, q, strict=True)})
    return targets


class RobotArms:
    """`aharobot.teleop.mapping.ArmRobot` over an `aharobot.Robot`."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.arms = {side: robot.arm(side) for side in SIDES}
        self._names = {side: [f"{side}.{n}" for n in arm.names] for side, arm in self.arms.items()}
        self._commanded: dict[str, float] = {}
        self._streaming: set[str] = set()  # arms whose last targets were a stream
        self._driving = False  # the base got a command
        self.stopped = False

    # -- reading -----------------------------------------------------------------------
    def joint_positions(self, arm: str) -> np.ndarray:
        """The arm's measured joints (lift m, then rad), within the chain's limits: a lift
        on its home switch reads a hair below zero."""
        chain = self.arms[arm].chain
        return np.clip(self.robot.arm_joints(arm), chain.lower, chain.upper)

    def arm_pose(self, arm: str) -> np.ndarray:
        return self.arms[arm].fk(self.joint_positions(arm))

    def commanded(self) -> dict[str, float]:
        """The last target sent to each robot joint ("left.shoulder", "head.tilt", ...)."""
        return dict(self._commanded)

    # -- commands ----------------------------------------------------------------------
    def stream_joint_targets(self, arm: str, q: np.ndarray) -> None:
        targets = dict(zip(self._names[arm], (float(v) for v in q), strict=True))
        self.robot.stream(targets)
        self._commanded.update(targets)
        self._streaming.add(arm)

    def hold(self, arm: str) -> None:
        """End the arm's stream at its last targets (one-shot: the boards hold there
        without their watchdog tripping); nothing to do when it is not streaming."""
        if arm not in self._streaming or self.stopped:
            return
        self._streaming.discard(arm)
        self.robot.stream({n: self._commanded[n] for n in self._names[arm]}, one_shot=True)

    def set_gripper(self, arm: str, closure: float) -> None:
        name = f"{arm}.{GRIPPER}"
        board, info = self.robot.joint(name)
        config = board.joint_config(info.name)
        closure = min(1.0, max(0.0, float(closure)))
        self._one_shot(name, config.q_min + closure * (config.q_max - config.q_min))

    def set_head_tilt(self, angle: float) -> None:
        """rad below the horizontal: the head's tilt joint turns the camera down for a
        positive angle (its axis is the base's y at pan 0), within its configured limits."""
        if HEAD_TILT not in self.robot.joints:
            return  # no head board connected
        board, info = self.robot.joint(HEAD_TILT)
        config = board.joint_config(info.name)
        self._one_shot(HEAD_TILT, min(config.q_max, max(config.q_min, float(angle))))

    def _one_shot(self, name: str, q: float) -> None:
        last = self._commanded.get(name)
        if last is not None and abs(last - q) < RESEND_RAD:
            return
        self.robot.stream({name: q}, one_shot=True)
        self._commanded[name] = q

    def drive(self, v: float, w: float) -> None:
        """The base, if the robot has one; zeros before it ever moved are not sent (the
        first drive enables the base)."""
        if self.robot.base is None or (v == 0.0 and w == 0.0 and not self._driving):
            return
        self._driving = True
        self.robot.drive(v, w)

    def estop(self) -> None:
        self.stopped = True
        self.robot.estop()
