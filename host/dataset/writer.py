"""LeRobot's dataset writer behind a queue: the record loop hands frames over and goes
on; one thread adds them (`LeRobotDataset.add_frame`, whose image writer threads store the
camera images) and saves episodes (`save_episode`: parquet, and the camera videos through
LeRobot's encoder). So neither the disk nor the video encoding holds up the loop that
streams targets to the boards.

Needs the `lerobot` extra (`pip install aharobot[lerobot]`).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UsageError

IMAGE_WRITER_THREADS = 4  # per camera: LeRobot's threads storing frames as images
ROBOT_TYPE = "aharobot"
DEFAULT_VCODEC = "libsvtav1"  # LeRobot's default (AV1)


def lerobot_missing() -> str | None:
    """Why LeRobot cannot be used here, or None."""
    try:
        import lerobot.datasets.lerobot_dataset  # noqa: F401
    except ImportError as exc:
        return f"LeRobot is not installed ({exc.name}): pip install 'aharobot[lerobot]'"
    return None


def require_lerobot() -> None:
    why = lerobot_missing()
    if why is not None:
        raise UsageError(why)


def dataset_features(state_names: list[str], action_names: list[str],
                     camera_shapes: dict[str, tuple[int, int, int]],
                     use_videos: bool = True) -> dict[str, dict]:
    """The dataset's features as LeRobot builds them from a robot's hardware features
    (`hw_to_dataset_features`): observation.state, action, observation.images.<camera>."""
    from .lerobot_api import feature_helpers

    hw_to_dataset_features, _ = feature_helpers()
    observation: dict[str, Any] = {name: float for name in state_names}
    observation.update(camera_shapes)
    features = hw_to_dataset_features(observation, "observation", use_videos)
    features.update(hw_to_dataset_features({n: float for n in action_names}, "action",
                                           use_videos))  # fmt: skip
    return features


@dataclass
class WriterStats:
    frames: int = 0  # added to the dataset
    saved: list[int] = field(default_factory=list)  # episode index of each saved episode
    discarded: int = 0
    # (start, end) monotonic times of each save_episode (its parquet and videos)
    save_windows: list[tuple[float, float]] = field(default_factory=list)
    backlog_max: int = 0  # most frames waiting in the queue at once


class DatasetWriter:
    """A LeRobotDataset created at `root`, fed from a queue in its own thread."""

    def __init__(self, root: Path, fps: int, features: dict[str, dict], *,
                 repo_id: str | None = None, use_videos: bool = True,
                 image_writer_threads: int = IMAGE_WRITER_THREADS,
                 vcodec: str = DEFAULT_VCODEC, streaming_encoding: bool = False,
                 on_saved: Callable[[int, int], None] | None = None) -> None:
        require_lerobot()
        import datasets

        from .lerobot_api import create_dataset

        datasets.disable_progress_bars()  # the recorder prints its own progress lines

        root = Path(root)
        if root.exists() and any(root.iterdir()):
            raise UsageError(f"{root} exists and is not empty: give a new folder")
        cameras = sum(1 for f in features.values() if f["dtype"] in ("video", "image"))
        self.dataset = create_dataset(
            repo_id or f"local/{root.name}", fps, features, root, robot_type=ROBOT_TYPE,
            use_videos=use_videos, image_writer_threads=image_writer_threads * cameras,
            vcodec=vcodec, streaming_encoding=streaming_encoding)
        self.stats = WriterStats()
        self.on_saved = on_saved  # (episode index, frames) after each save
        self.error: BaseException | None = None
        self._queue: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="dataset-writer", daemon=True)
        self._thread.start()

    # -- from the record loop (never waits) --------------------------------------------
    def add(self, frame: dict[str, Any]) -> None:
        self._check()
        self._queue.put(("frame", frame))
        self.stats.backlog_max = max(self.stats.backlog_max, self._queue.qsize())

    def save(self) -> None:
        """End the episode: it is saved (and its videos encoded) in the writer thread."""
        self._check()
        self._queue.put(("save", None))

    def discard(self) -> None:
        """Drop the frames of the episode in progress."""
        self._check()
        self._queue.put(("discard", None))

    # -- the end ---------------------------------------------------------------------
    def close(self) -> None:
        """Wait for the queue to drain, then finalize the dataset (its metadata closed)."""
        self._queue.put(("close", None))
        self._thread.join()
        self._check()

    def _check(self) -> None:
        if self.error is not None:
            raise RuntimeError(f"dataset writer failed: {self.error}") from self.error

    def _run(self) -> None:
        pending = 0  # frames in the episode buffer
        while True:
            kind, item = self._queue.get()
            try:
                if kind == "frame":
                    self.dataset.add_frame(item)
                    self.stats.frames += 1
                    pending += 1
                elif kind == "save" and pending:
                    start = time.monotonic()
                    index = self.dataset.num_episodes
                    self.dataset.save_episode()
                    self.stats.save_windows.append((start, time.monotonic()))
                    self.stats.saved.append(index)
                    if self.on_saved is not None:
                        self.on_saved(index, pending)
                    pending = 0
                elif kind == "discard":
                    if pending:
                        self.dataset.clear_episode_buffer()
                        self.stats.discarded += 1
                    pending = 0
                elif kind == "close":
                    if pending:
                        self.dataset.clear_episode_buffer()  # an unfinished episode
                    self.dataset.finalize()
                    return
            except BaseException as exc:  # handed to the loop at its next call
                self.error = exc
                if kind == "close":
                    return
