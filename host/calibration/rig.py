"""One joint under open-loop drive (MOTOR_DRIVE), one tick at a time."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from aharobot.protocol import Message, default_codec
from aharobot.protocol import messages as m

from ..board import JointState
from ..errors import UsageError
from ..link import LinkEvent
from ..units import COUNTS_PER_REV
from .limits import (
    DRIVE_DEADLINE_S,
    FLICKER_VARIANCE,
    TOLERATED_FAULTS,
    CalibrationError,
    Limits,
)

if TYPE_CHECKING:
    from aharobot.bench.session import Session


def wrap_counts(c: float) -> float:
    """Into [-2048, 2048): the firmware's JointSensor::wrap_counts, on floats (averaged
    readings). Kept here rather than called through the host build of the firmware, which
    a host that only talks to a real board does not have."""
    return (c + COUNTS_PER_REV // 2) % COUNTS_PER_REV - COUNTS_PER_REV // 2


class JointRig:
    """One joint under open-loop drive, one tick at a time, on a Session's board."""

    def __init__(
        self,
        session: Session,
        joint: str,
        limits: Limits,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        session.check_joint(joint)
        self.session = session
        self.board = session.board
        self.joint = joint
        self.info = self.board.info.joint(joint)
        self.n = self.info.motor_count
        self.limits = limits
        self.progress = progress or (lambda _text: None)
        self.config = self.board.joint_config(joint, refresh=True)
        if self.config.mode != m.JointMode.PWM_PID:
            raise UsageError(
                f"{joint}: calibration needs a pwm_pid joint (mode {self.config.mode.name.lower()})"
            )
        drive_limit = int(default_codec().schema.constants["drive_pwm_limit"])
        self.max_pwm = min(limits.max_pwm, self.config.u_max, drive_limit)
        self.logs: list[str] = []
        self.state: JointState | None = None
        self.ticks = 0

    # -- ticking ----------------------------------------------------------------------------
    def _on_other(self, msg: Message) -> None:
        if msg.NAME == "log":
            self.logs.append(msg.text)

    def tick(self, stream: Any) -> JointState:
        if self.session.transport is not None:
            self.session.transport.step()
        tel = self.board.next_telemetry(stream, self.session.telemetry_gap_s, self._on_other)
        self.state = self.board.joint_states(tel)[self.joint]
        self.ticks += 1
        bad = self.state.fault & ~TOLERATED_FAULTS & ~m.JointFault.COMMAND_TIMEOUT
        if bad:
            raise CalibrationError(f"{self.joint}: fault {bad!r} latched; {self._last_log()}")
        if any(r < 0 for r in self.state.raw):
            raise CalibrationError(f"{self.joint}: a servo gave no reading")
        return self.state

    def _last_log(self) -> str:
        return f"board said: {self.logs[-1]}" if self.logs else "no board log"

    def drain(self, stream: Any) -> None:
        """Drop the telemetry already queued: on a real board it may predate a command
        just acknowledged (log lines are kept)."""
        while (item := stream.get(timeout=0)) is not None:
            if isinstance(item, LinkEvent):
                self.board.raise_for_event(item)
            elif item.NAME != "telemetry":
                self._on_other(item)

    def drive(self, stream: Any, pwm: Sequence[float]) -> JointState:
        """Send one tick's PWM (servo frame, rounded, bounded) and advance a tick."""
        duties = [int(max(-self.max_pwm, min(self.max_pwm, round(p)))) for p in pwm]
        self.board.motor_drive(self.joint, duties, DRIVE_DEADLINE_S)
        self.drain(stream)
        st = self.tick(stream)
        if any(duties) and not st.driving:
            hint = ""
            if self.logs and "time is up" in self.logs[-1]:
                hint = f" (this host fell more than {DRIVE_DEADLINE_S} s behind; run it again)"
            raise CalibrationError(
                f"{self.joint}: the board ended the drive; {self._last_log()}{hint}"
            )
        return st

    def release(self, stream: Any, ticks: int = 5) -> JointState:
        """PWM 0, torque off, and let the joint rest."""
        self.board.motor_drive(self.joint, [0] * self.n, 0.0)
        self.drain(stream)
        st = self.tick(stream)
        for _ in range(ticks - 1):
            st = self.tick(stream)
        return st

    def rest_noise(self, stream: Any, ticks: int) -> float:
        """Torque off for `ticks`: the noise of the joint's reading (sigma of the mean of
        its encoders, counts) beyond a count's flicker. Each encoder's variance comes from
        its tick-to-tick changes (half their variance), so a slow drift of the resting
        joint is not noise; less FLICKER_VARIANCE, what an encoder resting on a count
        boundary shows with no noise to speak of (two counts by turns), which the bias
        step's 2 counts already allow for."""
        last = np.array(self.release(stream, 1).raw, dtype=float)
        changes = []
        for _ in range(ticks):
            now = np.array(self.tick(stream).raw, dtype=float)
            changes.append([wrap_counts(d) for d in now - last])
            last = now
        if len(changes) < 2:
            return 0.0
        variance = np.var(np.array(changes), axis=0) / 2.0
        excess = np.clip(variance - FLICKER_VARIANCE, 0.0, None)
        return float(np.sqrt(excess.sum()) / self.n)

    def raw(self) -> np.ndarray:
        assert self.state is not None
        return np.array(self.state.raw, dtype=float)

    # -- primitives -------------------------------------------------------------------------
    def shaft(self, mounts: Sequence[int], start: np.ndarray) -> float:
        """Shaft motion since `start` in joint-frame counts, averaged over the motors."""
        d = [mk * wrap_counts(r - s) for mk, r, s in zip(mounts, self.raw(), start, strict=True)]
        return float(np.mean(d))

    def check_travel(self, start: np.ndarray, what: str) -> None:
        moved = np.abs([wrap_counts(r - s) for r, s in zip(self.raw(), start, strict=True)])
        if moved.max() > self.limits.max_travel_counts:
            raise CalibrationError(
                f"{self.joint}: unexpected motion during {what}: {moved.max():.0f} counts "
                f"(limit {self.limits.max_travel_counts})"
            )

    def ramp(
        self,
        stream: Any,
        pwm_of: Callable[[float], Sequence[float]],
        stop: Callable[[], bool],
        rate: float,
        what: str = "ramp",
    ) -> float:
        """Ramp a PWM level from 0 until stop() or max_pwm; returns the level at stop."""
        origin = self.raw()
        level = 0.0
        while True:
            self.drive(stream, pwm_of(level))
            self.check_travel(origin, what)
            if stop():
                return level
            level += rate
            if level > self.max_pwm:
                raise CalibrationError(
                    f"{self.joint}: nothing moved during {what} up to PWM {self.max_pwm} "
                    "(joint blocked? raise --max-pwm within u_max)"
                )
