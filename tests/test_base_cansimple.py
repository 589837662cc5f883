"""The ODrive CAN Simple wire format (fw-v0.5.6) as `aharobot.base.cansimple` writes and
reads it: frame ids, little-endian layouts, heartbeat bits, error decoding."""

from __future__ import annotations

import struct

import pytest
from aharobot.base import cansimple as cs
from aharobot.base.cansimple import AxisError, Command, Heartbeat
from hypothesis import given
from hypothesis import strategies as st


def test_frame_id_is_node_shifted_by_five_or_command() -> None:
    # The protocol page's own example: axis 0x01, command 0x0C -> 0x2C.
    assert cs.arbitration_id(0x01, Command.SET_INPUT_POS) == 0x2C
    assert cs.split_id(0x2C) == (1, Command.SET_INPUT_POS)


@given(st.integers(0, cs.MAX_NODE_ID), st.sampled_from(list(Command)))
def test_split_id_inverts_arbitration_id(node: int, command: Command) -> None:
    arbitration = cs.arbitration_id(node, command)
    assert arbitration < 1 << 11  # a standard 11-bit id
    assert cs.split_id(arbitration) == (node, command)


@pytest.mark.parametrize("node", [-1, cs.MAX_NODE_ID + 1])
def test_node_ids_outside_six_bits_are_refused(node: int) -> None:
    with pytest.raises(ValueError, match="node id"):
        cs.arbitration_id(node, Command.HEARTBEAT)


def test_commands_fit_five_bits_and_payloads_one_frame() -> None:
    assert len({int(c) for c in Command}) == len(Command)
    assert all(0 < c <= cs.COMMAND_MASK for c in Command)
    assert all(layout.size <= 8 for layout in cs.LAYOUT.values())


def test_set_input_pos_layout() -> None:
    data = cs.input_pos_payload(1.5, vel_ff=0.25, torque_ff=-0.1)
    assert len(data) == 8
    assert struct.unpack_from("<f", data, 0)[0] == 1.5
    assert int.from_bytes(data[4:6], "little", signed=True) == round(0.25 / cs.FF_SCALE)
    assert int.from_bytes(data[6:8], "little", signed=True) == round(-0.1 / cs.FF_SCALE)
    saturated = cs.input_pos_payload(0.0, vel_ff=1e6)
    assert int.from_bytes(saturated[4:6], "little", signed=True) == 32767


def test_heartbeat_bytes() -> None:
    raw = (AxisError.WATCHDOG_TIMER_EXPIRED).to_bytes(4, "little") + bytes(
        [cs.AxisState.CLOSED_LOOP_CONTROL, 1, 0, cs.TRAJECTORY_DONE_BIT])
    beat = Heartbeat.decode(raw)
    assert beat.axis_error == AxisError.WATCHDOG_TIMER_EXPIRED
    assert beat.state == cs.AxisState.CLOSED_LOOP_CONTROL
    assert beat.motor_error and not beat.encoder_error
    assert beat.trajectory_done and not beat.controller_error
    assert Heartbeat.decode(beat.encode()) == beat


def test_heartbeat_of_an_unknown_state_keeps_the_number() -> None:
    raw = bytes(4) + bytes([5, 0, 0, 0])  # 5 is no AxisState of 0.5.6
    assert Heartbeat.decode(raw).state == 5


def test_short_frames_read_as_zero_padded() -> None:
    assert cs.unpack(Command.SET_AXIS_REQUESTED_STATE, b"\x08") == (8,)


def test_errors_decode_into_names_and_reasons() -> None:
    lines = cs.describe_errors(AxisError.WATCHDOG_TIMER_EXPIRED | AxisError.ESTOP_REQUESTED)
    assert lines[0].startswith("watchdog_timer_expired (")
    assert lines[1] == f"estop_requested ({cs.ERROR_HINTS[AxisError][AxisError.ESTOP_REQUESTED]})"
    assert cs.describe_errors(AxisError.NONE) == []
    assert cs.describe_errors(cs.MotorError(0x100000000 | 0x8000_0000_0000)) == [
        "unknown_voltage_command", "unknown bits 0x800000000000"]


def test_hints_belong_to_their_own_error_class() -> None:
    # The same bit means different things in different words.
    assert int(AxisError.INVALID_STATE) == int(cs.ControllerError.OVERSPEED)
    assert cs.describe_errors(cs.ControllerError.OVERSPEED) == [
        f"overspeed ({cs.ERROR_HINTS[cs.ControllerError][cs.ControllerError.OVERSPEED]})"]
    assert "calibrated" in cs.describe_errors(AxisError.INVALID_STATE)[0]
    assert cs.describe_errors(AxisError.SENSORLESS_ESTIMATOR_FAILED) == [
        "sensorless_estimator_failed"]  # 0x80, as ControllerError.SPINOUT_DETECTED
