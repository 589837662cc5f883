"""Shared test helpers.

Tests that need an external tool (cross compilers, clang, doctest) skip with a reason on a
machine without it, except when AHA_REQUIRE_TOOLS=1 (set by .ci/run): then a missing tool
is a failure, so CI cannot pass by skipping.
"""

from __future__ import annotations

import os
import shutil
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import pytest

# A run started in the background of a non-interactive shell inherits SIGINT ignored, and
# so would every CLI the tests start and stop with Ctrl-C: give them the default back.
signal.signal(signal.SIGINT, signal.default_int_handler)

if TYPE_CHECKING:
    from aharobot.sil.sil_board import SilBoard
    from test_host_fakeboard import FakeBoard

REPO_ROOT = Path(__file__).resolve().parent.parent


def tools_required() -> bool:
    return os.environ.get("AHA_REQUIRE_TOOLS") == "1"


def need(condition: bool, reason: str) -> None:
    """Skip (or fail under AHA_REQUIRE_TOOLS=1) when a prerequisite is missing."""
    if condition:
        return
    if tools_required():
        pytest.fail(f"required tool missing: {reason}")
    pytest.skip(reason)


def need_program(name: str, package: str) -> str:
    path = shutil.which(name)
    need(path is not None, f"{name} not installed (Debian package {package})")
    assert path is not None
    return path


def _need_built(load: Callable[[], object]) -> None:
    """Run `load` (it builds the firmware's host library on demand); skip without it."""
    from aharobot.sil.native import NativeBuildError

    try:
        load()
    except (NativeBuildError, OSError) as exc:
        need(False, f"host build of the firmware unavailable: {exc}")


def need_sil_library() -> None:
    """Skip (or fail under AHA_REQUIRE_TOOLS=1) without the host build of the firmware."""
    from aharobot.sil import native

    _need_built(native.load)


@pytest.fixture
def sil_library() -> None:
    """For `pytest.mark.usefixtures`: the test runs the firmware's host build."""
    need_sil_library()


@pytest.fixture(scope="session")
def cpp() -> ModuleType:
    """The C++ protocol code through ctypes (`aharobot.sil.native_codec`)."""
    from aharobot.sil import native_codec

    _need_built(native_codec.lib)
    return native_codec


@pytest.fixture
def fake() -> FakeBoard:
    """A scripted board speaking the protocol (tests/test_host_fakeboard.py)."""
    from test_host_fakeboard import FakeBoard

    return FakeBoard()


@pytest.fixture
def sil_arm() -> Iterator[SilBoard]:
    """The firmware on a simulated left arm board, telemetry every tick; closed after."""
    need_sil_library()
    from aharobot.sil.sil_board import SilBoard

    board = SilBoard.arm(telemetry_divider=1)
    yield board
    board.close()
