"""The golden vector tool: sample messages, their exact frames, and rejected inputs.

    python -m aharobot.protocol.vectors --check   exit 1 if vectors/*.json differ from this tool
    python -m aharobot.protocol.vectors --write   rewrite them (review the diff: it is the wire)

Each vector states its expectation here, by hand (message fields, error code, field and
element); the tool refuses to write a vector the Python decoder disagrees with. The C++
tests read the same vectors through a header emitted by `generate.py`. Tests only ever
read the files: a change on the wire shows up as a failing test and a diff.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cobs import cobs

from .codec import Codec, Message, default_codec
from .framing import CRC, HEADER, FrameDecoder, Rejection, crc32, encode_frame
from .schema import to_f32

VECTORS_DIR = Path(__file__).resolve().parent / "vectors"
FRAMES_FILE = VECTORS_DIR / "frames.json"
REJECTS_FILE = VECTORS_DIR / "rejects.json"

ARM_JOINTS = (  # name, kind, motors: two counter-driven joints of 4 servos, 3 wrist joints, gripper
    ("shoulder_pitch", "revolute", 4),
    ("elbow_pitch", "revolute", 4),
    ("wrist_roll", "revolute", 1),
    ("wrist_pitch", "revolute", 1),
    ("wrist_yaw", "revolute", 1),
    ("gripper", "revolute", 1),
)


def f32(x: float) -> float:
    return to_f32(x)


Sample = tuple[str, int, dict[str, Any], str]  # vector name, seq, plain fields, message


def identity_samples() -> list[Sample]:
    """HELLO, INFO, PING and PONG."""
    return [
        ("hello", 0, {"protocol_version": 1, "schema_hash": 0x12345678}, "hello"),
        (
            "info_arm",
            1,
            {
                "protocol_version": 1,
                "schema_hash": 0xCAFEF00D,
                "firmware_version": "0.1.0+g1a2b3c4",
                "role": "arm",
                "board_name": "left_arm",
                "boot_id": 0xA5A50001,
                "tick_period_us": 15000,
                "servo_count": 12,
                "joints": [{"name": n, "kind": k, "motor_count": m} for n, k, m in ARM_JOINTS],
            },
            "info",
        ),
        (
            "info_lift",
            2,
            {
                "protocol_version": 1,
                "schema_hash": 0,
                "firmware_version": "",
                "role": "lift",
                "board_name": "lift",
                "boot_id": 7,
                "tick_period_us": 15000,
                "servo_count": 0,
                "joints": [{"name": "lift", "kind": "prismatic", "motor_count": 1}],
            },
            "info",
        ),
        ("ping", 3, {"token": 0xDEADBEEF}, "ping"),
        (
            "pong",
            4,
            {"ref_seq": 3, "token": 0xDEADBEEF, "board_time_us": 123456789, "tick": 8230},
            "pong",
        ),
        (
            "pong_boot_id",
            23,
            {
                "ref_seq": 0xFFFF,
                "token": 0,
                "board_time_us": 0xFFFFFFFF,
                "tick": 1,
                "boot_id": 0xA5A50001,
            },
            "pong",
        ),
    ]


def reply_samples() -> list[Sample]:
    """ACK, ERROR and LOG."""
    return [
        ("ack", 5, {"ref_seq": 0x1234, "ref_id": 0x11}, "ack"),
        (
            "error_reply",
            6,
            {"ref_seq": 0x0102, "ref_id": 0x10, "code": 10, "field": 2, "index": 1},
            "error",
        ),
        (
            "error_torque_off",
            27,
            {"ref_seq": 0x0203, "ref_id": 0x10, "code": 40, "field": 1, "index": 0},
            "error",
        ),
        ("log_line", 7, {"level": 2, "tick": 99, "text": 'servo 7 "hot" \\ 71 C ~ {ok}'}, "log"),
    ]


def command_samples() -> list[Sample]:
    """JOINT_TARGETS and the one-field commands."""
    return [
        ("joint_targets_one", 0xFFFF, {"targets": [{"joint": 5, "q_r": 0.5}]}, "joint_targets"),
        (
            "joint_targets_one_shot",
            24,
            {"targets": [{"joint": 1, "q_r": f32(-0.7)}], "kind": "one_shot"},
            "joint_targets",
        ),
        (
            "joint_targets_stream",
            25,
            {"targets": [{"joint": 0, "q_r": 0.25}, {"joint": 7, "q_r": 0.0}], "kind": "stream"},
            "joint_targets",
        ),
        (
            "joint_targets_full",
            0x0100,
            {
                "targets": [
                    {"joint": j, "q_r": v}
                    for j, v in enumerate(
                        [0.0, -0.0, f32(0.1), -1.5, 16.0, -16.0, f32(3.14159265), f32(1e-30)]
                    )
                ]
            },
            "joint_targets",
        ),
        ("set_torque_all", 8, {"joint_mask": 0xFF, "enable": True}, "set_torque"),
        ("estop", 9, {}, "estop"),
        ("clear_fault", 10, {"joint_mask": 0b11}, "clear_fault"),
        ("set_telemetry", 11, {"divider": 1, "health_period_ms": 1000}, "set_telemetry"),
        ("set_tick_rate", 60, {"tick_period_us": 5000}, "set_tick_rate"),
        ("get_joint_config", 12, {"joint": 1}, "get_joint_config"),
    ]


def config_samples() -> list[Sample]:
    """JOINT_CONFIG and the configuration store commands."""
    return [
        (
            "joint_config_counter_driven",
            13,
            {
                "joint": 0,
                "mode": "pwm_pid",
                "motors": [
                    {"servo_id": 1, "mount": "positive", "bias": "positive", "offset": f32(0.0123)},
                    {"servo_id": 2, "mount": "negative", "bias": "negative", "offset": f32(-0.5)},
                    {"servo_id": 3, "mount": "positive", "bias": "negative", "offset": 0.0},
                    {
                        "servo_id": 4,
                        "mount": "negative",
                        "bias": "positive",
                        "offset": f32(6.2831853),
                    },
                ],
                "ratio": 1.0,
                "q_min": f32(-1.6),
                "q_max": f32(1.6),
                "kp": 1719.0,
                "ki": 0.0,
                "kd": f32(2.5),
                "i_max": 200,
                "u_b": 150,
                "u_s": 60,
                "dither_period": 2,
                "dither_enable": True,
                "counter_drive_enable": True,
                "v_r": f32(1.2),
                "a_r": 4.0,
                "u_max": 800,
            },
            "joint_config",
        ),
        (
            "joint_config_wrist",
            14,
            {
                "joint": 4,
                "mode": "servo_position",
                "motors": [
                    {"servo_id": 11, "mount": "negative", "bias": "positive", "offset": f32(3.1)}
                ],
                "ratio": 1.0,
                "q_min": f32(-2.9),
                "q_max": f32(2.9),
                "kp": 0.0,
                "ki": 0.0,
                "kd": 0.0,
                "i_max": 0,
                "u_b": 0,
                "u_s": 0,
                "dither_period": 254,
                "dither_enable": False,
                "counter_drive_enable": False,
                "v_r": 3.0,
                "a_r": 10.0,
                "u_max": 1000,
            },
            "joint_config",
        ),
        ("save_config", 15, {}, "save_config"),
        ("restore_defaults", 16, {}, "restore_defaults"),
    ]


def telemetry_samples() -> list[Sample]:
    """TELEMETRY and SERVO_HEALTH."""
    joint_tel = [
        {
            "q": f32(0.1 * (i + 1)),
            "q_s": f32(0.1 * (i + 1) + 0.01),
            "v_s": f32(-0.25 * i),
            "q_r": f32(0.5),
            "u_o": f32(-12.5 * i),
            "status": 0b101,
            "fault": 0 if i != 4 else 0b100001,
        }
        for i in range(6)
    ]
    return [
        (
            "telemetry_arm",
            17,
            {
                "tick": 66000,
                "time_us": 990000000,
                "status": 0b10100,
                "joints": joint_tel,
                "motors": [
                    {"pwm": p}
                    for p in (150, -150, 150, -150, -800, 800, -800, 800, 0, 1000, -1000, 61)
                ],
            },
            "telemetry",
        ),
        (
            "telemetry_empty",
            18,
            {"tick": 0, "time_us": 0, "status": 1, "joints": [], "motors": []},
            "telemetry",
        ),
        (
            "telemetry_tick_stats",
            26,
            {
                "tick": 7,
                "time_us": 105000,
                "status": 0b1_0001_0000,
                "joints": joint_tel[:1],
                "motors": [{"pwm": -1}],
                "tick_time_us": 2345,
                "bus_time_us": 65535,
                "overruns": 0x01020304,
            },
            "telemetry",
        ),
        (
            "servo_health",
            19,
            {
                "servos": [
                    {
                        "servo_id": 1,
                        "temperature": 41.0,
                        "voltage": f32(12.1),
                        "load": -230,
                        "error": 0,
                        "comm_errors": 0,
                    },
                    {
                        "servo_id": 2,
                        "temperature": 71.5,
                        "voltage": f32(11.9),
                        "load": 999,
                        "error": 0b100,
                        "comm_errors": 3,
                    },
                    {
                        "servo_id": 253,
                        "temperature": -40.0,
                        "voltage": 0.0,
                        "load": -1000,
                        "error": 0b101011,
                        "comm_errors": 65535,
                    },
                ]
            },
            "servo_health",
        ),
        (
            "telemetry_positions",
            28,
            {
                "tick": 9,
                "time_us": 135000,
                "status": 0b100,
                "joints": joint_tel[:1],
                "motors": [{"pwm": 120}, {"pwm": 0}],
                "tick_time_us": 2100,
                "bus_time_us": 1800,
                "overruns": 0,
                "positions": [{"raw": 4095}, {"raw": -1}],
            },
            "telemetry",
        ),
    ]


def drive_and_lift_samples() -> list[Sample]:
    """MOTOR_DRIVE and the lift messages."""
    return [
        (
            "motor_drive",
            29,
            {"joint": 1, "pwm": [{"pwm": 500}, {"pwm": -500}], "duration_ms": 2000},
            "motor_drive",
        ),
        ("lift_home", 20, {"axis_mask": 3}, "lift_home"),
        ("get_lift_status", 21, {}, "get_lift_status"),
        (
            "lift_status",
            22,
            {
                "axes": [
                    {"axis": 0, "state": "homed", "position": f32(0.6), "switch_active": False},
                    {"axis": 1, "state": "homing", "position": -2.0, "switch_active": True},
                ]
            },
            "lift_status",
        ),
    ]


def bus_samples() -> list[Sample]:
    """The servo bus pass-through: a READ of the model register and its status packet, a
    broadcast PING answered by two servos, a broadcast WRITE (no reply)."""

    def packet(*data: int) -> list[dict[str, int]]:
        return [{"value": b} for b in data]

    return [
        ("bus_exchange", 30, {"packet": packet(0xFF, 0xFF, 4, 4, 2, 3, 2, 0xF0)}, "bus_exchange"),
        (
            "bus_reply",
            31,
            {
                "ref_seq": 30,
                "result": "ok",
                "bus_time_us": 142,
                "reply": packet(0xFF, 0xFF, 4, 4, 0, 9, 3, 0xEB),
            },
            "bus_reply",
        ),
        (
            "bus_reply_broadcast_ping",
            32,
            {
                "ref_seq": 7,
                "result": "ok",
                "bus_time_us": 1210,
                "reply": packet(0xFF, 0xFF, 1, 2, 0, 0xFC, 0xFF, 0xFF, 2, 2, 0, 0xFB),
            },
            "bus_reply",
        ),
        (
            "bus_reply_none",
            33,
            {"ref_seq": 65535, "result": "no_reply", "bus_time_us": 65535, "reply": []},
            "bus_reply",
        ),
    ]


def link_stats_samples() -> list[Sample]:
    """GET_LINK_STATS and LINK_STATS."""
    link = {
        "frames_ok": 1200,
        "crc_mismatch": 3,
        "frame_overrun": 1,
        "bad_cobs": 2,
        "short_frame": 4,
        "bad_version": 0,
        "unknown_message": 5,
        "wrong_direction": 6,
        "bad_length": 7,
        "bad_value": 8,
        "seq_gaps": 9,
        "commands_refused": 10,
        "frames_sent": 0xFFFFFFFF,
        "frames_dropped": 0,
        "watchdog_trips": 2,
    }
    servos = [
        {
            "servo_id": 4,
            "requests": 100000,
            "timeouts": 12,
            "checksum_errors": 1,
            "malformed": 0,
            "error_replies": 0,
            "error_bits": 0,
        },
        {
            "servo_id": 253,
            "requests": 0x01020304,
            "timeouts": 0xFFFFFFFF,
            "checksum_errors": 65536,
            "malformed": 3,
            "error_replies": 7,
            "error_bits": 0b100100,
        },
    ]
    return [
        ("get_link_stats", 40, {}, "get_link_stats"),
        ("link_stats", 41, {**link, "servos": servos}, "link_stats"),
        ("link_stats_no_servos", 42, {**link, "servos": []}, "link_stats"),
    ]


def sample_messages(codec: Codec) -> list[Sample]:
    """(vector name, seq, plain fields, message name) for the canonical frames, in order."""
    return [
        *identity_samples(),
        *reply_samples(),
        *command_samples(),
        *config_samples(),
        *telemetry_samples(),
        *drive_and_lift_samples(),
        *bus_samples(),
        *link_stats_samples(),
    ]


def sample_fields(codec: Codec, name: str) -> dict[str, Any]:
    return next(plain for vec_name, _, plain, _ in sample_messages(codec) if vec_name == name)


# -- raw frame builders (bypass the encoder so that bad frames can be made) ----------------------
def body(msg_id: int, seq: int, payload: bytes, version: int = 1) -> bytes:
    return HEADER.pack(version, msg_id, seq) + payload


def wire(raw: bytes) -> bytes:
    return cobs.encode(raw) + b"\x00"


def framed(msg_id: int, seq: int, payload: bytes, version: int = 1, crc_xor: int = 0) -> bytes:
    content = body(msg_id, seq, payload, version)
    return wire(content + CRC.pack(crc32(content) ^ crc_xor))


def f32_bytes(x: float) -> bytes:
    return struct.pack("<f", x)


NAN = struct.unpack("<f", b"\x00\x00\xc0\x7f")[0]


@dataclass(frozen=True)
class RejectCase:
    name: str
    receiver: str
    wire: bytes
    code: str
    seq: int | None
    msg_id: int | None
    field: str | None = None  # flattened path
    index: int | None = None


def target_payload(*items: tuple[int, bytes]) -> bytes:
    """A JOINT_TARGETS payload: count, then (joint, q_r bytes) records."""
    return bytes([len(items)]) + b"".join(bytes([j]) + q for j, q in items)


def patched(data: bytes, at: int, new: bytes) -> bytes:
    return data[:at] + new + data[at + len(new) :]


def sample_config_payload(codec: Codec) -> bytes:
    return codec.encode_payload(
        codec.from_plain(
            codec.messages["joint_config"], sample_fields(codec, "joint_config_counter_driven")
        )
    )



def framing_rejects(codec: Codec) -> list[RejectCase]:
    """Frames the framing layer refuses: CRC, COBS, length, version, id, direction."""
    ping = codec.schema.messages["ping"].id
    telemetry = codec.schema.messages["telemetry"].id
    ping_ok = framed(ping, 0x0203, b"\x11\x22\x33\x44")
    return [
        RejectCase(
            "crc_flipped",
            "board",
            framed(ping, 0x0203, b"\x11\x22\x33\x44", crc_xor=0x80),
            "crc_mismatch",
            0x0203,
            ping,
        ),
        RejectCase("cobs_block_cut", "board", ping_ok[:-3] + b"\x00", "bad_cobs", 0x0203, ping),
        RejectCase("short_three_bytes", "board", wire(b"\x01\x03\x05"), "short_frame", None, None),
        RejectCase(
            "short_header_only",
            "board",
            wire(body(ping, 0x0405, b"")[:4] + b"\x01\x02"),
            "short_frame",
            0x0405,
            ping,
        ),
        RejectCase(
            "overrun_600_bytes",
            "board",
            wire(body(ping, 0x0607, b"\x5a" * 600)),
            "frame_overrun",
            0x0607,
            ping,
        ),
        RejectCase(
            "overrun_zeros",
            "board",
            wire(body(ping, 0x0809, bytes(520))),
            "frame_overrun",
            0x0809,
            ping,
        ),
        RejectCase(
            "bad_version",
            "board",
            framed(ping, 1, b"\x00\x00\x00\x00", version=2),
            "bad_version",
            1,
            ping,
        ),
        RejectCase("unknown_id", "board", framed(0x7F, 2, b""), "unknown_message", 2, 0x7F),
        RejectCase(
            "telemetry_to_board",
            "board",
            framed(telemetry, 3, bytes(7)),
            "wrong_direction",
            3,
            telemetry,
        ),
        RejectCase("ping_to_host", "host", framed(ping, 4, bytes(4)), "wrong_direction", 4, ping),
    ]


def structure_rejects(codec: Codec) -> list[RejectCase]:
    """Payloads whose structure is wrong (pass 1): lengths, counts, texts."""
    ping = codec.schema.messages["ping"].id
    targets = codec.schema.messages["joint_targets"].id
    log = codec.schema.messages["log"].id
    return [
        RejectCase(
            "ping_short_payload",
            "board",
            framed(ping, 5, b"\x01\x02\x03"),
            "bad_length",
            5,
            ping,
            "token",
        ),
        RejectCase(
            "targets_count_over_max",
            "board",
            framed(targets, 6, bytes([9]) + bytes(45)),
            "bad_length",
            6,
            targets,
            "targets",
        ),
        RejectCase(
            "targets_record_missing",
            "board",
            framed(
                targets,
                7,
                bytes([2]) + target_payload((0, f32_bytes(0.5)))[1:],  # count 2, one record
            ),
            "bad_length",
            7,
            targets,
            "targets.joint",
            1,
        ),
        RejectCase(
            "targets_record_cut",
            "board",
            framed(targets, 8, target_payload((0, f32_bytes(0.5)))[:-1]),
            "bad_length",
            8,
            targets,
            "targets.q_r",
            0,
        ),
        RejectCase(
            "targets_empty_payload",
            "board",
            framed(targets, 9, b""),
            "bad_length",
            9,
            targets,
            "targets",
        ),
        RejectCase(
            "log_text_too_long",
            "host",
            framed(log, 10, b"\x01" + bytes(4) + bytes([201]) + b"a" * 201),
            "bad_length",
            10,
            log,
            "text",
        ),
        RejectCase(
            "log_text_control_char",
            "host",
            framed(log, 11, b"\x01" + bytes(4) + b"\x03a\x07b"),
            "bad_text",
            11,
            log,
            "text",
        ),
    ]


def target_value_rejects(codec: Codec) -> list[RejectCase]:
    """JOINT_TARGETS with bad values (pass 2): floats, ranges, counts, keys."""
    targets = codec.schema.messages["joint_targets"].id
    return [
        RejectCase(
            "q_r_nan",
            "board",
            framed(targets, 12, target_payload((0, f32_bytes(0.5)), (1, f32_bytes(NAN)))),
            "not_finite",
            12,
            targets,
            "targets.q_r",
            1,
        ),
        RejectCase(
            "q_r_inf",
            "board",
            framed(targets, 13, target_payload((2, f32_bytes(float("inf"))))),
            "not_finite",
            13,
            targets,
            "targets.q_r",
            0,
        ),
        RejectCase(
            "q_r_minus_inf",
            "board",
            framed(targets, 14, target_payload((2, f32_bytes(float("-inf"))))),
            "not_finite",
            14,
            targets,
            "targets.q_r",
            0,
        ),
        RejectCase(
            "q_r_out_of_range",
            "board",
            framed(targets, 15, target_payload((3, f32_bytes(16.5)))),
            "out_of_range",
            15,
            targets,
            "targets.q_r",
            0,
        ),
        RejectCase(
            "joint_index_out_of_range",
            "board",
            framed(targets, 16, target_payload((8, f32_bytes(0.0)))),
            "out_of_range",
            16,
            targets,
            "targets.joint",
            0,
        ),
        RejectCase(
            "targets_count_zero",
            "board",
            framed(targets, 17, b"\x00"),
            "out_of_range",
            17,
            targets,
            "targets",
        ),
        RejectCase(
            "duplicate_joint",
            "board",
            framed(targets, 18, target_payload((2, f32_bytes(0.0)), (2, f32_bytes(1.0)))),
            "duplicate_key",
            18,
            targets,
            "targets.joint",
            1,
        ),
    ]


def command_value_rejects(codec: Codec) -> list[RejectCase]:
    """SET_TORQUE and JOINT_CONFIG with bad values, keys or rules (pass 2)."""
    torque = codec.schema.messages["set_torque"].id
    config = codec.schema.messages["joint_config"].id
    good_config = sample_config_payload(codec)
    # joint_config: joint, mode, count, 4 x (id, mount, bias, offset f32), ratio, q_min,
    # q_max, kp ...
    motors_end = 3 + 4 * 7
    q_min_at, q_max_at = motors_end + 4, motors_end + 8
    return [
        RejectCase(
            "bool_byte_two",
            "board",
            framed(torque, 19, b"\x01\x02"),
            "out_of_range",
            19,
            torque,
            "enable",
        ),
        RejectCase(
            "joint_mask_zero",
            "board",
            framed(torque, 20, b"\x00\x01"),
            "out_of_range",
            20,
            torque,
            "joint_mask",
        ),
        RejectCase(
            "mode_unknown",
            "board",
            framed(config, 21, patched(good_config, 1, b"\x07")),
            "bad_enum",
            21,
            config,
            "mode",
        ),
        RejectCase(
            "mount_sign_zero",
            "board",
            framed(config, 22, patched(good_config, 3 + 7 + 1, b"\x00")),
            "bad_enum",
            22,
            config,
            "motors.mount",
            1,
        ),
        RejectCase(
            "duplicate_servo",
            "board",
            framed(config, 23, patched(good_config, 3 + 7, b"\x01")),
            "duplicate_key",
            23,
            config,
            "motors.servo_id",
            1,
        ),
        RejectCase(
            "q_min_above_q_max",
            "board",
            framed(
                config,
                24,
                patched(patched(good_config, q_min_at, f32_bytes(1.0)), q_max_at, f32_bytes(-1.0)),
            ),
            "inconsistent",
            24,
            config,
            "q_min",
        ),
        RejectCase(
            "kp_negative",
            "board",
            framed(config, 25, patched(good_config, motors_end + 12, f32_bytes(-1.0))),
            "out_of_range",
            25,
            config,
            "kp",
        ),
    ]


def drive_and_kind_rejects(codec: Codec) -> list[RejectCase]:
    """MOTOR_DRIVE beyond its bounds, an unknown target kind."""
    drive = codec.schema.messages["motor_drive"].id
    targets = codec.schema.messages["joint_targets"].id
    return [
        RejectCase(
            "drive_pwm_beyond_limit",
            "board",
            framed(drive, 27,
                   b"\x00\x02" + struct.pack("<hh", 100, -1001) + struct.pack("<H", 500)),
            "out_of_range",
            27,
            drive,
            "pwm.pwm",
            1,
        ),
        RejectCase(
            "drive_too_long",
            "board",
            framed(drive, 28, b"\x00\x01" + struct.pack("<h", 100) + struct.pack("<H", 2001)),
            "out_of_range",
            28,
            drive,
            "duration_ms",
        ),
        RejectCase(
            "target_kind_unknown",
            "board",
            framed(targets, 26, target_payload((0, f32_bytes(0.5))) + b"\x03"),
            "bad_enum",
            26,
            targets,
            "kind",
        ),
    ]


def bus_rejects(codec: Codec) -> list[RejectCase]:
    """BUS_EXCHANGE packets shorter or longer than the schema's bounds."""
    exchange = codec.schema.messages["bus_exchange"].id
    cases = (
        ("bus_packet_too_short", 34, bytes([5, 0xFF, 0xFF, 1, 1, 0xFD]), "out_of_range"),
        ("bus_packet_too_long", 35, bytes([65]) + bytes(range(1, 66)), "bad_length"),
    )
    return [
        RejectCase(name, "board", framed(exchange, seq, payload), code, seq, exchange, "packet")
        for name, seq, payload, code in cases
    ]


