"""`aha calibrate JOINT`: measure a joint, write a TOML file `aha config load` reads.

aha calibrate elbow --sim --out elbow.toml
aha calibrate elbow --port /dev/ttyUSB0 --out elbow.toml
aha calibrate elbow --port /dev/ttyUSB0 --steps signs,offsets --save
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
from aharobot.config_file import dump_config
from aharobot.errors import UsageError

from . import calibrate as cal
from .cli import CliParser, guarded
from .session import Session, SimSetup

EXAMPLES = __doc__.split("\n\n", 1)[1].rstrip() if __doc__ else ""


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(
        prog="aha calibrate",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Measure a joint's mount signs, encoder offsets, backlash per motor, "
        "stiction threshold u_s and counter-drive bias u_b with bounded, time-limited PWM. "
        "Torque is off at the end and the board's configuration is put back; nothing is "
        "written to the board unless --save (after a confirmation).",
        epilog="examples:\n" + EXAMPLES,
    )
    p.add_argument("joint", help="joint name, e.g. elbow")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--port", help="serial port of a real board (or $AHA_PORT)")
    where.add_argument("--sim", action="store_true", help="a simulated arm board")
    p.add_argument(
        "--steps",
        default=",".join(cal.STEPS),
        help=f"comma-separated steps, run in this order: {','.join(cal.STEPS)} (all)",
    )
    p.add_argument("--out", metavar="TOML", help="result file (default: JOINT-calibration.toml)")
    p.add_argument(
        "--zero-here",
        action="store_true",
        help="the joint's present position becomes its zero (default: keep the zero)",
    )
    p.add_argument(
        "--max-pwm",
        type=int,
        default=cal.Limits.max_pwm,
        help=f"open-loop PWM bound, servo units ({cal.Limits.max_pwm}; never above u_max)",
    )
    p.add_argument(
        "--kp-counts",
        type=float,
        default=cal.experiments.SQUARE_KP,
        help="kp in PWM per count of the bias square wave "
        f"({cal.experiments.SQUARE_KP:g}; 0 keeps the joint's own)",
    )
    p.add_argument("--save", action="store_true", help="apply the result and store it on the board")
    p.add_argument("--yes", action="store_true", help="do not ask before --save")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sim = p.add_argument_group("simulated plant (--sim)")
    sim.add_argument("--backlash-deg", type=float, help="backlash gap per servo (0.95)")
    sim.add_argument("--friction-scale", type=float, default=1.0, help="friction x this (1.0)")
    sim.add_argument("--seed", type=int, default=0, help="per-servo spread seed (0)")
    sim.add_argument(
        "--flip",
        metavar="IDS",
        default="",
        help="servo ids mounted opposite to the firmware's defaults, e.g. 9",
    )
    return p


def _ids(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise UsageError(f"--flip takes servo ids separated by commas, got {text!r}") from None


def open_session(a: argparse.Namespace) -> Session:
    if a.sim:
        setup = SimSetup(
            backlash_deg=a.backlash_deg,
            friction_scale=a.friction_scale,
            seed=a.seed,
            flip_servos=_ids(a.flip),
        )
        return Session.sim(setup)
    port = a.port or os.environ.get("AHA_PORT")
    if not port:
        raise UsageError("give --port PORT (or AHA_PORT) for a real board, or --sim")
    return Session.port(port)


def result_toml(session: Session, result: cal.Calibration) -> str:
    """The proposed joint configuration, with what was measured as comments on top."""
    lines = [f"# Calibration of {result.joint}: steps {', '.join(result.steps_run)}."]
    if session.simulated:
        lines.append("# SIMULATED board.")
    for r in result.motors:
        band = r.dead_band_mean_counts
        lines.append(
            f"# servo {r.servo_id}: mount {r.mount:+d}, offset {r.offset_counts} counts"
            + (f", dead band {band:.1f} counts" if band is not None else "")
        )
    samples = result.breakaway_pwm
    if samples and result.u_s is not None:
        lines.append(
            f"# breakaway (u_o): median {float(np.median(samples)):.1f} PWM of {len(samples)} "
            f"samples (smallest {min(samples):.1f}) -> u_s {result.u_s}"
        )
    if result.u_b is not None:
        trials = ", ".join(f"{u}: {pp:.0f}" for u, pp in result.bias_trials)
        lines.append(f"# bias trials (u_b: limit cycle p-p counts): {trials}")
        lines.append(
            f"# u_b {result.u_b} (smallest passing {result.u_b_found} + 25 %), "
            f"headroom {result.headroom_pwm} PWM"
        )
    lines += [f"# note: {n}" for n in result.notes]
    text = dump_config(session.board.info, [result.proposed_config()])
    return "\n".join(lines) + "\n" + text


def _confirm(a: argparse.Namespace, what: str) -> None:
    if a.yes:
        return
    if not sys.stdin.isatty():
        raise UsageError("--save asks before writing; not interactive: add --yes")
    answer = input(f"{what} [y/N] ").strip().lower()
    if answer not in ("y", "yes"):
        raise UsageError("not saved")


def run(a: argparse.Namespace) -> int:
    steps = [s.strip() for s in a.steps.split(",") if s.strip()]
    if not 1 <= a.max_pwm <= 500:
        raise UsageError(f"--max-pwm {a.max_pwm}: give 1 to 500 (servo PWM units)")
    limits = cal.Limits(max_pwm=a.max_pwm)
    kp = None if a.kp_counts == 0 else a.kp_counts
    out = Path(a.out or f"{a.joint}-calibration.toml")

    def progress(text: str) -> None:
        if not a.quiet:
            print(f"  {text}", file=sys.stderr)

    with open_session(a) as session:
        result = cal.run_calibration(
            session,
            a.joint,
            steps,
            limits=limits,
            zero_here=a.zero_here,
            square_kp_pwm_per_count=kp,
            progress=progress,
        )
        text = result_toml(session, result)
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise UsageError(f"cannot write {out}: {exc.strerror or exc}") from None
        print(text.split("\n[", 1)[0].rstrip())
        print(f"written to {out} (apply with `aha config load {out}`)")
        if a.save:
            _confirm(a, f"apply this configuration of {a.joint} and store it on the board?")
            session.board.set_joint_config(result.proposed_config())
            session.board.save_config()
            print(f"{a.joint}: applied and stored")
    return 0


def main(argv: list[str] | None = None) -> int:
    return guarded("aha calibrate", build_parser(), run, argv)
