"""Exceptions of the host library, each with the exit code the `aha` CLI uses for it.

Every error a user can cause or meet (bad input, a missing or busy port, a board that
does not answer or refuses a command) is an `AhaError` whose text is one readable line;
the CLI prints that line and exits with `exit_code`, never a traceback.
"""

from __future__ import annotations

from functools import cache

from aharobot.protocol import SchemaMismatchError

EXIT_OK = 0
EXIT_BOARD = 1  # the board refused a command or reported a fault
EXIT_USAGE = 2  # bad arguments or input: unit, joint name, limits, config file
EXIT_LINK = 3  # port missing or busy, no answer, link lost, board reset
EXIT_SCHEMA = 4  # the board was built from another schema
EXIT_NOT_SETTLED = 5  # a move did not settle within tolerance and time
EXIT_INTERRUPTED = 130  # Ctrl-C: 128 + SIGINT, as a shell reports a program it interrupted

# The one table of the CLI's exit codes, printed by `aha --help` and listed in the README.
EXIT_CODE_TABLE: tuple[tuple[int, str], ...] = (
    (EXIT_OK, "success (move --wait, jog, home: settled or homed within tolerance and time)"),
    (
        EXIT_BOARD,
        "the board refused the command or reported a fault (its reason is printed),\n"
        "a calibration step stopped, or an internal error (AHA_DEBUG=1: its traceback)",
    ),
    (
        EXIT_USAGE,
        "bad arguments or input: an option out of range, unknown joint, bad unit,\n"
        "target beyond the joint's limits (nothing sent), malformed config file",
    ),
    (EXIT_LINK, "no such port, port busy, no answer, link lost, board reset"),
    (EXIT_SCHEMA, "the board was built from another protocol schema"),
    (EXIT_NOT_SETTLED, "move --wait / jog / home: not settled or homed within tolerance and time"),
    (EXIT_INTERRUPTED, "interrupted (Ctrl-C); monitor and record end there normally (0)"),
)

NO_INDEX = 0xFF  # "none" in ERROR.field / ERROR.index
NO_SEQ = 0xFFFF  # "unknown" in ERROR.ref_seq


class AhaError(Exception):
    """Base of the library's errors; str() is one line meant for the user."""

    exit_code = EXIT_BOARD


# -- bad input ----------------------------------------------------------------------------
class UsageError(AhaError):
    exit_code = EXIT_USAGE


class UnitError(UsageError):
    """A position or delta that cannot be parsed ("10x", "5counts" on the lift)."""


class UnknownJointError(UsageError):
    def __init__(self, joint: str | int, known: list[str]):
        self.joint = joint
        self.known = known
        names = ", ".join(known) if known else "none"
        super().__init__(f"unknown joint {str(joint)!r} (this board has: {names})")


class LimitError(UsageError):
    """A target outside [q_min, q_max] of the joint, refused before anything was sent."""

    def __init__(self, joint: str, target: float, q_min: float, q_max: float, text: str):
        self.joint = joint
        self.target = target
        self.q_min = q_min
        self.q_max = q_max
        super().__init__(text)


class ConfigFileError(UsageError):
    """A configuration file that cannot be used, with the line and field at fault."""

    def __init__(self, path: str, line: int | None, field: str | None, reason: str):
        self.path = path
        self.line = line
        self.field = field
        self.reason = reason
        where = path if line is None else f"{path}:{line}"
        what = f"{field}: " if field else ""
        super().__init__(f"{where}: {what}{reason}")


# -- the link -----------------------------------------------------------------------------
class LinkError(AhaError):
    exit_code = EXIT_LINK


class PortNotFoundError(LinkError):
    pass


class PortBusyError(LinkError):
    pass


class PortAccessError(LinkError):
    pass


class NoAnswerError(LinkError):
    """No reply within the timeout (after the retries the request allows)."""


class LinkLostError(LinkError):
    """The port went away (unplugged, closed by the other side)."""


class BoardResetError(LinkError):
    """The board rebooted (new boot id): its torque, targets and telemetry rate are gone."""

    def __init__(self, text: str, old_boot_id: int | None = None, new_boot_id: int | None = None):
        self.old_boot_id = old_boot_id
        self.new_boot_id = new_boot_id
        super().__init__(text)


class BoardSchemaError(AhaError, SchemaMismatchError):
    """The board was built from another schema (the text names both sides)."""

    exit_code = EXIT_SCHEMA


# -- the board ----------------------------------------------------------------------------
class BoardError(AhaError):
    """The board answered ERROR: nothing of the command was applied.

    `code` is the firmware's reason (an ErrorCode member, or an int from a newer schema),
    `reason` its name ("estop_active"), `command` the refused message's name and `field`
    the offending field's path ("targets.q_r") when the board named one.
    """

    def __init__(
        self,
        code: int,
        command: str | None = None,
        field: str | None = None,
        index: int | None = None,
    ):
        self.code = code
        self.reason = _reason_name(code)
        self.command = command
        self.field = field
        self.index = index
        doc = _reason_docs().get(int(code), "")
        target = f"board refused {command.upper()}" if command else "board reported an error"
        where = ""
        if field:
            where = f" in {field}" + (f"[{index}]" if index is not None else "")
        super().__init__(f"{target}: {self.reason}{where}" + (f" ({doc})" if doc else ""))


class TorqueOffError(BoardError):
    """Targets refused because a joint has torque off (ERROR torque_off)."""

    def __init__(self, joint: str, command: str | None = None, index: int | None = None):
        super().__init__(_codec().ErrorCode.TORQUE_OFF, command, "targets.joint", index)
        self.joint = joint
        self.args = (f"{joint}: torque is off (aha enable {joint})",)

    def __str__(self) -> str:
        return self.args[0]


class BoardFaultError(AhaError):
    """A latched joint fault or the e-stop seen in telemetry."""


class NotSettledError(AhaError):
    """A move or homing did not finish within its tolerance and time; `result` holds the
    move's last state (a MoveResult) when there is one."""

    exit_code = EXIT_NOT_SETTLED

    def __init__(self, text: str, result: object | None = None):
        self.result = result
        super().__init__(text)


def _reason_name(code: int) -> str:
    enum_cls = _codec().ErrorCode
    try:
        return enum_cls(int(code)).name.lower()
    except ValueError:
        return f"error {int(code)}"


def _codec():
    from aharobot.protocol import default_codec  # the codec only once an error needs it

    return default_codec()


@cache
def _reason_docs() -> dict[int, str]:
    return {v.value: v.doc for v in _codec().schema.enums["error_code"].values}
