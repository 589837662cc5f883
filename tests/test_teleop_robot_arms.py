"""The teleoperation mapping on the real robot API (`RobotArms` over `Robot.simulated()`):
a synthetic handle circle mapped onto the right arm moves the simulated tool (forward
kinematics of the plant's true shafts) along the mapped targets; releasing the dead-man
holds the arm where it was last sent without tripping the boards' watchdog; the e-stop
stops every board and nothing more is sent; `aha teleop replay --sim` runs it all.

One simulated robot serves the tests of RobotArms (the e-stop test last of them); the CLI
runs its own."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from aharobot.errors import EXIT_OK, BoardFaultError, LimitError
from aharobot.robot import Robot
from aharobot.teleop.mapping import ArmMapping, Status
from aharobot.teleop.robot_arms import RobotArms, working_pose
from aharobot.teleop.trajectory import synthetic
from conftest import need_sil_library
from test_cli_fakeboard import aha

SIDE = "right"
RATE_HZ = 30.0
SIM_SPEED = 1.0  # simulated seconds per wall second while the handles are mapped
# The tool follows the streamed targets with the boards' own trapezoids, a few frames
# behind on the 40 mm circle: measured up to 12 mm (median 6 mm) at the true shafts.
FOLLOW_TOLERANCE_M = 0.025
# Held still, the arm ends within the robot API's reach tolerance of the last targets
# (a lone wrist servo stops a few counts short on friction; measured 1.6 mm).
HOLD_TOLERANCE_M = 0.003


@pytest.fixture(scope="module")
def robot() -> Iterator[Robot]:
    need_sil_library()
    with Robot.simulated(seed=2, base=False) as simulated:  # the arms only
        simulated.enable()
        simulated.move(working_pose(simulated))
        # From here on at most SIM_SPEED x real time: as fast as it runs, the simulation
        # could pass the boards' 300 ms watchdog while this thread computes one frame.
        simulated.sim.stop()
        simulated.sim.speed = SIM_SPEED
        simulated.sim.start()
        yield simulated


@pytest.fixture(scope="module")
def arms(robot: Robot) -> RobotArms:
    return RobotArms(robot)


def true_tool(robot: Robot) -> np.ndarray:
    truth = robot.sim.true_joints()
    arm = robot.arm(SIDE)
    return arm.fk(np.array([truth[d.board][d.joint] for d in arm.drives]))[:3, 3]


def commanded_tool(robot: Robot, arms: RobotArms) -> np.ndarray:
    arm = robot.arm(SIDE)
    commanded = arms.commanded()
    return arm.fk(np.array([commanded[f"{SIDE}.{n}"] for n in arm.names]))[:3, 3]


def no_watchdog_trip(robot: Robot) -> bool:
    status = robot.status()
    return all("command_timeout" not in status.boards[d.board].flags
               for d in robot.arm(SIDE).drives)  # fmt: skip


def test_the_true_tool_follows_a_mapped_handle_circle(robot: Robot, arms: RobotArms) -> None:
    arm = robot.arm(SIDE)
    mapping = ArmMapping(SIDE, arm, arms)
    assert np.allclose(arms.arm_pose(SIDE)[:3, 3], true_tool(robot), atol=0.003)
    errors, sent = [], []
    start = robot.timeline.clock()
    for frame in synthetic(3.0, RATE_HZ, arms=(SIDE,)):
        robot.timeline.sleep(start + frame.t - robot.timeline.clock())
        step = mapping.step(frame.handles[SIDE], dead_man=True)
        if step.q is not None:
            assert step.status == Status.TRACKING, step.note
            sent.append(arm.fk(step.q)[:3, 3])
            assert np.allclose(commanded_tool(robot, arms), sent[-1])
            errors.append(float(np.linalg.norm(true_tool(robot) - sent[-1])))
    assert len(sent) >= 80  # every frame but the first (the clutch engaging) sent targets
    path = np.array(sent)
    assert np.ptp(path, axis=0).max() > 0.05  # the 40 mm circle, turned into the base frame
    assert max(errors) < FOLLOW_TOLERANCE_M, f"max {1000 * max(errors):.1f} mm"
    assert no_watchdog_trip(robot)


def test_releasing_the_dead_man_holds_at_the_last_targets(robot: Robot, arms: RobotArms) -> None:
    mapping = ArmMapping(SIDE, robot.arm(SIDE), arms)
    frames = synthetic(1.0, RATE_HZ, arms=(SIDE,))
    for frame in frames[:10]:
        mapping.step(frame.handles[SIDE], dead_man=True)
        robot.timeline.sleep(1.0 / RATE_HZ)
    held = commanded_tool(robot, arms)
    for frame in frames[10:]:  # the handle moves on, the pedal is up
        assert mapping.step(frame.handles[SIDE], dead_man=False).status == Status.RELEASED
        robot.timeline.sleep(1.0 / RATE_HZ)
    robot.timeline.sleep(1.0)  # well past the boards' 300 ms watchdog
    assert np.allclose(commanded_tool(robot, arms), held)
    assert np.linalg.norm(true_tool(robot) - held) < HOLD_TOLERANCE_M
    assert no_watchdog_trip(robot)  # the hold ended the stream: nothing timed out


def test_the_head_and_gripper_get_one_shot_targets_within_their_limits(
    robot: Robot, arms: RobotArms
) -> None:
    arms.set_head_tilt(10.0)  # beyond the tilt's limit: clamped to it
    board, info = robot.joint("head.tilt")
    assert arms.commanded()["head.tilt"] == board.joint_config(info.name).q_max
    arms.set_gripper(SIDE, 1.0)
    board, info = robot.joint(f"{SIDE}.gripper")
    assert arms.commanded()[f"{SIDE}.gripper"] == board.joint_config(info.name).q_max


def test_robot_stream_sends_one_frame_per_board_and_checks_every_limit_first(
    robot: Robot, arms: RobotArms, monkeypatch: pytest.MonkeyPatch
) -> None:
    sent: list[tuple[str, dict[str, float]]] = []
    for board in robot.boards.values():
        def record(joints, name=board.name) -> None:
            sent.append((name, dict(joints)))

        monkeypatch.setattr(board, "stream_targets", record)
    here = arms.joint_positions(SIDE)
    names = [f"{SIDE}.{n}" for n in robot.arm(SIDE).names]
    robot.stream(dict(zip(names, here, strict=True)))
    assert sorted(name for name, _ in sent) == ["lift", "right_arm"]
    assert dict(sent)["lift"] == {"lift_right": pytest.approx(here[0])}
    assert len(dict(sent)["right_arm"]) == 5
    sent.clear()
    with pytest.raises(LimitError):
        robot.stream({"right.lift": here[0], "right.elbow": 10.0})
    assert sent == []  # the lift's target was fine, but nothing went out


def test_the_estop_stops_every_board_and_nothing_more_is_sent(
    robot: Robot, arms: RobotArms
) -> None:
    arms.estop()
    robot.timeline.sleep(0.3)
    assert robot.status().all_stopped
    with pytest.raises(BoardFaultError, match="e-stopped"):
        arms.stream_joint_targets(SIDE, arms.joint_positions(SIDE))
    arms.hold(SIDE)  # a hold after the e-stop sends nothing (and does not raise)


def test_replay_runs_on_the_simulated_robot_from_the_cli(capsys, tmp_path) -> None:
    need_sil_library()
    path = tmp_path / "c.csv"
    assert aha(capsys, "teleop", "synth", "--seconds", "1", "--out", str(path))[0] == EXIT_OK
    code, text, err = aha(capsys, "teleop", "replay", str(path), "--sim", "--sim-speed", "5",
                          "--every", "10")  # fmt: skip
    assert code == EXIT_OK, err
    assert "right: 29 tracking, 1 engaged" in text and "left: 29 tracking, 1 engaged" in text
    assert "58 joint targets sent" in text and "working pose" in err
