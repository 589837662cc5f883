"""A thread's periodic loop: `work` every `period` s until `stop` is set."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def run_every(stop: threading.Event, period: float, work: Callable[[], object]) -> None:
    due = time.monotonic()
    while not stop.wait(max(0.0, due - time.monotonic())):
        due = max(due + period, time.monotonic() - period)  # a stall does not cause a burst
        work()


def start_loop(name: str, stop: threading.Event, period: float,
               work: Callable[[], object]) -> threading.Thread:  # fmt: skip
    thread = threading.Thread(target=run_every, args=(stop, period, work), name=name, daemon=True)
    thread.start()
    return thread
