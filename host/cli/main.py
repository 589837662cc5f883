"""The `aha` parser (every command registers its own sub-parser) and the one error
wrapper: every failure a user can meet prints one line (`aha: error: ...`) and exits
with a code of aharobot.errors.EXIT_CODE_TABLE (printed by `aha --help`)."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from aharobot import __version__
from aharobot.protocol import SchemaMismatchError

from .. import servo_tool
from ..defaults import DEFAULT_BAUD, DEFAULT_TIMEOUT_S
from ..errors import EXIT_BOARD, EXIT_INTERRUPTED, EXIT_OK, EXIT_SCHEMA, EXIT_USAGE, AhaError
from . import bench, calibrate, config, drive, info, kinematics, motion, record, robot, sim, teleop
from . import dataset as dataset_commands
from .common import ALL_COMMANDS, EPILOG, Commands, Handler, Parser, command_in

COMMAND_MODULES = (
    info, motion, config, record, sim, bench, calibrate, servo_tool, drive, kinematics, robot,
    teleop, dataset_commands,
)


def build_parser(command: str | object | None = ALL_COMMANDS) -> argparse.ArgumentParser:
    """The `aha` parser; with `command` (a name, or None) only that command's sub-parser is
    built in full, the others are listed (what `main` does: start-up time)."""
    parser = Parser(
        prog="aha",
        description="Control AhaRobot boards (real or simulated) from a terminal.\n\n"
        "Start with `aha ports`, then give a board's port with --port (or AHA_PORT).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"aha {__version__}")
    parser.set_defaults(port=None, baud=DEFAULT_BAUD, timeout=DEFAULT_TIMEOUT_S)
    parser.add_argument("-p", "--port", help="serial port or pyserial URL (default: $AHA_PORT)")
    commands = Commands(parser, command)
    for module in COMMAND_MODULES:
        module.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser(command_in(argv))
        args = parser.parse_args(argv)
        handler: Handler | None = getattr(args, "handler", None)
        if handler is None:
            parser.print_help()
            return EXIT_USAGE
        return handler(args)
    except AhaError as exc:
        _fail(str(exc))
        return exc.exit_code
    except SchemaMismatchError as exc:
        _fail(str(exc))
        return EXIT_SCHEMA
    except KeyboardInterrupt:
        _fail("interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # a bug: one line unless asked for the traceback
        if os.environ.get("AHA_DEBUG") == "1":
            raise
        _fail(f"internal error: {type(exc).__name__}: {exc} (AHA_DEBUG=1 shows the traceback)")
        return EXIT_BOARD


def _fail(text: str) -> None:
    sys.stderr.write(f"aha: error: {text}\n")
