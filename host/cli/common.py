"""What the command modules share: the parser class, the link options, how a command
registers its sub-parser, the port, progress lines and the exit-code epilog."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ..defaults import DEFAULT_BAUD, DEFAULT_TIMEOUT_S
from ..errors import EXIT_CODE_TABLE, UsageError
from ..units import NEGATIVE_QUANTITY
from . import options

if TYPE_CHECKING:
    from ..board import Board
    from ..link import Link

Handler = Callable[[argparse.Namespace], int]


def _exit_code_lines() -> str:
    lines = []
    for code, text in EXIT_CODE_TABLE:
        first, *rest = text.split("\n")
        lines.append(f"  {code:<3} {first}")
        lines += [f"      {more}" for more in rest]
    return "\n".join(lines)


EPILOG = f"""\
exit codes:
{_exit_code_lines()}

environment:
  AHA_PORT   serial port (or pyserial URL) used when --port is not given
  AHA_PORTS  extra ports for `aha ports`, separated by '{os.pathsep}', globs allowed
  AHA_DEBUG  set to 1 to see the traceback of an internal error
"""


class Parser(argparse.ArgumentParser):
    """argparse that reads "-5deg" as a value, not as an unknown option, and reports a
    bad argument as one line (UsageError, exit code 2) instead of usage plus error."""

    def _parse_optional(self, arg_string):  # type: ignore[override]
        if NEGATIVE_QUANTITY.match(arg_string):
            return None
        return super()._parse_optional(arg_string)

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix("aha").strip()
        where = f"{command}: " if command else ""
        raise UsageError(f"{where}{message} (`{self.prog} --help` explains)")


def link_options() -> argparse.ArgumentParser:
    """--port, --baud and --reply-timeout, for every command that talks to a board."""
    common = Parser(add_help=False)
    group = common.add_argument_group("link")
    group.add_argument(
        "-p",
        "--port",
        default=argparse.SUPPRESS,
        help="serial port or pyserial URL (default: $AHA_PORT)",
    )
    group.add_argument(
        "--baud",
        type=options.BAUD,
        default=argparse.SUPPRESS,
        help=f"baud rate (default {DEFAULT_BAUD})",
    )
    group.add_argument(
        "--reply-timeout",
        dest="timeout",
        type=options.REPLY_TIMEOUT,
        default=argparse.SUPPRESS,
        metavar="S",
        help=f"reply timeout in s, {options.REPLY_TIMEOUT.range_text()} "
        f"(default {DEFAULT_TIMEOUT_S})",
    )
    return common


class _Unbuilt:
    """Stands for the sub-parser of a command that is not being run: it takes the calls of
    a module's `register` (add_argument, groups, nested sub-parsers) and keeps nothing."""

    def __getattr__(self, _: str) -> Callable[..., _Unbuilt]:
        return self._ignore

    def _ignore(self, *_: object, **__: object) -> _Unbuilt:
        return self

    def parse_known_args(self, *_: object, **__: object) -> None:
        # `command_in` finds the word argparse selects, so only a built parser is run.
        raise RuntimeError("aha: the parser of the command being run was not built")


class _CommandTree:
    """The sub-parsers action, building a command's full parser only when it is `wanted`
    (None: none, e.g. for `aha --help`); every command is still listed, with its summary."""

    def __init__(self, action: argparse._SubParsersAction, wanted: str | object | None):
        self._action = action
        self._wanted = wanted

    def builds(self, name: str) -> bool:
        return self._wanted is ALL_COMMANDS or self._wanted == name

    def add_parser(self, name: str, **kwargs: object) -> argparse.ArgumentParser:
        if self.builds(name):
            return self._action.add_parser(name, **kwargs)
        # Listed (name and summary, as add_parser lists it) without a parser object: some
        # thirty argparse parsers, their groups and translated titles cost start-up time.
        action = self._action
        action._choices_actions.append(action._ChoicesPseudoAction(name, (), kwargs.get("help")))
        unbuilt = _Unbuilt()
        action._name_parser_map[name] = unbuilt  # type: ignore[assignment]
        return unbuilt  # type: ignore[return-value]


ALL_COMMANDS = object()  # build every command's parser (the default of build_parser)


def command_in(argv: list[str]) -> str | None:
    """The command word of an `aha` command line (after the global options), if any."""
    words = iter(argv)
    for word in words:
        if word == "-p" or (len(word) > 2 and "--port".startswith(word)):  # argparse: --po
            next(words, None)
        elif not word.startswith("-"):
            return word
    return None


class Commands:
    """The `aha` sub-command tree: each command module's `register(commands)` adds its
    sub-parsers with `add`, beside the handlers they run. Only the parser of the command
    being run is built (`wanted`); the others are listed by name and summary, so a
    command starts without building some thirty parsers."""

    def __init__(
        self, parser: argparse.ArgumentParser, wanted: str | object | None = ALL_COMMANDS
    ) -> None:
        self.tree = _CommandTree(
            parser.add_subparsers(dest="command", metavar="COMMAND"), wanted
        )
        self.link = link_options()

    def builds(self, name: str) -> bool:
        """Whether command `name`'s parser is built (its module may skip costly set-up)."""
        return self.tree.builds(name)

    def add(
        self,
        name: str,
        summary: str,
        details: str,
        examples: str,
        handler: Handler,
        *,
        uses_port: bool = True,
    ) -> argparse.ArgumentParser:
        sub = self.tree.add_parser(
            name,
            help=summary,
            description=f"{summary[0].upper()}{summary[1:]}.\n\n{details}\n\nexample:\n{examples}",
            epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=[self.link] if uses_port else [],
        )
        sub.set_defaults(handler=handler)
        return sub


def port_of(args: argparse.Namespace) -> str:
    port = getattr(args, "port", None) or os.environ.get("AHA_PORT")
    if not port:
        raise UsageError("no port given: use --port PORT or set AHA_PORT (`aha ports` lists them)")
    return port


def open_board(args: argparse.Namespace) -> Board:
    from ..board import Board

    return Board.open(port_of(args), baudrate=args.baud, timeout=args.timeout)


def open_link(args: argparse.Namespace) -> Link:
    """The board's link after the handshake, without the rest of a Board (its joints, units
    and moves): what `aha estop` needs, in less start-up time."""
    from ..link import HELLO_RETRIES, Link

    link = Link.open(port_of(args), baudrate=args.baud, timeout=args.timeout)
    try:
        link.handshake(retries=HELLO_RETRIES)
    except BaseException:
        link.close()
        raise
    return link


def joints_arg(values: list[str] | None) -> str | list[str]:
    return "all" if not values or "all" in values else values


def progress_writer() -> Callable[..., None]:
    """Progress on stderr: one updating line on a terminal, a line per half second otherwise."""
    tty = sys.stderr.isatty()
    last = [0.0]

    def write(text: str, final: bool = False) -> None:
        if tty:
            sys.stderr.write("\r\x1b[K" + text + ("\n" if final else ""))
            sys.stderr.flush()
        elif final or time.monotonic() - last[0] >= 0.5:
            last[0] = time.monotonic()
            sys.stderr.write(text + "\n")

    return write


def write_text(path: str | Path, text: str) -> None:
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
