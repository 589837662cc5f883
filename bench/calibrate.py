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
  breakaway) while the others push the shaft slowly from one of its faces to the other:
  the travel between the two stops is that motor's dead band (a little long: the soft
  contacts are pressed at each stop);
- a free single-servo shaft offers neither (nothing clamps or holds it): offsets only.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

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
    backlash_repeats: int = 2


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


def _settle(rig: JointRig, stream: Any, quiet_ticks: int = 40) -> None:
    """Release (PWM 0, torque off) and wait until no count has changed for quiet_ticks:
    a free shaft may bounce between the gear faces for a while."""
    rig.release(stream, 1)
    last, quiet = rig.raw(), 0
    for _ in range(400):
        rig.tick(stream)
        now = rig.raw()
        quiet = quiet + 1 if np.array_equal(now, last) else 0
        last = now
        if quiet >= quiet_ticks:
            return
    raise CalibrationError(f"{rig.joint}: still moving 400 ticks after release")


def _bias_signs(rig: JointRig, result: Calibration) -> list[int]:
    """Servo-frame sign of each motor's counter-drive share: m_i * b_i."""
    return [r.mount * int(mc.bias) for r, mc in zip(result.motors, rig.config.motors, strict=True)]


def _stiction(rig: JointRig, stream: Any, result: Calibration) -> None:
    """The joint's breakaway in u_o, the PWM every motor adds in the joint's direction,
    as the closed loop drives it: the motors first clamp the shaft between the two bias
    groups (u_i = m_i (u_o + b_i P), P above any breakaway, ramped in), so no gear has
    play to cross and the shaft cannot bounce; then u_o ramps slowly until the shaft has
    moved a count, in both directions, a few times (after one pair that works the clamp
    in). To move, every gear must slide, so this is close to the motors' mean static
    friction. u_s goes 10 % below the median.
    One motor: not measured - nothing can clamp the shaft, so a sample would include
    crossing the play or a shaft still coasting; the configured u_s is kept."""
    if rig.n == 1:
        result.notes.append(
            "stiction: one motor - nothing clamps the shaft, so a ramp would time the play "
            "rather than the breakaway: not measured, u_s kept"
        )
        return
    lim = rig.limits
    mounts = _mounts(result)
    signs = _bias_signs(rig, result)
    clamp = min(120.0, 0.5 * rig.max_pwm)

    def pwm(u_o: float, p: float) -> list[float]:
        return [mk * u_o + sk * p for mk, sk in zip(mounts, signs, strict=True)]

    for k in range(20):
        rig.drive(stream, pwm(0.0, clamp * (k + 1) / 20))
    for _ in range(10):
        rig.drive(stream, pwm(0.0, clamp))
    origin_all = rig.raw()
    for repeat in range(lim.repeats + 1):
        for direction in (1, -1):
            origin = rig.raw()
            u = 0.0
            while direction * rig.shaft(mounts, origin) < 1.0:
                u += 0.5 * lim.ramp_pwm_per_tick
                if u > clamp - 10:
                    raise CalibrationError(f"{rig.joint}: no breakaway below u_o {u:.0f} PWM")
                rig.drive(stream, pwm(direction * u, clamp))
                rig.check_travel(origin_all, "stiction")
            if repeat > 0:  # the first pair only works the clamp's residual stress out
                result.breakaway_pwm.append(round(u, 1))
            for _ in range(10):
                rig.drive(stream, pwm(0.0, clamp))
    for k in range(20):
        rig.drive(stream, pwm(0.0, clamp * (19 - k) / 20))
    rig.release(stream, 3)
    samples = result.breakaway_pwm
    # The median, not the smallest: a low sample is stress a drive before left locked in
    # the gear contacts (seen after the signs step over a serial link: 18 to 52 among ~60s).
    result.u_s = math.floor(0.9 * float(np.median(samples)))


