"""`aha bench EXPERIMENT [options]`: bench experiments on a real board or the simulator.

    aha bench stair --sim --out runs/stair
    aha bench square --port /dev/ttyUSB0 --joint elbow --out runs/square
    aha bench compare stair --sim --out runs/cmp
    aha bench report --out report            (the simulated report of the README)
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable

from aharobot.errors import EXIT_USAGE, AhaError, UsageError

from . import experiments as ex
from . import runner
from .session import SimSetup

DEFAULT_JOINT = "elbow"


class CliParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2 like the rest of `aha`
        raise UsageError(message)


def _target_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--port", help="serial port of a real board (or $AHA_PORT)")
    where.add_argument("--sim", action="store_true", help="a simulated arm board for the run")
    p.add_argument("--joint", default=DEFAULT_JOINT, help=f"joint (default {DEFAULT_JOINT})")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sim = p.add_argument_group("simulated plant (--sim)")
    sim.add_argument("--backlash-deg", type=float, help="backlash gap per servo (0.95)")
    sim.add_argument("--friction-scale", type=float, default=1.0,
                     help="static and Coulomb friction x this (1.0)")  # fmt: skip
    sim.add_argument("--params", metavar="TOML", help="plant parameter overrides")
    sim.add_argument("--seed", type=int, default=0, help="per-servo spread seed (0)")


def _experiment_options(p: argparse.ArgumentParser, name: str) -> None:
    if name == "step":
        p.add_argument("--size", type=float, default=200.0, help="counts (200)")
        p.add_argument("--band", type=float, default=2.0, help="settling band, counts (2)")
    elif name == "square":
        p.add_argument("--amplitude", type=float, default=256.0, help="counts (256)")
        p.add_argument("--period", type=float, default=4.0, help="s (4)")
        p.add_argument("--cycles", type=int, default=3)
        p.add_argument("--kp-counts", type=float, default=ex.SQUARE_KP,
                       help=f"kp in PWM per count for the run ({ex.SQUARE_KP:g}); "
                       "0 keeps the joint's own")  # fmt: skip
    elif name == "stair":
        p.add_argument("--step", type=float, default=2.0, help="counts per step (2)")
        p.add_argument("--up", type=int, default=4)
        p.add_argument("--down", type=int, default=4)
        p.add_argument("--dwell", type=float, default=2.0, help="s per step (2)")
    elif name == "sine":
        p.add_argument("--amplitude", type=float, default=100.0, help="counts (100)")
        p.add_argument("--period", type=float, default=2.0, help="s (2)")
        p.add_argument("--cycles", type=int, default=3)
    elif name == "repeat":
        p.add_argument("-n", type=int, default=15, help="approaches (15)")
        p.add_argument("--offset", type=float, default=-200.0, help="approach from, counts")
        p.add_argument("--radius-mm", type=float, default=750.0, help="for mm (750)")


def make_experiment(name: str, a: argparse.Namespace) -> ex.Experiment:
    if name == "step":
        return ex.step(size=a.size, band=a.band)
    if name == "square":
        kp = a.kp_counts if a.kp_counts > 0 else None
        return ex.square(amplitude=a.amplitude, period_s=a.period, cycles=a.cycles,
                         kp_pwm_per_count=kp)  # fmt: skip
    if name == "stair":
        return ex.stair(step_counts=a.step, up=a.up, down=a.down, dwell_s=a.dwell)
    if name == "sine":
        return ex.sine(amplitude=a.amplitude, period_s=a.period, cycles=a.cycles)
    return ex.repeat(n=a.n, offset_counts=a.offset, radius_mm=a.radius_mm)


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(prog="aha bench", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    sub = parser.add_subparsers(dest="command", metavar="EXPERIMENT", required=True)
    for name in ex.EXPERIMENTS:
        p = sub.add_parser(name, help=f"the {name} experiment")
        _target_options(p)
        _experiment_options(p, name)
    cmp = sub.add_parser("compare", help="one experiment under several configurations")
    cmp_sub = cmp.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    for name in ex.EXPERIMENTS:
        p = cmp_sub.add_parser(name, help=f"compare configurations on {name}")
        _target_options(p)
        _experiment_options(p, name)
        p.add_argument("--configs", help=f"comma-separated ({','.join(ex.CONFIGS)})")
    rep = sub.add_parser("report", help="the simulated report: compare stair/square, repeat")
    rep.add_argument("--out", required=True, metavar="DIR")
    rep.add_argument("--quiet", action="store_true")
    return parser


def target_of(a: argparse.Namespace) -> runner.Target:
    if a.sim:
        return SimSetup(backlash_deg=a.backlash_deg, friction_scale=a.friction_scale,
                        seed=a.seed, params_file=a.params)  # fmt: skip
    port = a.port or os.environ.get("AHA_PORT")
    if not port:
        raise UsageError("give --port PORT (or AHA_PORT) for a real board, or --sim")
    return port


def _run(a: argparse.Namespace) -> int:
    if a.command == "report":
        from . import report

        report.build(a.out, runner.Progress(not a.quiet))
        return 0
    out = runner.prepare_out(a.out)
    progress = runner.Progress(not a.quiet)
    target = target_of(a)
    if a.command == "compare":
        exp = make_experiment(a.experiment, a)
        configs = a.configs.split(",") if a.configs else None
        data = runner.compare(target, exp, a.joint, out, progress, configs)
        runner.write_json(out / "metrics.json", data)
        print(data["table"])
    else:
        data = runner.single(target, make_experiment(a.command, a), a.joint, out, progress)
        print(runner.summary_text(make_experiment(a.command, a), data["metrics"]))
    return 0


def guarded(prog: str, parser: argparse.ArgumentParser,
            run: Callable[[argparse.Namespace], int], argv: list[str] | None) -> int:  # fmt: skip
    """Parse and run a sub-command: one-line errors with `aha`'s exit codes."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        return run(parser.parse_args(argv))
    except AhaError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except Exception as exc:
        if os.environ.get("AHA_DEBUG") == "1":
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_USAGE if isinstance(exc, ValueError) else 1


def main(argv: list[str] | None = None) -> int:
    return guarded("aha bench", build_parser(), _run, argv)
