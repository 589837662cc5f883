"""The clutch mapping against the kinematic stand-in robot: relative motion, precise mode,
workspace clamping, and the safety holds (lost tracking, jumps, dead-man)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest
from aharobot.kinematics.transforms import axis_rotation, rotation_angle
from aharobot.teleop.mapping import (
    CAMERA_FACING_OPERATOR,
    MAX_JUMP_M,
    PRECISE_SCALE,
    ArmMapping,
    Status,
    Workspace,
)
from aharobot.teleop.standin import KinematicRobot

SIDE = "right"
M = CAMERA_FACING_OPERATOR
HANDLE0 = np.array([0.02, -0.01, 0.5])  # camera frame, m
TOL_M = 1e-6  # closed-form IK and FK agree to far below this


@dataclass
class Handle:
    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))


def engaged(workspace: Workspace | None = None) -> tuple[KinematicRobot, ArmMapping]:
    robot = KinematicRobot()
    mapping = ArmMapping(SIDE, robot.arms[SIDE], robot, workspace=workspace or Workspace())
    assert mapping.step(Handle(HANDLE0), dead_man=True).status == Status.ENGAGED
    return robot, mapping


def at(*offset: float) -> Handle:
    """The handle at an offset (camera frame, m) from HANDLE0, not turned."""
    return Handle(HANDLE0 + np.array(offset))


def walk(mapping: ArmMapping, offsets, dead_man: bool = True):
    """Small steps to each camera-frame offset from HANDLE0 (below the jump threshold)."""
    return [mapping.step(at(*offset), dead_man) for offset in offsets]


def line(to, n: int = 10):
    return [np.asarray(to) * (k + 1) / n for k in range(n)]


def test_engaging_the_clutch_never_moves_the_arm() -> None:
    robot = KinematicRobot()
    before = robot.arm_pose(SIDE)
    mapping = ArmMapping(SIDE, robot.arms[SIDE], robot)
    # the handle far from anything the arm's pose corresponds to, and turned
    far = Handle(np.array([0.3, 0.2, 0.9]), axis_rotation([1.0, 1.0, 0.0], 1.2))
    assert mapping.step(far, dead_man=True).status == Status.ENGAGED
    assert robot.targets == []
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)
    # holding the handle still keeps the arm where it is
    step = mapping.step(far, dead_man=True)
    assert step.status == Status.TRACKING
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)


@pytest.mark.parametrize("precise", [False, True])
def test_relative_motion_maps_one_to_one_and_halves_in_precise_mode(precise: bool) -> None:
    robot, mapping = engaged()
    mapping.precise = precise
    walk(mapping, [np.zeros(3)])  # re-engages at the new scale
    start = robot.arm_pose(SIDE)
    offset = np.array([0.04, -0.03, -0.05])  # right, up, towards the camera
    steps = walk(mapping, line(offset))
    assert all(s.status == Status.TRACKING for s in steps)
    scale = PRECISE_SCALE if precise else 1.0
    moved = robot.arm_pose(SIDE)[:3, 3] - start[:3, 3]
    np.testing.assert_allclose(moved, scale * (M @ offset), atol=TOL_M)
    np.testing.assert_allclose(robot.arm_pose(SIDE)[:3, :3], start[:3, :3], atol=TOL_M)


@pytest.mark.parametrize("precise", [False, True])
def test_rotation_maps_relative_and_halves_in_precise_mode(precise: bool) -> None:
    robot, mapping = engaged()
    mapping.precise = precise
    walk(mapping, [np.zeros(3)])
    start = robot.arm_pose(SIDE)
    axis = np.array([0.0, 0.0, 1.0])  # the camera's optical axis: the robot's -x
    for k in range(1, 11):
        mapping.step(Handle(HANDLE0, axis_rotation(axis, 0.03 * k)), dead_man=True)
    turn = robot.arm_pose(SIDE)[:3, :3] @ start[:3, :3].T
    scale = PRECISE_SCALE if precise else 1.0
    expected = axis_rotation(M @ axis, scale * 0.3)
    assert float(rotation_angle(turn @ expected.T)) < 1e-6


def test_switching_precise_mode_does_not_move_the_arm() -> None:
    robot, mapping = engaged()
    walk(mapping, line([0.03, 0.0, 0.0], 5))
    before = robot.arm_pose(SIDE)
    mapping.precise = True
    step = mapping.step(at(0.03, 0.0, 0.0), dead_man=True)
    assert step.status == Status.ENGAGED
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)


def test_the_target_is_clamped_into_the_workspace_box_and_says_so() -> None:
    robot, mapping = engaged()
    start_z = robot.arm_pose(SIDE)[2, 3]
    box = Workspace(high=(0.85, 0.80, start_z + 0.02))
    robot, mapping = engaged(box)
    steps = walk(mapping, line([0.0, -0.08, 0.0]))  # 8 cm up
    assert steps[-1].status == Status.CLAMPED and "workspace box" in steps[-1].note
    assert robot.arm_pose(SIDE)[2, 3] == pytest.approx(start_z + 0.02, abs=TOL_M)


def test_an_unreachable_target_stops_at_the_reach_with_its_reason() -> None:
    robot, mapping = engaged()
    # 0.6 m towards the camera = 0.6 m forward: beyond the arm's reach
    steps = walk(mapping, line([0.0, 0.0, -0.6], 20))
    clamped = [s for s in steps if s.status == Status.CLAMPED]
    assert clamped, "the arm cannot reach 0.6 m further"
    assert "beyond" in clamped[-1].note or "limit" in clamped[-1].note
    # every target sent was within the joint limits (the stand-in refuses others) and the
    # arm went as far as it could towards the target
    reached = robot.arm_pose(SIDE)[0, 3]
    assert reached > KinematicRobot().arm_pose(SIDE)[0, 3] + 0.05
    arm = robot.arms[SIDE]
    with pytest.raises(Exception, match=r"beyond|limit"):
        arm.ik(clamped[-1].target, robot.q[SIDE])


def test_a_pose_jump_is_rejected_and_the_arm_holds() -> None:
    robot, mapping = engaged()
    walk(mapping, line([0.01, 0.0, 0.0], 2))
    before, sent = robot.arm_pose(SIDE), len(robot.targets)
    jump = mapping.step(at(0.01 + 1.5 * MAX_JUMP_M, 0.0, 0.0), dead_man=True)
    assert jump.status == Status.JUMP
    assert len(robot.targets) == sent and robot.holds[SIDE] >= 1
    # the pose where it jumped to is taken as a new reference: no jump of the arm
    step = mapping.step(at(0.01 + 1.5 * MAX_JUMP_M, 0.0, 0.0), dead_man=True)
    assert step.status == Status.ENGAGED
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)


def test_a_turn_jump_is_rejected() -> None:
    robot, mapping = engaged()
    step = mapping.step(Handle(HANDLE0, axis_rotation([1.0, 0.0, 0.0], 1.0)), dead_man=True)
    assert step.status == Status.JUMP and robot.targets == []


def test_lost_tracking_holds_and_resumes_relative_to_the_new_pose() -> None:
    robot, mapping = engaged()
    walk(mapping, line([0.02, 0.0, 0.0], 4))
    before, sent = robot.arm_pose(SIDE), len(robot.targets)
    for _ in range(3):
        assert mapping.step(None, dead_man=True).status == Status.LOST
    assert len(robot.targets) == sent and robot.holds[SIDE] == 3
    # back somewhere else: engages there, then moves relative to it
    assert mapping.step(at(0.2, 0.1, 0.0), dead_man=True).status == Status.ENGAGED
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)
    mapping.step(at(0.21, 0.1, 0.0), dead_man=True)
    moved = robot.arm_pose(SIDE)[:3, 3] - before[:3, 3]
    np.testing.assert_allclose(moved, M @ [0.01, 0.0, 0.0], atol=TOL_M)


def test_no_motion_without_the_dead_man_pedal() -> None:
    robot, mapping = engaged()
    steps = walk(mapping, line([0.05, 0.0, 0.0]), dead_man=False)
    assert all(s.status == Status.RELEASED for s in steps)
    assert robot.targets == []
    # pressed again: the hand's motion while released is not replayed
    before = robot.arm_pose(SIDE)
    assert walk(mapping, [[0.05, 0.0, 0.0]])[0].status == Status.ENGAGED
    np.testing.assert_allclose(robot.arm_pose(SIDE), before, atol=TOL_M)


def test_engaging_starts_from_where_the_robot_is_now() -> None:
    robot, mapping = engaged()
    mapping.step(None, dead_man=True)  # holding: something else moves the arm meanwhile
    moved_to = robot.arm_pose(SIDE)
    moved_to[1, 3] += 0.05
    robot.q[SIDE] = robot.arms[SIDE].ik(moved_to, robot.q[SIDE])
    assert walk(mapping, [[0.0, 0.0, 0.0]])[0].status == Status.ENGAGED
    walk(mapping, [[0.01, 0.0, 0.0]])
    np.testing.assert_allclose(robot.arm_pose(SIDE)[:3, 3] - moved_to[:3, 3],
                               M @ [0.01, 0.0, 0.0], atol=TOL_M)  # fmt: skip
