"""What drives the robot while recording: a handle trajectory (recorded, or written by
`aha teleop synth`) played through the teleop session onto the robot's arms, looped in
time; the recording buttons from the keyboard or a pedal device on top.
"""

from __future__ import annotations

import bisect
from dataclasses import replace
from typing import TYPE_CHECKING

from ..teleop.pedals import PedalSource, PedalState

if TYPE_CHECKING:
    from ..robot import Robot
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


class ScriptedPilot:
    """Trajectory frames at time t (looped over the trajectory's duration) through the
    session; `buttons` (keyboard or pedals) adds the recording buttons and the e-stop."""

    def __init__(self, session: TeleopSession, frames: list[Frame],
                 buttons: PedalSource | None = None) -> None:
        if not frames:
            raise ValueError("a trajectory of no frames")
        self.session = session
        self.frames = frames
        self.times = [f.t - frames[0].t for f in frames]
        gap = self.times[1] - self.times[0] if len(frames) > 1 else 1.0
        self.duration = self.times[-1] + gap  # the loop's period: one frame after the last
        self.buttons = buttons

    def frame(self, t: float) -> Frame:
        return self.frames[max(0, bisect.bisect_right(self.times, t % self.duration) - 1)]

    def __call__(self, t: float) -> PedalState:
        frame = self.frame(t)
        pedals = frame.pedals
        if self.buttons is not None:
            pedals = merge_buttons(pedals, self.buttons.read(t))
        self.session.step(t, frame.handles, pedals)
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
