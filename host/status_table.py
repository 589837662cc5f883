"""The joint table of `aha status` and `aha monitor`, from TELEMETRY and SERVO_HEALTH."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields

from aharobot.protocol import Counters, Message
from aharobot.protocol import messages as m

from .board import BoardInfo, JointInfo, JointState, flag_names
from .units import format_position

HEADERS = ("joint", "position", "target", "error", "PWM", "temp", "voltage", "state", "faults")


def render(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Columns padded to their widest cell, separated by two spaces."""
    widths = [
        max(len(str(cell)) for cell in column) for column in zip(headers, *rows, strict=False)
    ]
    lines = [
        "  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=False)).rstrip()
        for line in (headers, *rows)
    ]
    return "\n".join(lines)


def _state_text(state: JointState) -> str:
    words = ["on" if state.torque_on else "off"]
    if state.moving:
        words.append("moving")
    if state.status & m.JointStatus.LIMITED:
        words.append("limited")
    if state.status & m.JointStatus.SATURATED:
        words.append("saturated")
    return " ".join(words)


def joint_rows(
    states: Mapping[str, JointState],
    health: Mapping[int, Message],
    servo_joints: Mapping[int, JointInfo],
) -> list[list[str]]:
    """One row per joint; temperature is the hottest of its servos, voltage the lowest."""
    rows = []
    for name, state in states.items():
        kind = state.joint.kind
        servos = [s for sid, s in health.items() if servo_joints.get(sid) == state.joint]
        temp = f"{max(s.temperature for s in servos):.0f} C" if servos else "-"
        volt = f"{min(s.voltage for s in servos):.1f} V" if servos else "-"
        faults = flag_names(state.fault, m.JointFault)
        for servo in servos:
            if servo.error:
                bits = ",".join(flag_names(servo.error, m.ServoError))
                faults.append(f"servo {servo.servo_id}: {bits}")
        rows.append(
            [
                name,
                format_position(state.q, kind),
                format_position(state.q_r, kind),
                format_position(state.q - state.q_r, kind),
                " ".join(f"{p:+d}" for p in state.pwm) or "-",
                temp,
                volt,
                _state_text(state),
                ", ".join(faults) or "-",
            ]
        )
    return rows


def board_line(info: BoardInfo, telemetry: Message) -> str:
    flags = flag_names(telemetry.status, m.BoardStatus)
    state = ", ".join(flags) if flags else "ok"
    return f"board {info.name} ({info.role})  tick {telemetry.tick}  status: {state}"


def timing_text(telemetry: Message) -> str:
    """The board's own timing of its previous tick, and its overruns since boot."""
    return (
        f"tick time {telemetry.tick_time_us} us, bus time {telemetry.bus_time_us} us, "
        f"{telemetry.overruns} overruns"
    )


def config_text(telemetry: Message) -> str:
    """Where the running joint configuration came from, from the board status bits."""
    status = telemetry.status
    if status & m.BoardStatus.CONFIG_DEFAULTED:
        text = "role defaults: no usable stored record (`aha config save` stores one)"
    else:
        text = "stored"
    if status & m.BoardStatus.CONFIG_UNSAVED:
        text += ", unsaved changes"
    return text


def status_text(
    info: BoardInfo,
    telemetry: Message,
    states: Mapping[str, JointState],
    health: Mapping[int, Message],
    servo_joints: Mapping[int, JointInfo],
) -> str:
    return "\n".join(
        (
            board_line(info, telemetry),
            f"timing: {timing_text(telemetry)}",
            render(HEADERS, joint_rows(states, health, servo_joints)),
        )
    )


# LINK_STATS: the decoder's rejection counters (its Counters, but for frames_ok), in order.
REJECT_REASONS = tuple(f.name for f in fields(Counters) if f.name != "frames_ok")
LINK_HEADERS = (
    "frames accepted", "rejected", "seq gaps", "refused", "sent", "dropped", "watchdog trips",
)  # fmt: skip
BUS_HEADERS = (
    "servo", "joint", "requests", "timeouts", "checksum", "malformed", "error replies",
    "error bits",
)  # fmt: skip


def rejected_text(stats: Message) -> str:
    """The non-zero rejection counts by reason, or "none"."""
    counts = [(reason, getattr(stats, reason)) for reason in REJECT_REASONS]
    return ", ".join(f"{reason} {n}" for reason, n in counts if n) or "none"


def link_text(stats: Message, servo_joints: Mapping[int, JointInfo]) -> str:
    """The board's host-link counters since boot, then one row of bus counters per servo
    (error bits: those of its last intact reply)."""
    rejected = sum(getattr(stats, reason) for reason in REJECT_REASONS)
    link = [
        str(stats.frames_ok),
        str(rejected),
        str(stats.seq_gaps),
        str(stats.commands_refused),
        str(stats.frames_sent),
        str(stats.frames_dropped),
        str(stats.watchdog_trips),
    ]
    servos = [
        [
            str(s.servo_id),
            servo_joints[s.servo_id].name if s.servo_id in servo_joints else "-",
            str(s.requests),
            str(s.timeouts),
            str(s.checksum_errors),
            str(s.malformed),
            str(s.error_replies),
            ",".join(flag_names(s.error_bits, m.ServoError)) or "-",
        ]
        for s in stats.servos
    ]
    parts = [
        "host link (since boot):",
        render(LINK_HEADERS, [link]),
        f"rejected by reason: {rejected_text(stats)}",
    ]
    if servos:
        parts += ["servo bus (since boot):", render(BUS_HEADERS, servos)]
    return "\n".join(parts)
