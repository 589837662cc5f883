"""The robot API end to end on the simulated robot (four SIL boards and the base on one
clock, in this process): the joint namespace, moves across boards arriving together,
reach measured by forward kinematics of the plant's true shafts, the base's 1 m and 90 deg,
one e-stop stopping everything, park; reach over several plants, each its own robot.

One simulated robot serves the module's first tests; the e-stop test runs last of them
(the tests on a robot of their own follow: meanwhile the first robot's clock runs on)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import numpy as np
import pytest
from aharobot.base import BaseFault
from aharobot.base.cansimple import AxisState
from aharobot.errors import BoardFaultError, UnknownJointError
from aharobot.kinematics import Unreachable, pose
from aharobot.reach_finish import wait_still
from aharobot.robot import ARRIVAL_TOLERANCE, PARK_POSE, REACH_TOLERANCE_M, Robot
from aharobot.sil.robot_sim import BOARD_NAMES
from aharobot.sim import family
from conftest import need_sil_library

BASE_TOLERANCE = 0.02  # 2 % of the distance and of the angle
# Plants whose lone wrist servos come to rest: above a gear gap of ~1.1 deg (default
# friction) the lone wrist-yaw servo under the board's P slope hunts across its gap without
# end (+-12 counts at 1.8 deg, measured), and no correction from the host holds it.
RESTING_GAP_DEG = (0.5, 1.05)
HUNTING_GAP_DEG = 1.6


@pytest.fixture(scope="module")
def robot() -> Iterator[Robot]:
    need_sil_library()
    with Robot.simulated(seed=3) as simulated:
        simulated.enable()
        yield simulated


def true_arm_joints(robot: Robot, side: str) -> np.ndarray:
    """The arm's joints as the plant has them (shaft angles, carriage height), not as the
    firmware reads them."""
    truth = robot.sim.true_joints()
    return np.array([truth[d.board][d.joint] for d in robot.arm(side).drives])


def test_every_board_and_the_joint_namespace(robot: Robot) -> None:
    assert sorted(robot.boards) == sorted(BOARD_NAMES)
    assert robot.joints["left.lift"].board == "lift"
    assert robot.joints["left.lift"].joint == "lift_left"
    assert robot.joints["right.elbow"].board == "right_arm"
    board, joint = robot.joint("head.pan")
    assert (board.name, joint.name) == ("head", "pan")
    board, joint = robot.joint("left_arm.elbow")  # board names still work
    assert (board.name, joint.name) == ("left_arm", "elbow")
    with pytest.raises(UnknownJointError, match=r"left\.shoulder"):
        robot.joint("left.knee")


def test_a_move_across_boards_arrives_together(robot: Robot) -> None:
    targets = {"left.shoulder": 0.25, "head.pan": -0.15, "right.lift": 0.12}
    start = robot.positions(targets)
    located = {name: robot.joint(name) for name in targets}
    samples: list[tuple[float, dict[str, float]]] = []

    def record() -> None:
        truth = robot.sim.true_joints()
        samples.append((robot.sim.clock(), {
            name: truth[board.name][joint.name] for name, (board, joint) in located.items()
        }))

    robot.sim.every(0.015, record)
    duration = robot.move(targets)
    # When each joint first covered 90 % of its travel: together, within 15 % of the move.
    reached = {}
    for name, q in targets.items():
        travel = q - start[name]
        reached[name] = next(
            t for t, values in samples if (values[name] - start[name]) / travel >= 0.9
        )
    assert max(reached.values()) - min(reached.values()) < 0.15 * duration
    final = robot.positions(targets)
    for name, q in targets.items():
        kind = robot.joint(name)[1].kind
        assert final[name] == pytest.approx(q, abs=ARRIVAL_TOLERANCE[kind])


@pytest.mark.parametrize(
    ("side", "offset", "rpy"),
    [("left", (0.06, -0.04, 0.05), (0.0, 0.0, 0.3)), ("right", (-0.05, -0.03, 0.08), (0.0,) * 3)],
)
def test_reach_ends_within_2_mm_at_the_true_shafts(
    robot: Robot, side: str, offset: tuple[float, ...], rpy: tuple[float, ...]
) -> None:
    arm = robot.arm(side)
    start = arm.fk(robot.arm_joints(side))
    target = pose(start[:3, 3] + np.array(offset), rpy)
    target[:3, :3] = target[:3, :3] @ start[:3, :3]
    result = robot.reach(side, target)
    truth = arm.fk(true_arm_joints(robot, side))
    assert np.linalg.norm(truth[:3, 3] - target[:3, 3]) < REACH_TOLERANCE_M
    assert len(result.stream.t) > 10  # it was a stream, not a jump


def reach_from_here(robot: Robot, side: str, rng: np.random.Generator) -> tuple[float, str]:
    """Reach a point drawn in a +-6 cm cube around the tool (orientation kept, drawn again
    where unreachable): its distance from the target at the true shafts, and the finish."""
    arm = robot.arm(side)
    while True:
        target = arm.fk(true_arm_joints(robot, side))
        target[:3, 3] += rng.uniform(-0.06, 0.06, 3)
        try:
            result = robot.reach(side, target)
        except Unreachable:
            continue
        truth = arm.fk(true_arm_joints(robot, side))
        return float(np.linalg.norm(truth[:3, 3] - target[:3, 3])), result.finish


def test_an_unreachable_pose_moves_nothing(robot: Robot) -> None:
    before = robot.arm_joints("left")
    with pytest.raises(Unreachable, match="reach"):
        robot.reach("left", pose([2.0, 0.3, 0.5]))
    assert np.allclose(robot.arm_joints("left"), before, atol=0.01)


def test_the_base_drives_1_m_and_turns_90_degrees(robot: Robot) -> None:
    sim = robot.sim.base
    x0 = sim.pose.x
    robot.drive(0.2, 0.0, seconds=5.0)
    assert sim.pose.x - x0 == pytest.approx(1.0, rel=BASE_TOLERANCE)
    theta0 = sim.pose.theta
    robot.drive(0.0, math.pi / 8, seconds=4.0)
    assert sim.pose.theta - theta0 == pytest.approx(math.pi / 2, rel=BASE_TOLERANCE)


def test_park_zeroes_arms_and_head_and_turns_their_torque_off(robot: Robot) -> None:
    robot.park()
    status = robot.status()
    for name in PARK_POSE:
        assert status.boards[robot.joints[name].board].joints[name].q == pytest.approx(
            0.0, abs=0.02
        )
    for board in status.boards.values():
        assert board.torque_off == (board.role != "lift")
    with pytest.raises(BoardFaultError, match="torque is off"):
        robot.move({"left.elbow": 0.1})
    robot.enable()


def test_one_estop_stops_every_board_and_the_base(robot: Robot) -> None:
    robot.drive(0.1, 0.0)
    assert robot.estop() == []
    robot.sim.sleep(0.3)  # the heartbeats of both axes come every 100 ms
    status = robot.status()
    assert status.all_stopped, status
    for name, sil in robot.sim.boards.items():
        assert status.boards[name].estopped
        if sil.sim is not None:  # servo boards: torque off in the firmware itself
            assert not any(sil.joint_torque(j) for j in range(sil.joint_count))
    for axis in (sim.left_axis, sim.right_axis) if (sim := robot.sim.base) else ():
        assert axis.state == AxisState.IDLE
    with pytest.raises(BoardFaultError, match="estop"):
        robot.move({"left.elbow": 0.1})
    with pytest.raises(BaseFault, match="e-stopped"):
        robot.drive(0.1, 0.0)  # latched until enable(), as on the boards
    robot.clear()
    robot.enable()
    robot.drive(0.0, 0.2, seconds=0.5)
    assert robot.status().base.enabled


def test_the_reach_tracking_bench_measures_the_true_tool(capsys) -> None:
    from aharobot.bench import reach_tracking

    points = np.array([[0.0, 0.0, 0.0], [0.5, 0.2, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    distances = reach_tracking.distance_to_segment(points, np.zeros(3), np.array([1.0, 0, 0]))
    assert distances == pytest.approx([0.0, 0.2, 1.0, 1.0])
    assert reach_tracking.main(["--lines", "2", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert "2 straight lines" in out and "final: median" in out
    assert reach_tracking.main(["--plants", "1", "--lines", "1"]) == 0
    out = capsys.readouterr().out
    assert "over 2 plants x 1 lines" in out and "wrist at rest: median" in out


def test_the_view_draws_each_chain_to_its_tool_point(tmp_path) -> None:
    from aharobot.kinematics import load
    from aharobot.robot_view import chain_points, draw

    description = load()
    arm = description.arm("left").chain
    q = np.array([0.3, 0.2, -0.4, 0.1, 0.2, 0.0])
    points = chain_points(arm, q)
    assert np.allclose(points[-1], arm.fk(q)[:3, 3])
    assert len(points) == len(arm.joints) + 2  # base origin, each joint, the tool point
    path = draw(description, {"left.lift": 0.3, "head.pan": 0.2}, tmp_path / "robot.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("interrupted", [False, True])
def test_leaving_the_block_parks_or_only_turns_the_torque_off(interrupted: bool) -> None:
    """Normally the robot parks (joint zero) then torques off; on an exception (Ctrl-C
    alike) nothing moves, the arms and head torque off; the lifts hold either way."""
    need_sil_library()
    kept: list = []

    class Stop(Exception):
        pass

    with pytest.raises(Stop) if interrupted else contextlib.nullcontext(), \
            Robot.simulated(seed=5) as robot:
        robot.enable()
        robot.move({"left.elbow": 0.2})
        kept.append((robot.sim, robot.sim.close))
        robot.sim.close = lambda: None  # kept open to look at the boards afterwards
        if interrupted:
            raise Stop
    sim, close = kept[0]
    try:
        elbow = sim.boards["left_arm"].sim.plant.joint_angle_rad("elbow")
        assert elbow == pytest.approx(0.2 if interrupted else 0.0, abs=0.02)
        for name, sil in sim.boards.items():
            torque = [sil.joint_torque(j) for j in range(sil.joint_count)]
            assert any(torque) == (name == "lift"), name
    finally:
        close()


def simulated_plants() -> list[tuple[int, object]]:
    """(seed, parameters): two more draws of the default plant's servos, and two plants of
    a family over every range but the gear gap (friction x0.7..2, noise up to 1 count)."""
    drawn = family.draw(2, seed=11, ranges={"backlash_deg": list(RESTING_GAP_DEG)})
    return [(1, None), (4, None)] + [(p.seed % 1000, p.params()) for p in drawn]


@pytest.mark.parametrize(("seed", "params"), simulated_plants())
def test_every_reach_ends_within_2_mm_on_several_plants(seed: int, params: object) -> None:
    need_sil_library()
    rng = np.random.default_rng(seed)
    with Robot.simulated(seed=seed, params=params, base=False) as robot:
        robot.enable()
        robot.move({"left.lift": 0.3, "right.lift": 0.3})
        for side in ("left", "right"):
            for _ in range(4):
                error, finish = reach_from_here(robot, side, rng)
                assert error < REACH_TOLERANCE_M, (side, error, finish)


def test_a_hunting_lone_servo_is_never_taken_for_still() -> None:
    """On a gear gap the lone wrist cannot rest in, the finish sees it moving."""
    need_sil_library()
    plant = family.default_plant()
    params = plant.params().with_overrides({"backlash": {"gap_deg": HUNTING_GAP_DEG}})
    with Robot.simulated(seed=2, params=params, base=False) as robot:
        robot.enable()
        robot.move({"left.wrist_yaw": 0.3}, wait=False)
        robot.sim.sleep(1.0)
        assert wait_still(robot["left_arm"], ["wrist_yaw"], timeout_s=3.0) is None
        robot.estop()  # no park on a joint that does not settle


def test_a_correction_stays_within_the_effort_bound_and_the_limits() -> None:
    """The P term of a corrected command never asks more than the effort fraction of the
    stall threshold, a joint within a count is left alone, and the limits hold."""
    from types import SimpleNamespace

    from aharobot.reach_finish import CORRECTION_EFFORT_FRACTION, _corrected
    from aharobot.units import RAD_PER_COUNT

    config = SimpleNamespace(ratio=1.0, kp=10.0 / RAD_PER_COUNT, stall_pwm=300, u_max=800,
                             q_min=-1.0, q_max=0.5)
    board = SimpleNamespace(joint_config=lambda _name: config)
    bound = CORRECTION_EFFORT_FRACTION * config.stall_pwm / config.kp
    goals = {"far": 0.2, "near": 0.2, "edge": 0.5}
    readings = {"far": 0.2 - 100 * RAD_PER_COUNT, "near": 0.2 - 0.5 * RAD_PER_COUNT,
                "edge": 0.5 - 20 * RAD_PER_COUNT}
    offsets = dict.fromkeys(goals, 0.0)
    for _ in range(5):  # the offsets grow step by step, the commands stay bounded
        commands = _corrected(board, list(goals), goals, readings, offsets)
        assert "near" not in commands
        assert abs(commands["far"] - readings["far"]) <= bound + 1e-12
        assert commands["edge"] <= config.q_max
