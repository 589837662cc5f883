"""Calibration of one joint: mount signs, encoder offsets, per-motor backlash, the stiction
threshold u_s and the counter-drive bias u_b, measured on the joint itself.

Every step drives the motors open-loop through MOTOR_DRIVE (bounded PWM, a short
deadline renewed every tick, so a host that stops talking stops the motors) or, for the
bias, runs the joint's own closed loop on a short square wave. A step stops at its
tick budget, on any latched fault, when the board ends a drive by itself, or when the
joint moves farther than the step needs. Torque is off at the end and the board's
configuration is put back: nothing is written to the board unless the caller saves.

The STS3215's encoder reads its output shaft, behind the gear play, so all encoders
of a joint read the shaft. What that makes observable, and how each step uses it:
- signs: any shaft motion changes every motor's count by m_k * dq, so the ratios of the
  count changes give the mount signs relative to the first motor (whose sign defines
  the joint's positive direction and is kept);
- stiction: with the two bias groups clamping the shaft (no play left to cross, no
  bouncing), a common u_o ramp moves the shaft once every gear slides: the joint's
  breakaway as the closed loop meets it;
- backlash: motor i's gear held still (PWM against the coming contact, below its
  breakaway) while the others, clamping the shaft, turn it from one of its faces to the
  other: the travel between the faces is that motor's dead band, each face read where
  the shaft stands on it unloaded as it leaves (a soft contact read on arrival is
  pressed), at three joint angles so that the encoder's count is split;
- a free single-servo shaft offers neither (nothing clamps or holds it): offsets only.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from aharobot.board import JointState
from aharobot.errors import AhaError, UsageError
from aharobot.link import LinkEvent
from aharobot.protocol import Message, default_codec
from aharobot.protocol import messages as m
from aharobot.units import COUNTS_PER_REV, RAD_PER_COUNT

from . import experiments
from .session import Session

STEPS = ("signs", "offsets", "stiction", "backlash", "bias")

# Faults a calibration drive may run with: what it is there to find.
TOLERATED_FAULTS = m.JointFault.ENCODER_DISAGREE | m.JointFault.MOUNT_SIGN
DRIVE_DEADLINE_S = 0.3  # each tick's MOTOR_DRIVE holds this long if the host falls silent

LIMIT_CYCLE_OK_COUNTS = 2.01  # bias: p-p within 2 counts (+ float rounding) is no limit cycle
U_S_OF_BREAKAWAY = 0.88  # stiction: u_s, of the median breakaway sample
GLIDE = 0.9  # backlash: u_o while the shaft moves, of what broke it loose (near sliding)
STALL_TICKS = 20  # backlash: a shaft reading this long unchanged has stopped
# stiction: motion that is the gears sliding (a count can be the soft contacts creeping
# or a reading flipping at a count boundary)
BREAKAWAY_COUNTS = 2.0
TURN_COUNTS = 5.0  # backlash: the joint turns this far between samples


class CalibrationError(AhaError):
    """A step stopped: fault, time limit, unexpected motion, or a reading that makes no sense."""


@dataclass
class Limits:
    """Bounds of the open-loop steps (PWM in servo units, motion in encoder counts)."""

    max_pwm: int = 500  # never above the joint's u_max nor the protocol's drive limit (500)
    sign_travel_counts: int = 48  # shaft motion that decides the signs (> the board's check)
    max_travel_counts: int = 160  # any more during a step is unexpected motion
    ramp_pwm_per_tick: float = 1.0  # stiction ramp
    sign_ramp_pwm_per_tick: float = 2.0
    repeats: int = 3  # stiction samples per motor and direction
    backlash_positions: int = 3  # dead band samples are taken at this many joint angles


@dataclass
class MotorResult:
    servo_id: int
    mount: int  # proposed m_i
    offset_counts: int  # proposed raw count at joint zero
    dead_band_counts: list[float] = field(default_factory=list)  # every sample

    @property
    def dead_band_mean_counts(self) -> float | None:
        return float(np.mean(self.dead_band_counts)) if self.dead_band_counts else None


@dataclass
class Calibration:
    joint: str
    original: Message  # JOINT_CONFIG before
    motors: list[MotorResult]
    steps_run: list[str] = field(default_factory=list)
    signs_changed: bool = False
    u_s: int | None = None
    u_b: int | None = None
    u_b_found: int | None = None  # smallest bias that removed the limit cycle
    bias_trials: list[tuple[int, float]] = field(default_factory=list)  # (u_b, p-p counts)
    headroom_pwm: int | None = None  # u_max - u_b - u_s: what the PID keeps
    breakaway_pwm: list[float] = field(default_factory=list)  # the joint's, in u_o, each sample
    wrap_margin_counts: float | None = None
    notes: list[str] = field(default_factory=list)

    def proposed_config(self) -> Message:
        cfg = self.original
        motors = [
            dataclasses.replace(
                mc,
                mount=m.Sign(r.mount),
                offset=float(np.float32(r.offset_counts * RAD_PER_COUNT)),
            )
            for mc, r in zip(cfg.motors, self.motors, strict=True)
        ]
        changes: dict[str, Any] = {"motors": motors}
        if self.u_s is not None:
            changes["u_s"] = self.u_s
        if self.u_b is not None:
            changes["u_b"] = self.u_b
            changes["counter_drive_enable"] = True
        return dataclasses.replace(cfg, **changes)

    @property
    def breakaway_min_pwm(self) -> float | None:
        return min(self.breakaway_pwm) if self.breakaway_pwm else None

    def summary(self) -> dict[str, Any]:
        return {
            "joint": self.joint,
            "steps": self.steps_run,
            "signs_changed": self.signs_changed,
            "motors": [
                {
                    "servo_id": r.servo_id,
                    "mount": r.mount,
                    "offset_counts": r.offset_counts,
                    "dead_band_counts": r.dead_band_counts,
                    "dead_band_mean_counts": r.dead_band_mean_counts,
                }
                for r in self.motors
            ],
            "breakaway_pwm": self.breakaway_pwm,
            "breakaway_min_pwm": self.breakaway_min_pwm,
            "u_s": self.u_s,
            "u_b": self.u_b,
            "u_b_found": self.u_b_found,
            "bias_trials": self.bias_trials,
            "headroom_pwm": self.headroom_pwm,
            "wrap_margin_counts": self.wrap_margin_counts,
            "notes": self.notes,
        }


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
        tel = self.board.next_telemetry(stream, on_other=self._on_other)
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


def run_calibration(
    session: Session,
    joint: str,
    steps: Sequence[str] = STEPS,
    *,
    limits: Limits | None = None,
    zero_here: bool = False,
    square_kp_pwm_per_count: float | None = experiments.SQUARE_KP,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Run the steps in order on the joint; the board is left as it was found (torque off,
    configuration restored). Raises CalibrationError when a step stops."""
    unknown = [s for s in steps if s not in STEPS]
    if unknown:
        raise UsageError(f"unknown calibration step(s) {unknown}; steps are {', '.join(STEPS)}")
    limits = limits or Limits()
    rig = JointRig(session, joint, limits, progress)
    board = session.board
    cfg = rig.config
    cpr = cfg.ratio / RAD_PER_COUNT
    result = Calibration(
        joint,
        cfg,
        [
            MotorResult(
                mc.servo_id, int(mc.mount), round(mc.offset / RAD_PER_COUNT) % COUNTS_PER_REV
            )
            for mc in cfg.motors
        ],
    )
    board.disable(joint)
    try:
        with (
            board.link.queue(("telemetry", "log"), maxsize=100000) as stream,
            board.telemetry_on(None),
        ):
            rig.release(stream, 3)
            for step in STEPS:
                if step not in steps:
                    continue
                if step != "bias":
                    rig.progress(f"{joint}: {step}")
                if step == "signs":
                    _signs(rig, stream, result)
                elif step == "offsets":
                    _offsets(rig, stream, result, zero_here)
                elif step == "stiction":
                    _stiction(rig, stream, result)
                elif step == "backlash":
                    _backlash(rig, stream, result)
                if step != "bias":
                    result.steps_run.append(step)
            rig.release(stream, 2)
        if "bias" in steps:
            rig.progress(f"{joint}: bias")
            _bias(session, rig, result, square_kp_pwm_per_count)
            result.steps_run.append("bias")
    finally:
        try:
            board.motor_drive(joint, [0] * rig.n, 0.0)
            board.disable(joint)
        finally:
            session.restore()
    lo, hi = cfg.q_min * cpr, cfg.q_max * cpr
    result.wrap_margin_counts = 2048 - max(abs(lo), abs(hi))
    if result.wrap_margin_counts <= 0:
        result.notes.append(
            f"the joint's limits reach {max(abs(lo), abs(hi)):.0f} counts from zero: more than "
            "half "
            "a turn, the measurement wraps; narrow q_min..q_max"
        )
    return result


