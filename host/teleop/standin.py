"""An in-process robot for the mapping: the arms are where they were last commanded (the
FK of the streamed joints), and every command is recorded. It refuses joint targets beyond
the chain's limits, so a test catches any unreachable pose the mapping would send."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kinematics import arm_kinematics, pose
from ..kinematics.arm import ArmKinematics

SIDES = ("right", "left")
# A working pose in front of the robot: 0.45 m forward, 0.3 m to the side, 0.7 m up, the
# tool pitched 0.8 rad down (comfortably inside every joint's limits).
START_XYZ = (0.45, 0.30, 0.70)
START_PITCH_RAD = 0.8


def start_pose(side: str) -> np.ndarray:
    x, y, z = START_XYZ
    return pose([x, y if side == "left" else -y, z], [0.0, START_PITCH_RAD, 0.0])


class LimitViolation(AssertionError):
    pass


@dataclass
class KinematicRobot:
    arms: dict[str, ArmKinematics] = field(
        default_factory=lambda: {side: arm_kinematics(side) for side in SIDES})  # fmt: skip
    q: dict[str, np.ndarray] = field(default_factory=dict)
    targets: list[tuple[str, np.ndarray]] = field(default_factory=list)
    grippers: dict[str, float] = field(default_factory=dict)
    head_tilt: float | None = None
    drives: list[tuple[float, float]] = field(default_factory=list)
    holds: dict[str, int] = field(default_factory=dict)
    stopped: bool = False

    def __post_init__(self) -> None:
        for side, arm in self.arms.items():
            self.q.setdefault(side, arm.ik(start_pose(side)))

    def arm_pose(self, arm: str) -> np.ndarray:
        return self.arms[arm].fk(self.q[arm])

    def joint_positions(self, arm: str) -> np.ndarray:
        return self.q[arm].copy()

    def stream_joint_targets(self, arm: str, q: np.ndarray) -> None:
        if self.stopped:
            raise LimitViolation("a joint target after the e-stop")
        q = np.asarray(q, dtype=float)
        for joint, value in zip(self.arms[arm].chain.joints, q, strict=True):
            if not (np.isfinite(value) and joint.lower - 1e-9 <= value <= joint.upper + 1e-9):
                raise LimitViolation(f"{arm}.{joint.name} = {value} beyond its limits")
        self.q[arm] = q.copy()
        self.targets.append((arm, q.copy()))

    def set_gripper(self, arm: str, closure: float) -> None:
        self.grippers[arm] = closure

    def set_head_tilt(self, angle: float) -> None:
        self.head_tilt = angle

    def drive(self, v: float, w: float) -> None:
        self.drives.append((v, w))

    def hold(self, arm: str) -> None:
        self.holds[arm] = self.holds.get(arm, 0) + 1

    def estop(self) -> None:
        self.stopped = True
