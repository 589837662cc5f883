"""The record loop: at a fixed rate, the robot's state and camera images, one teleop step
(which streams the targets to the boards), the commanded action, handed to the dataset
writer; episodes started, ended, discarded and re-recorded from the pedals or the keyboard.

The loop only reads what is already there (the boards' newest TELEMETRY, each camera's
newest frame) and hands each frame to a queue, so the stream to the boards keeps its rate
while the writer thread stores images and encodes videos. A loop that falls a whole
period behind skips the missed frames (counted as dropped) instead of bunching them.
The loop is paced on the robot's timeline (`Robot.timeline`: the monotonic clock on
hardware, the simulator's clock in simulation), so in simulation the frames keep their
spacing in the robot's time even when the machine is busy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from ..teleop.pedals import PedalState

if TYPE_CHECKING:
    from .robot_io import RobotIO
    from .writer import DatasetWriter

# One teleop step at time t (s since the loop started): it streams its targets and
# returns the pedal state it read (the loop takes the recording buttons from it).
Teleop = Callable[[float], PedalState]


class Event(Enum):
    RECORD = "record"  # the record pedal or key: start an episode, or end it (saved)
    DISCARD = "discard"  # drop the episode in progress and record it again
    STOP = "stop"  # the e-stop: recording ends, the episode in progress is dropped


@dataclass
class EpisodeButtons:
    """Presses (rising edges) of the record and discard pedals or keys, and the e-stop."""

    _was: tuple[bool, bool] = (False, False)

    def update(self, state: PedalState) -> Event | None:
        record_was, discard_was = self._was
        self._was = (state.record_pressed, state.discard_pressed)
        if state.estop:
            return Event.STOP
        if state.discard_pressed and not discard_was:
            return Event.DISCARD
        if state.record_pressed and not record_was:
            return Event.RECORD
        return None


@dataclass(frozen=True)
class RecordSettings:
    task: str
    episodes: int = 1
    fps: int = 30
    episode_s: float = 20.0  # an episode ends after this long, or at a press of record
    reset_s: float = 0.0  # between episodes (teleop goes on, nothing recorded)
    start_on_press: bool = False  # each episode starts at a press of record, not by itself


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": math.nan, "p95": math.nan, "max": math.nan}
    a = np.asarray(values)
    return {"p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max())}  # fmt: skip


@dataclass
class LoopTiming:
    """When each recorded frame started against its slot, and what the loop body took."""

    fps: int
    starts: list[float] = field(default_factory=list)  # each frame's start, robot's time
    lateness_s: list[float] = field(default_factory=list)  # start minus the slot's time
    work_s: list[float] = field(default_factory=list)  # the loop body, wall time
    episode_starts: list[int] = field(default_factory=list)  # index in `starts` of each episode
    dropped: int = 0  # slots skipped while recording: the loop was a period late
    repeated_images: int = 0  # camera images that were the previous frame's again
    images: int = 0

    def summary(self) -> dict[str, object]:
        # frame-to-frame intervals within episodes (not across the pause between them)
        intervals = np.diff(self.starts) if len(self.starts) > 1 else np.array([])
        keep = np.ones(intervals.size, dtype=bool)
        keep[[i - 1 for i in self.episode_starts if 0 < i <= intervals.size]] = False
        intervals = intervals[keep]
        period = 1.0 / self.fps
        return {
            "frames": len(self.starts),
            "period_ms": 1000 * period,
            "interval_ms_mean": float(1000 * intervals.mean()) if intervals.size else math.nan,
            "interval_ms_std": float(1000 * intervals.std()) if intervals.size else math.nan,
            "interval_ms_max": float(1000 * intervals.max()) if intervals.size else math.nan,
            "lateness_ms": {k: 1000 * v for k, v in _percentiles(self.lateness_s).items()},
            "work_ms": {k: 1000 * v for k, v in _percentiles(self.work_s).items()},
            "dropped": self.dropped,
            "repeated_images": self.repeated_images,
            "images": self.images,
        }


@dataclass
class RecordResult:
    saved: int = 0  # episodes handed to the writer to save
    discarded: int = 0
    frames: int = 0
    stopped: bool = False  # ended by the e-stop
    timing: LoopTiming | None = None


class Recorder:
    """Records `settings.episodes` episodes of `io` into `writer`, driven by `teleop`."""

    def __init__(self, io: RobotIO, writer: DatasetWriter, settings: RecordSettings,
                 teleop: Teleop, commanded: Callable[[], Mapping[str, float]] | None = None,
                 say: Callable[[str], None] = lambda text: None,
                 timeline: Any = None) -> None:
        from .lerobot_api import feature_helpers

        self.io = io
        self.writer = writer
        self.settings = settings
        self.teleop = teleop
        self.commanded = commanded  # the targets sent (default: those sent through io.send)
        self.say = say
        # the robot's timeline (`Robot.timeline`): the simulator's clock in simulation, so
        # frames keep their spacing in the robot's time when the machine is busy
        self.clock: Callable[[], float] = timeline.clock if timeline else time.monotonic
        self.sleep: Callable[[float], None] = timeline.sleep if timeline else time.sleep
        self._frame = feature_helpers()[1]  # LeRobot's build_dataset_frame
        self._last_image: dict[str, int] = {}

    def _add_frame(self, state: dict[str, float], frames: dict, timing: LoopTiming) -> None:
        features = self.writer.dataset.features
        action = self.io.action(self.commanded() if self.commanded is not None else None)
        observation = dict(state)
        for name, frame in frames.items():
            observation[name] = frame.image
            timing.images += 1
            if self._last_image.get(name) == frame.number:
                timing.repeated_images += 1
            self._last_image[name] = frame.number
        self.writer.add({**self._frame(features, observation, "observation"),
                         **self._frame(features, action, "action"),
                         "task": self.settings.task})  # fmt: skip

    def run(self) -> RecordResult:
        s = self.settings
        period = 1.0 / s.fps
        per_episode = max(1, round(s.episode_s * s.fps))
        reset_slots = math.inf if s.start_on_press else round(s.reset_s * s.fps)
        buttons = EpisodeButtons()
        timing = LoopTiming(s.fps)
        result = RecordResult(timing=timing)
        recording = not s.start_on_press
        frames = 0  # in the episode being recorded
        waited = 0  # slots since the last episode ended
        if recording:
            self.say(f"episode 1 of {s.episodes}: recording")
        start = self.clock()
        k = 0
        while result.saved < s.episodes:
            due = start + k * period
            delay = due - self.clock()
            if delay > 0:
                self.sleep(delay)
            began = self.clock()
            wall = time.monotonic()
            late = int((began - due) // period)
            if late > 0:  # whole periods missed: skip those slots
                k += late
                due += late * period
                if recording:
                    timing.dropped += late
            state = self.io.state() if recording else None
            images = self.io.cameras.latest() if recording else None
            event = buttons.update(self.teleop(k * period))
            if event is Event.STOP:
                if recording and frames:
                    self.writer.discard()
                    result.discarded += 1
                result.stopped = True
                self.say("e-stop: recording ended, the episode in progress dropped")
                break
            if recording:
                assert state is not None and images is not None
                if frames == 0:
                    timing.episode_starts.append(len(timing.starts))
                self._add_frame(state, images, timing)
                timing.starts.append(began)
                timing.lateness_s.append(began - due)
                timing.work_s.append(time.monotonic() - wall)
                frames += 1
                result.frames += 1
                if event is Event.DISCARD:
                    self.writer.discard()
                    result.discarded += 1
                    result.frames -= frames
                    frames = 0
                    self.say(f"episode {result.saved + 1}: discarded, recording it again")
                elif event is Event.RECORD or frames >= per_episode:
                    self.writer.save()
                    result.saved += 1
                    self.say(f"episode {result.saved} of {s.episodes}: {frames} frames, saving")
                    recording, frames, waited = False, 0, 0
            elif result.saved < s.episodes:
                waited += 1
                if event is Event.RECORD or waited > reset_slots:
                    recording = True
                    self.say(f"episode {result.saved + 1} of {s.episodes}: recording")
            k += 1
        return result