# -- steps ----------------------------------------------------------------------------------
def _mounts(result: Calibration) -> list[int]:
    return [r.mount for r in result.motors]


def _signs(rig: JointRig, stream: Any, result: Calibration) -> None:
    """Drive each motor alone, forward then back, and read which way every encoder turns."""
    n, lim = rig.n, rig.limits
    if n == 1:
        result.notes.append("signs: one motor, nothing to compare; the configured sign is kept")
        return
    votes: list[list[int]] = []  # per drive: sign of each motor's count change, relative
    for i in range(n):
        for direction in (1, -1):
            origin = rig.raw()

            def pwm_of(level: float, i: int = i, direction: int = direction) -> list[float]:
                out = [0.0] * n
                out[i] = direction * level
                return out

            def moved(i: int = i, origin: np.ndarray = origin) -> bool:
                return abs(wrap_counts(rig.raw()[i] - origin[i])) >= lim.sign_travel_counts

            rig.ramp(stream, pwm_of, moved, lim.sign_ramp_pwm_per_tick, what=f"signs, motor {i}")
            rig.release(stream, 4)
            delta = [wrap_counts(r - s) for r, s in zip(rig.raw(), origin, strict=True)]
            if delta[i] * direction <= 0:
                raise CalibrationError(
                    f"{rig.joint}: servo {result.motors[i].servo_id} turned against its own PWM "
                    "(its direction setting is inverted?)"
                )
            for k, dk in enumerate(delta):
                if abs(dk) < 0.5 * abs(delta[i]) - 16:
                    raise CalibrationError(
                        f"{rig.joint}: servo {result.motors[k].servo_id} moved {dk:.0f} counts "
                        f"while servo {result.motors[i].servo_id} moved {delta[i]:.0f}: "
                        "not on this shaft?"
                    )
            votes.append([int(np.sign(dk) * np.sign(delta[0])) for dk in delta])
    if any(v != votes[0] for v in votes):
        raise CalibrationError(
            f"{rig.joint}: the motors' directions disagree between drives: {votes}"
        )
    ref = result.motors[0].mount
    for k, r in enumerate(result.motors):
        new = ref * votes[0][k]
        if new != r.mount:
            result.signs_changed = True
        r.mount = new
    if result.signs_changed:
        found = [r.mount for r in result.motors]
        result.notes.append(
            f"signs: the configured mounts {[int(mc.mount) for mc in result.original.motors]} are "
            f"wrong, found {found}: the board refuses torque on {rig.joint} until they are loaded"
        )


