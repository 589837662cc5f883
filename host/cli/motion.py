"""`aha enable/disable`, `aha move`, `aha jog`, `aha home`, `aha estop`, `aha clear`:
torque and motion; the waiting is the library's (Board.move_until_settled, Board.home)."""

from __future__ import annotations

import argparse

from ..defaults import HOME_TIMEOUT_S
from ..errors import EXIT_NOT_SETTLED, EXIT_OK
from ..units import DEFAULT_TOLERANCE, PRISMATIC, REVOLUTE, format_position, parse_position
from . import options
from .common import Commands, joints_arg, open_board, open_link, progress_writer

UNITS_HELP = (
    "Positions: a bare number is degrees (millimetres for a prismatic joint); suffixes\n"
    "deg, rad, counts or c (encoder counts of the motor shaft, 4096 per turn), mm, m."
)


def _joint_names(board, joints: str | list[str]) -> str:
    names = board.info.joint_names if joints == "all" else [board.joint(j).name for j in joints]
    return ", ".join(names)


def cmd_torque(args: argparse.Namespace) -> int:
    enable = args.command == "enable"
    with open_board(args) as board:
        joints = joints_arg(args.joints)
        board.set_torque(enable, joints)
        print(f"torque {'on' if enable else 'off'}: {_joint_names(board, joints)}")
    return EXIT_OK


def cmd_estop(args: argparse.Namespace) -> int:
    from aharobot.protocol import messages as m

    with open_link(args) as link:
        link.request(m.Estop())  # idempotent: resent until ACKed, as Board.estop
    print("e-stop latched: torque off on every joint until `aha clear`")
    return EXIT_OK


def cmd_clear(args: argparse.Namespace) -> int:
    with open_board(args) as board:
        joints = joints_arg(args.joints)
        board.clear_fault(joints)
        names = _joint_names(board, joints)
    print(f"faults cleared: {names} (torque stays off: `aha enable` turns it on)")
    return EXIT_OK


def _ratio(board, joint) -> float:
    return float(board.joint_config(joint.index).ratio)


def _send_or_wait(board, joint, target: float, args: argparse.Namespace, wait: bool) -> int:
    """Send the target and return, or wait with progress until the joint settles."""
    kind = joint.kind
    if not wait:
        board.set_targets({joint.index: target})  # torque off: TorqueOffError, nothing moves
        print(f"{joint.name}: target {format_position(target, kind)} sent")
        return EXIT_OK
    tolerance = None
    if args.tolerance is not None:
        tolerance = abs(parse_position(args.tolerance, kind, _ratio(board, joint)))
    progress = progress_writer()

    def report(states, errors) -> None:
        progress(
            f"{joint.name}: {format_position(states[joint.name].q, kind)} -> "
            f"{format_position(target, kind)}  error {format_position(errors[joint.name], kind)}"
        )

    try:
        result = board.move_until_settled(
            {joint.name: target}, tolerance=tolerance, timeout=args.timeout_move, on_progress=report
        )
    except BaseException:  # NotSettledError, a fault, Ctrl-C: end the progress line first
        progress("", True)
        raise
    progress(f"settled in {result.elapsed_s:.2f} s: {result.describe(joint.name)}", True)
    return EXIT_OK


def cmd_move(args: argparse.Namespace) -> int:
    with open_board(args) as board:
        joint = board.joint(args.joint)
        target = parse_position(args.position, joint.kind, _ratio(board, joint))
        board.check_target(joint.index, target)
        return _send_or_wait(board, joint, target, args, args.wait)


def cmd_jog(args: argparse.Namespace) -> int:
    with open_board(args) as board:
        joint = board.joint(args.joint)
        delta = parse_position(args.delta, joint.kind, _ratio(board, joint))
        state = board.current_states()[joint.name]
        # From the target the joint holds, not from one reading of its encoders: a
        # dithered joint flickers by a count, and repeated jogs must not drift.
        target = (state.q_r if state.torque_on else state.q) + delta
        board.check_target(joint.index, target)
        return _send_or_wait(board, joint, target, args, not args.no_wait)


def cmd_home(args: argparse.Namespace) -> int:
    from ..board import lift_text

    with open_board(args) as board:
        axes = "all" if args.axis in (None, "all") else [int(args.axis)]
        if args.no_wait:
            board.lift_home(axes)
            print("homing started")
            return EXIT_OK
        progress = progress_writer()
        try:
            status = board.home(
                axes,
                timeout=args.timeout_home,
                on_progress=lambda status: progress(f"homing: {lift_text(status)}"),
            )
        except BaseException:
            progress("", True)
            raise
        progress(f"homed: {lift_text(status)}", True)
    return EXIT_OK


