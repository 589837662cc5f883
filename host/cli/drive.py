"""`aha drive` (drive the wheeled base for a while) and `aha base status|estop|clear|sim`
(its ODrive over CAN: axis states and decoded errors, e-stop, clearing, a simulated
base served on a CAN bus). With --sim the commands run against a simulated base in this
process (python-can's virtual bus, stepped in lockstep with the host loop)."""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ..errors import EXIT_BOARD, EXIT_OK, UsageError
from .common import EPILOG, Commands, progress_writer
from .options import Number, at_least_zero, count, seconds

if TYPE_CHECKING:
    from aharobot.base import Base, BaseConfig
    from aharobot.sim.wheeled_base import SimWheeledBase

SPEED = Number(-2.0, 2.0, low_ok=True)  # m/s
TURN_RATE = Number(-6.0, 6.0, low_ok=True)  # rad/s
DRIVE_SECONDS = seconds(3600.0)
RATE = Number(0.0, 200.0)
BITRATE = count(10_000, 1_000_000)
SIM_SPEED = at_least_zero(100.0)
SETTLE_S = 2.0  # after the drive: how long the axes get to come to rest
STATUS_LISTEN_S = 0.35  # over three heartbeats


def _pair(kind: str, allowed: range | tuple[int, ...]):
    def parse(text: str) -> tuple[int, int]:
        try:
            first, second = (int(part) for part in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{kind}: expected two integers A,B, got "
                                             f"{text!r}") from None
        if first not in allowed or second not in allowed:
            raise argparse.ArgumentTypeError(f"{kind}: {text} outside {allowed}")
        return first, second

    return parse


NODES = _pair("node ids", range(64))
SIGNS = _pair("signs", (1, -1))


def add_can_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("CAN bus and ODrive")
    group.add_argument("--sim", action="store_true",
                       help="a simulated base in this process (no hardware)")
    group.add_argument("--sim-speed", type=SIM_SPEED, default=1.0, metavar="X",
                       help="with --sim: times real time (0: as fast as possible; default 1)")
    group.add_argument("--can-interface", default=os.environ.get("AHA_CAN_INTERFACE",
                                                                 "socketcan"),
                       help="python-can interface (default socketcan, or $AHA_CAN_INTERFACE)")
    group.add_argument("--can-channel", default=os.environ.get("AHA_CAN_CHANNEL", "can0"),
                       help="CAN channel (default can0, or $AHA_CAN_CHANNEL)")
    group.add_argument("--bitrate", type=BITRATE, default=250_000,
                       help="bit rate where the interface sets it (default 250000, ODrive's)")
    group.add_argument("--nodes", type=NODES, default=(0, 1), metavar="L,R",
                       help="ODrive node ids of the left and right wheel (default 0,1)")
    group.add_argument("--signs", type=SIGNS, default=(1, -1), metavar="L,R",
                       help="motor signs, +1 when positive turns roll forward (default 1,-1)")
    group.add_argument("--mode", choices=("position", "velocity"), default="position",
                       help="position: Set_Input_Pos with the trapezoid (default); "
                            "velocity: Set_Input_Vel with VEL_RAMP")
    group.add_argument("--rate", type=RATE, default=10.0, metavar="HZ",
                       help="host loop rate (default 10)")


def _config(args: argparse.Namespace) -> BaseConfig:
    from aharobot.base import BaseConfig, DriveMode

    return BaseConfig(left_node=args.nodes[0], right_node=args.nodes[1],
                      left_sign=args.signs[0], right_sign=args.signs[1],
                      mode=DriveMode(args.mode), rate_hz=args.rate)


@contextmanager
def opened_base(args: argparse.Namespace) -> Iterator[tuple[Base, SimWheeledBase | None]]:
    """The base of the command line (a simulated one with --sim), closed on the way out:
    loop stopped, axes IDLE, bus released."""
    from aharobot.base import Base
    from aharobot.base.odrive_can import open_bus

    config = _config(args)
    if not args.sim:
        base = Base(open_bus(args.can_interface, args.can_channel, args.bitrate), config)
        try:
            yield base, None
        finally:
            base.close()
        return
    from aharobot.sim.wheeled_base import SimWheeledBase, WheelMount

    channel = f"aha-sim-base-{os.getpid()}-{time.monotonic_ns()}"
    sim = SimWheeledBase.on_virtual_bus(
        channel, geometry=config.geometry,
        left=WheelMount(config.left_node, config.left_sign),
        right=WheelMount(config.right_node, config.right_sign))
    speed = args.sim_speed

    def lockstep(dt: float) -> None:
        sim.advance(dt)
        if speed > 0:
            time.sleep(dt / speed)

    base = Base(open_bus("virtual", channel), config, clock=sim.clock, sleep=lockstep)
    try:
        yield base, sim
    finally:
        base.close()
        sim.close()


