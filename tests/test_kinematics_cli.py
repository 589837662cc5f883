"""`aha fk` and `aha ik`: values in, pose or joints out; an unreachable pose is one line and
exit code 2; fk reads the joints from the boards that drive them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from aharobot.errors import EXIT_OK, EXIT_USAGE
from aharobot.kinematics import arm_kinematics, matrix_rpy, pose
from aharobot.protocol import messages as m
from test_cli_fakeboard import aha, one_line_error
from test_host_fakeboard import FakeBoard, PtyServer

LEFT = arm_kinematics("left")


def printed_pose(out: str) -> tuple[np.ndarray, np.ndarray]:
    lines = {line.split()[0]: line.split()[1:4] for line in out.splitlines() if line.strip()}
    return np.array(lines["xyz"], dtype=float), np.radians(np.array(lines["rpy"], dtype=float))


def printed_joints(out: str) -> np.ndarray:
    values = []
    for joint in LEFT.names:
        line = next(x for x in out.splitlines() if x.split()[:1] == [joint])
        number = line.split()[1].rstrip("°")
        values.append(
            float(number) / 1000.0 if line.split()[2] == "mm" else math.radians(float(number))
        )
    return np.array(values)


def test_fk_prints_the_pose_of_given_joint_values(capsys) -> None:
    code, out, _ = aha(capsys, "fk", "left", "--joints", "300", "10", "-20", "5deg", "0.2rad", "0")
    assert code == EXIT_OK
    q = np.array([0.3, math.radians(10), math.radians(-20), math.radians(5), 0.2, 0.0])
    xyz, rpy = printed_pose(out)
    expected = LEFT.fk(q)
    np.testing.assert_allclose(xyz, expected[:3, 3], atol=1e-4)
    np.testing.assert_allclose(rpy, matrix_rpy(expected[:3, :3]), atol=1e-4)
    assert "lift.lift_left" in out and "left_arm.wrist_roll" in out


def test_ik_prints_joints_whose_fk_is_the_pose(capsys) -> None:
    code, out, _ = aha(capsys, "ik", "left", "0.40", "0.35", "0.50", "--rpy", "0", "20", "-30")
    assert code == EXIT_OK
    q = printed_joints(out)
    target = pose([0.40, 0.35, 0.50], np.radians([0, 20, -30]))
    np.testing.assert_allclose(LEFT.fk(q)[:3, 3], target[:3, 3], atol=2e-4)


@pytest.mark.parametrize(
    ("argv", "text"),
    [
        (["ik", "right", "1.5", "-0.4", "0.3"], "beyond the arm's reach"),
        (["ik", "right", "0.45", "-0.4", "2.5"], "beyond its range"),
        (["ik", "left", "nan", "0", "0"], "argument XYZ: must be in"),
        (["fk", "left", "--joints", "1", "2"], "takes 6 values"),
        (["fk", "left", "--joints", "300", "10x", "0", "0", "0", "0"], "10x"),
        (["fk", "left", "--joints", "300", "120", "0", "0", "0", "0"], "shoulder beyond"),
        (["ik", "left", "0.4", "0.3", "0.5", "--tool", "wand"], "no tool 'wand'"),
    ],
)
def test_bad_input_and_unreachable_poses_are_one_line_and_exit_2(capsys, argv, text) -> None:
    code, _, err = aha(capsys, *argv)
    assert code == EXIT_USAGE
    assert text in one_line_error(err)


def test_fk_reads_the_joints_of_the_boards_that_drive_the_arm(capsys) -> None:
    q = np.array([0.25, 0.3, -0.4, 0.1, 0.2, -0.3])
    arm_joints = tuple((name, (4 + i,)) for i, name in enumerate(LEFT.names[1:]))
    arm = FakeBoard(name="left_arm", joints=arm_joints)
    lift = FakeBoard(
        name="lift",
        role=m.BoardRole.LIFT,
        joints=(("lift_left", (1,)), ("lift_right", (2,))),
        lift_axes=2,
    )
    for joint, value in zip(arm.joints, q[1:], strict=True):
        joint.q = float(value)
    lift.joints[0].q = float(q[0])
    with PtyServer(arm) as arm_pty, PtyServer(lift) as lift_pty:
        code, out, err = aha(capsys, "fk", "left", "--ports", arm_pty.path, lift_pty.path)
    assert code == EXIT_OK, err
    xyz, _ = printed_pose(out)
    np.testing.assert_allclose(xyz, LEFT.fk(q)[:3, 3], atol=1e-4)


@pytest.mark.parametrize("command", ["fk", "ik"])
def test_help_has_examples(capsys, command) -> None:
    from aharobot import cli

    with pytest.raises(SystemExit) as done:
        cli.main([command, "--help"])
    out = capsys.readouterr().out
    assert done.value.code == EXIT_OK
    assert f"example:\n  aha {command}" in out and "exit codes:" in out


def test_ik_speed_bench_reports_every_case_and_its_check(capsys) -> None:
    from aharobot.bench import ik_speed

    assert ik_speed.main(["--poses", "20", "--runs", "2"]) == 0
    out = capsys.readouterr().out
    for case in ("closed form, single", "closed form, batched (20)", "FK, single"):
        assert f"{case}" in out
    error_mm = float(out.split("largest FK(IK(x)) - x: ")[1].split(" mm")[0])
    assert error_mm < 1e-4
