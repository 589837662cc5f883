"""LeRobot's dataset writer behind a queue: the record loop hands frames over and goes
on; one thread adds them (`LeRobotDataset.add_frame`, whose image writer threads store the
camera images) and saves episodes (`save_episode`: parquet, and the camera videos through
LeRobot's encoder). So neither the disk nor the video encoding holds up the loop that
streams targets to the boards. On Linux that thread runs WRITER_NICE steps nicer than the
loop, and so does everything LeRobot starts from it (it creates the dataset: the image
writer threads, the encoders' threads and processes inherit the niceness), so the CPU
goes to the control stream first.

Needs the `lerobot` extra (`pip install aharobot[lerobot]`).
"""

from __future__ import annotations

import contextlib
import os
import queue
import sys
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
WRITER_NICE = 10


def lower_thread_priority(steps: int) -> None:
    """This thread `steps` nicer (Linux: niceness is per thread, and threads and processes
    started from it inherit it); elsewhere nothing."""
    if sys.platform != "linux":
        return
    tid = threading.get_native_id()
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + steps))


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
    # (start, end) of each save_episode (its parquet and videos), on the writer's clock
    save_windows: list[tuple[float, float]] = field(default_factory=list)
    backlog_max: int = 0  # most frames waiting in the queue at once


class DatasetWriter:
    """A LeRobotDataset created at `root`, fed from a queue in its own thread."""

    def __init__(self, root: Path, fps: int, features: dict[str, dict], *,
                 repo_id: str | None = None, use_videos: bool = True,
                 image_writer_threads: int = IMAGE_WRITER_THREADS,
                 vcodec: str = DEFAULT_VCODEC, streaming_encoding: bool = False,
                 on_saved: Callable[[int, int], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        require_lerobot()
        import datasets

        datasets.disable_progress_bars()  # the recorder prints its own progress lines
        root = Path(root)
        if root.exists() and any(root.iterdir()):
            raise UsageError(f"{root} exists and is not empty: give a new folder")
        cameras = sum(1 for f in features.values() if f["dtype"] in ("video", "image"))
        self._create = dict(repo_id=repo_id or f"local/{root.name}", fps=fps, features=features,
                            root=root, robot_type=ROBOT_TYPE, use_videos=use_videos,
                            image_writer_threads=image_writer_threads * cameras, vcodec=vcodec,
                            streaming_encoding=streaming_encoding)  # fmt: skip
        self.dataset: Any = None
        self.stats = WriterStats()
        self.on_saved = on_saved  # (episode index, frames) after each save
        self.clock = clock  # of the save windows (the record loop's clock)
        self.error: BaseException | None = None
        self._queue: queue.Queue[tuple[str, Any]] = queue.Queue()
        created = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(created,),
                                        name="dataset-writer", daemon=True)  # fmt: skip
        self._thread.start()
        created.wait()
        if self.dataset is None:
            self._thread.join()
            raise RuntimeError(f"cannot create the dataset: {self.error}") from self.error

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

    def _run(self, created: threading.Event) -> None:
        from .lerobot_api import create_dataset

        lower_thread_priority(WRITER_NICE)
        try:
            self.dataset = create_dataset(**self._create)
        except BaseException as exc:
            self.error = exc
            return
        finally:
            created.set()
        pending = 0  # frames in the episode buffer
        while True:
            kind, item = self._queue.get()
            try:
                if kind == "frame":
                    self.dataset.add_frame(item)
                    self.stats.frames += 1
                    pending += 1
                elif kind == "save" and pending:
                    start = self.clock()
                    index = self.dataset.num_episodes
                    self.dataset.save_episode()
                    self.stats.save_windows.append((start, self.clock()))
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