def _pose_text(x: float, y: float, theta: float) -> str:
    def signed(value: float, digits: int) -> str:
        return f"{round(value, digits) + 0.0:+.{digits}f}"  # no "-0.000"

    return f"x {signed(x, 3)} m  y {signed(y, 3)} m  heading {signed(math.degrees(theta), 1)} deg"


def cmd_drive(args: argparse.Namespace) -> int:
    write = progress_writer()
    with opened_base(args) as (base, sim):
        base.enable()
        base.reset_odometry()
        base.drive(args.v, args.w)

        def progress(elapsed: float) -> None:
            odo = base.odometry()
            write(f"t {elapsed:4.1f}/{args.seconds:g} s  {_pose_text(*_xyt(odo.pose))}  "
                  f"v {odo.v:+.2f} m/s  w {odo.w:+.2f} rad/s")

        try:
            base.run_for(args.seconds, progress)
        except KeyboardInterrupt:
            base.stop()
            base.settle(SETTLE_S)  # a controlled stop before close() leaves the axes idle
            raise
        base.stop()
        still = base.settle(SETTLE_S)
        odo = base.odometry()
        write(f"done after {args.seconds:g} s", final=True)
        print(f"odometry: {_pose_text(*_xyt(odo.pose))}  path {odo.distance_m:.3f} m")
        if sim is not None:
            print(f"simulated truth: {_pose_text(*_xyt(sim.pose))}  path {sim.distance_m:.3f} m")
        if not still:
            print(f"wheels still moving {SETTLE_S:g} s after the stop")
    return EXIT_OK


def _xyt(pose) -> tuple[float, float, float]:
    return pose.x, pose.y, pose.theta


def _listen(base: Base, seconds_: float) -> None:
    base.request_errors()
    base.run_for(seconds_)


def cmd_status(args: argparse.Namespace) -> int:
    with opened_base(args) as (base, _):
        _listen(base, STATUS_LISTEN_S)
        status = base.status()
        print(f"ODrive CAN Simple ({_firmware()}), loop "
              f"{'enabled' if status.enabled else 'not enabled'} in this command")
        for wheel in status.wheels:
            pos = "-" if wheel.pos_turns is None else f"{wheel.pos_turns:+.4f} turn"
            vel = "-" if wheel.vel_turns_s is None else f"{wheel.vel_turns_s:+.3f} turn/s"
            volts = "-" if wheel.bus_voltage is None else f"{wheel.bus_voltage:.1f} V"
            print(f"{wheel.name:<5} node {wheel.node_id:<2} {wheel.state:<22} pos {pos:<14} "
                  f"vel {vel:<15} bus {volts}")
            for text in wheel.errors or ["no error"]:
                print(f"      {text}")
        pose = status.odometry.pose
        print(f"odometry over {STATUS_LISTEN_S:g} s: {_pose_text(pose.x, pose.y, pose.theta)}")
        print(f"frames: {status.frames.sent} sent, {status.frames.received} received")
        silent = [w.name for w in status.wheels if w.heartbeat_age_s is None]
        if silent:
            raise _no_heartbeat(silent)
    return EXIT_OK


def _no_heartbeat(names: list[str]) -> Exception:
    from aharobot.errors import NoAnswerError

    return NoAnswerError(f"no heartbeat from the {' and '.join(names)} axis "
                         f"within {STATUS_LISTEN_S:g} s")


def _firmware() -> str:
    from aharobot.base import cansimple

    return cansimple.FIRMWARE


def cmd_estop(args: argparse.Namespace) -> int:
    from aharobot.base.cansimple import AxisError

    with opened_base(args) as (base, _):
        base.estop()
        _listen(base, STATUS_LISTEN_S)
        wheels = base.status().wheels
        for wheel in wheels:
            print(f"{wheel.name} node {wheel.node_id}: {wheel.state}, "
                  f"{', '.join(wheel.errors) or 'no error'}")
        confirmed = all(base.odrive.axes[w.node_id].axis_error & AxisError.ESTOP_REQUESTED
                        for w in wheels)
        if not confirmed:
            print("e-stop not confirmed by both heartbeats")
            return EXIT_BOARD
        print("both axes e-stopped (aha base clear, then drive again)")
    return EXIT_OK


