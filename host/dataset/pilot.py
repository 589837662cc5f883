"""What drives the robot while recording: the handles' poses, from a trajectory (recorded,
or written by `aha teleop synth`; looped in time) or tracked live in a webcam's frames,
through the teleop session onto the robot's arms; the pedals and the recording buttons
from the trajectory, a pedal device or the keyboard.
"""

from __future__ import annotations

import bisect
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from ..teleop.pedals import PedalSource, PedalState

if TYPE_CHECKING:
    from ..robot import Robot
    from ..teleop.mapping import HandleLike
    from ..teleop.session import TeleopSession
    from ..teleop.trajectory import Frame


def teleop_session(arms: object, robot: Robot) -> TeleopSession:
    """Both arms of `robot` mapped from the handles, through `arms` (an ArmRobot)."""
    from ..teleop.mapping import ArmMapping
    from ..teleop.session import HeadGeometry, TeleopSession

    mappings = {side: ArmMapping(side, robot.arm(side), arms)  # type: ignore[arg-type]
                for side in ("right", "left") if f"{side}.shoulder" in robot.joints}
    return TeleopSession(arms, mappings, HeadGeometry.of(robot.description))  # type: ignore[arg-type]


def merge_buttons(pedals: PedalState, buttons: PedalState) -> PedalState:
    """The trajectory's pedals with the recording buttons and e-stop of another source."""
    return replace(pedals, estop=pedals.estop or buttons.estop,
                   record_pressed=pedals.record_pressed or buttons.record_pressed,
                   discard_pressed=pedals.discard_pressed or buttons.discard_pressed)


class TrajectoryHandles:
    """Handle poses and pedals of trajectory frames at time t, looped over the
    trajectory's duration; `buttons` (keyboard or pedals) adds the recording buttons and
    the e-stop."""

    def __init__(self, frames: list[Frame], buttons: PedalSource | None = None) -> None:
        if not frames:
            raise ValueError("a trajectory of no frames")
        self.frames = frames
        self.times = [f.t - frames[0].t for f in frames]
        gap = self.times[1] - self.times[0] if len(frames) > 1 else 1.0
        self.duration = self.times[-1] + gap  # the loop's period: one frame after the last
        self.buttons = buttons

    def frame(self, t: float) -> Frame:
        return self.frames[max(0, bisect.bisect_right(self.times, t % self.duration) - 1)]

    def at(self, t: float) -> tuple[dict[str, HandleLike | None], PedalState]:
        frame = self.frame(t)
        pedals = frame.pedals
        if self.buttons is not None:
            pedals = merge_buttons(pedals, self.buttons.read(t))
        return dict(frame.handles), pedals

    def close(self) -> None:
        close = getattr(self.buttons, "close", None)
        if close is not None:
            close()


class LiveHandles:
    """Both handles tracked in a webcam's newest frame (its own thread reads the camera);
    the pedals from `pedals` (a device or the keyboard), or the dead-man held."""

    def __init__(self, camera: int | str, intrinsics: str | Path, handle: str = "handle26",
                 left_first_id: int = 17, pedals: PedalSource | None = None) -> None:
        from ..cameras import Webcam
        from ..teleop.camera import load_camera
        from ..teleop.geometry import load_handle
        from ..teleop.tracker import HandleTracker
        from .frames import CameraPump

        lens = load_camera(Path(intrinsics))
        self.trackers = {"right": HandleTracker(load_handle(handle), lens),
                         "left": HandleTracker(load_handle(handle, left_first_id), lens)}
        self.pump = CameraPump(Webcam(camera, "handles", lens.width, lens.height))
        self.pedals = pedals
        self._last = -1
        self._poses: dict[str, HandleLike | None] = dict.fromkeys(self.trackers)

    def at(self, t: float) -> tuple[dict[str, HandleLike | None], PedalState]:
        import cv2

        pedals = self.pedals.read(t) if self.pedals is not None else PedalState(dead_man=True)
        frame = self.pump.latest()
        if frame.number != self._last:  # a new image (else the poses of the last one)
            self._last = frame.number
            grey = cv2.cvtColor(frame.image, cv2.COLOR_RGB2GRAY)
            self._poses = {side: tr.update(grey, t) for side, tr in self.trackers.items()}
        return dict(self._poses), pedals

    def close(self) -> None:
        self.pump.close()
        close = getattr(self.pedals, "close", None)
        if close is not None:
            close()


class Pilot:
    """One teleop step at time t: the source's handles and pedals through the session
    (a `recorder.Teleop`)."""

    def __init__(self, session: TeleopSession, source: TrajectoryHandles | LiveHandles) -> None:
        self.session = session
        self.source = source

    def __call__(self, t: float) -> PedalState:
        handles, pedals = self.source.at(t)
        self.session.step(t, handles, pedals)
        return pedals


class ThreadedPedals:
    """A pedal source that may block (a device's `readline`) read in its own thread; `read`
    returns the newest state at once (released pedals before the first)."""

    def __init__(self, source: PedalSource) -> None:
        import threading

        self.source = source
        self._state = PedalState()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pedals", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import time

        while not self._stop.is_set():
            self._state = self.source.read(time.monotonic())

    def read(self, t: float) -> PedalState:
        return self._state

    def close(self) -> None:
        self._stop.set()


KEY_NAMES = {" ": "space", "\t": "tab", "\x1b": "escape", "\n": "enter", "\r": "enter",
             "\x7f": "backspace", "\b": "backspace"}  # fmt: skip


class TerminalKeys:
    """KeyboardPedals fed from a terminal's keys without waiting (stdin in cbreak mode
    while inside the with-block; no terminal: no keys)."""

    def __init__(self, stream=None) -> None:
        import sys

        from ..teleop.pedals import KeyboardPedals

        self.stream = stream or sys.stdin
        self.keys = KeyboardPedals()
        self._saved = None

    def __enter__(self) -> TerminalKeys:
        import termios
        import tty

        if self.stream.isatty():
            self._saved = termios.tcgetattr(self.stream)
            tty.setcbreak(self.stream)
        return self

    def __exit__(self, *_: object) -> None:
        import termios

        if self._saved is not None:
            termios.tcsetattr(self.stream, termios.TCSADRAIN, self._saved)
            self._saved = None

    def read(self, t: float) -> PedalState:
        import select

        from ..teleop.pedals import KeyEvent

        if self._saved is not None:
            while select.select([self.stream], [], [], 0.0)[0]:
                char = self.stream.read(1)
                self.keys.feed(KeyEvent(KEY_NAMES.get(char, char), t))
        return self.keys.read(t)
