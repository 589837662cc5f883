"""One arm's kinematics: forward kinematics and Jacobian from its chain, the closed-form
inverse, and straight-line Cartesian moves sampled into joint streams.

    from aharobot.kinematics import arm_kinematics, pose
    right = arm_kinematics("right")
    q = right.ik(pose([0.45, -0.40, 0.30]))          # Unreachable (one-line reason) if not
    stream = right.linear_move(q, pose([0.45, -0.30, 0.40]))
    stream.by_board(0)  # {"lift": {"lift_right": ...}, "right_arm": {"shoulder": ...}}
"""

from __future__ import annotations

import math

import numpy as np

from .cartesian import JointStream, Limits, interpolate, path_timing
from .description import Arm, Description, load
from .differential import dls_track
from .ik import ArmSolver, Reason, Solutions, Unreachable
from .transforms import Array

SAMPLE_PERIOD_S = 0.015  # one arm board tick (66.7 Hz)
JUMP_RAD = 0.3  # a step larger than this between samples is a branch change, not motion
PATH_TOLERANCE_M = 0.002  # a damped step farther than this from the line fails the move
PATH_TOLERANCE_RAD = math.radians(2.0)  # ... or turned this far from the path's orientation


class ArmKinematics:
    def __init__(self, arm: Arm, tool: str | None = None):
        self.side = arm.side
        self.chain = arm.chain
        self.tool = tool or arm.chain.default_tool
        self.solver = ArmSolver(arm.chain, self.tool)
        self.names = tuple(arm.chain.names)
        self.drives = tuple(j.drive for j in arm.chain.joints)

    def fk(self, q: Array) -> Array:
        return self.chain.fk(q, self.tool)

    def jacobian(self, q: Array) -> Array:
        return self.chain.jacobian(q, self.tool)

    def ik(self, target: Array, current: Array | None = None) -> Array:
        return self.solver.solve(target, current)

    def ik_many(self, targets: Array, current: Array | None = None) -> Solutions:
        return self.solver.solve_many(targets, current)

    def linear_move(
        self,
        start_q: Array,
        target: Array,
        limits: Limits | None = None,
        sample_period: float = SAMPLE_PERIOD_S,
    ) -> JointStream:
        """The tool from its pose at `start_q` to `target` on a straight line (orientation
        turning about one axis), timed by a task-space trapezoid, every `sample_period`
        s. Each sample takes the closed-form solution nearest the previous one; where that
        jumps (a branch change) or there is none, damped least-squares steps from the
        previous sample stand in, and the move fails (`Unreachable`) if they leave the line
        by more than PATH_TOLERANCE_M or turn off the path's orientation by more than
        PATH_TOLERANCE_RAD."""
        start_q = np.asarray(start_q, dtype=float)
        target = np.asarray(target, dtype=float)
        self.ik(target, start_q)  # the end must be reachable: its reason otherwise
        start = self.fk(start_q)
        timing = path_timing(start, target, limits or Limits())
        count = max(1, math.ceil(timing.duration / sample_period))
        t = np.append(np.arange(count) * sample_period, timing.duration)
        poses = interpolate(start, target, timing.position(t))
        q = np.empty((len(t), len(self.names)))
        q_prev = start_q
        deviation, damped = 0.0, 0
        for k, pose_k in enumerate(poses):
            result = self.solver.solve_many(pose_k[None], q_prev)
            step = result.q[0] - q_prev
            if result.reason[0] == Reason.OK and np.max(np.abs(step[1:])) <= JUMP_RAD:
                q_prev = result.q[0]
            else:
                tracked = dls_track(self.chain, pose_k, q_prev, tool=self.tool)
                damped += 1
                deviation = max(deviation, tracked.position_error)
                if (
                    tracked.position_error > PATH_TOLERANCE_M
                    or tracked.angle_error > PATH_TOLERANCE_RAD
                ):
                    raise self._off_line(result, step, k / (len(t) - 1), tracked.position_error)
                q_prev = tracked.q
            q[k] = q_prev
        return JointStream(t, q, self.names, self.drives, poses, deviation, damped)

    def _off_line(
        self, result: Solutions, step: Array, fraction: float, error: float
    ) -> Unreachable:
        """Why sample `fraction` of a line cannot be followed: the closed form's reason, or
        the joint that would have to jump (a branch change at a limit)."""
        where = f"the line leaves the arm's workspace at {100.0 * fraction:.0f} % of its length"
        if result.reason[0] != Reason.OK:
            return Unreachable(
                Reason(int(result.reason[0])), f"{where}: {self.solver.explain(result, 0)}"
            )
        joint = int(np.argmax(np.abs(step[1:]))) + 1
        return Unreachable(
            Reason.JOINT_LIMIT,
            f"{where}: {self.names[joint]} would jump {abs(step[joint]):.2f} rad to another "
            f"solution (damped steps stay {1000.0 * error:.1f} mm off the line)",
        )


def arm_kinematics(
    side: str, description: Description | None = None, tool: str | None = None
) -> ArmKinematics:
    """The kinematics of arm `side` ("left" or "right") of a description (the default one
    unless given)."""
    return ArmKinematics((description or load()).arm(side), tool)
