"""The whole simulated robot on one clock: the left_arm, right_arm, head and lift boards
(the firmware compiled for this machine, each in lockstep with its simulated servos or
rails) and the wheeled base (the simulated ODrive on python-can's virtual bus).

    sim = SimRobot()                  # in this process; boards behind SilTransports
    robot = Robot.simulated()         # the same, wrapped as an aharobot.Robot

One thread owns time. Every base period (the lift board's 5 ms; the arm and head boards
tick every third period, at their 15 ms) it ticks the boards that are due, advances the
base and runs the callbacks scheduled on the simulated clock: the host's target streams
and the base's control loop run there, so they stay in lockstep with the plant whatever
the machine's load. `speed` is simulated seconds per wall second (0: as fast as it runs).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from .serve import BoardServer, SimulatedDevice
from .sil_board import LIFT_AXIS_NAMES, SilBoard
from .sil_transport import SilTransport

BOARD_NAMES = ("left_arm", "right_arm", "head", "lift")  # `aha sim --robot` serves these
RAIL_START_MM = 60.0  # the simulated carriages start just above their switches: homing is short
HOMING_TIMEOUT_S = 30.0  # of simulated time


@dataclass
class _Periodic:
    period_us: int
    callback: Callable[[], None]
    due_us: int


@dataclass
class _Playback:
    """Samples sent at their simulated times, on the stepping thread."""

    start_us: int
    times_us: list[int]
    send: Callable[[int], None]
    next: int = 0
    error: BaseException | None = None
    done: threading.Event = field(default_factory=threading.Event)


class SimRobot:
    def __init__(
        self,
        seed: int = 0,
        *,
        speed: float = 0.0,
        base: bool = True,
        start: bool = True,
        rail_start_mm: float = RAIL_START_MM,
        params: Any = None,
    ) -> None:
        """`seed` draws each servo's own friction and gap around `params` (a
        sim.params.Sts3215Params: a plant of sim/family.py, say; the default STS3215 when
        None) for the arm and head boards."""
        from aharobot.sim.board import SimulatedBoard
        from aharobot.sim.rail import SimRail

        self.speed = speed
        self.boards: dict[str, SilBoard] = {
            "left_arm": SilBoard(SimulatedBoard.arm("left", seed, params=params), name="left_arm"),
            "right_arm": SilBoard(SimulatedBoard.arm("right", seed + 1, params=params),
                                  name="right_arm"),
            "head": SilBoard(SimulatedBoard.head(seed + 2, params=params), role="head",
                             name="head"),
            "lift": SilBoard.lift([SimRail(start_mm=rail_start_mm) for _ in LIFT_AXIS_NAMES]),
        }
        self.transports = {
            name: SilTransport(board, port=f"sil://{name}") for name, board in self.boards.items()
        }
        periods = [board.tick_period_us for board in self.boards.values()]
        self.period_us = math.gcd(*periods)
        self._every = {n: b.tick_period_us // self.period_us for n, b in self.boards.items()}
        self.base = None
        self.can_channel: str | None = None
        if base:
            from aharobot.sim.wheeled_base import SimWheeledBase

            self.can_channel = f"aha-sim-robot-{os.getpid()}-{time.monotonic_ns()}"
            self.base = SimWheeledBase.on_virtual_bus(self.can_channel)
        self.ticks = 0
        self.errors: list[Exception] = []  # raised by periodic callbacks (then dropped)
        self._lock = threading.Lock()  # the periodic callbacks and playbacks
        self._periodic: list[_Periodic] = []
        self._playbacks: list[_Playback] = []
        self._advanced = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if start:
            self.start()

    # -- time ------------------------------------------------------------------------
    @property
    def time_us(self) -> int:
        return self.ticks * self.period_us

    def clock(self) -> float:
        """Simulated seconds since the start."""
        return self.time_us * 1e-6

    def step(self) -> None:
        """One base period: the boards that are due tick, the base advances, then the
        callbacks due at the new time run."""
        for name, transport in self.transports.items():
            if self.ticks % self._every[name] == 0:
                transport.step()
        if self.base is not None:
            self.base.advance(self.period_us * 1e-6)
        self.ticks += 1
        self._run_due()
        with self._advanced:
            self._advanced.notify_all()

    def _run_due(self) -> None:
        now = self.time_us
        with self._lock:
            periodic = [p for p in self._periodic if p.due_us <= now]
            playbacks = list(self._playbacks)
        for p in periodic:
            p.due_us += p.period_us
            try:
                p.callback()
            except Exception as exc:  # e.g. the host's base closed: drop it, keep stepping
                self.errors.append(exc)
                with self._lock:
                    self._periodic.remove(p)
        for play in playbacks:
            try:
                while play.next < len(play.times_us) and \
                        play.start_us + play.times_us[play.next] <= now:
                    play.send(play.next)
                    play.next += 1
            except BaseException as exc:  # handed to the caller waiting in play()
                play.error = exc
            if play.error is not None or play.next >= len(play.times_us):
                with self._lock:
                    self._playbacks.remove(play)
                play.done.set()

    def every(self, period_s: float, callback: Callable[[], None]) -> None:
        """Run `callback` on the stepping thread every `period_s` of simulated time."""
        period_us = max(self.period_us, round(period_s * 1e6))
        with self._lock:
            self._periodic.append(_Periodic(period_us, callback, self.time_us + period_us))

    def run_base(self, base: Any) -> None:
        """The host base's control loop (`Base.tick`) on this clock, every its period."""
        self.every(base.config.period_s, base.tick)

    def play(self, times: Sequence[float], send: Callable[[int], None],
             cancelled: Callable[[], bool] = lambda: False) -> None:
        """send(k) at simulated time start + times[k], on the stepping thread; returns
        when the last was sent (raises what a send raised)."""
        play = _Playback(self.time_us, [round(t * 1e6) for t in times], send)
        with self._lock:
            self._playbacks.append(play)
        while not play.done.wait(0.05):
            if cancelled() or self._stop.is_set():
                with self._lock, contextlib.suppress(ValueError):
                    self._playbacks.remove(play)
                return
        if play.error is not None:
            raise play.error

    def sleep(self, seconds: float) -> None:
        """Wait until `seconds` of simulated time have passed."""
        self.wait_until(self.clock() + seconds)

    def wait_until(self, t_s: float) -> None:
        due_us = round(t_s * 1e6)
        with self._advanced:
            while self.time_us < due_us and not self._stop.is_set():
                self._advanced.wait(0.05)

    # -- the stepping thread ---------------------------------------------------------
    def start(self) -> None:
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="sim-robot", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        start = time.monotonic()
        ticks0 = self.ticks
        while not self._stop.is_set():
            self.step()
            if self.speed > 0:
                due = start + (self.ticks - ticks0) * self.period_us * 1e-6 / self.speed
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -1.0:  # far behind (machine busy): do not try to catch up
                    start += -delay
            elif self.ticks % 16 == 0:
                time.sleep(0)  # let the host's threads in

    def run_until(self, done: Callable[[], bool], max_s: float) -> bool:
        """Step on this thread (the stepping thread not running) until done() or max_s."""
        end = self.time_us + round(max_s * 1e6)
        while not done() and self.time_us < end:
            self.step()
        return done()

    def wait_homed(self, timeout_s: float = HOMING_TIMEOUT_S) -> None:
        """Run (on this thread) until both rails are homed; they home at start-up."""
        lift = self.boards["lift"]
        homed = 2  # lib/lift's state number of a homed axis
        if not self.run_until(
            lambda: all(lift.lift_axis(i)["state"] == homed for i in range(len(lift.rails))),
            timeout_s,
        ):
            raise RuntimeError(f"the simulated lift did not home within {timeout_s:g} s")

    # -- the truth -------------------------------------------------------------------
    def true_joints(self) -> dict[str, dict[str, float]]:
        """Each board joint's true position (the plant's shaft angles in rad, each rail's
        carriage above its switch in m): what the boards should read."""
        out: dict[str, dict[str, float]] = {}
        for name, board in self.boards.items():
            if board.sim is not None:
                plant = board.sim.plant
                out[name] = {j: plant.joint_angle_rad(j) for j in plant.joint_names}
            else:
                out[name] = {
                    axis: (rail.position_mm - rail.switch_mm) / 1000.0
                    for axis, rail in zip(LIFT_AXIS_NAMES, board.rails, strict=False)
                }
        return out

    def stop(self) -> None:
        """Stop the stepping thread (time stands still until start())."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        for transport in self.transports.values():
            transport.close()
        if self.base is not None:
            self.base.close()
        for board in self.boards.values():
            board.close()

    def __enter__(self) -> SimRobot:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()


class RobotServer(BoardServer):
    """`aha sim --robot`: the four boards behind pseudo-terminals, as `aha sim` serves
    them, and the simulated base on a CAN bus other processes reach (a SocketCAN vcan
    interface), advanced in the same loop: one clock for all of them."""

    def __init__(
        self,
        devices: Sequence[tuple[str, SimulatedDevice]],
        links: Sequence[Any] = (),
        base: Any = None,
    ) -> None:
        super().__init__(devices, links)
        self.base = base

    def step(self) -> int:
        moved_us = super().step()
        if self.base is not None:
            self.base.advance(moved_us * 1e-6)
        return moved_us

    def close(self) -> None:
        super().close()
        if self.base is not None:
            self.base.close()
            self.base = None
