"""`aha fk` and `aha ik`: one arm's tool pose from joint values (given, or read from the
connected boards) and the joint values of a tool pose, from the robot description."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

from ..errors import EXIT_OK, UsageError
from ..units import PRISMATIC, REVOLUTE, format_position, parse_position
from . import options
from .common import Commands

if TYPE_CHECKING:  # numpy and the kinematics load in the handlers: `aha --help` stays light
    import numpy as np

    from ..kinematics import ArmKinematics

COORDINATE = options.Number(-10.0, 10.0, low_ok=True)  # m, anywhere near the robot
ANGLE_DEG = options.Number(-360.0, 360.0, low_ok=True)

DESCRIPTION_HELP = (
    "robot description TOML (default: the AhaRobot's, aharobot/kinematics/astra.toml)"
)
JOINTS_HELP = (
    "one value per joint, lift first: the lift in mm unless suffixed (300, 0.3m), angles "
    "in deg unless suffixed (10, 0.2rad)"
)


def _arm(args: argparse.Namespace) -> ArmKinematics:
    from ..kinematics import arm_kinematics, load

    return arm_kinematics(args.arm, load(args.description), args.tool)


def _joint_values(arm: ArmKinematics, texts: list[str], option: str) -> np.ndarray:
    import numpy as np

    if len(texts) != len(arm.names):
        raise UsageError(
            f"{option} takes {len(arm.names)} values ({', '.join(arm.names)}), got {len(texts)}"
        )
    kinds = [REVOLUTE if j.revolute else PRISMATIC for j in arm.chain.joints]
    return np.array([parse_position(t, k) for t, k in zip(texts, kinds, strict=True)])


def _joints_from_boards(arm: ArmKinematics, ports: list[str] | None) -> np.ndarray:
    """Each joint's measured position from the board that drives it."""
    import numpy as np

    from ..robot import Robot

    with Robot.connect(ports) as robot:
        if not robot.boards:
            raise UsageError("no board answered: give --joints, or the boards' ports with --ports")
        states: dict[str, dict] = {}
        values = []
        for drive in arm.drives:
            if drive.board not in states:
                states[drive.board] = robot[drive.board].current_states()
            try:
                values.append(states[drive.board][drive.joint].q)
            except KeyError:
                raise UsageError(f"board {drive.board} has no joint {drive.joint!r}") from None
    return np.array(values)


def _joint_lines(arm: ArmKinematics, q: np.ndarray) -> list[str]:
    width = max(len(n) for n in arm.names)
    drive_width = max(len(str(d)) for d in arm.drives)
    lines = []
    for joint, drive, value in zip(arm.chain.joints, arm.drives, q, strict=True):
        kind = REVOLUTE if joint.revolute else PRISMATIC
        lines.append(
            f"  {joint.name:<{width}}  {format_position(value, kind, 3):>10}   "
            f"{drive!s:<{drive_width}}"
        )
    return lines


def _pose_lines(target: np.ndarray) -> list[str]:
    import numpy as np

    from ..kinematics import matrix_rpy

    xyz = target[:3, 3]
    rpy = np.degrees(matrix_rpy(target[:3, :3]))
    return [
        "  xyz  " + " ".join(f"{v:9.4f}" for v in xyz) + "  m",
        "  rpy  "
        + " ".join(f"{v:9.3f}" for v in rpy)
        + "  deg (roll, pitch, yaw about base x, y, z)",
    ]


def cmd_fk(args: argparse.Namespace) -> int:
    arm = _arm(args)
    if args.joints is not None:
        q = _joint_values(arm, args.joints, "--joints")
    else:
        q = _joints_from_boards(arm, args.ports)
    if not arm.chain.within_limits(q):
        outside = [
            j.name for j, v in zip(arm.chain.joints, q, strict=True) if not j.lower <= v <= j.upper
        ]
        raise UsageError(f"{', '.join(outside)} beyond the description's limits")
    print(f"{arm.side} arm, tool {arm.tool}, in the base frame:")
    print("\n".join(_pose_lines(arm.fk(q))))
    print("joints:")
    print("\n".join(_joint_lines(arm, q)))
    return EXIT_OK


def cmd_ik(args: argparse.Namespace) -> int:
    from ..kinematics import Unreachable, pose

    arm = _arm(args)
    current = None if args.current is None else _joint_values(arm, args.current, "--current")
    target = pose(args.xyz, [math.radians(v) for v in args.rpy])
    try:
        q = arm.ik(target, current)
    except Unreachable as exc:
        raise Unreachable(exc.reason, f"{arm.side} arm cannot reach that pose: {exc}") from None
    print(f"{arm.side} arm, tool {arm.tool}:")
    print("\n".join(_joint_lines(arm, q)))
    return EXIT_OK


def _common(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("arm", choices=("left", "right"), help="which arm")
    sub.add_argument("--tool", help="tool point of the description (default: its default, teleop)")
    sub.add_argument("--description", metavar="FILE.toml", help=DESCRIPTION_HELP)


def register(commands: Commands) -> None:
    fk = commands.add(
        "fk",
        "forward kinematics: an arm's tool pose from its joint values",
        "The tool point's position (m) and orientation (roll, pitch, yaw in deg) in the\n"
        "robot's base frame (x forward, y left, z up) from the robot description. Joint\n"
        "values come from --joints, or else from the boards that drive the arm's joints\n"
        "(its arm board and the lift board), found on the serial ports (AHA_PORTS, AHA_PORT)\n"
        "or on --ports.",
        "  aha fk right --joints 200 0 0 0 0 0\n"
        "  aha fk left --joints 0.3m 10 -20 0 15 0 --tool ee\n"
        "  AHA_PORTS=/tmp/aha-arm:/tmp/aha-lift aha fk left",
        cmd_fk,
        uses_port=False,
    )
    _common(fk)
    fk.add_argument("--joints", nargs="+", metavar="Q", help=JOINTS_HELP)
    fk.add_argument("--ports", nargs="+", metavar="PORT", help="the boards' ports (default: probe)")
    ik = commands.add(
        "ik",
        "inverse kinematics: an arm's joint values for a tool pose",
        "The closed-form solution nearest --current (default: the zero pose) within the\n"
        "joint limits, for the tool point at X Y Z (m) in the robot's base frame turned by\n"
        "--rpy (deg about base x, y, z; default 0 0 0, the tool's orientation at the zero\n"
        "pose). A pose the arm cannot reach is one line naming the reason (exit code 2).",
        "  aha ik right 0.45 -0.40 0.30\n"
        "  aha ik left 0.40 0.35 0.50 --rpy 0 20 -30 --current 300 0 0 0 0 0",
        cmd_ik,
        uses_port=False,
    )
    _common(ik)
    ik.add_argument(
        "xyz", nargs=3, type=COORDINATE, metavar="XYZ", help="the tool point: X Y Z in m"
    )
    ik.add_argument(
        "--rpy",
        nargs=3,
        type=ANGLE_DEG,
        default=(0.0, 0.0, 0.0),
        metavar="DEG",
        help="R P Y in deg",
    )
    ik.add_argument(
        "--current", nargs="+", metavar="Q", help="the joint state to stay near; " + JOINTS_HELP
    )
