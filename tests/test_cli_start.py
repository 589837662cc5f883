"""What `aha` loads to start: `aha --help` and `aha estop` (against a board behind a pty)
import none of the heavy libraries; the parser built for one command gives the same help
as the full parser; the pickled schema is the parsed one and follows its file.
(Correctness tests; the timing is bench/cli_start.py.)"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

import pytest
from aharobot.cli.common import command_in
from aharobot.cli.main import build_parser
from aharobot.errors import EXIT_OK
from aharobot.protocol.schema import SCHEMA_PATH, cached_schema, load_schema
from test_host_fakeboard import FakeBoard, PtyServer

HEAVY = ("numpy", "matplotlib", "numba", "control", "scipy")

# Runs `aha ARGS` in a fresh interpreter, then prints its exit code and the top-level
# packages it had imported.
PROBE = """
import contextlib, io, json, sys
from aharobot.cli import main
try:
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(sys.argv[1:])
except SystemExit as end:  # --help
    code = end.code
print(json.dumps([code, sorted({name.split(".")[0] for name in sys.modules})]))
"""


def loaded_by(*argv: str, probe: str = PROBE) -> tuple[int, set[str]]:
    done = subprocess.run(
        [sys.executable, "-c", probe, *argv], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    code, modules = json.loads(done.stdout.strip().splitlines()[-1])
    return code, set(modules)


def loaded_by_module(*argv: str) -> tuple[int, set[str]]:
    """The modules (full names) `aha ARGS` had loaded, for the modules of this package."""
    return loaded_by(*argv, probe=PROBE.replace('name.split(".")[0]', "name"))


def test_help_imports_no_heavy_library() -> None:
    code, modules = loaded_by("--help")
    assert code == 0 and "argparse" in modules
    assert not modules & set(HEAVY), modules & set(HEAVY)
    assert "serial" not in modules  # nor the link


def test_estop_against_a_board_imports_no_heavy_library() -> None:
    board = FakeBoard()
    with PtyServer(board) as server:
        code, modules = loaded_by("estop", "--port", server.path)
    assert code == EXIT_OK and board.estop  # it did talk to the board
    assert "serial" in modules and "cobs" in modules
    assert not modules & set(HEAVY), modules & set(HEAVY)


def test_estop_needs_no_board_client_nor_logging() -> None:
    board = FakeBoard()
    with PtyServer(board) as server:
        _, modules = loaded_by_module("estop", "--port", server.path)
    assert board.estop
    assert "aharobot.link" in modules
    unneeded = {"aharobot.board", "logging", "textwrap"}  # the table of `aha servo`: lazy
    assert not modules & unneeded, modules & unneeded


def help_of(parser, argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        parser.parse_args([*argv, "--help"])
    return out.getvalue()


COMMANDS = sorted(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]


def test_every_command_is_listed_when_none_is_built() -> None:
    full = build_parser()
    assert help_of(build_parser(None), []) == help_of(full, [])
    assert {"estop", "move", "bench", "sim", "calibrate", "servo"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_the_parser_built_for_one_command_helps_as_the_full_one(command) -> None:
    assert help_of(build_parser(command), [command]) == help_of(build_parser(), [command])


def test_nested_commands_are_built_with_their_command() -> None:
    for argv in (["bench", "stair"], ["bench", "compare", "square"], ["servo", "scan"]):
        assert help_of(build_parser(argv[0]), argv) == help_of(build_parser(), argv)


@pytest.mark.parametrize(
    "argv, command",
    [
        ([], None),
        (["--help"], None),
        (["estop"], "estop"),
        (["-p", "/dev/ttyUSB0", "estop"], "estop"),
        (["--port", "move", "move", "elbow", "5"], "move"),  # a port named like a command
        (["--port=/dev/x", "--version"], None),
        (["--po", "/dev/x", "info"], "info"),  # argparse takes abbreviated options
        (["jog", "--help"], "jog"),
    ],
)
def test_the_command_word_is_found_after_the_global_options(argv, command) -> None:
    assert command_in(argv) == command


def test_the_cached_schema_is_the_parsed_one_and_follows_its_file(tmp_path) -> None:
    source = tmp_path / "schema.toml"
    source.write_text(SCHEMA_PATH.read_text(encoding="utf-8"), encoding="utf-8")
    cache_file = tmp_path / "cache" / "schema.pickle"
    first = cached_schema(source, cache_file)
    assert cache_file.exists() or sys.dont_write_bytecode
    assert first == load_schema(source) == cached_schema(source, cache_file)
    text = source.read_text(encoding="utf-8")
    source.write_text(text.replace('doc = "', 'doc = "Changed. ', 1), encoding="utf-8")
    changed = cached_schema(source, cache_file)
    assert changed == load_schema(source) and changed.hash != first.hash


def test_a_broken_cache_file_is_ignored(tmp_path) -> None:
    cache_file = tmp_path / "schema.pickle"
    cache_file.write_bytes(b"not a pickle")
    assert cached_schema(SCHEMA_PATH, cache_file) == load_schema(SCHEMA_PATH)