def reject_cases(codec: Codec) -> list[RejectCase]:
    """Every rejected-input vector, in order."""
    return [
        *framing_rejects(codec),
        *structure_rejects(codec),
        *target_value_rejects(codec),
        *command_value_rejects(codec),
        *drive_and_kind_rejects(codec),
        *bus_rejects(codec),
    ]


def expected_event(codec: Codec, case: RejectCase) -> dict[str, Any]:
    spec = codec.schema.by_id.get(case.msg_id) if case.msg_id is not None else None
    field = None
    if case.field is not None:
        assert spec is not None
        field = next(f.index for f in spec.flat_fields if f.path == case.field)
    return {
        "code": case.code,
        "seq": case.seq,
        "msg_id": case.msg_id,
        "field": field,
        "index": case.index,
    }


def check_against_decoder(
    codec: Codec, receiver: str, data: bytes, expected: list[dict[str, Any]]
) -> None:
    events = FrameDecoder(codec, receiver).feed(data)
    got = [event_record(codec, e) for e in events]
    if got != expected:
        raise AssertionError(
            f"Python decoder disagrees with the vector:\n  expected {expected}\n  got      {got}"
        )


def event_record(codec: Codec, event) -> dict[str, Any]:
    if isinstance(event, Rejection):
        return {
            "code": event.code.name.lower(),
            "seq": event.seq,
            "msg_id": event.msg_id,
            "field": event.field,
            "index": event.index,
        }
    return {"code": None, "seq": event.seq, "msg_id": event.msg_id, "field": None, "index": None}


