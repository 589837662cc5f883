"""Argument types that validate numbers while parsing: a bad value is a usage error
(one line, exit code 2) before anything is opened or sent."""

from __future__ import annotations

import argparse
import math
from typing import NamedTuple

SECONDS_PER_DAY = 86_400.0


class Number(NamedTuple):
    """An argparse `type`: a finite number in [low, high] (`low` excluded unless
    `low_ok`); ints for `integer`. (A NamedTuple: cheaper to define than a dataclass,
    and every `aha` command defines it.)"""

    low: float
    high: float
    low_ok: bool = False
    integer: bool = False

    def __call__(self, text: str) -> float | int:
        try:
            value: float | int = int(text) if self.integer else float(text)
        except ValueError:
            kind = "an integer" if self.integer else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        above = value >= self.low if self.low_ok else value > self.low
        if not (math.isfinite(value) and above and value <= self.high):
            raise argparse.ArgumentTypeError(f"must be in {self.range_text()}, got {text}")
        return value

    def range_text(self) -> str:
        opening = "[" if self.low_ok else "("
        return f"{opening}{self.low:g}, {self.high:g}]"


def seconds(high: float) -> Number:
    """A duration in s: more than 0, at most `high`."""
    return Number(0.0, high)


def count(low: int, high: int) -> Number:
    return Number(low, high, low_ok=True, integer=True)


def at_least_zero(high: float) -> Number:
    return Number(0.0, high, low_ok=True)


REPLY_TIMEOUT = seconds(60.0)
WAIT_TIMEOUT = seconds(3600.0)
DURATION = seconds(SECONDS_PER_DAY)
RATE_HZ = Number(0.0, 1000.0)
BAUD = count(1, 10_000_000)
SEED = count(0, 2**32 - 1)