def _add_target_command(
    sub: argparse.ArgumentParser, value: tuple[str, str], wait_flag: tuple[str, str]
) -> None:
    """JOINT, the target or delta (dest, metavar), the flag that sets waiting, and the
    options of the wait: `move` and `jog`."""
    sub.add_argument("joint", metavar="JOINT")
    sub.add_argument(value[0], metavar=value[1])
    sub.add_argument(wait_flag[0], action="store_true", help=wait_flag[1])
    sub.add_argument(
        "--tolerance",
        metavar="TOL",
        help=f"settled when |error| <= TOL (default {DEFAULT_TOLERANCE[REVOLUTE]}: the "
        f"board's own band; a lone servo's gear-gap band; {DEFAULT_TOLERANCE[PRISMATIC]} "
        "for prismatic joints)",
    )
    sub.add_argument(
        "--timeout",
        dest="timeout_move",
        type=options.WAIT_TIMEOUT,
        metavar="S",
        help=f"give up after S seconds, {options.WAIT_TIMEOUT.range_text()} "
        "(default: from the joint's v_r and a_r, plus 2 s)",
    )


def register(commands: Commands) -> None:
    for name, verb in (("enable", "turn torque on"), ("disable", "turn torque off")):
        sub = commands.add(
            name,
            f"{verb} for joints (all by default)",
            "Joints by name or index; `all` (the default) means every joint of the board.",
            f"  aha {name} elbow\n  aha {name} all",
            cmd_torque,
        )
        sub.add_argument(
            "joints", nargs="*", metavar="JOINT", help="joint names or indices, or all"
        )
    _add_target_command(
        commands.add(
            "jog",
            "move a joint by a relative amount and wait until it settles",
            "DELTA is added to the joint's current target (where it holds).\n"
            f"{UNITS_HELP}\nExits {EXIT_NOT_SETTLED} when the joint does not settle within the "
            "tolerance and time.",
            "  aha jog elbow 5          # +5 degrees\n  aha jog wrist_roll -0.1rad\n"
            "  aha jog gripper 50c      # 50 encoder counts",
            cmd_jog,
        ),
        ("delta", "DELTA"),
        ("--no-wait", "send the target and return"),
    )
    _add_target_command(
        commands.add(
            "move",
            "move a joint to an absolute position",
            f"{UNITS_HELP}\nTargets beyond the joint's limits are refused before sending. With\n"
            f"--wait, shows progress until the joint settles; exit code {EXIT_OK} when it settled"
            f"\nwithin tolerance and time, {EXIT_NOT_SETTLED} otherwise.",
            "  aha move elbow 30 --wait\n  aha move shoulder 0.5rad --wait --tolerance 0.2deg",
            cmd_move,
        ),
        ("position", "POS"),
        ("--wait", "wait until settled (with progress)"),
    )
    commands.add(
        "estop",
        "latch the e-stop: torque off on every joint",
        "The board keeps torque off until `aha clear`.",
        "  aha estop",
        cmd_estop,
    )
    clear = commands.add(
        "clear",
        "clear latched faults and the e-stop",
        "Torque stays off; `aha enable` turns it on again.",
        "  aha clear\n  aha clear elbow",
        cmd_clear,
    )
    clear.add_argument("joints", nargs="*", metavar="JOINT", help="joint names or indices, or all")
    home = commands.add(
        "home",
        "home the lift axes against their switches",
        "Starts homing and shows progress until every axis is homed.",
        "  aha home --port /dev/ttyUSB2\n  aha home 0",
        cmd_home,
    )
    home.add_argument(
        "axis", nargs="?", choices=("0", "1", "all"), metavar="AXIS", help="0, 1 or all (default)"
    )
    home.add_argument("--no-wait", action="store_true", help="start homing and return")
    home.add_argument(
        "--timeout",
        dest="timeout_home",
        type=options.WAIT_TIMEOUT,
        default=HOME_TIMEOUT_S,
        metavar="S",
        help=f"give up after S seconds, {options.WAIT_TIMEOUT.range_text()} ({HOME_TIMEOUT_S:g})",
    )