def _arrival(readings: list[float], quiet: int = 4) -> float:
    """Where the shaft arrived at the face it ends on: of the final readings that stay
    within 1 count of the last, the value of the first run of `quiet` equal readings
    (the shaft at rest there, before the rising push compresses the contact further)."""
    last = readings[-1]
    k = len(readings) - 1
    while k > 0 and abs(readings[k - 1] - last) <= 1.0:
        k -= 1
    tail = readings[k:]
    for j in range(len(tail) - quiet + 1):
        if all(x == tail[j] for x in tail[j : j + quiet]):
            return tail[j]
    return last


def _backlash(rig: JointRig, stream: Any, result: Calibration) -> None:
    """Per motor i: its gear is held still (PWM against the contact to come, 80 % of the
    smallest breakaway sample: below its own static friction, which it adds to) while the
    other motors push the shaft from one of its faces to the other and back. Each push
    ramps to 1.4 x the median breakaway (past every other gear's breakaway, short of what
    would drag the held gear) and holds there: the shaft's arrival at motor i's face is the
    stop; the travel between successive stops is motor i's dead band."""
    n = rig.n
    if n == 1:
        result.notes.append(
            "backlash: one motor - its play is inside the servo, in front of the encoder, and "
            "nothing else holds the shaft: not measurable"
        )
        return
    if not result.breakaway_pwm:
        raise CalibrationError(f"{rig.joint}: backlash needs the stiction step first")
    mounts = _mounts(result)
    samples = result.breakaway_pwm
    hold = 0.8 * min(samples)
    top = min(1.25 * max(samples), float(rig.max_pwm))
    rate = rig.limits.ramp_pwm_per_tick
    for i, r in enumerate(result.motors):
        origin = rig.raw()
        stops: list[float] = []
        for phase in range(2 * rig.limits.backlash_repeats + 1):
            direction = 1 if phase % 2 == 0 else -1

            def pwm_of(
                level: float, against: int, direction: int = direction, i: int = i
            ) -> list[float]:
                out = [mounts[k] * direction * level for k in range(n)]
                out[i] = -mounts[i] * against * hold
                return out

            # Motor i keeps holding against the last contact until the shaft has left it
            # (turning its hold round while that contact is loaded would drag its gear).
            against = -direction if stops else direction
            leave_from = direction * rig.shaft(mounts, origin)
            readings: list[float] = []
            level, frozen, still = 0.0, False, 0
            while level < top + 15 * rate:
                rig.drive(stream, pwm_of(min(level, top), against))
                rig.check_travel(origin, f"backlash, motor {i}")
                readings.append(direction * rig.shaft(mounts, origin))
                if against != direction and readings[-1] - leave_from >= 2.0:
                    against = direction  # on the way: hold against the contact to come
                # Once the shaft moves, the level drops back to 90 % (sliding needs less than
                # breaking away) and stays there until the shaft stops: a slow arrival, as
                # the contact is soft and a fast one runs into the face by counts.
                if not frozen and against == direction and readings[-1] - leave_from >= 2.0:
                    frozen = True
                    level *= 0.85
                still = still + 1 if len(readings) > 1 and readings[-1] == readings[-2] else 0
                if frozen and still < 6 and level < top:
                    continue
                level += rate
            if against != direction:
                raise CalibrationError(
                    f"{rig.joint}: the other motors did not move the shaft (backlash, motor {i})"
                )
            stops.append(direction * _arrival(readings))
            for _ in range(3):  # the others let go; motor i keeps holding
                rig.drive(stream, pwm_of(0.0, direction))
        _settle(rig, stream)
        # The first stop may be a face the shaft was already resting on: skip it.
        travel = [abs(a - b) for a, b in itertools.pairwise(stops[1:])]
        if max(travel) > 0.5 * rig.limits.max_travel_counts:
            raise CalibrationError(
                f"{rig.joint}: servo {r.servo_id} did not hold the shaft ({travel})"
            )
        r.dead_band_counts.extend(travel)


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
        if limit_cycle(u_b) <= 2.0:
            found = u_b
            break
    if found is None:
        raise CalibrationError(
            f"{rig.joint}: no bias up to {ceiling} PWM removed the limit cycle "
            f"({result.bias_trials})"
        )
    proposed = min(math.ceil(max(found, 10) * 1.25), ceiling)
    if limit_cycle(proposed) > 2.0:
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
