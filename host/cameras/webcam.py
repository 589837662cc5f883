"""A webcam (or a video file, or any cv2.VideoCapture source) as a FrameSource: a thread
reads frames as they come, so read() hands over the newest one without waiting for the
device (only the first read waits, up to FIRST_FRAME_S). A video file plays at its own
frame rate; after its last frame, read() is a CameraError."""

from __future__ import annotations

import os
import threading
import time

import numpy as np

from ..errors import LinkError
from .source import require_cv2

FIRST_FRAME_S = 5.0  # a webcam may take this long to start streaming


class CameraError(LinkError):
    """A camera that cannot be opened or stopped sending frames (exit code 3, as a
    serial port that is missing or busy)."""


class Webcam:
    def __init__(self, device: int | str, name: str = "webcam", width: int = 640,
                 height: int = 480) -> None:  # fmt: skip
        cv2 = require_cv2()
        self.name = name
        self.width = width
        self.height = height
        self.device = device
        self._capture = cv2.VideoCapture(device)
        if not self._capture.isOpened():
            self._capture.release()
            raise CameraError(f"camera {device!r}: cannot open it (no such device or file, "
                              "or it is busy)")  # fmt: skip
        self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        fps = self._capture.get(cv2.CAP_PROP_FPS)
        playing_file = isinstance(device, str) and os.path.isfile(device) and fps > 0
        self._frame_period = 1.0 / fps if playing_file else 0.0  # a device paces itself
        self._latest: np.ndarray | None = None
        self._ended = False
        self._stop = threading.Event()
        self._fresh = threading.Condition()
        self._thread = threading.Thread(target=self._run, name=f"webcam-{name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        cv2 = require_cv2()
        while not self._stop.is_set():
            if self._latest is not None and self._frame_period:
                time.sleep(self._frame_period)
            ok, bgr = self._capture.read()
            if not ok:
                with self._fresh:
                    self._ended = True
                    self._fresh.notify_all()
                return
            if bgr.shape[:2] != (self.height, self.width):  # the device chose another mode
                bgr = cv2.resize(bgr, (self.width, self.height), interpolation=cv2.INTER_AREA)
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            with self._fresh:
                self._latest = rgb
                self._fresh.notify_all()

    def read(self) -> np.ndarray:
        """The newest frame, (height, width, 3) uint8 RGB."""
        with self._fresh:
            if self._latest is None and not self._ended:
                self._fresh.wait_for(lambda: self._latest is not None or self._ended,
                                     FIRST_FRAME_S)  # fmt: skip
            if self._ended or self._latest is None:
                raise CameraError(f"camera {self.device!r}: no frames "
                                  + ("any more" if self._ended else f"within {FIRST_FRAME_S:g} s"))
            return self._latest

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._capture.release()
