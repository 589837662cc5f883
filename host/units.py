"""Positions as people type them, and back: deg, rad, encoder counts, mm, m.

The library works in SI (rad for revolute joints, m for prismatic ones). The CLI takes
a bare number as degrees (millimetres for a prismatic joint) and accepts a unit suffix:

    "10"  "10deg"  "-2.5°"  "0.2rad"  "50counts"  "50c"        revolute
    "120" "120mm"  "0.12m"                                      prismatic

Encoder counts are STS3215 counts of the motor shaft (4096 per revolution); the joint
moves 1/ratio of that, where ratio is the joint's "motor shaft rad per joint rad".
"""

from __future__ import annotations

import contextlib
import math
import re
import struct

from aharobot.protocol import default_schema

from .errors import UnitError

COUNTS_PER_REV = default_schema().conventions.counts_per_turn
# The board's at_target band, motor-shaft counts: the default tolerance of a move.
AT_TARGET_COUNTS = default_schema().conventions.at_target_counts
RAD_PER_COUNT = 2 * math.pi / COUNTS_PER_REV

REVOLUTE = "revolute"
PRISMATIC = "prismatic"
# "At target" of a move: the firmware's own band of 3 encoder counts (1 mm on a lift).
DEFAULT_TOLERANCE = {REVOLUTE: f"{AT_TARGET_COUNTS}c", PRISMATIC: "1mm"}

_QUANTITY = re.compile(
    r"^\s*(?P<number>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(?P<unit>[a-zA-Z°]*)\s*$"
)
# What argparse must take as a value, not an option: "-5", "-5deg", "-.2rad".
NEGATIVE_QUANTITY = re.compile(r"^-(?:\d|\.\d)[\w.°+-]*$")

_REVOLUTE_UNITS = {
    "": "deg",
    "deg": "deg",
    "°": "deg",
    "rad": "rad",
    "counts": "counts",
    "count": "counts",
    "c": "counts",
}
_PRISMATIC_UNITS = {"": "mm", "mm": "mm", "m": "m"}


def counts_to_rad(counts: float, ratio: float = 1.0) -> float:
    """Joint angle of `counts` motor encoder counts through a gear of `ratio`."""
    return counts * RAD_PER_COUNT / ratio


def rad_to_counts(angle: float, ratio: float = 1.0) -> float:
    return angle * ratio / RAD_PER_COUNT


def parse_position(text: str, kind: str = REVOLUTE, ratio: float = 1.0) -> float:
    """Position (or delta) in SI from a typed value; raises UnitError naming the problem."""
    match = _QUANTITY.match(text)
    if match is None:
        raise UnitError(f"cannot read {text!r} as a position (examples: 10, 10deg, 0.2rad, 50c)")
    value = float(match["number"])
    unit = match["unit"].lower() if match["unit"] != "°" else "°"
    if kind == PRISMATIC:
        canonical = _PRISMATIC_UNITS.get(unit)
        if canonical is None:
            raise UnitError(
                f"unit {match['unit']!r} does not fit a prismatic joint: use mm (default) or m"
            )
        return value / 1000.0 if canonical == "mm" else value
    canonical = _REVOLUTE_UNITS.get(unit)
    if canonical is None:
        raise UnitError(
            f"unknown unit {match['unit']!r} in {text!r}: use deg (default), rad or counts"
        )
    if canonical == "deg":
        return math.radians(value)
    if canonical == "counts":
        return counts_to_rad(value, ratio)
    return value


def format_position(value: float, kind: str = REVOLUTE, digits: int = 2) -> str:
    """ "12.34°" or "120.0 mm"."""
    if kind == PRISMATIC:
        return f"{value * 1000.0:.{max(digits - 1, 0)}f} mm"
    return f"{math.degrees(value):.{digits}f}°"


def f32_text(value: float) -> str:
    """Shortest decimal that reads back as the same float32 ("0.3", not 0.30000001192...)."""
    target = struct.pack("<f", value)
    (value,) = struct.unpack("<f", target)  # the value the board holds
    for digits in range(1, 10):
        text = f"{value:.{digits}g}"
        with contextlib.suppress(OverflowError):  # rounded past the largest float32
            if struct.pack("<f", float(text)) == target:
                break
    return repr(float(text))  # "1000.0" rather than "1e+03"; always a valid TOML float
