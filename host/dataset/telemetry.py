"""The robot's newest state without waiting: every board's TELEMETRY kept as it arrives
(a link subscription, in the link's reader thread), read by the record loop in no time.

`Robot.positions()` waits for each board's next TELEMETRY in turn (a board period each);
at 30 frames/s over four boards that would take most of a frame. Here the loop reads what
came last, and `age_s` says how old it is.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from ..errors import AhaError

if TYPE_CHECKING:
    from ..board import Board, JointState
    from ..robot import Robot

# TELEMETRY at least this many times per frame, so the newest is never older than half a frame
READINGS_PER_FRAME = 2


class LatestTelemetry:
    """Keeps each board's newest TELEMETRY; `positions()` and `states()` decode it."""

    def __init__(self, robot: Robot, frame_rate_hz: float) -> None:
        self.robot = robot
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[float, Any]] = {}
        self._arrived = threading.Condition(self._lock)
        self._restore: dict[str, int] = {}
        self._subscriptions = []
        names = {(j.board, j.joint): name for name, j in robot.joints.items()}
        self._names = {b: {joint: names.get((b, joint), f"{b}.{joint}")
                           for joint in (i.name for i in board.info.joints)}
                       for b, board in robot.boards.items()}  # fmt: skip
        for name, board in robot.boards.items():
            self._subscriptions.append(
                board.link.subscribe("telemetry", lambda message, n=name: self._store(n, message)))
            self._restore[name] = board.telemetry_divider or 0
            wanted = board.divider_for(frame_rate_hz * READINGS_PER_FRAME)
            if not board.telemetry_divider or board.telemetry_divider > wanted:
                board.set_telemetry(wanted, board.health_period_s or 0.0)

    def _store(self, board: str, message: Any) -> None:
        with self._arrived:
            self._latest[board] = (time.monotonic(), message)
            self._arrived.notify_all()

    def wait_all(self, timeout: float = 2.0) -> bool:
        """Until every board has sent one TELEMETRY (start-up); False on timeout."""
        deadline = time.monotonic() + timeout
        with self._arrived:
            while len(self._latest) < len(self.robot.boards):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._arrived.wait(left)
        return True

    def states(self, boards: Iterable[str] | None = None) -> dict[str, JointState]:
        """Every joint's newest state by robot joint name (BOARD.JOINT where it has none)."""
        with self._lock:
            latest = dict(self._latest)
        out: dict[str, JointState] = {}
        for name in boards if boards is not None else latest:
            if name not in latest:
                continue
            board: Board = self.robot.boards[name]
            names = self._names[name]
            for joint, state in board.joint_states(latest[name][1]).items():
                out[names[joint]] = state
        return out

    def positions(self) -> dict[str, float]:
        """Newest measured position (rad, m) of every joint, by robot joint name."""
        return {name: state.q for name, state in self.states().items()}

    def age_s(self) -> float:
        """How old the oldest board's newest TELEMETRY is (inf before the first)."""
        with self._lock:
            if len(self._latest) < len(self.robot.boards):
                return float("inf")
            return time.monotonic() - min(t for t, _ in self._latest.values())

    def close(self) -> None:
        """Unsubscribe and put each board's telemetry rate back as found."""
        for sub in self._subscriptions:
            sub.close()
        self._subscriptions.clear()
        for name, divider in self._restore.items():
            board = self.robot.boards[name]
            if board.telemetry_divider != divider:
                with contextlib.suppress(AhaError):  # a board gone away: closing goes on
                    board.set_telemetry(divider, board.health_period_s or 0.0)
        self._restore.clear()
