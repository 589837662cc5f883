"""Typed client of one board: handshake, commands, configuration, telemetry, moves.

    with Board.open("/dev/ttyUSB0") as board:      # HELLO, schema-hash check
        board.enable("elbow")
        result = board.move({"elbow": 0.5}, tolerance=0.005, timeout=5.0)   # rad, s
        print(result.settled, board.joint_config("elbow").q_max)

Positions are rad for revolute joints and m for prismatic ones. Joints are named as the
board names them in INFO, or by index. An ERROR reply raises BoardError with the
firmware's reason; targets outside a joint's [q_min, q_max] raise LimitError before
anything is sent. A board reset is raised as BoardResetError on the next command.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field, replace

from aharobot.protocol import Message, default_codec, default_schema
from aharobot.protocol import messages as m

from .defaults import HOME_TIMEOUT_S
from .errors import (
    BoardError,
    BoardFaultError,
    BoardResetError,
    LimitError,
    LinkError,
    LinkLostError,
    NoAnswerError,
    NotSettledError,
    TorqueOffError,
    UnknownJointError,
    UsageError,
)
from .link import (
    DEFAULT_BAUD,
    DEFAULT_RETRIES,
    DEFAULT_TIMEOUT_S,
    HELLO_RETRIES,
    Link,
    LinkEvent,
    QueueSubscription,
)
from .units import DEFAULT_TOLERANCE, PRISMATIC, REVOLUTE, format_position, parse_position

ALL = "all"
ALL_MASK = 0xFF  # "all joints" in SET_TORQUE and CLEAR_FAULT
TELEMETRY_GAP_S = 1.0  # no telemetry for this long while waiting for it: the board is gone
# Latched after a target stream stops; the board still accepts moves with it set.
NON_BLOCKING_FAULTS = int(m.JointFault.COMMAND_TIMEOUT)
SENT_TARGETS_KEPT = 256  # joints of recent JOINT_TARGETS frames, to name one in an ERROR
# The at_target band of each kind of servo joint, motor-shaft counts: the schema's
# conventions, which the firmware's at_target bit uses too. A lone servo (no counter-drive)
# cannot hold the counter-driven 3 counts: its link floats in its gear gap
# (protocol/schema.toml says by how much and why).
CONVENTIONS = default_schema().conventions
LONE_SERVO_TOLERANCE_COUNTS = {
    m.JointMode.PWM_PID: CONVENTIONS.at_target_counts_lone_pwm,
    m.JointMode.SERVO_POSITION: CONVENTIONS.at_target_counts_lone_position,
}
LIFT_POLL_S = 0.25  # LIFT_STATUS comes on each change; polled this often meanwhile

JointKey = str | int


@dataclass(frozen=True)
class JointInfo:
    index: int
    name: str
    kind: str  # "revolute" (rad) or "prismatic" (m)
    motor_count: int
    first_motor: int  # index of its first motor in TELEMETRY.motors


@dataclass(frozen=True)
class BoardInfo:
    role: str  # "arm", "head", "lift"
    name: str
    firmware_version: str
    protocol_version: int
    schema_hash: int
    boot_id: int
    tick_period_us: int
    servo_count: int
    joints: tuple[JointInfo, ...]

    @property
    def tick_period_s(self) -> float:
        return self.tick_period_us * 1e-6

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def joint(self, key: JointKey) -> JointInfo:
        """A joint by name, or by index (an int or a string of digits)."""
        if isinstance(key, str) and key.isdigit():
            key = int(key)
        for joint in self.joints:
            if joint.name == key or joint.index == key:
                return joint
        raise UnknownJointError(key, self.joint_names)

    @classmethod
    def from_message(cls, info: Message) -> BoardInfo:
        joints, first = [], 0
        for index, j in enumerate(info.joints):
            kind = PRISMATIC if j.kind == m.JointKind.PRISMATIC else REVOLUTE
            joints.append(JointInfo(index, j.name, kind, j.motor_count, first))
            first += j.motor_count
        role = info.role.name.lower() if isinstance(info.role, m.BoardRole) else str(info.role)
        return cls(
            role,
            info.board_name,
            info.firmware_version,
            info.protocol_version,
            info.schema_hash,
            info.boot_id,
            info.tick_period_us,
            info.servo_count,
            tuple(joints),
        )


@dataclass(frozen=True)
class JointState:
    """One joint at one telemetry tick (SI units; PWM in servo units)."""

    joint: JointInfo
    q: float
    q_s: float
    v_s: float
    q_r: float
    u_o: float
    status: m.JointStatus
    fault: m.JointFault
    pwm: tuple[int, ...]
    raw: tuple[int, ...] = ()  # each motor's encoder count (0..4095, -1: no reading)

    @property
    def torque_on(self) -> bool:
        return bool(self.status & m.JointStatus.TORQUE_ON)

    @property
    def driving(self) -> bool:
        return bool(self.status & m.JointStatus.DRIVING)

    @property
    def moving(self) -> bool:
        return bool(self.status & m.JointStatus.MOVING)


@dataclass(frozen=True)
class Pong:
    round_trip_s: float
    board_time_us: int
    tick: int
    boot_id: int = 0  # 0 from a firmware that does not report it


@dataclass
class MoveResult:
    settled: bool
    elapsed_s: float
    targets: dict[str, float]
    states: dict[str, JointState]  # the last telemetry seen
    tolerances: dict[str, float] = field(default_factory=dict)

    def error(self, name: str) -> float:
        return self.states[name].q - self.targets[name]

    def describe(self, name: str) -> str:
        """The joint's position, target and error in display units, for messages."""
        kind = self.states[name].joint.kind
        return (
            f"{name} at {format_position(self.states[name].q, kind)} "
            f"(target {format_position(self.targets[name], kind)}, "
            f"error {format_position(self.error(name), kind)})"
        )


