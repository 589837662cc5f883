"""Camera frames for the record loop without waiting: one thread per camera reads it
(a webcam's next frame, or a rendered view of the simulated robot) and keeps the newest,
so a slow camera makes frames repeat instead of making the loop late. A camera that
answers at once (a rendered view) is read once per frame period, not as fast as it goes:
its thread would otherwise take the interpreter from the loop all the time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..cameras import FrameSource


@dataclass(frozen=True)
class Frame:
    image: np.ndarray  # (height, width, 3) uint8 RGB
    t: float  # time.monotonic() when it was read
    number: int  # frames read from this camera so far


class CameraPump:
    """Reads one camera in its own thread, at most once per `period_s` (0: as fast as it
    delivers); `latest()` is the newest frame."""

    def __init__(self, source: FrameSource, period_s: float = 0.0) -> None:
        self.source = source
        self.period_s = period_s
        self.error: BaseException | None = None
        self._latest: Frame | None = None
        self._first = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"camera-{source.name}",
                                        daemon=True)
        self._thread.start()

    def _run(self) -> None:
        count = 0
        due = time.monotonic()
        while not self._stop.is_set():
            if self.period_s > 0:
                delay = due - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
                due = max(due, time.monotonic()) + self.period_s  # no catching up
            try:
                image = self.source.read()
            except Exception as exc:  # handed to the loop through `latest()`
                self.error = exc
                self._first.set()
                return
            count += 1
            self._latest = Frame(image, time.monotonic(), count)  # one reference: atomic
            self._first.set()

    def latest(self, timeout: float = 2.0) -> Frame:
        """The newest frame (waits for the first one only); raises what the camera raised."""
        if not self._first.wait(timeout):
            raise TimeoutError(f"camera {self.source.name}: no frame within {timeout:g} s")
        if self.error is not None:
            raise RuntimeError(f"camera {self.source.name}: {self.error}") from self.error
        assert self._latest is not None
        return self._latest

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.source.close()


class CameraSet:
    """Every camera of a recording, each behind its pump."""

    def __init__(self, sources: Mapping[str, FrameSource], period_s: float = 0.0) -> None:
        self.pumps: dict[str, CameraPump] = {}
        self.add(sources, period_s)

    def add(self, sources: Mapping[str, FrameSource], period_s: float = 0.0) -> None:
        for name, source in sources.items():
            if name in self.pumps:
                raise ValueError(f"two cameras named {name!r}")
            self.pumps[name] = CameraPump(source, period_s)

    @property
    def shapes(self) -> dict[str, tuple[int, int, int]]:
        return {n: (p.source.height, p.source.width, 3) for n, p in self.pumps.items()}

    def latest(self) -> dict[str, Frame]:
        return {name: pump.latest() for name, pump in self.pumps.items()}

    def close(self) -> None:
        for pump in self.pumps.values():
            pump.close()
