"""The teleoperation state behind the web page: the pilot's key events (keyboard or the
page's pedal buttons) through `KeyboardPedals` into a `TeleopSession`, stepped at
CONTROL_RATE_HZ on its own thread, and the robot's status read on another.

Who may move the robot is decided here only by the pilot: the one connection the server
let take control (it checks the token first). Without a pilot nothing is stepped, so
nothing is sent. A pilot silent for longer than PILOT_TIMEOUT_S (a closed tab, a stalled
network) loses its held keys: the dead-man is released, so the arms hold and the base
gets zero. The e-stop is anyone's, at once: it is sent from the calling thread, not at
the next step, and it latches until `clear`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

from ..mapping import ArmRobot, HandleLike
from ..pedals import (
    KEY_AXES,
    KEY_DEAD_MAN,
    KEY_MODE,
    KEY_PRECISE,
    KeyboardPedals,
    KeyEvent,
    PedalState,
)
from ..session import SessionStep, TeleopSession
from .periodic import start_loop
from .status import status_json

if TYPE_CHECKING:
    from ...robot import RobotStatus

CONTROL_RATE_HZ = 30.0  # session steps per s (the arms' target stream)
STATUS_PERIOD_S = 0.25  # the robot's status is read this often
PILOT_TIMEOUT_S = 1.0  # the pilot's page heard from at least this often, or its keys drop
# The keys a pilot may send: the pedals' (the e-stop keys go through `estop`).
PILOT_KEYS = frozenset({*KEY_AXES, KEY_MODE, KEY_PRECISE, KEY_DEAD_MAN})


class RobotControl(Protocol):
    """The whole robot as the page needs it (`aharobot.robot.Robot` is one)."""

    def status(self) -> RobotStatus: ...

    def estop(self) -> list[str]: ...  # the boards (or "base") it could not reach

    def clear(self) -> None: ...

    def enable(self) -> None: ...


class HandleSource(Protocol):
    """Handle poses (camera frame) by arm, None where not tracked, e.g. a tracker."""

    def poses(self, t: float) -> Mapping[str, HandleLike | None]: ...


class NotPilot(PermissionError):
    """A motion input from a connection that does not hold control."""


class WebTeleop:
    def __init__(
        self,
        robot: RobotControl,
        new_session: Callable[[], TeleopSession],
        handles: HandleSource | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.robot = robot
        self.handles = handles
        self.clock = clock
        self._new_session = new_session
        self._lock = threading.Lock()  # the input state below, between the server and the loop
        self._session = new_session()
        self._keys = KeyboardPedals()
        self._unseen: set[str] = set()  # keys pressed since the last step read the pedals
        self._release_after_step: set[str] = set()  # ... and released before it did
        self._pilot: object | None = None
        self._heard = -float("inf")
        self._stepping = False  # the last step ran with a pilot: a lapse sends one hold step
        self._estopped = False
        self._last: SessionStep | None = None
        self.error: str | None = None  # the last error of a step, a status read or a clear
        self.robot_status: dict[str, Any] | None = None
        self.status_time = -float("inf")
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    @property
    def arms(self) -> ArmRobot:
        """The present session's robot (a new one after each clear)."""
        return self._session.robot

    # -- control, from the server --------------------------------------------------
    def take_control(self, who: object) -> object | None:
        """`who` (an authenticated connection) becomes the pilot; returns the one it
        replaces, whose held keys are dropped."""
        with self._lock:
            previous, self._pilot = self._pilot, who
            self._keys = KeyboardPedals()
            self._heard = self.clock()
        return previous if previous is not who else None

    def leave(self, who: object) -> None:
        with self._lock:
            if self._pilot is who:
                self._pilot = None

    def is_pilot(self, who: object) -> bool:
        return self._pilot is who

    def heard(self, who: object) -> None:
        """Any message from `who`: the pilot's page is alive."""
        with self._lock:
            if self._pilot is who:
                self._heard = self.clock()

    def key(self, who: object, key: str, down: bool) -> None:
        if key not in PILOT_KEYS:
            raise ValueError(f"unknown key {key!r}")
        with self._lock:
            if self._pilot is not who:
                raise NotPilot("this page does not hold control")
            self._heard = t = self.clock()
            if down:
                self._unseen.add(key)
                self._release_after_step.discard(key)  # pressed again: held after all
            elif key in self._unseen:  # a tap shorter than a step: released after the next
                self._release_after_step.add(key)
                return
            self._keys.feed(KeyEvent(key, t, down))

    def estop(self) -> list[str]:
        """E-stop every board and the base now, whoever asks; latched until `clear`."""
        with self._lock:
            self._estopped = True
        return self.robot.estop()

    def clear(self) -> None:
        """Clear the e-stop and faults, torque on, and a new session (the old one latched)."""
        self.robot.clear()
        self.robot.enable()
        with self._lock:
            self._session = self._new_session()  # new arms too: nothing from before is resent
            self._keys = KeyboardPedals()
            self._estopped = False
            self._stepping = False
            self._last = None
            self.error = None

    # -- the loops -----------------------------------------------------------------
    def pedals(self, t: float, *, stepping: bool = False) -> PedalState | None:
        """The pilot's pedals at t, released ones when it is silent; None: no pilot.
        `stepping`: the step's reading, after which the keys tapped since are released."""
        with self._lock:
            if self._pilot is None:
                return None
            if t - self._heard > PILOT_TIMEOUT_S:
                self._keys = KeyboardPedals()
            state = self._keys.read(t)
            if stepping:
                for key in self._release_after_step:
                    self._keys.feed(KeyEvent(key, t, down=False))
                self._release_after_step.clear()
                self._unseen.clear()
            return state

    def step(self) -> SessionStep | None:
        """One session step with the pilot's pedals; none without a pilot or when
        e-stopped, except one step with the pedals released right after a pilot left
        (the arms hold, the base gets zero)."""
        t = self.clock()
        state = self.pedals(t, stepping=True)
        with self._lock:
            if self._estopped:
                return None
            if state is None:
                if not self._stepping:
                    return None
                state = PedalState()
            self._stepping = self._pilot is not None
            session = self._session
        handles = dict(self.handles.poses(t)) if self.handles is not None else {}
        try:
            step = session.step(t, handles, state)
        except Exception as exc:  # the robot's error: shown on the page, the loop goes on
            self.error = f"{type(exc).__name__}: {exc}"
            return None
        if step.stopped:  # the e-stop key among the pilot's keys: the session sent it
            with self._lock:
                self._estopped = True
        self._last = step
        return step

    def read_status(self) -> None:
        try:
            base = getattr(self.robot, "base", None)
            if base is not None and not base.status().enabled:
                base.tick()  # its loop runs only once it drove: read the axes' heartbeats
            self.robot_status = status_json(self.robot.status())
            self.status_time = self.clock()
        except Exception as exc:  # a board gone: the page shows it
            self.error = f"status: {type(exc).__name__}: {exc}"

    def start(self) -> None:
        self._stop.clear()
        self._threads = [
            start_loop("teleop-control", self._stop, 1.0 / CONTROL_RATE_HZ, self.step),
            start_loop("teleop-status", self._stop, STATUS_PERIOD_S, self.read_status),
        ]

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        if self._stepping and not self._estopped:
            with contextlib.suppress(Exception):  # leave with the arms held, the base at zero
                self._session.step(self.clock(), {}, PedalState())

    # -- what the page shows -------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        t = self.clock()
        state = self.pedals(t) or PedalState()
        step, session = self._last, self._session
        arms = {}
        if step is not None:
            arms = {side: {"status": arm.status.value, "note": arm.note}
                    for side, arm in step.arms.items()}  # fmt: skip
        return {
            "t": t,
            "piloted": self._pilot is not None,
            "estopped": self._estopped,
            "mode": session.mode.value,
            "precise": session.pedals.precise,
            "dead_man": state.dead_man,
            "axes": list(state.axes),
            "grippers": dict(session.grippers),
            "tracker": self.handles is not None,
            "tracker_error": getattr(self.handles, "error", None),
            "arms": arms,
            "error": self.error,
            "robot": self.robot_status,
            "status_age": t - self.status_time,
        }