def _offsets(rig: JointRig, stream: Any, result: Calibration, zero_here: bool) -> None:
    """Each motor's raw count at joint zero, so that every encoder gives the same position.
    The joint zero stays where the first motor's configured offset puts it (--zero-here:
    the present position)."""
    samples = []
    for _ in range(5):
        rig.tick(stream)
        samples.append(rig.raw())
    raw = np.mean(samples, axis=0)
    first = result.motors[0]
    q_ref = 0.0 if zero_here else first.mount * wrap_counts(raw[0] - first.offset_counts)
    for r, value in zip(result.motors, raw, strict=True):
        r.offset_counts = round(value - r.mount * q_ref) % COUNTS_PER_REV


def _joint_bias(rig: JointRig) -> list[int]:
    """Joint-frame sign b_i of each motor's counter-drive share, as configured: the side
    of the shaft its bias group presses from."""
    return [int(mc.bias) for mc in rig.config.motors]


def _bias_signs(rig: JointRig, result: Calibration) -> list[int]:
    """Servo-frame sign of each motor's counter-drive share: m_i * b_i."""
    return [r.mount * b for r, b in zip(result.motors, _joint_bias(rig), strict=True)]


class _Clamp:
    """The two bias groups press the shaft between them (u_k = m_k u_o + m_k b_k P_k, P
    ramped in over 20 ticks), so no gear has play to cross and the shaft cannot coast
    or bounce; drive(u_o) turns the clamped shaft, release() ramps P out and lets go.
    With `held` one motor is left out of the clamp and holds its gear still (PWM `hold`
    against the direction `against`); the smaller group presses harder so the two
    groups still balance."""

    def __init__(
        self,
        rig: JointRig,
        stream: Any,
        result: Calibration,
        held: int | None = None,
        hold: float = 0.0,
        against: int = 1,
    ) -> None:
        self.rig, self.stream = rig, stream
        self.mounts = _mounts(result)
        self.signs = _bias_signs(rig, result)
        self.held, self.hold = held, hold
        self.level = min(120.0, 0.5 * rig.max_pwm)
        members = [k for k in range(rig.n) if k != held]
        side = _joint_bias(rig)
        groups = {g: sum(1 for k in members if side[k] == g) for g in (1, -1)}
        larger = max(groups.values())
        self.share = [larger / groups[side[k]] if k != held else 0.0 for k in range(rig.n)]
        for k in range(20):
            self.drive(0.0, against, self.level * (k + 1) / 20)
        for _ in range(10):
            self.drive(0.0, against)

    @staticmethod
    def possible(rig: JointRig, held: int | None = None) -> bool:
        """Both bias groups keep a motor."""
        side = _joint_bias(rig)
        return {side[k] for k in range(rig.n) if k != held} == {1, -1}

    def drive(self, u_o: float, against: int = 1, p: float | None = None) -> None:
        p = self.level if p is None else p
        pwm = [
            mk * u_o + sk * p * share
            for mk, sk, share in zip(self.mounts, self.signs, self.share, strict=True)
        ]
        if self.held is not None:
            pwm[self.held] = -self.mounts[self.held] * against * self.hold
        self.rig.drive(self.stream, pwm)

    def turn(self, direction: int, counts: float, travel_from: np.ndarray, what: str) -> float:
        """Ramp u_o until the clamped shaft has moved `counts` in `direction`; returns
        u_o then. Raises near the clamp level (the groups would let go) and on more
        travel from `travel_from` than the limits allow."""
        rig = self.rig
        origin = rig.raw()
        u = 0.0
        while direction * rig.shaft(self.mounts, origin) < counts:
            u += 0.5 * rig.limits.ramp_pwm_per_tick
            if u > self.level - 10:
                raise CalibrationError(f"{rig.joint}: no breakaway below u_o {u:.0f} PWM ({what})")
            self.drive(direction * u)
            rig.check_travel(travel_from, what)
        return u

    def release(self, against: int = 1, torque_off: bool = True) -> None:
        for k in range(20):
            self.drive(0.0, against, self.level * (19 - k) / 20)
        if torque_off:
            self.rig.release(self.stream, 3)


