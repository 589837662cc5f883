"""`aha calibrate JOINT`: measure a joint, write a TOML file `aha config load` reads.

aha calibrate elbow --sim --out elbow.toml
aha calibrate elbow --port /dev/ttyUSB0 --out elbow.toml
aha calibrate elbow --port /dev/ttyUSB0 --steps signs,offsets --save
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aharobot.bench.catalogue import SQUARE_KP

from ..errors import EXIT_OK, UsageError
from .bench import KP_COUNTS, board_options, board_port, sim_plant_options
from .common import EPILOG, Commands, write_text
from .options import count

EXAMPLES = __doc__.split("\n\n", 1)[1].rstrip() if __doc__ else ""
MAX_PWM = count(1, 1000)  # servo PWM units; the protocol's drive limit, then u_max


def open_session(a: argparse.Namespace):
    from aharobot.bench.session import Session, SimSetup
    from aharobot.sil.serve import servo_ids

    if a.sim:
        setup = SimSetup(
            backlash_deg=a.backlash_deg,
            friction_scale=a.friction_scale,
            seed=a.seed,
            flip_servos=servo_ids(a.flip),
        )
        return Session.sim(setup)
    return Session.port(board_port(a))


def _confirm(a: argparse.Namespace, what: str) -> None:
    if a.yes:
        return
    if not sys.stdin.isatty():
        raise UsageError("--save asks before writing; not interactive: add --yes")
    answer = input(f"{what} [y/N] ").strip().lower()
    if answer not in ("y", "yes"):
        raise UsageError("not saved")


def cmd_calibrate(a: argparse.Namespace) -> int:
    """Torque is off at the end, also on an error or Ctrl-C (run_calibration's finally)."""
    from ..calibration.limits import Limits
    from ..calibration.report import result_toml
    from ..calibration.run import run_calibration

    steps = [s.strip() for s in a.steps.split(",") if s.strip()]
    kp = None if a.kp_counts == 0 else a.kp_counts
    out = Path(a.out or f"{a.joint}-calibration.toml")

    def progress(text: str) -> None:
        if not a.quiet:
            print(f"  {text}", file=sys.stderr)

    with open_session(a) as session:
        result = run_calibration(
            session,
            a.joint,
            steps,
            limits=Limits(max_pwm=a.max_pwm),
            zero_here=a.zero_here,
            square_kp_pwm_per_count=kp,
            progress=progress,
        )
        text = result_toml(session, result)
        write_text(out, text)
        print(text.split("\n[", 1)[0].rstrip())
        print(f"written to {out} (apply with `aha config load {out}`)")
        if a.save:
            _confirm(a, f"apply this configuration of {a.joint} and store it on the board?")
            session.board.set_joint_config(result.proposed_config())
            session.board.save_config()
            print(f"{a.joint}: applied and stored")
    return EXIT_OK


SUMMARY = "measure a joint's signs, offsets, backlash, u_s and u_b (`aha calibrate --help`)"


def register(commands: Commands) -> None:
    if not commands.builds("calibrate"):  # listed only: its options need the calibration
        commands.tree.add_parser("calibrate", help=SUMMARY)
        return
    from ..calibration.limits import STEPS, Limits

    p = commands.tree.add_parser(
        "calibrate",
        help=SUMMARY,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Measure a joint's mount signs, encoder offsets, backlash per motor,\n"
        "stiction threshold u_s and counter-drive bias u_b with bounded, time-limited PWM.\n"
        "Torque is off at the end and the board's configuration is put back; nothing is\n"
        "written to the board unless --save (after a confirmation).",
        epilog=f"examples:\n{EXAMPLES}\n\n{EPILOG}",
    )
    p.set_defaults(handler=cmd_calibrate)
    p.add_argument("joint", help="joint name, e.g. elbow")
    board_options(p)
    p.add_argument(
        "--steps",
        default=",".join(STEPS),
        help=f"comma-separated steps, run in this order: {','.join(STEPS)} (all)",
    )
    p.add_argument("--out", metavar="TOML", help="result file (default: JOINT-calibration.toml)")
    p.add_argument(
        "--zero-here",
        action="store_true",
        help="the joint's present position becomes its zero (default: keep the zero)",
    )
    p.add_argument(
        "--max-pwm",
        type=MAX_PWM,
        default=Limits.max_pwm,
        help=f"open-loop PWM bound, servo units, 1 to 1000 ({Limits.max_pwm}; never above the "
        "joint's u_max)",
    )
    p.add_argument(
        "--kp-counts",
        type=KP_COUNTS,
        default=SQUARE_KP,
        help=f"kp in PWM per count of the bias square wave ({SQUARE_KP:g}; 0 keeps the "
        "joint's own)",
    )
    p.add_argument("--save", action="store_true", help="apply the result and store it on the board")
    p.add_argument("--yes", action="store_true", help="do not ask before --save")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sim = sim_plant_options(p)
    sim.add_argument(
        "--flip",
        metavar="IDS",
        default="",
        help="servo ids mounted opposite to the firmware's defaults, e.g. 9",
    )
