"""`aha robot status|estop|clear|enable`, `aha reach` and `aha park`: the whole robot
(every board found on the serial ports, and the base when a CAN channel is given) through
`aharobot.robot.Robot`. With --sim the commands run against the simulated robot in this
process (four SIL boards and the base on one clock)."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ..errors import EXIT_BOARD, EXIT_OK, NoAnswerError
from ..units import PRISMATIC, REVOLUTE, format_position
from .common import EPILOG, Commands, progress_writer
from .kinematics import ANGLE_DEG, COORDINATE
from .options import Number, at_least_zero

if TYPE_CHECKING:
    from ..robot import Robot, RobotStatus

LINE_SPEED = Number(0.0, 0.5)  # m/s of the tool point
SIM_SPEED = at_least_zero(100.0)


def add_robot_options(parser: argparse.ArgumentParser, sim_speed: float = 0.0) -> None:
    group = parser.add_argument_group("the robot")
    group.add_argument("--sim", action="store_true",
                       help="the simulated robot, in this process (no hardware)")
    fastest = ": as fast as possible" if sim_speed == 0 else ""
    group.add_argument("--sim-speed", type=SIM_SPEED, default=sim_speed, metavar="X",
                       help=f"with --sim: times real time (default {sim_speed:g}{fastest})")
    group.add_argument("--ports", nargs="+", metavar="PORT",
                       help="the boards' ports (default: probe the serial ports, AHA_PORTS, "
                            "AHA_PORT)")
    group.add_argument("--can-channel", default=os.environ.get("AHA_CAN_CHANNEL"),
                       help="the base's CAN channel (default $AHA_CAN_CHANNEL; none: no base)")
    group.add_argument("--can-interface", default=os.environ.get("AHA_CAN_INTERFACE",
                                                                 "socketcan"),
                       help="python-can interface (default socketcan, or $AHA_CAN_INTERFACE)")


@contextmanager
def opened_robot(args: argparse.Namespace) -> Iterator[Robot]:
    """The robot of the command line, released on the way out without moving (the
    boards hold their targets; the base stops and idles)."""
    from ..robot import Robot

    if args.sim:
        robot = Robot.simulated(speed=args.sim_speed)
        robot.enable()  # a new simulated robot: torque on, as after `aha robot enable`
    else:
        base = None
        if args.can_channel:
            from ..base import Base

            base = Base.open(args.can_interface, args.can_channel)
        robot = Robot.connect(args.ports, base=base)
        if not robot.boards:
            robot.close()
            raise NoAnswerError("no board answered: check the USB cables, or give --ports "
                                "(`aha ports` lists what answers)")
    try:
        yield robot
    finally:
        robot.close()


def status_lines(status: RobotStatus) -> list[str]:
    lines = []
    for board in status.boards.values():
        lines.append(f"board {board.name} ({board.role}) {board.port}: "
                     f"{', '.join(board.flags) or 'ok'}")
        width = max((len(n) for n in board.joints), default=0)
        for name, state in board.joints.items():
            kind = state.joint.kind
            faults = ", ".join(f.name.lower() for f in type(state.fault) if state.fault & f)
            lines.append(
                f"  {name:<{width}}  {format_position(state.q, kind, 2):>10}  target "
                f"{format_position(state.q_r, kind, 2):>10}  "
                f"{'torque on ' if state.torque_on else 'torque off'}  {faults or '-'}")
    for name, problem in status.problems.items():
        lines.append(f"{name}: {problem}")
    if status.base is not None:
        base = status.base
        state = "e-stopped" if base.estopped else "enabled" if base.enabled else "not enabled"
        lines.append(f"base: {state}" + (f", fault: {base.fault}" if base.fault else ""))
        for wheel in base.wheels:
            lines.append(f"  {wheel.name:<5} node {wheel.node_id}  {wheel.state:<22} "
                         f"{', '.join(wheel.errors) or 'no error'}")
    return lines


def cmd_status(args: argparse.Namespace) -> int:
    with opened_robot(args) as robot:
        if robot.base is not None:
            robot.base.run_for(0.35)  # three heartbeats
        status = robot.status()
        print("\n".join(status_lines(status)))
    return EXIT_BOARD if status.problems else EXIT_OK


def cmd_estop(args: argparse.Namespace) -> int:
    with opened_robot(args) as robot:
        failed = robot.estop()
        robot.timeline.sleep(0.3)  # the base's heartbeats confirm it
        status = robot.status()
        print("\n".join(status_lines(status)))
        if failed or not status.all_stopped:
            print(f"e-stop not confirmed by: {', '.join(failed) or 'every board and the base'}")
            return EXIT_BOARD
        print("every board and the base e-stopped (aha robot clear, then aha robot enable)")
    return EXIT_OK


def cmd_clear(args: argparse.Namespace) -> int:
    with opened_robot(args) as robot:
        robot.clear()
        print(f"cleared: {', '.join(robot.boards)}")
    return EXIT_OK


def cmd_enable(args: argparse.Namespace) -> int:
    with opened_robot(args) as robot:
        robot.enable()
        print(f"torque on: {', '.join(robot.boards)}")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    from ..errors import UsageError
    from ..robot_view import draw

    with opened_robot(args) as robot:
        joints = robot.positions()
        try:
            path = draw(robot.description, joints, args.out)
        except OSError as exc:
            raise UsageError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    print(f"wrote {path} ({len(joints)} joints from {', '.join(robot.boards)})")
    return EXIT_OK


ACTIONS = {"status": cmd_status, "estop": cmd_estop, "clear": cmd_clear, "enable": cmd_enable,
           "view": cmd_view}


def cmd_robot(args: argparse.Namespace) -> int:
    return ACTIONS[args.robot_action](args)


def cmd_reach(args: argparse.Namespace) -> int:
    from ..kinematics import Limits, Unreachable, matrix_rpy, pose

    target = pose(args.xyz, [math.radians(v) for v in args.rpy])
    write = progress_writer()
    with opened_robot(args) as robot:
        try:
            result = robot.reach(args.arm, target, limits=Limits(speed=args.speed),
                                 wait=args.wait)
        except Unreachable as exc:
            raise Unreachable(exc.reason, f"{args.arm} arm cannot reach that pose: {exc}") \
                from None
        stream = result.stream
        write(f"{args.arm} arm: a straight line to {_xyz_text(target)}, {len(stream.t)} "
              f"samples over {stream.t[-1]:.2f} s", final=True)
        rpy = [math.degrees(v) for v in matrix_rpy(result.tool[:3, :3])]
        print(f"tool at {_xyz_text(result.tool)}  rpy {' '.join(f'{v:.1f}' for v in rpy)} deg  "
              f"({1000.0 * result.position_error_m:.1f} mm from the target"
              f"{'' if args.wait else ', not waiting to settle'})")
        arm = robot.arm(args.arm)
        for joint, value in zip(arm.chain.joints, result.q, strict=True):
            kind = REVOLUTE if joint.revolute else PRISMATIC
            print(f"  {args.arm}.{joint.name:<12} {format_position(value, kind, 2):>10}")
    return EXIT_OK


def _xyz_text(frame) -> str:
    return " ".join(f"{v:.3f}" for v in frame[:3, 3]) + " m"


def cmd_park(args: argparse.Namespace) -> int:
    write = progress_writer()
    with opened_robot(args) as robot:
        write("parking: arms and head to joint zero")
        try:
            robot.park(torque_off=not args.hold)
        except KeyboardInterrupt:
            robot.estop()  # no half-parked arm left powered: the stream stops, torque off
            raise
        write("parked" + (", torque on" if args.hold else ", torque off on arms and head"),
              final=True)
    return EXIT_OK


def register(commands: Commands) -> None:
    robot = commands.add(
        "robot",
        "the whole robot: every board and the base at once",
        "status   every board's status bits and joints (robot names: left.shoulder,\n"
        "         right.lift, head.pan, ...), and the base's axes\n"
        "estop    e-stop every board and the base (exit 1 unless all confirm it)\n"
        "clear    clear the e-stop and faults on every board\n"
        "enable   torque on every joint of every board\n"
        "view     a PNG of the arms and head from forward kinematics (--out FILE.png)\n"
        "Boards are found by probing the serial ports (AHA_PORTS, AHA_PORT) or on --ports;\n"
        "the base is on --can-channel. `aha sim --robot` serves a simulated robot's boards.",
        "  aha robot status --sim\n"
        "  AHA_PORTS='/dev/ttyACM*' aha robot estop --can-channel can0",
        cmd_robot,
        uses_port=False,
    )
    actions = robot.add_subparsers(dest="robot_action", metavar="ACTION", required=True)
    for name, text in (("status", "every board and the base"), ("estop", "e-stop everything"),
                       ("clear", "clear e-stops and faults"), ("enable", "torque on"),
                       ("view", "a PNG of the robot's state from forward kinematics")):
        action = actions.add_parser(
            name, help=text, description=f"{text[0].upper()}{text[1:]}.\n\nexample:\n"
            f"  aha robot {name} --sim", epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter)
        add_robot_options(action)
        if name == "view":
            action.add_argument("--out", default="robot.png", metavar="FILE.png",
                                help="where to write the PNG (default robot.png)")
    reach = commands.add(
        "reach",
        "move an arm's tool on a straight line to a pose",
        "X Y Z in m and --rpy R P Y in deg (about base x, y, z; default 0 0 0, the tool's\n"
        "orientation at the zero pose) in the robot's base frame. The line starts where the\n"
        "arm is (its measured joints), is solved in closed form along the way and streamed\n"
        "to the arm and lift boards; a pose the arm cannot reach is one line naming the\n"
        "reason (exit 2), before anything moves. --wait: until the joints settled (exit 5\n"
        "if not). Ctrl-C stops the stream; the boards hold where it stopped, torque on.",
        "  aha reach left 0.40 0.35 0.50 --rpy 0 20 -30 --wait\n"
        "  aha reach right 0.45 -0.30 0.40 --sim --wait",
        cmd_reach,
        uses_port=False,
    )
    reach.add_argument("arm", choices=("left", "right"), help="which arm")
    reach.add_argument("xyz", nargs=3, type=COORDINATE, metavar="XYZ",
                       help="the tool point: X Y Z in m")
    reach.add_argument("--rpy", nargs=3, type=ANGLE_DEG, default=(0.0, 0.0, 0.0),
                       metavar="DEG", help="R P Y in deg")
    reach.add_argument("--wait", action="store_true", help="wait until the joints settled")
    reach.add_argument("--speed", type=LINE_SPEED, default=0.10, metavar="M_S",
                       help=f"tool speed along the line, m/s in {LINE_SPEED.range_text()} "
                            "(default 0.1)")
    add_robot_options(reach)
    park = commands.add(
        "park",
        "arms and head to their park pose, then torque off",
        "Every arm and head joint to the description's zero, all arriving together, then\n"
        "torque off on the arm and head boards (the lifts hold: a vertical carriage whose\n"
        "stepper is off would drop). Ctrl-C e-stops the robot.",
        "  aha park\n  aha park --hold --sim",
        cmd_park,
        uses_port=False,
    )
    park.add_argument("--hold", action="store_true", help="keep the torque on once parked")
    add_robot_options(park)
