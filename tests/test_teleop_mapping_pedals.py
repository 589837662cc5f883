"""Pedals (dead zone, modes, keyboard fallback, device lines) and the session on the
kinematic stand-in: lift speed, head tilt, base drive, grippers, e-stop."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from aharobot.teleop.mapping import CAMERA_FACING_OPERATOR, PRECISE_SCALE, ArmMapping, Status
from aharobot.teleop.pedals import (
    BASE_SPEED_M_S,
    BASE_TURN_RAD_S,
    DEAD_ZONE,
    GRIPPER_RATE_PER_S,
    KEY_HOLD_S,
    LIFT_SPEED_M_S,
    KeyboardPedals,
    KeyEvent,
    LinePedals,
    Mode,
    PedalCommands,
    PedalState,
    dead_zone,
    parse_pedal_line,
)
from aharobot.teleop.session import LOOK_AHEAD_M, MAX_STEP_S, HeadGeometry, TeleopSession
from aharobot.teleop.standin import SIDES, KinematicRobot

DT = 1.0 / 30.0


@dataclass
class Handle:
    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.5]))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))


def test_dead_zone_is_ten_percent_and_full_travel_gives_full_output() -> None:
    assert pytest.approx(0.10) == DEAD_ZONE
    assert dead_zone(0.0) == dead_zone(0.099) == dead_zone(-0.1) == 0.0
    assert dead_zone(0.11) > 0.0 and dead_zone(-0.11) < 0.0
    assert dead_zone(1.0) == 1.0 and dead_zone(-1.0) == -1.0
    assert dead_zone(0.55) == pytest.approx(0.5)  # the rest of the travel rescaled
    assert dead_zone(3.0) == 1.0  # an out-of-range reading is clipped


def test_mode_toggles_on_each_press_and_nothing_moves_without_the_dead_man() -> None:
    pedals = PedalCommands()
    assert pedals.mode == Mode.ARM
    full = PedalState((1.0, 1.0), dead_man=True)
    arm = pedals.update(full)
    assert arm.lift_speed == LIFT_SPEED_M_S and arm.v == arm.w == 0.0
    pedals.update(PedalState((1.0, 1.0), mode_pressed=True, dead_man=True))
    held = pedals.update(PedalState((1.0, -1.0), mode_pressed=True, dead_man=True))
    assert pedals.mode == Mode.BASE  # held down: one toggle only
    assert (held.v, held.w) == (BASE_SPEED_M_S, -BASE_TURN_RAD_S) and held.lift_speed == 0.0
    released = pedals.update(PedalState((1.0, 1.0), dead_man=False))
    assert (released.v, released.w, released.lift_speed, released.gripper_rate) == (0, 0, 0, 0)


def test_keyboard_events_map_to_pedal_states() -> None:
    keys = KeyboardPedals()
    keys.feed(KeyEvent("space", 0.0))
    keys.feed(KeyEvent("w", 0.0))
    keys.feed(KeyEvent("a", 0.1))
    state = keys.read(0.2)
    assert state.dead_man and state.axes == (1.0, -1.0) and not state.estop
    keys.feed(KeyEvent("w", 0.3, down=False))  # a keyboard that reports releases
    assert keys.read(0.3).axes == (0.0, -1.0)
    # a terminal reports no releases: a key counts as held for KEY_HOLD_S after its press
    assert keys.read(0.1 + KEY_HOLD_S + 0.01).axes == (0.0, 0.0)
    assert not keys.read(KEY_HOLD_S + 0.01).dead_man
    keys.feed(KeyEvent("escape", 2.0))
    assert keys.read(10.0).estop  # latched


def test_pedal_device_lines_are_checked() -> None:
    assert parse_pedal_line("0.5 -1 1 1 0") == PedalState((0.5, -1.0), True, True, False)
    for bad in ("0.5 0 1 1", "2 0 0 1 0", "0 0 0 2 0", "a b c d e"):
        with pytest.raises(ValueError):
            parse_pedal_line(bad)
    device = LinePedals(io.StringIO("0.5 0 0 1 0\ngarbage\n"))
    assert device.read(0.0).dead_man
    assert device.read(0.1) == PedalState() and device.errors == 1  # released, no motion
    assert device.read(0.2) == PedalState()  # nothing more from the device


def session() -> tuple[KinematicRobot, TeleopSession]:
    robot = KinematicRobot()
    mappings = {side: ArmMapping(side, robot.arms[side], robot) for side in SIDES}
    return robot, TeleopSession(robot, mappings)


def run(s: TeleopSession, frames: int, state: PedalState, t0: float = 0.0) -> float:
    for k in range(frames):
        s.step(t0 + k * DT, {side: Handle() for side in SIDES}, state)
    return t0 + frames * DT


def test_lift_pedal_moves_the_lifts_at_half_a_metre_per_second() -> None:
    robot, s = session()
    start = {side: robot.q[side].copy() for side in SIDES}
    end = run(s, 16, PedalState((1.0, 0.0), dead_man=True))
    duration = end - DT  # from the first frame (it engages) to the last
    for side in SIDES:
        assert robot.q[side][0] - start[side][0] == pytest.approx(LIFT_SPEED_M_S * duration)
        pose_change = robot.arm_pose(side)[:3, 3] - robot.arms[side].fk(start[side])[:3, 3]
        np.testing.assert_allclose(pose_change, [0, 0, LIFT_SPEED_M_S * duration], atol=1e-6)


def test_head_tilt_follows_the_lift() -> None:
    robot, s = session()
    head = HeadGeometry.of()
    tilts = []
    for _ in range(3):
        run(s, 6, PedalState((-1.0, 0.0), dead_man=True))  # down
        lift = np.mean([robot.q[side][0] for side in SIDES])
        assert robot.head_tilt == pytest.approx(head.tilt(lift))
        # it looks at the carriage LOOK_AHEAD_M ahead
        drop = math.tan(robot.head_tilt) * LOOK_AHEAD_M
        assert head.head_z - drop == pytest.approx(head.carriage_z + lift)
        tilts.append(robot.head_tilt)
    assert tilts[0] < tilts[1] < tilts[2]  # lifts lower, head further down


def test_base_mode_drives_and_arm_mode_stops_the_base() -> None:
    robot, s = session()
    run(s, 1, PedalState(mode_pressed=True, dead_man=True))
    assert s.mode == Mode.BASE
    run(s, 2, PedalState((0.55, 0.0), dead_man=True), t0=1.0)
    assert robot.drives[-1] == pytest.approx((0.5 * BASE_SPEED_M_S, 0.0))
    run(s, 1, PedalState((0.55, 0.0), dead_man=False), t0=2.0)
    assert robot.drives[-1] == (0.0, 0.0)


def test_gripper_pedal_closes_the_grippers_within_zero_to_one() -> None:
    robot, s = session()
    run(s, 90, PedalState((0.0, 1.0), dead_man=True))
    assert all(robot.grippers[side] == 1.0 for side in SIDES)
    # after a pause the first step integrates MAX_STEP_S at most
    run(s, 10, PedalState((0.0, -1.0), dead_man=True), t0=10.0)
    expected = 1.0 - GRIPPER_RATE_PER_S * (MAX_STEP_S + 9 * DT)
    assert all(robot.grippers[side] == pytest.approx(expected) for side in SIDES)


def test_estop_latches_and_nothing_is_sent_after_it() -> None:
    robot, s = session()
    run(s, 3, PedalState((0.0, 0.0), dead_man=True))
    step = s.step(1.0, {side: Handle() for side in SIDES}, PedalState(dead_man=True, estop=True))
    assert step.stopped and robot.stopped
    sent = len(robot.targets)
    after = s.step(1.1, {side: Handle() for side in SIDES}, PedalState((1.0, 0.0), dead_man=True))
    assert after.stopped and len(robot.targets) == sent  # the stand-in raises on any target


def test_one_arm_lost_holds_while_the_other_tracks() -> None:
    _, s = session()
    run(s, 2, PedalState(dead_man=True))
    step = s.step(1.0, {"right": None, "left": Handle()}, PedalState(dead_man=True))
    assert step.arms["right"].status == Status.LOST
    assert step.arms["left"].status == Status.TRACKING


def test_the_precise_key_halves_the_motion_without_moving_the_arm() -> None:
    robot, s = session()
    keys = KeyboardPedals()
    keys.feed(KeyEvent("space", 0.0))
    s.step(0.0, {side: Handle() for side in SIDES}, keys.read(0.0))  # engages
    before = robot.arm_pose("right")
    keys.feed(KeyEvent("p", 0.1))
    keys.feed(KeyEvent("space", 0.1))
    step = s.step(0.1, {side: Handle() for side in SIDES}, keys.read(0.1))
    assert step.commands.precise and step.arms["right"].status == Status.ENGAGED
    np.testing.assert_allclose(robot.arm_pose("right"), before, atol=1e-9)
    moved_handle = Handle(np.array([0.02, 0.0, 0.5]))
    s.step(0.2, {side: moved_handle for side in SIDES}, keys.read(0.2))
    moved = robot.arm_pose("right")[:3, 3] - before[:3, 3]
    np.testing.assert_allclose(moved, PRECISE_SCALE * (CAMERA_FACING_OPERATOR @ [0.02, 0, 0]),
                               atol=1e-6)  # fmt: skip