def _stiction(rig: JointRig, stream: Any, result: Calibration) -> None:
    """The joint's breakaway in u_o, the PWM every motor adds in the joint's direction,
    as the closed loop drives it: the motors first clamp the shaft between the two bias
    groups (u_i = m_i (u_o + b_i P), P above any breakaway, ramped in), so no gear has
    play to cross and the shaft cannot bounce; then u_o ramps slowly until the shaft has
    moved BREAKAWAY_COUNTS, in both directions, a few times (after one pair that works
    the clamp in). To move, every gear must slide, so this is close to the motors' mean
    static friction. u_s is U_S_OF_BREAKAWAY of the median: 12 % below it, which the
    sample scatter (about +-5 %) keeps below the joint's true breakaway and within 15 %.
    One motor: not measured - nothing can clamp the shaft, so a sample would include
    crossing the play or a shaft still coasting; the configured u_s is kept."""
    if rig.n == 1:
        result.notes.append(
            "stiction: one motor - nothing clamps the shaft, so a ramp would time the play "
            "rather than the breakaway: not measured, u_s kept"
        )
        return
    lim = rig.limits
    clamp = _Clamp(rig, stream, result)
    origin_all = rig.raw()
    for repeat in range(lim.repeats + 1):
        for direction in (1, -1):
            u = clamp.turn(direction, BREAKAWAY_COUNTS, origin_all, "stiction")
            if repeat > 0:  # the first pair only works the clamp's residual stress out
                result.breakaway_pwm.append(round(u, 1))
            for _ in range(10):
                clamp.drive(0.0)
    clamp.release()
    samples = result.breakaway_pwm
    # The median, not the smallest: a low sample is stress a drive before left locked in
    # the gear contacts (seen after the signs step over a serial link: 18 to 52 among ~60s).
    result.u_s = math.floor(U_S_OF_BREAKAWAY * float(np.median(samples)))