def streams(codec: Codec) -> list[dict[str, Any]]:
    """Byte streams mixing garbage, good and bad frames: events and counters after them."""
    ping = codec.messages["ping"]
    targets = codec.messages["joint_targets"]
    target = codec.records["joint_target"]
    good1 = encode_frame(ping(token=1), seq=100)
    good2 = encode_frame(targets(targets=[target(joint=1, q_r=0.25)]), seq=101)
    bad_crc = bytearray(encode_frame(ping(token=2), seq=102))
    bad_crc[-2] ^= 0x01  # last CRC byte
    wire_bytes = (
        b"\x13\x37\xfe\x41\x42"
        + b"\x00"  # line noise up to a delimiter: a COBS block cut short
        + good1
        + b"\x00\x00"  # extra delimiters are skipped
        + bytes(bad_crc)
        + good2
        + good1[:5]  # a frame cut by a reset...
        + b"\x00"  # ...then a delimiter
        + b"\x07" * 700
        + b"\x00"  # a run with no delimiter: overrun, then resync
        + good1
    )
    ping_id, targets_id = ping.ID, targets.ID
    events = [
        {"code": "bad_cobs", "seq": 0x4241, "msg_id": 0xFE, "field": None, "index": None},
        {"code": None, "seq": 100, "msg_id": ping_id, "field": None, "index": None},
        {"code": "crc_mismatch", "seq": 102, "msg_id": ping_id, "field": None, "index": None},
        {"code": None, "seq": 101, "msg_id": targets_id, "field": None, "index": None},
        {"code": "bad_cobs", "seq": 100, "msg_id": ping_id, "field": None, "index": None},
        {"code": "frame_overrun", "seq": 0x0707, "msg_id": 0x07, "field": None, "index": None},
        {"code": None, "seq": 100, "msg_id": ping_id, "field": None, "index": None},
    ]
    counters = {
        "frames_ok": 3,
        "crc_mismatch": 1,
        "frame_overrun": 1,
        "bad_cobs": 2,
        "short_frame": 0,
        "bad_version": 0,
        "unknown_message": 0,
        "wrong_direction": 0,
        "bad_length": 0,
        "bad_value": 0,
    }
    return [
        {
            "name": "noise_good_bad_overrun",
            "receiver": "board",
            "wire": wire_bytes.hex(),
            "events": events,
            "counters": counters,
        }
    ]


