"""A lone servo's move settles within the default tolerance, move after move, on the
firmware's host build and the simulated arm (aha move JOINT POS --wait with no --tolerance)."""

from __future__ import annotations

import math

import pytest
from aharobot.board import LONE_SERVO_TOLERANCE_COUNTS, Board
from aharobot.link import Link
from aharobot.protocol import messages as m
from aharobot.units import AT_TARGET_COUNTS, RAD_PER_COUNT
from test_cli_sil import SilDevice
from test_host_fakeboard import FakeTransport

MOVES_DEG = (10.0, 0.0, 10.0, -20.0, 5.0, 0.0)


@pytest.fixture
def board():
    device = SilDevice()
    transport = FakeTransport(device, tick_s=0.001)  # type: ignore[arg-type]
    client = Board(Link(transport, timeout=0.25))
    yield client
    client.close()


@pytest.mark.parametrize("joint", ["wrist_roll", "wrist_yaw"])
def test_every_move_of_a_lone_servo_settles_within_the_default_tolerance(
    board: Board, joint: str
) -> None:
    board.enable(joint)
    tolerance = board.default_tolerance(joint)
    errors = []
    for deg in MOVES_DEG:
        result = board.move_until_settled({joint: math.radians(deg)})  # raises if not settled
        errors.append(result.error(joint) / RAD_PER_COUNT)
    assert all(abs(e) * RAD_PER_COUNT <= tolerance for e in errors), errors


@pytest.mark.parametrize("joint", ["wrist_roll", "wrist_yaw"])
def test_the_board_reports_at_target_where_the_host_counts_a_lone_servo_settled(
    board: Board, joint: str
) -> None:
    """One band on both sides (the schema's conventions): the board's at_target bit is set
    after every move the host's --wait counts as settled, however far in its gear gap."""
    board.enable(joint)
    errors = []
    for deg in MOVES_DEG:
        result = board.move_until_settled({joint: math.radians(deg)})
        errors.append(round(result.error(joint) / RAD_PER_COUNT, 1))
        state = board.current_states()[joint]
        assert state.status & m.JointStatus.AT_TARGET, (deg, errors)


def test_only_joints_without_counter_drive_get_the_lone_servo_band(board: Board) -> None:
    for joint in ("shoulder", "elbow"):
        assert board.joint_config(joint).counter_drive_enable
        assert board.default_tolerance(joint) == pytest.approx(AT_TARGET_COUNTS * RAD_PER_COUNT)
    lone = LONE_SERVO_TOLERANCE_COUNTS[m.JointMode.PWM_PID]
    assert board.default_tolerance("wrist_roll") == pytest.approx(lone * RAD_PER_COUNT)
