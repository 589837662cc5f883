"""The cameras' newest frames as JPEG, for the page: one thread reads every camera at
`fps` while anyone watches (a camera that is not watched is not read, so a simulated one
is not rendered), stamps each frame with the time it was read and encodes it."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .periodic import start_loop

DEFAULT_FPS = 10.0
JPEG_QUALITY = 80
WAIT_POLL_S = 0.01  # how often a waiting stream looks for a newer frame


class FrameSource(Protocol):
    """A camera (`aharobot.cameras.FrameSource`): the newest (height, width, 3) RGB frame."""

    name: str
    width: int
    height: int

    def read(self) -> np.ndarray: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class Frame:
    seq: int  # 1, 2, ... per camera
    t: float  # s, the feed's clock, when the frame was read
    jpeg: bytes
    width: int
    height: int


def encode_jpeg(rgb: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    import cv2

    ok, data = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return data.tobytes()


class FrameFeed:
    def __init__(
        self,
        cameras: Mapping[str, FrameSource],
        fps: float = DEFAULT_FPS,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cameras = dict(cameras)
        self.period = 1.0 / fps
        self.clock = clock
        self.errors: dict[str, str] = {}  # camera -> its last read error
        self._frames: dict[str, Frame] = {}
        self._watchers = dict.fromkeys(self.cameras, 0)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def names(self) -> list[str]:
        return list(self.cameras)

    def latest(self, name: str) -> Frame | None:
        return self._frames.get(name)

    def watch(self, name: str, delta: int) -> None:
        with self._lock:
            self._watchers[name] += delta

    def capture(self) -> None:
        """Read and encode every watched camera once."""
        with self._lock:
            watched = [name for name, n in self._watchers.items() if n > 0]
        for name in watched:
            try:
                rgb = self.cameras[name].read()
                t = self.clock()
                jpeg = encode_jpeg(rgb)
            except Exception as exc:  # a camera unplugged: the others go on
                self.errors[name] = f"{type(exc).__name__}: {exc}"
                continue
            self.errors.pop(name, None)
            previous = self._frames.get(name)
            seq = previous.seq + 1 if previous else 1
            self._frames[name] = Frame(seq, t, jpeg, rgb.shape[1], rgb.shape[0])

    async def next_frame(self, name: str, after: int) -> Frame:
        """The first frame of camera `name` newer than sequence number `after`."""
        while True:
            frame = self._frames.get(name)
            if frame is not None and frame.seq > after:
                return frame
            await asyncio.sleep(WAIT_POLL_S)

    def start(self) -> None:
        self._stop.clear()
        self._thread = start_loop("camera-feed", self._stop, self.period, self.capture)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for camera in self.cameras.values():
            camera.close()
