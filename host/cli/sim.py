"""`aha sim` (simulated boards behind pseudo-terminals) and `aha demo` (a closed-loop
simulation of one joint). The simulator itself is imported only by the handlers."""

from __future__ import annotations

import argparse

from .common import EPILOG, Commands
from .options import SEED, at_least_zero

# The server's numbers, checked here (its own parser takes any float).
SERVER_TYPES = {"speed": at_least_zero(1000.0), "seed": SEED,
                "friction_scale": at_least_zero(100.0), "backlash_deg": at_least_zero(45.0)}


def _argv_of(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    """The options of `parser` that `args` sets, as a command line again: the simulator
    server's main() takes its own argv."""
    argv: list[str] = []
    for action in parser._actions:
        if not action.option_strings or action.default == argparse.SUPPRESS:
            continue
        value = getattr(args, action.dest, action.default)
        if value == action.default:
            continue
        if isinstance(action, argparse._StoreTrueAction):
            argv.append(action.option_strings[-1])
            continue
        for item in value if isinstance(action, argparse._AppendAction) else [value]:
            argv += [action.option_strings[-1], str(item)]
    return argv


def cmd_sim(args: argparse.Namespace) -> int:
    from aharobot.sil import serve

    return serve.main(_argv_of(serve.build_parser(), args))


def cmd_demo(_: argparse.Namespace) -> int:
    from aharobot.sil import demo

    return demo.main()


SIM_SUMMARY = "serve simulated boards behind pseudo-terminals"


def _register_sim(commands: Commands) -> None:
    if not commands.builds("sim"):  # listed only: skip building the server's parser
        commands.tree.add_parser("sim", help=SIM_SUMMARY)
        return
    import textwrap

    from aharobot.sil import serve  # argparse and the standard library only

    server = serve.build_parser()
    sim = commands.tree.add_parser(
        "sim",
        help=SIM_SUMMARY,
        description=textwrap.fill(server.description or "", 88),
        epilog=f"{server.epilog}\n\n{EPILOG}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[server],
        add_help=False,  # the server's -h is inherited
    )
    sim.set_defaults(handler=cmd_sim)
    for action in sim._actions:
        action.type = SERVER_TYPES.get(action.dest, action.type)


def register(commands: Commands) -> None:
    _register_sim(commands)
    demo = commands.tree.add_parser(
        "demo",
        help="closed-loop simulation of a dual-motor joint (step, stair, square wave)",
        description="Runs the firmware's control core on a simulated joint of two "
        "counter-driven STS3215 servos and prints step, stair and square-wave results.",
        epilog=f"example:\n  aha demo\n\n{EPILOG}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.set_defaults(handler=cmd_demo)