def build(codec: Codec | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    codec = codec or default_codec()
    frames = []
    for name, seq, plain, msg_name in sample_messages(codec):
        message: Message = codec.from_plain(codec.messages[msg_name], plain)
        frame = encode_frame(message, seq)
        check_against_decoder(
            codec,
            "any",
            frame,
            [{"code": None, "seq": seq, "msg_id": message.ID, "field": None, "index": None}],
        )
        decoded = FrameDecoder(codec, "any").feed(frame)[0].message
        if codec.to_plain(decoded) != codec.to_plain(message):
            raise AssertionError(f"{name}: round trip changed the message")
        frames.append(
            {
                "name": name,
                "message": msg_name,
                "seq": seq,
                "fields": codec.to_plain(message),
                "payload": codec.encode_payload(message).hex(),
                "wire": frame.hex(),
            }
        )
    ping = codec.messages["ping"]
    newer_payload = codec.encode_payload(ping(token=0x01020304)) + b"\x5a" * 300
    variants = [
        {
            "name": "ping_from_newer_peer",
            "message": "ping",
            "seq": 0x0A0B,
            "note": "300 bytes after the last known field: fields a newer schema appended; ignored",
            "fields": {"token": 0x01020304},
            "payload": newer_payload.hex(),
            "wire": framed(ping.ID, 0x0A0B, newer_payload).hex(),
        }
    ]
    for v in variants:
        check_against_decoder(
            codec,
            "board",
            bytes.fromhex(v["wire"]),
            [{"code": None, "seq": v["seq"], "msg_id": ping.ID, "field": None, "index": None}],
        )
    rejects = []
    for case in reject_cases(codec):
        expected = expected_event(codec, case)
        check_against_decoder(codec, case.receiver, case.wire, [expected])
        rejects.append(
            {
                "name": case.name,
                "receiver": case.receiver,
                "wire": case.wire.hex(),
                **expected,
                "field_path": case.field,
            }
        )
    stream_docs = streams(codec)
    for s in stream_docs:
        decoder = FrameDecoder(codec, s["receiver"])
        got = [event_record(codec, e) for e in decoder.feed(bytes.fromhex(s["wire"]))]
        if got != s["events"] or decoder.counters.as_dict() != s["counters"]:
            raise AssertionError(f"stream {s['name']}: decoder gives {got} {decoder.counters}")
    header = {
        "protocol_version": codec.schema.version,
        "about": "Golden frames, written by `python -m aharobot.protocol.vectors --write`.",
    }
    return (
        {**header, "frames": frames, "variants": variants},
        {**header, "rejects": rejects, "streams": stream_docs},
    )


def render(doc: dict[str, Any]) -> str:
    return json.dumps(doc, indent=1) + "\n"


def stale(codec: Codec | None = None) -> list[Path]:
    frames, rejects = build(codec)
    return [
        path
        for path, doc in ((FRAMES_FILE, frames), (REJECTS_FILE, rejects))
        if not path.exists() or path.read_text() != render(doc)
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--check", action="store_true")
    group.add_argument("--write", action="store_true")
    args = parser.parse_args(argv)
    if args.check:
        paths = stale()
        for path in paths:
            print(f"differs from the vector tool: {path.name}", file=sys.stderr)
        return 1 if paths else 0
    frames, rejects = build()
    VECTORS_DIR.mkdir(exist_ok=True)
    FRAMES_FILE.write_text(render(frames))
    REJECTS_FILE.write_text(render(rejects))
    print(
        f"wrote {FRAMES_FILE.name} ({len(frames['frames'])} frames, "
        f"{len(frames['variants'])} variants), {REJECTS_FILE.name} "
        f"({len(rejects['rejects'])} rejects, {len(rejects['streams'])} streams)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
