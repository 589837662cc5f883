"""`aha ports`, `aha info`, `aha status`, `aha monitor`: which boards answer and what
they report."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable

from ..defaults import DEFAULT_BAUD
from ..errors import EXIT_OK
from . import options
from .common import Commands, open_board

STATUS_HEALTH_WAIT_S = 1.0  # servo health comes at its own period, each servo once read


def cmd_ports(args: argparse.Namespace) -> int:
    from ..robot import candidate_ports, probe_ports
    from ..status_table import render

    ports = [(p, "") for p in args.ports] if args.ports else candidate_ports()
    if not ports:
        print("no serial ports found (a simulator's ports can be listed with AHA_PORTS)")
        return EXIT_OK
    if args.no_probe:
        print(render(("port", "description"), [[p, d or "-"] for p, d in ports]))
        return EXIT_OK
    rows = []
    for report in probe_ports(ports, timeout=args.timeout, baudrate=args.baud):
        if report.info:
            i = report.info
            answer = (
                f"board {i.name} ({i.role}, firmware {i.firmware_version}, {len(i.joints)} joints)"
            )
        else:
            answer = f"- {report.problem}"
        rows.append([report.port, report.description or "-", answer])
    print(render(("port", "description", "answer"), rows))
    return EXIT_OK


def cmd_info(args: argparse.Namespace) -> int:
    from aharobot.protocol import default_codec

    from ..status_table import config_text, link_text, render, timing_text
    from ..units import format_position

    with open_board(args) as board:
        info = board.info
        schema = default_codec().schema
        print(f"board      {info.name} ({info.role})")
        print(f"port       {board.link.name}")
        print(
            f"firmware   {info.firmware_version}, protocol v{info.protocol_version}, "
            f"schema 0x{info.schema_hash:08x} (this host: v{schema.version}, {schema.hash_hex})"
        )
        print(f"boot id    0x{info.boot_id:08x}")
        print(f"tick       {info.tick_period_us} us ({1 / info.tick_period_s:.1f} Hz)")
        print(f"servos     {info.servo_count}")
        telemetry = board.current_telemetry()
        print(f"config     {config_text(telemetry)}")
        print(f"timing     {timing_text(telemetry)}")
        rows = []
        for joint in info.joints:
            config = board.joint_config(joint.index)
            rows.append(
                [
                    str(joint.index),
                    joint.name,
                    joint.kind,
                    config.mode.name.lower() if hasattr(config.mode, "name") else str(config.mode),
                    " ".join(str(motor.servo_id) for motor in config.motors),
                    f"[{format_position(config.q_min, joint.kind)}, "
                    f"{format_position(config.q_max, joint.kind)}]",
                ]
            )
        print()
        print(render(("#", "joint", "kind", "mode", "servos", "limits"), rows))
        print()
        print(link_text(board.link_stats(), board.servo_joints()))
    return EXIT_OK


def _collector(health: dict) -> Callable:
    def collect(item) -> None:
        if item.NAME == "servo_health":
            health.update({servo.servo_id: servo for servo in item.servos})

    return collect


def cmd_status(args: argparse.Namespace) -> int:
    from ..status_table import link_text, status_text

    with open_board(args) as board:
        servo_joints = board.servo_joints()
        health: dict = {}
        collect = _collector(health)
        with board.telemetry_stream(
            ("telemetry", "servo_health"), rate_hz=20.0, health_period_s=0.2
        ) as stream:
            telemetry = board.next_telemetry(stream, on_other=collect)
            deadline = time.monotonic() + STATUS_HEALTH_WAIT_S
            while not health.keys() >= servo_joints.keys() and time.monotonic() < deadline:
                telemetry = board.next_telemetry(stream, on_other=collect)
        states = board.joint_states(telemetry)
        print(status_text(board.info, telemetry, states, health, servo_joints))
        print()
        print(link_text(board.link_stats(), servo_joints))
    return EXIT_OK


def cmd_monitor(args: argparse.Namespace) -> int:
    from ..status_table import status_text

    tty = sys.stdout.isatty()
    with open_board(args) as board:
        servo_joints = board.servo_joints()
        health: dict = {}
        collect = _collector(health)
        end = time.monotonic() + args.seconds if args.seconds else math.inf
        with board.telemetry_stream(
            ("telemetry", "servo_health"), rate_hz=args.rate, health_period_s=0.5
        ) as stream:
            try:
                while time.monotonic() < end:
                    telemetry = board.next_telemetry(stream, on_other=collect)
                    states = board.joint_states(telemetry)
                    text = status_text(board.info, telemetry, states, health, servo_joints)
                    if tty:
                        sys.stdout.write("\x1b[H\x1b[J" + text + "\n(Ctrl-C to stop)\n")
                    else:
                        sys.stdout.write(text + "\n\n")
                    sys.stdout.flush()
            except KeyboardInterrupt:  # the documented way to stop: not an error
                pass
    return EXIT_OK


def register(commands: Commands) -> None:
    ports = commands.add(
        "ports",
        "list serial ports and which answer as boards",
        "Sends HELLO to each port (the system's serial ports, plus $AHA_PORTS and $AHA_PORT)\n"
        "and shows the role and name of each board that answers.",
        "  aha ports\n  AHA_PORTS=/dev/pts/7 aha ports",
        cmd_ports,
        uses_port=False,
    )
    ports.add_argument("ports", nargs="*", metavar="PORT", help="probe only these ports")
    ports.add_argument("--no-probe", action="store_true", help="list the ports, send nothing")
    ports.add_argument(
        "--timeout", type=options.REPLY_TIMEOUT, default=0.3, help="probe timeout in s (0.3)"
    )
    ports.add_argument("--baud", type=options.BAUD, default=DEFAULT_BAUD, help=argparse.SUPPRESS)
    commands.add(
        "info",
        "show the board's identity, joints and limits",
        "Handshake (schema check), then role, name, firmware, boot id, tick period, where\n"
        "the configuration came from (stored or role defaults), the board's tick time, bus\n"
        "time and overruns, for each joint its kind, mode, servo ids and position limits,\n"
        "then the link counters (host frames accepted, rejected by reason, sequence gaps,\n"
        "refused commands, watchdog trips) and each servo's bus counters.",
        "  aha info --port /dev/ttyUSB0",
        cmd_info,
    )
    commands.add(
        "status",
        "print a table of the joints",
        "One telemetry snapshot: board status bits, tick time, bus time and overruns, then\n"
        "per joint position, target, error, motor PWM, the hottest servo's temperature,\n"
        "the lowest voltage, state and latched faults; then the link counters (host frames\n"
        "accepted, rejected by reason, sequence gaps, refused commands, watchdog trips) and\n"
        "each servo's bus counters (requests, timeouts, damaged replies, error bits).",
        "  aha status --port /dev/ttyUSB0",
        cmd_status,
    )
    monitor = commands.add(
        "monitor",
        "live joint table",
        "Redraws the status table at --rate Hz until Ctrl-C (or --seconds).",
        "  aha monitor --port /dev/ttyUSB0 --rate 10",
        cmd_monitor,
    )
    monitor.add_argument(
        "--rate", type=options.RATE_HZ, default=10.0, help="refresh rate in Hz, (0, 1000] (10)"
    )
    monitor.add_argument("--seconds", type=options.DURATION, help="stop after this many seconds")
