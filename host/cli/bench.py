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

from aharobot.bench.catalogue import (
    CALIBRATED,
    CONFIGS,
    EXPERIMENT_NAMES,
    SQUARE_KP,
    SWEEP_CONFIGS,
    SWEEP_JOINT,
    SWEEP_KINDS,
)

from ..errors import EXIT_OK, UsageError
from .common import EPILOG, Commands
from .options import SEED, Number, at_least_zero, count, seconds

# The experiments (numpy, matplotlib, the simulator) are imported by the handler only.
DEFAULT_JOINT = "elbow"
COUNTS = Number(-4096.0, 4096.0, low_ok=True)  # an offset from the start, encoder counts
PIECE_S = seconds(600.0)  # one period, dwell or cycle of a reference
REPEATS = count(1, 1000)
BACKLASH_DEG = at_least_zero(45.0)
FRICTION_SCALE = at_least_zero(100.0)
KP_COUNTS = at_least_zero(1000.0)


def sim_plant_options(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """The simulated plant's options of `--sim` (bench and calibrate)."""
    sim = p.add_argument_group("simulated plant (--sim)")
    sim.add_argument("--backlash-deg", type=BACKLASH_DEG, help="backlash gap per servo (0.95)")
    sim.add_argument("--friction-scale", type=FRICTION_SCALE, default=1.0,
                     help="static and Coulomb friction x this (1.0)")  # fmt: skip
    sim.add_argument("--seed", type=SEED, default=0, help="per-servo spread seed (0)")
    return sim


def board_options(p: argparse.ArgumentParser) -> None:
    """--port of a real board or --sim (bench and calibrate)."""
    where = p.add_mutually_exclusive_group()
    # SUPPRESS: `aha --port PORT bench ...` keeps the port given before the command.
    where.add_argument("--port", default=argparse.SUPPRESS,
                       help="serial port of a real board (or $AHA_PORT)")  # fmt: skip
    where.add_argument("--sim", action="store_true", help="a simulated arm board for the run")


def board_port(a: argparse.Namespace) -> str:
    port = a.port or os.environ.get("AHA_PORT")
    if not port:
        raise UsageError("give --port PORT (or AHA_PORT) for a real board, or --sim")
    return port


def _target_options(p: argparse.ArgumentParser) -> None:
    board_options(p)
    p.add_argument("--joint", default=DEFAULT_JOINT, help=f"joint (default {DEFAULT_JOINT})")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sim = sim_plant_options(p)
    sim.add_argument("--params", metavar="TOML", help="plant parameter overrides")


def _experiment_options(p: argparse.ArgumentParser, name: str) -> None:
    if name == "step":
        p.add_argument("--size", type=COUNTS, default=200.0, help="counts (200)")
        p.add_argument("--band", type=Number(0.0, 4096.0), default=2.0,
                       help="settling band, counts (2)")  # fmt: skip
    elif name == "square":
        p.add_argument("--amplitude", type=COUNTS, default=256.0, help="counts (256)")
        p.add_argument("--period", type=PIECE_S, default=4.0, help="s (4)")
        p.add_argument("--cycles", type=REPEATS, default=3)
        p.add_argument("--kp-counts", type=KP_COUNTS, default=SQUARE_KP,
                       help=f"kp in PWM per count for the run ({SQUARE_KP:g}); "
                       "0 keeps the joint's own")  # fmt: skip
    elif name == "stair":
        p.add_argument("--step", type=COUNTS, default=2.0, help="counts per step (2)")
        p.add_argument("--up", type=count(0, 1000), default=4)
        p.add_argument("--down", type=count(0, 1000), default=4)
        p.add_argument("--dwell", type=PIECE_S, default=2.0, help="s per step (2)")
    elif name == "sine":
        p.add_argument("--amplitude", type=COUNTS, default=100.0, help="counts (100)")
        p.add_argument("--period", type=PIECE_S, default=2.0, help="s (2)")
        p.add_argument("--cycles", type=REPEATS, default=3)
    elif name == "repeat":
        p.add_argument("-n", type=REPEATS, default=15, help="approaches (15)")
        p.add_argument("--offset", type=COUNTS, default=-200.0, help="approach from, counts")
        p.add_argument("--radius-mm", type=Number(0.0, 10_000.0), default=750.0,
                       help="for mm (750)")  # fmt: skip


def sweep_options(p: argparse.ArgumentParser) -> None:
    """The options of `aha bench sweep` (and `python -m aharobot.bench.sweep`)."""
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--family", metavar="TOML", help="the plants (see sim/family.py); else drawn")
    p.add_argument("--n", type=count(1, 10_000), default=48, help="plants drawn (48)")
    p.add_argument("--seed", type=SEED, default=1, help="seed of the draw (1)")
    p.add_argument("--method", default="lhs", help="draw: lhs or uniform (lhs)")
    p.add_argument("--configs", default="", help=f"comma-separated ({','.join(SWEEP_CONFIGS)}; and "
                   f"{CALIBRATED}: each plant calibrated first)")
    p.add_argument("--config-file", metavar="TOML",
                   help="more configurations: [name] tables of JOINT_CONFIG changes")  # fmt: skip
    p.add_argument("--experiments", default=",".join(SWEEP_KINDS),
                   help=f"of {','.join(SWEEP_KINDS)}")  # fmt: skip
    p.add_argument("--jobs", type=count(1, 256), default=None, help="processes (all CPU cores)")
    p.add_argument("--joint", default=SWEEP_JOINT, help=f"joint ({SWEEP_JOINT})")
    p.add_argument("--target-fraction", type=Number(0.0, 1.0), default=0.95,
                   help="fraction of plants a target needs (0.95)")  # fmt: skip
    p.add_argument("--stair-dwell", type=PIECE_S, default=2.0, help="s per stair step (2)")
    p.add_argument("--square-cycles", type=REPEATS, default=3, help="square cycles (3)")
    p.add_argument("--repeat-n", type=REPEATS, default=15, help="repeat approaches (15)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--rates", metavar="HZ,HZ", help="instead of the claims: stair, square, step "
                   "and repeat at each joint loop rate, with bus load and overruns, e.g. "
                   "66.7,100,200,400 (rates.md)")  # fmt: skip


def make_experiment(name: str, a: argparse.Namespace):
    from aharobot.bench import experiments as ex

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


def target_of(a: argparse.Namespace):
    from aharobot.bench.session import SimSetup

    if a.sim:
        return SimSetup(backlash_deg=a.backlash_deg, friction_scale=a.friction_scale,
                        seed=a.seed, params_file=a.params)  # fmt: skip
    return board_port(a)


def cmd_bench(a: argparse.Namespace) -> int:
    """Experiments leave the joint's torque as the run ends it: off (see runner)."""
    from aharobot.bench import runner

    progress = runner.Progress(not a.quiet)
    if a.experiment_command == "report":
        from aharobot.bench import report

        report.build(a.out, progress)
        return EXIT_OK
    if a.experiment_command == "sweep":
        from aharobot.bench import sweep

        return sweep.run_args(a, "aha " + " ".join(sys.argv[1:]))
    out = runner.prepare_out(a.out)
    target = target_of(a)
    if a.experiment_command == "compare":
        exp = make_experiment(a.experiment, a)
        configs = a.configs.split(",") if a.configs else None
        data = runner.compare(target, exp, a.joint, out, progress, configs)
        runner.write_json(out / "metrics.json", data)
        print(data["table"])
    else:
        exp = make_experiment(a.experiment_command, a)
        data = runner.single(target, exp, a.joint, out, progress)
        print(runner.summary_text(exp, data["metrics"]))
    return EXIT_OK


def register(commands: Commands) -> None:
    bench = commands.tree.add_parser(
        "bench",
        help="bench experiments with plots and metrics (`aha bench --help`)",
        description=__doc__,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.set_defaults(handler=cmd_bench)
    sub = bench.add_subparsers(dest="experiment_command", metavar="EXPERIMENT", required=True)
    for name in EXPERIMENT_NAMES:
        p = sub.add_parser(name, help=f"the {name} experiment")
        _target_options(p)
        _experiment_options(p, name)
    cmp = sub.add_parser("compare", help="one experiment under several configurations")
    cmp_sub = cmp.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    for name in EXPERIMENT_NAMES:
        p = cmp_sub.add_parser(name, help=f"compare configurations on {name}")
        _target_options(p)
        _experiment_options(p, name)
        p.add_argument("--configs", help=f"comma-separated ({','.join(CONFIGS)})")
    sweep = sub.add_parser("sweep", help="the claims over a family of simulated plants",
                           epilog="examples:\n  aha bench sweep --out runs/sweep --n 48 --seed 1\n"
                           "  aha bench sweep --rates 66.7,100,200,400 --out runs/rates --n 8",
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    sweep_options(sweep)
    rep = sub.add_parser("report", help="the simulated report: compare stair/square, repeat")
    rep.add_argument("--out", required=True, metavar="DIR")
    rep.add_argument("--quiet", action="store_true")
