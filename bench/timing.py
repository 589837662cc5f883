"""Repeated measurements and their summary: every figure a benchmark prints is the median
of its runs with the lowest and highest of the same runs (standard library only)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Runs:
    """The values of one figure over the runs of a benchmark, in run order."""

    values: tuple[float, ...]

    @classmethod
    def of(cls, values: Sequence[float]) -> Runs:
        if not values:
            raise ValueError("no runs")
        return cls(tuple(values))

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    @property
    def low(self) -> float:
        return min(self.values)

    @property
    def high(self) -> float:
        return max(self.values)

    @property
    def spread_percent(self) -> float:
        """(highest - lowest) / median, in percent."""
        return 100.0 * (self.high - self.low) / self.median if self.median else 0.0

    def text(self, fmt: str = ",.0f", unit: str = "") -> str:
        """"median M (L..H over n runs, spread S %)"."""
        return (
            f"median {self.median:{fmt}}{unit} ({self.low:{fmt}}..{self.high:{fmt}}{unit} "
            f"over {len(self.values)} runs, spread {self.spread_percent:.0f} %)"
        )


def calls_per_second(work: Callable[[], object], seconds: float) -> float:
    """Calls per second of `work`, timed in batches over about `seconds` (at least one batch)."""
    batch, calls, start = 64, 0, time.perf_counter()
    while True:
        for _ in range(batch):
            work()
        calls += batch
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls / elapsed


def interleaved(
    cases: dict[str, Callable[[], float]], runs: int
) -> dict[str, Runs]:
    """Each run measures every case once, in turn, so a machine's load changes all alike."""
    values: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(runs):
        for name, measure in cases.items():
            values[name].append(measure())
    return {name: Runs.of(v) for name, v in values.items()}
