"""The ODrive "CAN Simple" protocol: every command id, payload layout and enum the base
uses, in this one place (the host client and the simulated ODrive both import it).

Source: ODrive firmware fw-v0.5.6 (the last open-source release, for ODrive v3.x boards),
odriverobotics/ODrive at tag fw-v0.5.6:
  - ids and layouts: docs/figures/can-protocol.csv (the "CAN Protocol" page) and
    Firmware/communication/can/can_simple.{hpp,cpp};
  - enums and error bits: tools/odrive/enums.py (generated from odrive-interface.yaml);
  - watchdog: Firmware/MotorControl/axis.cpp (watchdog_feed/watchdog_check) and
    can_simple.cpp, whose do_command feeds the axis watchdog on EVERY frame addressed to
    the axis before it handles it.
The 0.6.x firmware of ODrive Pro/S1 renumbers some of these (0x003 is Get_Error there,
with other payloads): this module follows 0.5.x only.

Frame: 11-bit standard id = node_id << 5 | command (node id 0..63, command 0..31); all
multi-byte fields little-endian. The Get_* commands are requests with the RTR bit set
(or an empty data frame); the axis answers with the same id and the payload below.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

FIRMWARE = "fw-v0.5.6"

NODE_ID_BITS = 6
COMMAND_BITS = 5
MAX_NODE_ID = (1 << NODE_ID_BITS) - 1
COMMAND_MASK = (1 << COMMAND_BITS) - 1
DEFAULT_BITRATE = 250_000  # odrive_can.hpp: can.config.baud_rate = CAN_BAUD_250K
HEARTBEAT_PERIOD_S = 0.100  # axis.config.can.heartbeat_rate_ms default (cyclic since 0.5.4)
ENCODER_PERIOD_S = 0.010  # axis.config.can.encoder_rate_ms default


class Command(enum.IntEnum):
    """Command ids of can_simple.hpp (fw-v0.5.6), the lower 5 bits of the frame id."""

    HEARTBEAT = 0x001  # axis -> host, cyclic
    ESTOP = 0x002  # host -> axis: sets AxisError.ESTOP_REQUESTED, the axis goes IDLE
    GET_MOTOR_ERROR = 0x003
    GET_ENCODER_ERROR = 0x004
    GET_SENSORLESS_ERROR = 0x005
    SET_AXIS_NODE_ID = 0x006
    SET_AXIS_REQUESTED_STATE = 0x007  # "Set_Axis_State"
    GET_ENCODER_ESTIMATES = 0x009  # also cyclic
    GET_ENCODER_COUNT = 0x00A
    SET_CONTROLLER_MODES = 0x00B  # "Set_Controller_Mode"
    SET_INPUT_POS = 0x00C
    SET_INPUT_VEL = 0x00D
    SET_INPUT_TORQUE = 0x00E
    SET_LIMITS = 0x00F
    SET_TRAJ_VEL_LIMIT = 0x011
    SET_TRAJ_ACCEL_LIMITS = 0x012
    SET_TRAJ_INERTIA = 0x013
    GET_IQ = 0x014
    REBOOT = 0x016
    GET_BUS_VOLTAGE_CURRENT = 0x017
    CLEAR_ERRORS = 0x018  # clears the errors of the whole ODrive (odrv.clear_errors())
    SET_LINEAR_COUNT = 0x019
    SET_POS_GAIN = 0x01A
    SET_VEL_GAINS = 0x01B
    GET_CONTROLLER_ERROR = 0x01D


# Payload of each command as a struct format (little-endian); absent: no payload.
# Set_Input_Pos: float pos [turn], int16 vel_ff [0.001 turn/s], int16 torque_ff [0.001 Nm].
# Heartbeat: u32 axis error, u8 axis state, u8 motor-error flag, u8 encoder-error flag,
# u8 controller-error flag whose bit 7 is "trajectory done".
LAYOUT: dict[Command, struct.Struct] = {
    Command.HEARTBEAT: struct.Struct("<IBBBB"),
    Command.GET_MOTOR_ERROR: struct.Struct("<Q"),
    Command.GET_ENCODER_ERROR: struct.Struct("<I"),
    Command.GET_SENSORLESS_ERROR: struct.Struct("<I"),
    Command.SET_AXIS_NODE_ID: struct.Struct("<I"),
    Command.SET_AXIS_REQUESTED_STATE: struct.Struct("<I"),
    Command.GET_ENCODER_ESTIMATES: struct.Struct("<ff"),  # pos [turn], vel [turn/s]
    Command.GET_ENCODER_COUNT: struct.Struct("<ii"),  # shadow count, count in cpr
    Command.SET_CONTROLLER_MODES: struct.Struct("<ii"),  # control mode, input mode
    Command.SET_INPUT_POS: struct.Struct("<fhh"),
    Command.SET_INPUT_VEL: struct.Struct("<ff"),  # vel [turn/s], torque ff [Nm]
    Command.SET_INPUT_TORQUE: struct.Struct("<f"),
    Command.SET_LIMITS: struct.Struct("<ff"),  # vel limit [turn/s], current limit [A]
    Command.SET_TRAJ_VEL_LIMIT: struct.Struct("<f"),  # [turn/s]
    Command.SET_TRAJ_ACCEL_LIMITS: struct.Struct("<ff"),  # accel, decel [turn/s^2]
    Command.SET_TRAJ_INERTIA: struct.Struct("<f"),
    Command.GET_IQ: struct.Struct("<ff"),  # setpoint, measured [A]
    Command.GET_BUS_VOLTAGE_CURRENT: struct.Struct("<ff"),  # [V], [A]
    Command.SET_LINEAR_COUNT: struct.Struct("<i"),
    Command.SET_POS_GAIN: struct.Struct("<f"),
    Command.SET_VEL_GAINS: struct.Struct("<ff"),
    Command.GET_CONTROLLER_ERROR: struct.Struct("<I"),
}
FF_SCALE = 0.001  # Set_Input_Pos feed-forward factor (vel_ff, torque_ff)
TRAJECTORY_DONE_BIT = 0x80  # heartbeat byte 7


class AxisState(enum.IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13


class ControlMode(enum.IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(enum.IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    MIX_CHANNELS = 4
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6
    MIRROR = 7
    TUNING = 8


class AxisError(enum.IntFlag):
    NONE = 0
    INVALID_STATE = 0x1
    MOTOR_FAILED = 0x40
    SENSORLESS_ESTIMATOR_FAILED = 0x80
    ENCODER_FAILED = 0x100
    CONTROLLER_FAILED = 0x200
    WATCHDOG_TIMER_EXPIRED = 0x800
    MIN_ENDSTOP_PRESSED = 0x1000
    MAX_ENDSTOP_PRESSED = 0x2000
    ESTOP_REQUESTED = 0x4000
    HOMING_WITHOUT_ENDSTOP = 0x20000
    OVER_TEMP = 0x40000
    UNKNOWN_POSITION = 0x80000


class MotorError(enum.IntFlag):
    NONE = 0
    PHASE_RESISTANCE_OUT_OF_RANGE = 0x1
    PHASE_INDUCTANCE_OUT_OF_RANGE = 0x2
    DRV_FAULT = 0x8
    CONTROL_DEADLINE_MISSED = 0x10
    MODULATION_MAGNITUDE = 0x80
    CURRENT_SENSE_SATURATION = 0x400
    CURRENT_LIMIT_VIOLATION = 0x1000
    MODULATION_IS_NAN = 0x10000
    MOTOR_THERMISTOR_OVER_TEMP = 0x20000
    FET_THERMISTOR_OVER_TEMP = 0x40000
    TIMER_UPDATE_MISSED = 0x80000
    CURRENT_MEASUREMENT_UNAVAILABLE = 0x100000
    CONTROLLER_FAILED = 0x200000
    I_BUS_OUT_OF_RANGE = 0x400000
    BRAKE_RESISTOR_DISARMED = 0x800000
    SYSTEM_LEVEL = 0x1000000
    BAD_TIMING = 0x2000000
    UNKNOWN_PHASE_ESTIMATE = 0x4000000
    UNKNOWN_PHASE_VEL = 0x8000000
    UNKNOWN_TORQUE = 0x10000000
    UNKNOWN_CURRENT_COMMAND = 0x20000000
    UNKNOWN_CURRENT_MEASUREMENT = 0x40000000
    UNKNOWN_VBUS_VOLTAGE = 0x80000000
    UNKNOWN_VOLTAGE_COMMAND = 0x100000000
    UNKNOWN_GAINS = 0x200000000
    CONTROLLER_INITIALIZING = 0x400000000
    UNBALANCED_PHASES = 0x800000000


class EncoderError(enum.IntFlag):
    NONE = 0
    UNSTABLE_GAIN = 0x1
    CPR_POLEPAIRS_MISMATCH = 0x2
    NO_RESPONSE = 0x4
    UNSUPPORTED_ENCODER_MODE = 0x8
    ILLEGAL_HALL_STATE = 0x10
    INDEX_NOT_FOUND_YET = 0x20
    ABS_SPI_TIMEOUT = 0x40
    ABS_SPI_COM_FAIL = 0x80
    ABS_SPI_NOT_READY = 0x100
    HALL_NOT_CALIBRATED_YET = 0x200


class ControllerError(enum.IntFlag):
    NONE = 0
    OVERSPEED = 0x1
    INVALID_INPUT_MODE = 0x2
    UNSTABLE_GAIN = 0x4
    INVALID_MIRROR_AXIS = 0x8
    INVALID_LOAD_ENCODER = 0x10
    INVALID_ESTIMATE = 0x20
    INVALID_CIRCULAR_RANGE = 0x40
    SPINOUT_DETECTED = 0x80


# One line of explanation for the errors a wheeled base meets most (from the brief/doc
# texts of odrive-interface.yaml, fw-v0.5.6); others are decoded by name only. Keyed by
# class first: the flag classes share bit values (AxisError.INVALID_STATE == 1 ==
# ControllerError.OVERSPEED as ints, so one flat dict would mix them up).
ERROR_HINTS: dict[type[enum.IntFlag], dict[int, str]] = {
    AxisError: {
        AxisError.INVALID_STATE: "a state was requested before it was allowed "
        "(motor not calibrated, or encoder not ready)",
        AxisError.MOTOR_FAILED: "see the motor error",
        AxisError.ENCODER_FAILED: "see the encoder error",
        AxisError.CONTROLLER_FAILED: "see the controller error",
        AxisError.WATCHDOG_TIMER_EXPIRED: "no frame reached the axis within "
        "axis.config.watchdog_timeout",
        AxisError.ESTOP_REQUESTED: "the Estop message was sent over CAN",
    },
    MotorError: {
        MotorError.CURRENT_LIMIT_VIOLATION: "the motor current exceeded its limit",
        MotorError.DRV_FAULT: "the gate driver reported a fault",
        MotorError.UNKNOWN_VBUS_VOLTAGE: "no valid bus voltage",
    },
    ControllerError: {
        ControllerError.OVERSPEED: "velocity beyond vel_limit * vel_limit_tolerance",
        ControllerError.SPINOUT_DETECTED: "mechanical and electrical power disagree "
        "(encoder slipped, or wrong encoder offset)",
    },
    EncoderError: {
        EncoderError.CPR_POLEPAIRS_MISMATCH: "encoder cpr and motor pole pairs disagree",
    },
}


def arbitration_id(node_id: int, command: int) -> int:
    if not 0 <= node_id <= MAX_NODE_ID:
        raise ValueError(f"ODrive node id {node_id} outside 0..{MAX_NODE_ID}")
    return node_id << COMMAND_BITS | (int(command) & COMMAND_MASK)


def split_id(arbitration: int) -> tuple[int, int]:
    """(node id, command) of a frame id."""
    return arbitration >> COMMAND_BITS, arbitration & COMMAND_MASK


def pack(command: Command, *values: float | int) -> bytes:
    layout = LAYOUT.get(command)
    if layout is None:
        if values:
            raise ValueError(f"{command.name} has no payload")
        return b""
    return layout.pack(*values)


def unpack(command: Command, data: bytes | bytearray) -> tuple:
    """The fields of a payload; a short frame is zero-padded (ODrive reads missing
    bytes as zero) and bytes past the layout are ignored."""
    layout = LAYOUT[command]
    raw = bytes(data[: layout.size]).ljust(layout.size, b"\0")
    return layout.unpack(raw)


def input_pos_payload(pos_turns: float, vel_ff: float = 0.0, torque_ff: float = 0.0) -> bytes:
    """Set_Input_Pos: the feed-forwards are int16 in units of 0.001 (saturated)."""

    def scaled(value: float) -> int:
        return max(-32768, min(32767, round(value / FF_SCALE)))

    return pack(Command.SET_INPUT_POS, pos_turns, scaled(vel_ff), scaled(torque_ff))


@dataclass(frozen=True)
class Heartbeat:
    axis_error: AxisError
    state: AxisState | int
    motor_error: bool
    encoder_error: bool
    controller_error: bool
    trajectory_done: bool

    @classmethod
    def decode(cls, data: bytes | bytearray) -> Heartbeat:
        error, state, motor, encoder, controller = unpack(Command.HEARTBEAT, data)
        return cls(
            axis_error=AxisError(error),
            state=_enum_or_int(AxisState, state),
            motor_error=bool(motor & 1),
            encoder_error=bool(encoder & 1),
            controller_error=bool(controller & ~TRAJECTORY_DONE_BIT & 0xFF),
            trajectory_done=bool(controller & TRAJECTORY_DONE_BIT),
        )

    def encode(self) -> bytes:
        controller = int(self.controller_error) | (TRAJECTORY_DONE_BIT * self.trajectory_done)
        return pack(
            Command.HEARTBEAT,
            int(self.axis_error),
            int(self.state),
            int(self.motor_error),
            int(self.encoder_error),
            controller,
        )


def _enum_or_int(kind: type[enum.IntEnum], value: int) -> enum.IntEnum | int:
    try:
        return kind(value)
    except ValueError:
        return value


def describe_errors(flags: enum.IntFlag) -> list[str]:
    """Each set bit as "name (what it means)"; unknown bits as hex."""
    kind = type(flags)
    lines: list[str] = []
    known = 0
    for member in kind:
        if member.value and member.value & int(flags) == member.value:
            known |= member.value
            hint = ERROR_HINTS.get(kind, {}).get(member.value)
            name = (member.name or hex(member.value)).lower()
            lines.append(f"{name} ({hint})" if hint else name)
    rest = int(flags) & ~known
    if rest:
        lines.append(f"unknown bits {rest:#x}")
    return lines