ProgressCallback = Callable[[dict[str, JointState], dict[str, float]], None]
HomingCallback = Callable[[list[Message]], None]


def lift_text(axes: Iterable[Message]) -> str:
    """LIFT_STATUS axes as text: "axis 0: homing at 120.0 mm, ..."."""
    return ", ".join(
        f"axis {a.axis}: {a.state.name.lower()} at {a.position * 1000:.1f} mm" for a in axes
    )


def check_timeout(timeout: float) -> None:
    """A wait's timeout must be a positive finite number of seconds (NaN never expires)."""
    if not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f"timeout must be a positive number of seconds, got {timeout}")


def flag_names(flags: int, enum_cls: type) -> list[str]:
    """Names of the set bits of a bit-set value ("torque_on", "moving"...)."""
    return [member.name.lower() for member in enum_cls if flags & member]


class Board:
    """The client of one board over a Link (see the module doc)."""

    def __init__(self, link: Link, *, handshake: bool = True, hello_retries: int = HELLO_RETRIES):
        self.link = link
        self._info: BoardInfo | None = None
        self._configs: dict[int, Message] = {}
        self.telemetry_divider: int | None = None  # as last set by this client
        self.health_period_s: float | None = None
        self._sent_targets: OrderedDict[int, tuple[int, ...]] = OrderedDict()
        if handshake:
            try:
                self.hello(retries=hello_retries)
            except BaseException:
                link.close()
                raise

    @classmethod
    def open(
        cls,
        port: str,
        *,
        baudrate: int = DEFAULT_BAUD,
        timeout: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        hello_retries: int = HELLO_RETRIES,
    ) -> Board:
        """Open `port` (a device or pyserial URL) and shake hands; see Link.open for errors."""
        link = Link.open(port, baudrate=baudrate, timeout=timeout, retries=retries)
        return cls(link, hello_retries=hello_retries)

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> Board:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- identity -------------------------------------------------------------------------
    @property
    def info(self) -> BoardInfo:
        if self._info is None:
            raise LinkError(f"{self.link.name}: no handshake yet (call hello())")
        return self._info

    @property
    def name(self) -> str:
        return self._info.name if self._info else self.link.name

    def hello(self, *, timeout: float | None = None, retries: int | None = None) -> BoardInfo:
        """HELLO -> INFO; refuses a board of another schema with BoardSchemaError."""
        reply = self.link.handshake(timeout=timeout, retries=retries)
        self._info = BoardInfo.from_message(reply)
        return self._info

    def check_reset(self) -> None:
        """Raise BoardResetError if the board rebooted since the handshake.

        A tick that ran backwards is confirmed with HELLO (the boot id decides).
        """
        link = self.link
        link.check_up()
        if link.reset_suspected and link.reset_seen is None:
            link.reset_suspected = False
            self.hello()
        event = link.reset_seen
        if event is not None:
            raise BoardResetError(
                f"board {self.name} was reset ({event.detail}): torque, targets and "
                "telemetry settings are back to their defaults",
                event.old_boot_id,
                event.new_boot_id,
            )

    def acknowledge_reset(self) -> BoardInfo:
        """Accept a reset: forget cached state and shake hands again."""
        self.link.acknowledge_reset()
        self._configs.clear()
        self.telemetry_divider = self.health_period_s = None
        return self.hello()

    def reconnect(self, timeout: float = 5.0) -> bool:
        """Reopen the port after an unplug and shake hands; True if the board was reset."""
        self.link.reconnect(timeout)
        self.hello()
        reset = self.link.reset_seen is not None
        if reset:
            self.acknowledge_reset()
        return reset

    def ping(self, token: int | None = None) -> Pong:
        self.check_reset()
        token = int.from_bytes(os.urandom(4), "little") if token is None else token
        start = time.monotonic()
        pong = self.link.request(m.Ping(token=token), "pong")
        if self.link.reset_seen is not None:  # the PONG's boot id differs from INFO's
            self.check_reset()
        return Pong(time.monotonic() - start, pong.board_time_us, pong.tick, pong.boot_id)

    # -- joints ---------------------------------------------------------------------------
    def joint(self, key: JointKey) -> JointInfo:
        return self.info.joint(key)

    def joint_mask(self, joints: JointKey | Iterable[JointKey] = ALL) -> int:
        if joints == ALL:
            return ALL_MASK
        keys = [joints] if isinstance(joints, str | int) else list(joints)
        mask = 0
        for key in keys:
            mask |= 1 << self.joint(key).index
        if mask == 0:
            raise UsageError("no joint given")
        return mask

    def _command(self, message: Message, reply: str = "ack") -> Message:
        self.check_reset()
        return self.link.request(message, reply)

    def set_torque(self, enable: bool, joints: JointKey | Iterable[JointKey] = ALL) -> None:
        self._command(m.SetTorque(joint_mask=self.joint_mask(joints), enable=enable))

    def enable(self, joints: JointKey | Iterable[JointKey] = ALL) -> None:
        self.set_torque(True, joints)

    def disable(self, joints: JointKey | Iterable[JointKey] = ALL) -> None:
        self.set_torque(False, joints)

    def estop(self) -> None:
        """Latch the e-stop (torque off everywhere until clear_fault). Resent until ACKed."""
        self._command(m.Estop())

    def clear_fault(self, joints: JointKey | Iterable[JointKey] = ALL) -> None:
        self._command(m.ClearFault(joint_mask=self.joint_mask(joints)))

    def motor_drive(self, joint: JointKey, pwm: Iterable[int], duration_s: float) -> None:
        """Open-loop PWM (servo units, each servo's own direction) on the motors of a joint
        whose torque is off, for duration_s (0 stops at once); the board ends it by itself
        after that or on any fault. For calibration: no control law runs meanwhile."""
        info = self.joint(joint)
        duties = [int(p) for p in pwm]
        if len(duties) != info.motor_count:
            raise UsageError(
                f"{info.name}: {info.motor_count} motor(s), got {len(duties)} PWM value(s)"
            )
        limit = int(default_codec().schema.constants["drive_pwm_limit"])
        if any(abs(p) > limit for p in duties):
            raise UsageError(f"{info.name}: drive PWM beyond +-{limit}: {duties}")
        max_ms = int(default_codec().schema.constants["drive_max_ms"])
        duration_ms = round(duration_s * 1000.0)
        if not 0 <= duration_ms <= max_ms:
            raise UsageError(f"drive duration {duration_s} s outside 0..{max_ms / 1000} s")
        self._command(
            m.MotorDrive(
                joint=info.index, pwm=[m.DrivePwm(pwm=p) for p in duties], duration_ms=duration_ms
            )
        )

    # -- targets --------------------------------------------------------------------------
    def check_target(self, joint: JointKey, q: float) -> JointInfo:
        """Raise LimitError if q is outside the joint's configured [q_min, q_max]."""
        info = self.joint(joint)
        if not math.isfinite(q):
            raise UsageError(f"{info.name}: target must be a finite number")
        config = self.joint_config(info.index)
        if not config.q_min <= q <= config.q_max:
            raise LimitError(
                info.name,
                q,
                config.q_min,
                config.q_max,
                f"{info.name}: target {format_position(q, info.kind)} is beyond the joint's "
                f"limits [{format_position(config.q_min, info.kind)}, "
                f"{format_position(config.q_max, info.kind)}]; nothing was sent",
            )
        return info

    def _targets_message(self, targets: Mapping[JointKey, float], kind: m.TargetKind) -> Message:
        if not targets:
            raise UsageError("no target given")
        records = []
        for key, q in targets.items():
            info = self.check_target(key, q)
            records.append(m.JointTarget(joint=info.index, q_r=float(q)))
        return m.JointTargets(targets=records, kind=kind)

    def _send_targets(
        self, targets: Mapping[JointKey, float], kind: m.TargetKind, confirm: bool
    ) -> int:
        self.check_reset()
        message = self._targets_message(targets, kind)
        seq = self.link.send(message)
        self._sent_targets[seq] = tuple(t.joint for t in message.targets)
        while len(self._sent_targets) > SENT_TARGETS_KEPT:
            self._sent_targets.popitem(last=False)
        if confirm:
            self.link.request(m.Ping(token=seq), "pong")
            if self.link.reset_seen is not None:  # a reset board refuses them: say why
                self.check_reset()
            error = self.link.take_stream_error(seq)
            if error is not None:
                raise self._targets_error(error)
        return seq

    def set_targets(self, targets: Mapping[JointKey, float], *, confirm: bool = True) -> int:
        """Send joint targets (rad or m) once, as one-shot moves; checks limits first.

        The board runs one-shot targets to their end and never stops them for a silent
        host (its command watchdog guards streams only). JOINT_TARGETS is not
        acknowledged, so with `confirm` a PING follows: the board handles frames in
        order, so an ERROR for the targets arrives before the PONG and is raised here as
        BoardError (TorqueOffError for a joint with torque off).
        """
        return self._send_targets(targets, m.TargetKind.ONE_SHOT, confirm)

    def stream_targets(self, targets: Mapping[JointKey, float]) -> int:
        """Send targets without waiting, as part of a stream: the board's watchdog stops
        the joints (hold or torque off) when the stream pauses for its timeout.

        An ERROR the board sent for an earlier frame of the stream is raised here.
        """
        error = self._take_any_stream_error()
        if error is not None:
            raise self._targets_error(error)
        return self._send_targets(targets, m.TargetKind.STREAM, confirm=False)

    def _targets_error(self, error: Message) -> BoardError:
        """The exception for an ERROR to JOINT_TARGETS, naming the joint where it can."""
        joints = self._sent_targets.get(error.ref_seq, ())
        if error.code == m.ErrorCode.TORQUE_OFF and error.index < len(joints):
            index = joints[error.index]
            name = self.info.joints[index].name if index < len(self.info.joints) else str(index)
            return TorqueOffError(name, "joint_targets", error.index)
        return self.link.board_error(error)

    def _take_any_stream_error(self) -> Message | None:
        errors = self.link.stream_errors
        if not errors:
            return None
        return self.link.take_stream_error(next(iter(errors)))

    # -- configuration --------------------------------------------------------------------
    def joint_config(self, joint: JointKey, *, refresh: bool = False) -> Message:
        """The JOINT_CONFIG of a joint (cached after the first read)."""
        index = self.joint(joint).index
        if refresh or index not in self._configs:
            self.check_reset()
            self._configs[index] = self.link.request(
                m.GetJointConfig(joint=index),
                "joint_config",
                match=lambda reply: reply.joint == index,
            )
        return self._configs[index]

    def set_joint_config(self, config: Message) -> None:
        """Apply a JOINT_CONFIG (ACK); not stored until save_config()."""
        self._configs.pop(config.joint, None)
        self._command(config)
        self._configs[config.joint] = config

    def save_config(self) -> None:
        self._command(m.SaveConfig())

    def restore_defaults(self) -> None:
        self._configs.clear()
        self._command(m.RestoreDefaults())

    def servo_joints(self) -> dict[int, JointInfo]:
        """Servo id -> joint it drives, from the joint configurations."""
        out: dict[int, JointInfo] = {}
        for info in self.info.joints:
            for motor in self.joint_config(info.index).motors:
                out[motor.servo_id] = info
        return out

    def link_stats(self) -> Message:
        """The board's LINK_STATS: host frames by outcome (this request counted), sequence
        gaps, refused commands, frames sent and dropped, watchdog trips, and each servo's
        bus counters (requests, timeouts, damaged replies, error replies and bits)."""
        self.check_reset()
        return self.link.request(m.GetLinkStats(), "link_stats")

    # -- telemetry ------------------------------------------------------------------------
    def set_telemetry(self, divider: int, health_period_s: float = 0.0) -> None:
        """TELEMETRY every `divider`-th tick (0: off), SERVO_HEALTH every period (0: off)."""
        period_ms = round(health_period_s * 1000)
        self._command(m.SetTelemetry(divider=divider, health_period_ms=period_ms))
        self.telemetry_divider = divider
        self.health_period_s = health_period_s

    def set_tick_rate(self, rate_hz: float) -> None:
        """The joint loop's tick rate (SET_TICK_RATE; every joint must be off). The board
        refuses a rate its servo bus cannot serve (ERROR out_of_range); TELEMETRY keeps its
        period in time (the board changes the divider to the nearest whole tick)."""
        period_us = round(1e6 / rate_hz)
        self._command(m.SetTickRate(tick_period_us=period_us))
        self._info = replace(self.info, tick_period_us=period_us)

    def divider_for(self, rate_hz: float) -> int:
        """The telemetry divider closest to `rate_hz` (at least every tick, at most 255)."""
        ticks = 1.0 / (rate_hz * self.info.tick_period_s)
        return max(1, min(255, round(ticks)))

    @contextlib.contextmanager
    def telemetry_on(
        self, rate_hz: float | None = None, health_period_s: float = 0.0
    ) -> Iterator[None]:
        """Telemetry at `rate_hz` (None: every tick) while inside; turned off afterwards."""
        divider = 1 if rate_hz is None else self.divider_for(rate_hz)
        self.set_telemetry(divider, health_period_s)
        try:
            yield
        finally:
            with contextlib.suppress(LinkError, BoardError):
                if self.link.lost is None and self.link.reset_seen is None:
                    self.set_telemetry(0, 0.0)

    @contextlib.contextmanager
    def telemetry_stream(
        self,
        kinds: str | Iterable[str] = "telemetry",
        *,
        rate_hz: float | None = None,
        health_period_s: float = 0.0,
        maxsize: int = 256,
    ) -> Iterator[QueueSubscription]:
        """A queue of TELEMETRY (and the other `kinds`) at `rate_hz` while inside."""
        with (
            self.link.queue(kinds, maxsize=maxsize) as stream,
            self.telemetry_on(rate_hz=rate_hz, health_period_s=health_period_s),
        ):
            yield stream

    def current_telemetry(self) -> Message:
        """The next TELEMETRY (turned on briefly if this client had it off)."""
        with self.link.queue("telemetry", maxsize=8) as stream:
            if self.telemetry_divider:
                return self.next_telemetry(stream)
            with self.telemetry_on(rate_hz=20.0):
                return self.next_telemetry(stream)

    def current_states(self) -> dict[str, JointState]:
        return self.joint_states(self.current_telemetry())

    def joint_states(self, telemetry: Message) -> dict[str, JointState]:
        states = {}
        for info, j in zip(self.info.joints, telemetry.joints, strict=False):
            pwm = tuple(
                p.pwm
                for p in telemetry.motors[info.first_motor : info.first_motor + info.motor_count]
            )
            span = slice(info.first_motor, info.first_motor + info.motor_count)
            raw = tuple(p.raw for p in telemetry.positions[span])
            states[info.name] = JointState(
                info, j.q, j.q_s, j.v_s, j.q_r, j.u_o, j.status, j.fault, pwm, raw
            )
        return states

    def next_telemetry(
        self,
        stream: QueueSubscription,
        timeout: float = TELEMETRY_GAP_S,
        on_other: Callable[[Message], None] | None = None,
    ) -> Message:
        """The next TELEMETRY from a queue subscription; other messages go to `on_other`.

        Raises NoAnswerError after `timeout` s without telemetry (BoardResetError when a
        HELLO then shows a new boot id), LinkLostError when the port goes away.
        """
        deadline = time.monotonic() + timeout
        while True:
            item = stream.get(timeout=max(deadline - time.monotonic(), 0.0))
            if item is None:
                self.link.reset_suspected = True  # silence may be a reboot: let HELLO decide
                self.check_reset()
                raise NoAnswerError(f"no telemetry from board {self.name} for {timeout:.1f} s")
            if isinstance(item, LinkEvent):
                self.raise_for_event(item)
            elif item.NAME == "telemetry":
                return item
            elif on_other is not None:
                on_other(item)

    def raise_for_event(self, event: LinkEvent) -> None:
        """Raise for a LinkEvent from a queue: lost port or (confirmed) reset."""
        if event.kind == "lost":
            raise LinkLostError(f"{self.link.name}: link lost ({event.detail})")
        if event.kind in ("reset", "reset_suspected"):
            self.check_reset()

    # -- moves ----------------------------------------------------------------------------
    def default_tolerance(self, joint: JointKey) -> float:
        """The band a move of the joint can reach, in rad or m: the firmware's "at
        target" band of the joint's kind (counter-driven, or the wider band of a lone
        servo's gear gap and friction: LONE_SERVO_TOLERANCE_COUNTS), 1 mm on a lift."""
        info = self.joint(joint)
        config = self.joint_config(info.index)
        ratio = float(config.ratio)
        text = DEFAULT_TOLERANCE[info.kind]
        if info.kind == REVOLUTE and config.mode in LONE_SERVO_TOLERANCE_COUNTS:
            position = config.mode == m.JointMode.SERVO_POSITION
            band = CONVENTIONS.at_target_band(position, bool(config.counter_drive_enable))
            text = f"{band}c"
        return parse_position(text, info.kind, ratio)

    def move_timeout(self, targets: Mapping[JointKey, float]) -> float:
        """Twice the time the slowest joint's trapezoid needs from where it is (its v_r
        and a_r), plus 2 s: what a move may take before it counts as not settled."""
        states = self.current_states()
        longest = 0.0
        for key, q in targets.items():
            info = self.joint(key)
            config = self.joint_config(info.index)
            distance = abs(float(q) - states[info.name].q)
            longest = max(longest, distance / config.v_r + config.v_r / config.a_r)
        return 2.0 * longest + 2.0

    def move_until_settled(
        self,
        targets: Mapping[JointKey, float],
        *,
        tolerance: float | Mapping[str, float] | None = None,
        timeout: float | None = None,
        on_progress: ProgressCallback | None = None,
    ) -> MoveResult:
        """move() with the defaults a person at a terminal expects: each joint's own
        tolerance (default_tolerance) and the estimated timeout (move_timeout); raises
        NotSettledError (the result in `.result`) when the move does not settle."""
        if tolerance is None:
            tolerance = {self.joint(k).name: self.default_tolerance(k) for k in targets}
        if timeout is None:
            timeout = self.move_timeout(targets)
        result = self.move(targets, tolerance=tolerance, timeout=timeout, on_progress=on_progress)
        if not result.settled:
            joints = "; ".join(
                f"{result.describe(name)}, tolerance "
                f"{format_position(result.tolerances[name], result.states[name].joint.kind)}"
                for name in result.targets
            )
            raise NotSettledError(f"not settled within {timeout:.1f} s: {joints}", result)
        return result

    def move(
        self,
        targets: Mapping[JointKey, float],
        *,
        tolerance: float | Mapping[str, float],
        timeout: float,
        settle_s: float = 0.2,
        stream_period_s: float | None = None,
        on_progress: ProgressCallback | None = None,
    ) -> MoveResult:
        """Move joints to `targets` and wait until each is within `tolerance` and stopped.

        The targets go out once, as a one-shot move the board runs to its end. With
        `stream_period_s` they are a stream instead, resent every that many seconds of
        board time (counted in telemetry ticks, so a simulator running faster than real
        time gets the same stream), which the board's command watchdog guards. Telemetry is
        turned on (every tick) for the move if this client had it off. Settled means: the
        trajectory is done and every joint stays within its tolerance for `settle_s` of
        board time; otherwise MoveResult(settled=False) after `timeout` s of wall time.
        Refused before sending: a joint with torque off or a latched fault
        (BoardFaultError); a fault latched during the move raises too.
        """
        check_timeout(timeout)
        named = {self.joint(k).name: float(q) for k, q in targets.items()}
        for name, q in named.items():
            self.check_target(name, q)
        tolerances = {
            name: tolerance[name] if isinstance(tolerance, Mapping) else float(tolerance)
            for name in named
        }
        with contextlib.ExitStack() as stack:
            stream = stack.enter_context(self.link.queue("telemetry", maxsize=256))
            if not self.telemetry_divider:
                stack.enter_context(self.telemetry_on(rate_hz=None))  # every tick
            telemetry = self.next_telemetry(stream)
            states = self.joint_states(telemetry)
            known_faults = self._check_before_move(states, named)
            start = time.monotonic()
            kind = m.TargetKind.ONE_SHOT if stream_period_s is None else m.TargetKind.STREAM
            self._send_targets(named, kind, confirm=True)
            period_ticks = (
                None
                if stream_period_s is None
                else max(1, round(stream_period_s / self.info.tick_period_s))
            )
            sent_tick = telemetry.tick
            settle_ticks = max(1, round(settle_s / self.info.tick_period_s))
            within_since: int | None = None  # tick from which every joint is in tolerance
            while True:
                telemetry = self.next_telemetry(stream)
                if period_ticks is not None and telemetry.tick - sent_tick >= period_ticks:
                    self.stream_targets(named)
                    sent_tick = telemetry.tick
                states = self.joint_states(telemetry)
                self._check_new_faults(states, known_faults)
                errors = {name: states[name].q - q for name, q in named.items()}
                if on_progress is not None:
                    on_progress(states, errors)
                done = all(
                    abs(errors[name]) <= tolerances[name] and not states[name].moving
                    for name in named
                )
                if not done:
                    within_since = None
                elif within_since is None:
                    within_since = telemetry.tick
                elapsed = time.monotonic() - start
                if within_since is not None and telemetry.tick - within_since >= settle_ticks:
                    return MoveResult(True, elapsed, named, states, tolerances)
                if elapsed > timeout:
                    return MoveResult(False, elapsed, named, states, tolerances)

    def _check_before_move(
        self, states: dict[str, JointState], names: Iterable[str]
    ) -> dict[str, int]:
        """Refuse joints that cannot move; returns their faults that do not block a move."""
        known = {}
        for name in names:
            state = states.get(name)
            if state is None:
                raise LinkError(f"board {self.name} sent no telemetry for joint {name}")
            blocking = state.fault & ~NON_BLOCKING_FAULTS
            if blocking:
                raise BoardFaultError(
                    f"{name}: fault latched ({', '.join(flag_names(blocking, m.JointFault))}); "
                    f"`aha clear {name}` clears it"
                )
            if not state.torque_on:
                raise BoardFaultError(
                    f"{name}: torque is off; enable it first (`aha enable {name}`)"
                )
            known[name] = int(state.fault)
        return known

    def _check_new_faults(self, states: dict[str, JointState], known: dict[str, int]) -> None:
        for name, before in known.items():
            new = states[name].fault & ~before
            if new:
                raise BoardFaultError(
                    f"{name}: fault latched ({', '.join(flag_names(new, m.JointFault))}) "
                    f"during the move; `aha clear {name}` clears it"
                )

    # -- lift -----------------------------------------------------------------------------
    def lift_home(self, axes: int | Iterable[int] | str = ALL) -> None:
        """Start homing lift axes (all the board has, by default); LIFT_STATUS follows."""
        present = [axis.axis for axis in self.lift_status()]
        if axes == ALL:
            indices = present
        else:
            indices = [axes] if isinstance(axes, int) else [int(a) for a in axes]
        if not indices:
            raise UsageError(f"board {self.name} has no lift axis to home")
        mask = 0
        for axis in indices:
            if axis not in present:
                raise UsageError(f"lift axis {axis} does not exist on board {self.name}")
            mask |= 1 << axis
        self._command(m.LiftHome(axis_mask=mask))

    def lift_status(self) -> list[Message]:
        self.check_reset()
        return list(self.link.request(m.GetLiftStatus(), "lift_status").axes)

    def home(
        self,
        axes: int | Iterable[int] | str = ALL,
        *,
        timeout: float = HOME_TIMEOUT_S,
        on_progress: HomingCallback | None = None,
    ) -> list[Message]:
        """Home lift axes and wait until each is homed; returns their LIFT_STATUS axes.

        Raises BoardFaultError when an axis fails to home (its switch was not found),
        NotSettledError when they are not homed within `timeout` s.
        """
        check_timeout(timeout)
        wanted = None if axes == ALL else {axes} if isinstance(axes, int) else set(axes)
        with self.link.queue("lift_status", maxsize=64) as stream:
            self.lift_home(axes)
            deadline = time.monotonic() + timeout
            while True:
                status = [a for a in self.lift_status() if wanted is None or a.axis in wanted]
                if any(a.state == m.LiftState.FAILED for a in status):
                    raise BoardFaultError(
                        f"homing failed ({lift_text(status)}); check the switch, "
                        "then `aha home` again"
                    )
                if status and all(a.state == m.LiftState.HOMED for a in status):
                    return status
                if on_progress is not None:
                    on_progress(status)
                if time.monotonic() > deadline:
                    raise NotSettledError(f"not homed within {timeout:g} s ({lift_text(status)})")
                item = stream.get(timeout=LIFT_POLL_S)
                if isinstance(item, LinkEvent):
                    self.raise_for_event(item)