class _Push(NamedTuple):
    """One push of the clamped shaft, joint-frame counts from the step's origin."""

    left: float  # where it stood unloaded against the face it started from
    arrived: float | None  # where it stopped on the held gear's other face


def _push(
    rig: JointRig,
    clamp: _Clamp,
    direction: int,
    origin: np.ndarray,
    u_top: float,
    arrive: bool = True,
) -> _Push:
    """The clamped shaft (every motor but the held one) is turned in `direction` from
    the held gear's face it rests on to the other one.

    Leaving: u_o ramps from 0. The contact pressed at the last face unloads first while
    the clamp's gears still stick, and the shaft stands on that face unloaded until
    they break loose (their static friction is above their sliding friction): that
    stand (see _unloaded) is the face as `left`.
    Arriving: u_o drops to GLIDE of the breakaway level (near sliding: the shaft goes on
    slowly) and ramps again whenever the shaft has gained nothing for STALL_TICKS; the
    first stall is the face unless the shaft then travels on 2 counts (a friction
    stall); the push ends at u_top, above any breakaway, so the next push leaves a
    face, not a friction stall. `arrived` (pressed) only checks that the shaft stayed.
    The held motor keeps holding against the last contact until the shaft has left it
    (turning its hold round while that contact is loaded would drag its gear), then
    against the coming one."""
    mounts = clamp.mounts
    rate = 0.5 * rig.limits.ramp_pwm_per_tick
    against = -direction
    leave_from = direction * rig.shaft(mounts, origin)
    u, left, at_top = 0.0, None, 0
    readings: list[float] = []
    levels: list[float] = []  # u_o at each reading, while leaving
    peak, peak_at = -math.inf, 0  # the farthest reading and when it was first seen
    face: float | None = None  # the first stall's reading, until the shaft travels on
    ramping = False
    budget = int(8 * u_top / rate) + 30 * rig.limits.max_travel_counts
    for tick in range(budget):
        clamp.drive(direction * u, against)
        rig.check_travel(origin, "backlash")
        x = direction * rig.shaft(mounts, origin)
        if left is None:
            if x - leave_from >= 2.0:
                left = direction * _unloaded(readings, levels, GLIDE * u)
                if not arrive:
                    return _Push(left, None)
                against, u = direction, GLIDE * u
            elif u < u_top:
                u = min(u_top, u + rate)
            elif (at_top := at_top + 1) > 2 * STALL_TICKS:
                break
            readings.append(x)
            levels.append(u)
            peak, peak_at = max(peak, x), tick  # the stall clock starts once it has left
            continue
        readings.append(x)
        if x > peak:  # it moved on
            peak, peak_at = x, tick
            if ramping:
                ramping, u = False, GLIDE * u
            if face is not None and x >= face + 2.0:
                face = None  # it travelled on: that stall was friction, not the face
        if tick - peak_at >= STALL_TICKS:
            if face is None:
                face = float(np.mean(readings[-STALL_TICKS:]))
            if u >= u_top:
                return _Push(left, direction * face)
            ramping = True
        if ramping:  # the face was read, this only tells a face from a friction stall
            u = min(u_top, u + rate)
    raise CalibrationError(
        f"{rig.joint}: the shaft did not move between the held gear's faces (backlash, u_o {u:.0f})"
    )


