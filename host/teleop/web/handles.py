"""The handles tracked in one camera's frames, as the page's `HandleSource`: each arm's
`HandleTracker` on the newest frame at every step. A frame that cannot be read counts as
no handle seen (the arms hold) and its error is kept for the page."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..camera import CameraIntrinsics
from ..tracker import HandlePose, HandleTracker
from .frames import FrameSource


def grey_frame(rgb: np.ndarray, camera: CameraIntrinsics) -> np.ndarray:
    """A camera's RGB frame as the tracker wants it: grey, at the intrinsics' size."""
    import cv2

    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if grey.shape != (camera.height, camera.width):
        grey = cv2.resize(grey, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    return grey


class TrackedHandles:
    def __init__(self, source: FrameSource, trackers: Mapping[str, HandleTracker]) -> None:
        self.source = source
        self.trackers = dict(trackers)
        self.error: str | None = None

    def poses(self, t: float) -> dict[str, HandlePose | None]:
        try:
            rgb = self.source.read()
        except Exception as exc:  # the camera gone: no handle is seen, the arms hold
            self.error = f"tracking camera: {type(exc).__name__}: {exc}"
            return dict.fromkeys(self.trackers)
        self.error = None
        return {side: tracker.update(grey_frame(rgb, tracker.camera), t)
                for side, tracker in self.trackers.items()}  # fmt: skip
