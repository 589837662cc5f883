"""What a camera is to the rest of the stack (`FrameSource`), the robot's camera names,
and OpenCV imported on first use with a one-line error when it is not installed."""

from __future__ import annotations

from types import ModuleType
from typing import Protocol

import numpy as np

from ..errors import UsageError

CAMERA_NAMES = ("head", "left_wrist", "right_wrist")


class FrameSource(Protocol):
    name: str  # "head", "left_wrist", "right_wrist", or a webcam's name
    width: int
    height: int

    def read(self) -> np.ndarray: ...  # (height, width, 3) uint8 RGB, the newest frame

    def close(self) -> None: ...


def require_cv2() -> ModuleType:
    try:
        import cv2
    except ImportError:
        raise UsageError("cameras need OpenCV: pip install 'aharobot[teleop]' "
                         "(the package opencv-python-headless)") from None  # fmt: skip
    return cv2