def _unloaded(readings: list[float], levels: list[float], sliding: float) -> float:
    """Where the shaft stood on the face it left: the mean reading from u_o = `sliding`
    (the pressed contact has let go once the clamp's gears could slide back: its load
    is then below their sliding friction) to 8 ticks before it had moved 2 counts (it
    starts to move a few ticks before that)."""
    start = next((k for k, u in enumerate(levels) if u >= sliding), len(levels) - 1)
    window = readings[start : max(start + 1, len(readings) - 8)]
    return float(np.mean(window))


def _backlash(rig: JointRig, stream: Any, result: Calibration) -> None:
    """Per motor i: its gear is held still (PWM against the contact to come, 80 % of the
    smallest breakaway sample: below its own static friction, which it adds to) while the
    other motors, clamping the shaft between their two bias groups, turn it from one of
    the held gear's faces to the other and back; the travel between the faces is motor
    i's dead band. The clamp keeps the shaft from coasting or bouncing off a face. Each
    face is read where the shaft stood on it unloaded, as it left (see _push): a face
    read on arrival is pressed by the push (0.1 to 0.4 count in the simulator). The
    encoder resolves a count, so one travel is off by up to one from quantisation
    alone: between samples the whole clamp turns the joint a few counts, which puts the
    faces at another fraction of a count, and the mean over the samples resolves less
    than a count."""
    n = rig.n
    if n == 1:
        result.notes.append(
            "backlash: one motor - its play is inside the servo, in front of the encoder, and "
            "nothing else holds the shaft: not measurable"
        )
        return
    if not result.breakaway_pwm:
        raise CalibrationError(f"{rig.joint}: backlash needs the stiction step first")
    lim = rig.limits
    samples = result.breakaway_pwm
    hold = 0.8 * min(samples)
    u_top = min(1.2 * max(samples), float(rig.max_pwm))
    turns = 0
    for i, r in enumerate(result.motors):
        if not _Clamp.possible(rig, held=i):
            result.notes.append(
                f"backlash: with servo {r.servo_id} holding, one bias group is left empty: "
                "nothing clamps the shaft (a free shaft bounces off the faces), not measured"
            )
            continue
        rig.progress(f"{rig.joint}: backlash, servo {r.servo_id}")
        # After a clamp the held gear rests on the shaft from the side it pressed: the
        # first push goes away from it.
        first = _joint_bias(rig)[i]
        for _ in range(lim.backlash_positions):
            origin = rig.raw()
            clamp = _Clamp(rig, stream, result, held=i, hold=hold, against=-first)
            faces: list[float] = []
            arrived: float | None = None
            for phase in range(4):
                direction = first if phase % 2 == 0 else -first
                push = _push(rig, clamp, direction, origin, u_top, arrive=phase < 3)
                if arrived is not None:
                    if abs(push.left - arrived) > 3.0:
                        raise CalibrationError(
                            f"{rig.joint}: the shaft moved on servo {r.servo_id}'s face "
                            f"({arrived:.0f} -> {push.left:.0f} counts; backlash)"
                        )
                    faces.append(push.left)
                arrived = push.arrived
                for _ in range(10):  # u_o back to 0; the held motor keeps holding
                    clamp.drive(0.0, direction)
            clamp.release(against=direction, torque_off=False)
            travel = [abs(a - b) for a, b in itertools.pairwise(faces)]
            if max(travel) > 0.5 * lim.max_travel_counts:
                raise CalibrationError(
                    f"{rig.joint}: servo {r.servo_id} did not hold the shaft ({travel})"
                )
            r.dead_band_counts.extend(travel)
            _turn_joint(rig, stream, result, turns)
            turns += 1


