"""Foot pedals: two analogue axes, a mode switch, a dead-man pedal and an e-stop, from a
pedal device (one text line per reading, e.g. a USB-serial or HID reader) or from the
keyboard as a fallback. Both end as a `PedalState`; `PedalCommands` turns a state into
base or arm commands.

Base mode: axis 0 drives forward/back, axis 1 turns. Arm mode: axis 0 moves the lifts
(up to LIFT_SPEED_M_S), axis 1 opens/closes the grippers. Each axis has a DEAD_ZONE: a
foot resting on a pedal does nothing, and the rest of the travel is rescaled to 0..1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

DEAD_ZONE = 0.10  # of full travel
LIFT_SPEED_M_S = 0.5  # the lifts at full pedal
BASE_SPEED_M_S = 0.3  # forward at full pedal
BASE_TURN_RAD_S = 1.0  # turn rate at full pedal
GRIPPER_RATE_PER_S = 1.0  # closure (0 open .. 1 closed) per s at full pedal
KEY_HOLD_S = 0.6  # a key without a release event counts as held this long (> autorepeat delay)


class Mode(Enum):
    BASE = "base"
    ARM = "arm"


@dataclass(frozen=True)
class PedalState:
    axes: tuple[float, float] = (0.0, 0.0)  # each in [-1, 1]
    mode_pressed: bool = False  # the mode pedal is down (a press toggles the mode)
    dead_man: bool = False  # held: motion allowed
    estop: bool = False
    precise_pressed: bool = False  # the precise-mode key (a press toggles it)
    record_pressed: bool = False  # recording: a press ends the episode (aharobot.dataset)
    discard_pressed: bool = False  # recording: a press discards the episode and re-records it


def dead_zone(value: float, zone: float = DEAD_ZONE) -> float:
    """0 within +-zone, then linear to +-1 at full travel; clipped to [-1, 1]."""
    magnitude = min(abs(value), 1.0)
    if magnitude <= zone:
        return 0.0
    return (magnitude - zone) / (1.0 - zone) * (1.0 if value > 0 else -1.0)


@dataclass(frozen=True)
class Commands:
    """One step's pedal commands: base velocity, lift velocity, gripper rate."""

    mode: Mode
    precise: bool = False  # precise mode: half the motion
    v: float = 0.0  # m/s
    w: float = 0.0  # rad/s
    lift_speed: float = 0.0  # m/s, + up
    gripper_rate: float = 0.0  # closure per s, + closes


@dataclass
class PedalCommands:
    """The pedal state machine: the mode toggles on each press of the mode pedal, precise
    mode on each press of its key; without the dead-man pedal every motion command is zero."""

    mode: Mode = Mode.ARM
    precise: bool = False
    _was_pressed: tuple[bool, bool] = (False, False)

    def update(self, state: PedalState) -> Commands:
        mode_was, precise_was = self._was_pressed
        if state.mode_pressed and not mode_was:
            self.mode = Mode.BASE if self.mode == Mode.ARM else Mode.ARM
        if state.precise_pressed and not precise_was:
            self.precise = not self.precise
        self._was_pressed = (state.mode_pressed, state.precise_pressed)
        if not state.dead_man or state.estop:
            return Commands(self.mode, self.precise)
        a0, a1 = (dead_zone(a) for a in state.axes)
        if self.mode == Mode.BASE:
            return Commands(self.mode, self.precise, v=BASE_SPEED_M_S * a0,
                            w=BASE_TURN_RAD_S * a1)  # fmt: skip
        return Commands(self.mode, self.precise, lift_speed=LIFT_SPEED_M_S * a0,
                        gripper_rate=GRIPPER_RATE_PER_S * a1)  # fmt: skip


class PedalSource(Protocol):
    def read(self, t: float) -> PedalState: ...


def parse_pedal_line(line: str) -> PedalState:
    """A device line "AXIS0 AXIS1 MODE DEADMAN ESTOP [RECORD DISCARD]": two numbers in
    [-1, 1], then 0/1 flags (the two recording buttons are optional). A malformed line is
    a ValueError (the device is untrusted; the caller holds)."""
    fields = line.split()
    if len(fields) not in (5, 7):
        raise ValueError(f"pedal line {line!r}: expected 5 fields (or 7 with the recording "
                         "buttons)")
    a0, a1 = float(fields[0]), float(fields[1])
    if not (-1.0 <= a0 <= 1.0 and -1.0 <= a1 <= 1.0):
        raise ValueError(f"pedal line {line!r}: axes must lie in [-1, 1]")
    flags = fields[2:]
    if any(f not in ("0", "1") for f in flags):
        raise ValueError(f"pedal line {line!r}: MODE DEADMAN ESTOP RECORD DISCARD must be 0 or 1")
    mode, dead_man, estop, record, discard = (f == "1" for f in [*flags, "0", "0"][:5])
    return PedalState((a0, a1), mode, dead_man, estop, record_pressed=record,
                      discard_pressed=discard)


class LinePedals:
    """A pedal device that writes one line per reading to a text stream (a serial port
    opened as a file, a pipe from a HID reader). A bad line, or none, reads as released
    pedals: no dead-man, no motion."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.errors = 0

    def read(self, t: float) -> PedalState:
        line = self.stream.readline()
        try:
            return parse_pedal_line(line) if line.strip() else PedalState()
        except ValueError:
            self.errors += 1
            return PedalState()


# The keyboard: w/s axis 0, a/d axis 1 (d = +), tab the mode pedal, p precise mode, space
# the dead-man, escape or x the e-stop (latched by the session); while recording, enter
# ends the episode and backspace discards it and records it again.
KEY_AXES = {"w": (0, 1.0), "s": (0, -1.0), "d": (1, 1.0), "a": (1, -1.0)}
KEY_MODE = "tab"
KEY_PRECISE = "p"
KEY_DEAD_MAN = "space"
KEYS_ESTOP = ("escape", "x")
KEY_RECORD = "enter"
KEY_DISCARD = "backspace"


@dataclass(frozen=True)
class KeyEvent:
    key: str
    t: float  # s
    down: bool = True  # False: a release (where the keyboard reports one)


@dataclass
class KeyboardPedals:
    """Key events to pedal states, a pure mapping (no terminal): a key is held from its
    press to its release, or for KEY_HOLD_S after its last press where the keyboard sends
    no releases (a terminal: autorepeat keeps a held key alive)."""

    hold_s: float = KEY_HOLD_S
    _held: dict[str, float] = field(default_factory=dict)  # key -> time of its last press
    _estop: bool = False

    def feed(self, event: KeyEvent) -> None:
        key = event.key.lower()
        if key in KEYS_ESTOP and event.down:
            self._estop = True
        if event.down:
            self._held[key] = event.t
        else:
            self._held.pop(key, None)

    def read(self, t: float) -> PedalState:
        held = {k for k, pressed in self._held.items() if t - pressed <= self.hold_s}
        axes = [0.0, 0.0]
        for key in held & KEY_AXES.keys():
            axis, value = KEY_AXES[key]
            axes[axis] += value
        return PedalState((max(-1.0, min(1.0, axes[0])), max(-1.0, min(1.0, axes[1]))),
                          KEY_MODE in held, KEY_DEAD_MAN in held, self._estop,
                          KEY_PRECISE in held, KEY_RECORD in held,
                          KEY_DISCARD in held)  # fmt: skip
