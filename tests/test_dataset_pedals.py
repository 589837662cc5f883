"""The recording buttons (record: end or start an episode; discard: record it again) on
the pedal device's optional two fields and on the keyboard (enter, backspace), and the
handle trajectory as the recorder's pilot plays it (looped, buttons merged). No LeRobot
needed."""

from __future__ import annotations

import pytest
from aharobot.dataset.pilot import TrajectoryHandles, merge_buttons
from aharobot.teleop.pedals import (
    KEY_DISCARD,
    KEY_RECORD,
    KeyboardPedals,
    KeyEvent,
    PedalState,
    parse_pedal_line,
)
from aharobot.teleop.trajectory import synthetic


def test_a_pedal_line_may_carry_the_recording_buttons() -> None:
    state = parse_pedal_line("0 0 0 1 0 1 0")
    assert state.dead_man and state.record_pressed and not state.discard_pressed
    assert parse_pedal_line("0 0 0 1 0 0 1").discard_pressed
    assert parse_pedal_line("0.5 -1 1 1 0") == PedalState((0.5, -1.0), True, True, False)
    for bad in ("0 0 0 1 0 1", "0 0 0 1 0 1 2"):
        with pytest.raises(ValueError):
            parse_pedal_line(bad)


def test_enter_and_backspace_are_the_recording_keys() -> None:
    keys = KeyboardPedals()
    keys.feed(KeyEvent(KEY_RECORD, 0.0))
    assert keys.read(0.1).record_pressed and not keys.read(0.1).discard_pressed
    keys.feed(KeyEvent(KEY_RECORD, 0.2, down=False))
    keys.feed(KeyEvent(KEY_DISCARD, 0.3))
    assert keys.read(0.4).discard_pressed and not keys.read(0.4).record_pressed


def test_the_trajectory_loops_and_takes_the_buttons_of_another_source() -> None:
    frames = synthetic(1.0, 10.0)  # t = 0.0 .. 0.9
    source = TrajectoryHandles(frames, buttons=type("B", (), {
        "read": staticmethod(lambda t: PedalState(record_pressed=t > 1.0))})())
    handles, pedals = source.at(0.35)
    assert handles["right"] is frames[3].handles["right"] and pedals.dead_man
    assert not pedals.record_pressed
    handles, pedals = source.at(1.35)  # one loop later: the same frame
    assert handles["right"] is frames[3].handles["right"] and pedals.record_pressed


def test_merged_buttons_keep_the_trajectory_pedals() -> None:
    merged = merge_buttons(PedalState((0.5, 0.0), dead_man=True), PedalState(estop=True))
    assert merged.axes == (0.5, 0.0) and merged.dead_man and merged.estop
