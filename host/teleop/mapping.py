"""The handle's pose to an arm's joint targets: clutch, precise mode, workspace limits,
inverse kinematics, and the safety holds (tracking lost, pose jumps, dead-man released).

Clutch: engaging captures the handle's pose H0 and the arm's present tool pose E0; from
then on the tool moves by the handle's motion since H0 (turned into the robot's frame by
`camera_to_robot`), p = p_E0 + s M (p_H - p_H0), R = (M R_H R_H0^T M^T)^s R_E0, with
s = 1, or PRECISE_SCALE in precise mode. Engaging sends nothing, so it never moves the arm.

Every command is checked before it is sent: the target's position is clamped into the
workspace box, then the closed-form IK is tried along the line from the last commanded
pose to the target (CLAMP_SAMPLES samples); the farthest sample the arm reaches (without
a branch jump) is sent and the step says why it stopped short. An unreachable pose is
never sent.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np

from ..kinematics.arm import JUMP_RAD, ArmKinematics
from ..kinematics.cartesian import interpolate
from ..kinematics.ik import Reason
from ..kinematics.transforms import axis_rotation, rotation_angle, rotation_log

PRECISE_SCALE = 0.5  # precise mode halves the motion
MAX_JUMP_M = 0.05  # a handle step larger than this between frames is a tracking error ...
MAX_JUMP_RAD = 0.5  # ... as is a turn larger than this (1.5 m/s, 15 rad/s at 30 frames/s)
CLAMP_SAMPLES = 16  # samples of the line from the last commanded pose to the target

# Camera frame (x right, y down, z forward) to robot frame (x forward, y left, z up) for a
# camera facing the operator: the hand moving towards the camera moves the tool forward,
# the operator's left (the image's right) is the robot's left.
CAMERA_FACING_OPERATOR = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


class ArmRobot(Protocol):
    """What the mapping needs from a robot (a simulated or real one behind an adapter)."""

    def arm_pose(self, arm: str) -> np.ndarray: ...  # 4x4 tool pose, base frame

    def joint_positions(self, arm: str) -> np.ndarray: ...  # (6,) lift m, then rad

    def stream_joint_targets(self, arm: str, q: np.ndarray) -> None: ...

    def set_gripper(self, arm: str, closure: float) -> None: ...  # 0 open .. 1 closed

    def set_head_tilt(self, angle: float) -> None: ...  # rad below the horizontal

    def drive(self, v: float, w: float) -> None: ...  # m/s, rad/s

    def hold(self, arm: str) -> None: ...  # stop streaming, keep the present joints

    def estop(self) -> None: ...


class HandleLike(Protocol):
    position: np.ndarray  # (3,) m, camera frame

    @property
    def rotation(self) -> np.ndarray: ...  # (3, 3) handle to camera


@dataclass(frozen=True)
class Workspace:
    """A box in the robot's base frame (m) the tool point is kept in."""

    low: tuple[float, float, float] = (0.10, -0.80, 0.05)
    high: tuple[float, float, float] = (0.85, 0.80, 1.55)

    def clamp(self, p: np.ndarray) -> np.ndarray:
        return np.clip(p, self.low, self.high)


class Status(Enum):
    TRACKING = "tracking"  # the target was sent as mapped
    CLAMPED = "clamped"  # a nearer pose was sent (or none): `note` says which limit
    ENGAGED = "engaged"  # the clutch took its reference: nothing sent
    LOST = "lost"  # no handle pose: holding
    JUMP = "jump"  # the handle pose jumped: rejected, holding
    RELEASED = "released"  # dead-man released: holding


HOLDS = (Status.LOST, Status.JUMP, Status.RELEASED)


@dataclass(frozen=True)
class ArmStep:
    status: Status
    q: np.ndarray | None = None  # the joint targets sent, if any
    target: np.ndarray | None = None  # the mapped tool pose before the limits
    note: str = ""