def _turn_joint(rig: JointRig, stream: Any, result: Calibration, turn: int) -> None:
    """Turn the joint a few counts with the shaft clamped (as for the stiction ramp: a
    free shaft would coast on), so the gear faces rest at another fraction of an
    encoder count: the turn goes on for a different number of ticks after the count
    that ends it (stopping right at that count would put them at the same fraction)."""
    direction = 1 if turn % 2 == 0 else -1
    clamp = _Clamp(rig, stream, result)
    u = clamp.turn(direction, TURN_COUNTS, rig.raw(), "backlash, turning the joint")
    for _ in range(5 * turn % 11):
        clamp.drive(direction * u)
    for k in range(10):
        clamp.drive(direction * u * (9 - k) / 10)
    clamp.release()


def _bias(session: Session, rig: JointRig, result: Calibration, kp: float | None) -> None:
    """Closed loop with the signs, offsets and u_s found, on a short square wave: the
    smallest u_b whose limit cycle stays within 2 counts, then 25 % more, re-checked."""
    if rig.n == 1:
        result.notes.append("bias: one motor, no counter-drive")
        return
    board = session.board
    candidate = result.proposed_config()
    cfg = rig.config
    exp = experiments.square(
        amplitude=96.0, period_s=2.0, cycles=2, kp_pwm_per_count=kp, tick_s=board.info.tick_period_s
    )

    def limit_cycle(u_b: int) -> float:
        changes = dict(exp.config)
        changes.update(u_b=u_b, counter_drive_enable=u_b > 0)
        config = dataclasses.replace(candidate, **changes)
        session.configure(rig.joint)  # remember the original for restore()
        board.disable(rig.joint)
        board.set_joint_config(config)
        # A joint driven with wrong configured signs has latched encoder_disagree; these
        # are the signs found.
        board.clear_fault(rig.joint)
        try:
            trace = session.run(rig.joint, exp.offsets)
        finally:
            board.disable(rig.joint)
        pp = float(exp.evaluate(trace)["limit_cycle_pp_max_counts"])
        result.bias_trials.append((u_b, pp))
        rig.progress(f"{rig.joint}: u_b {u_b}: limit cycle {pp:.0f} counts p-p")
        return pp

    ceiling = cfg.u_max // 2
    ladder = [0, 10, 20, 30, 40, 60, 80, 100, 130, 160, 200, 250, 300, 400]
    found = None
    for u_b in (b for b in ladder if b <= ceiling):
        if limit_cycle(u_b) <= LIMIT_CYCLE_OK_COUNTS:
            found = u_b
            break
    if found is None:
        raise CalibrationError(
            f"{rig.joint}: no bias up to {ceiling} PWM removed the limit cycle "
            f"({result.bias_trials})"
        )
    proposed = min(math.ceil(max(found, 10) * 1.25), ceiling)
    if limit_cycle(proposed) > LIMIT_CYCLE_OK_COUNTS:
        raise CalibrationError(
            f"{rig.joint}: u_b {proposed} failed the re-check ({result.bias_trials})"
        )
    result.u_b_found = found
    result.u_b = proposed
    result.headroom_pwm = int(cfg.u_max - proposed - (result.u_s or candidate.u_s))
    if result.headroom_pwm < cfg.u_max // 2:
        result.notes.append(
            f"bias: only {result.headroom_pwm} PWM of u_max {cfg.u_max} left for the PID after "
            "u_b and u_s"
        )