def cmd_clear(args: argparse.Namespace) -> int:
    with opened_base(args) as (base, _):
        for node in base.nodes:
            base.odrive.clear_errors(node)
        _listen(base, STATUS_LISTEN_S)
        for wheel in base.status().wheels:
            print(f"{wheel.name} node {wheel.node_id}: {wheel.state}, "
                  f"{', '.join(wheel.errors) or 'no error'}")
    return EXIT_OK


def cmd_serve(args: argparse.Namespace) -> int:
    """A simulated base on a real python-can bus (e.g. a vcan interface) until Ctrl-C."""
    from aharobot.base.odrive_can import open_bus
    from aharobot.sim.wheeled_base import SimWheeledBase, WheelMount

    config = _config(args)
    if args.sim:
        raise UsageError("base sim serves on --can-channel; --sim does not apply")
    sim = SimWheeledBase(open_bus(args.can_interface, args.can_channel, args.bitrate),
                         geometry=config.geometry,
                         left=WheelMount(config.left_node, config.left_sign),
                         right=WheelMount(config.right_node, config.right_sign))
    try:
        sim.run_in_background(args.sim_speed or 1.0)
        print(f"simulated ODrive: nodes {config.left_node},{config.right_node} on "
              f"{args.can_interface} {args.can_channel} (Ctrl-C stops)", flush=True)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print(f"stopped after {sim.clock():.1f} s simulated")
    finally:
        sim.close()
    return EXIT_OK


BASE_ACTIONS = {"status": cmd_status, "estop": cmd_estop, "clear": cmd_clear,
                "sim": cmd_serve}


def cmd_base(args: argparse.Namespace) -> int:
    return BASE_ACTIONS[args.base_action](args)


def register(commands: Commands) -> None:
    drive = commands.add(
        "drive",
        "drive the wheeled base at a body speed for a while, then stop",
        "Enables both ODrive axes (closed loop), sends the wheels' setpoints at --rate\n"
        "for --seconds, stops and prints the odometry (and, with --sim, the simulated\n"
        "truth). v is m/s forward, w rad/s counter-clockwise. Ctrl-C stops the base.",
        "  aha drive --v 0.2 --w 0 --seconds 2 --sim\n"
        "  aha drive --v 0 --w 0.5 --seconds 3 --can-channel can0 --can-interface socketcan",
        cmd_drive,
        uses_port=False,
    )
    add_can_options(drive)
    drive.add_argument("--v", type=SPEED, default=0.0, metavar="M_S",
                       help=f"forward speed, m/s in {SPEED.range_text()}")
    drive.add_argument("--w", type=TURN_RATE, default=0.0, metavar="RAD_S",
                       help=f"turn rate, rad/s in {TURN_RATE.range_text()}")
    drive.add_argument("--seconds", type=DRIVE_SECONDS, default=2.0,
                       help=f"how long, s in {DRIVE_SECONDS.range_text()} (default 2)")
    base = commands.add(
        "base",
        "the wheeled base's ODrive: status, e-stop, clear errors, a simulated base",
        "status   axis states, errors decoded, positions, bus voltage, odometry\n"
        "estop    ODrive Estop to both axes (they latch estop_requested and go idle)\n"
        "clear    Clear_Errors (then `aha drive` enables again)\n"
        "sim      serve a simulated base on --can-channel (e.g. vcan0) until Ctrl-C",
        "  aha base status --can-channel can0\n  aha base estop --sim\n"
        "  aha base sim --can-interface socketcan --can-channel vcan0",
        cmd_base,
        uses_port=False,
    )
    actions = base.add_subparsers(dest="base_action", metavar="ACTION", required=True)
    for name, text, example in (
        ("status", "axis states, decoded errors, odometry", "aha base status --sim"),
        ("estop", "e-stop both axes", "aha base estop --can-channel can0"),
        ("clear", "clear the ODrive's errors", "aha base clear --can-channel can0"),
        ("sim", "serve a simulated base on a CAN bus",
         "aha base sim --can-interface socketcan --can-channel vcan0"),
    ):
        add_can_options(actions.add_parser(
            name, help=text, description=f"{text[0].upper()}{text[1:]}.\n\nexample:\n  {example}",
            epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter))