@dataclass
class ArmMapping:
    side: str
    kinematics: ArmKinematics
    robot: ArmRobot
    camera_to_robot: np.ndarray = field(default_factory=CAMERA_FACING_OPERATOR.copy)
    workspace: Workspace = Workspace()
    max_jump_m: float = MAX_JUMP_M
    max_jump_rad: float = MAX_JUMP_RAD

    def __post_init__(self) -> None:
        self.q = np.asarray(self.robot.joint_positions(self.side), dtype=float)
        self.engaged = False
        self._precise = False
        self._handle0: tuple[np.ndarray, np.ndarray] | None = None
        self._tool0 = self.kinematics.fk(self.q)
        self._last_seen: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def precise(self) -> bool:
        return self._precise

    @precise.setter
    def precise(self, on: bool) -> None:
        if on != self._precise:
            self._precise = on
            self.engaged = False  # re-engage at the next frame: the scale changes, not the pose

    @property
    def scale(self) -> float:
        return PRECISE_SCALE if self._precise else 1.0

    def step(self, handle: HandleLike | None, dead_man: bool, lift_dz: float = 0.0) -> ArmStep:
        """One frame: the handle's pose (camera frame) or None, the dead-man pedal, and the
        lift pedal's height change (m) this frame."""
        if handle is None:
            self._last_seen = None  # on its return the handle is compared with nothing stale
            return self._hold(Status.LOST, "tracking lost")
        p, r = np.asarray(handle.position, dtype=float), np.asarray(handle.rotation, dtype=float)
        last, self._last_seen = self._last_seen, (p, r)
        if last is not None:
            moved = float(np.linalg.norm(p - last[0]))
            turned = float(rotation_angle(r @ last[1].T))
            if moved > self.max_jump_m or turned > self.max_jump_rad:
                return self._hold(Status.JUMP, f"handle jumped {1000 * moved:.0f} mm, "
                                  f"{np.degrees(turned):.0f} deg in one frame")  # fmt: skip
        if not dead_man:
            return self._hold(Status.RELEASED, "dead-man pedal released")
        if not self.engaged:  # from where the arm is: it may have been moved while held
            self.q = np.asarray(self.robot.joint_positions(self.side), dtype=float)
            self._handle0, self._tool0 = (p, r), self.kinematics.fk(self.q)
            self.engaged = True
            return ArmStep(Status.ENGAGED)
        self._tool0[2, 3] += lift_dz
        target = self.map(p, r)
        step = self._send(target)
        if step.status != Status.TRACKING:
            self._tool0[2, 3] -= lift_dz  # no wind-up of the lift beyond what the arm did
        return step

    def map(self, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The tool pose the clutch maps a handle pose (camera frame) to."""
        assert self._handle0 is not None
        m = self.camera_to_robot
        p0, r0 = self._handle0
        turn = rotation_log(m @ r @ r0.T @ m.T) * self.scale
        angle = float(np.linalg.norm(turn))
        rotation = axis_rotation(turn / angle, angle) if angle > 1e-12 else np.eye(3)
        target = np.eye(4)
        target[:3, :3] = rotation @ self._tool0[:3, :3]
        target[:3, 3] = self._tool0[:3, 3] + self.scale * (m @ (p - p0))
        return target

    def _send(self, target: np.ndarray) -> ArmStep:
        boxed = target.copy()
        boxed[:3, 3] = self.workspace.clamp(target[:3, 3])
        notes = ["workspace box"] if not np.allclose(boxed[:3, 3], target[:3, 3]) else []
        start = self.kinematics.fk(self.q)
        s = np.linspace(0.0, 1.0, CLAMP_SAMPLES + 1)[1:]
        result = self.kinematics.ik_many(interpolate(start, boxed, s), self.q)
        ok = result.reason == Reason.OK
        steps = np.abs(np.nan_to_num(result.q - self.q, nan=np.inf))[:, 1:]
        ok &= np.all(steps <= JUMP_RAD, axis=1)  # a larger step is a branch change, not motion
        reached = int(np.argmin(ok)) if not ok.all() else len(s)  # samples reached in a row
        if reached < len(s):
            why = Reason(int(result.reason[reached]))
            notes.append(self.kinematics.solver.explain(result, reached) if why != Reason.OK
                         else "a joint would jump to another solution")  # fmt: skip
        if reached == 0:
            self.robot.hold(self.side)
            return ArmStep(Status.CLAMPED, None, target, "; ".join(notes))
        self.q = result.q[reached - 1].copy()
        self.robot.stream_joint_targets(self.side, self.q)
        status = Status.CLAMPED if notes else Status.TRACKING
        return ArmStep(status, self.q.copy(), target, "; ".join(notes))

    def _hold(self, status: Status, note: str) -> ArmStep:
        self.engaged = False  # motion resumes relative to the pose where it is re-engaged
        self.robot.hold(self.side)
        return ArmStep(status, note=note)
