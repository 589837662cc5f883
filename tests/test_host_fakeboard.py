"""A minimal fake board for the host tests, and the transports that carry it.

`FakeBoard` speaks the host link with aharobot.protocol's codec as the board side: it
answers every message of the schema and moves each joint's setpoint toward its target at
v_r (no dynamics, no servos: it is not a second firmware). `FakeTransport` is a pyserial
look-alike over it (the loopback of the unit tests); `PtyServer` serves it behind a
pseudo-terminal for the CLI tests, as `aha sim` serves the real firmware.

Tick time is simulated: a tick advances the board by tick_period_us while the transport
runs ticks every `tick_s` of real time (1 ms), so board seconds pass 15 times faster.
"""

from __future__ import annotations

import math
import select
import threading
import time
from dataclasses import dataclass

import pytest
import serial
from aharobot.protocol import Frame, FrameDecoder, Message, Rejection, default_codec, encode_frame
from aharobot.protocol import messages as m
from aharobot.sil.inprocess_port import InProcessPort
from aharobot.sil.serve import PtyEndpoint

CODEC = default_codec()
E = m.ErrorCode
TICK_US = 15_000


def joint_config(index: int, servo_ids: tuple[int, ...], kind: str = "revolute") -> Message:
    prismatic = kind == "prismatic"
    return m.JointConfig(
        joint=index,
        mode=m.JointMode.STEPPER if prismatic else m.JointMode.PWM_PID,
        motors=[
            m.MotorConfig(
                servo_id=sid,
                mount=m.Sign.POSITIVE if k % 2 == 0 else m.Sign.NEGATIVE,
                bias=m.Sign.POSITIVE if k % 2 == 0 else m.Sign.NEGATIVE,
                offset=0.0,
            )
            for k, sid in enumerate(servo_ids)
        ],
        ratio=1.0,
        q_min=0.0 if prismatic else -math.pi / 2,
        q_max=1.2 if prismatic else math.pi / 2,
        kp=1955.0,
        ki=0.0,
        kd=0.0,
        i_max=200,
        u_b=150,
        u_s=60,
        dither_period=2,
        dither_enable=True,
        counter_drive_enable=len(servo_ids) > 1,
        v_r=0.3 if prismatic else 2.0,
        a_r=0.1 if prismatic else 8.0,
        u_max=800,
    )


@dataclass
class FakeJoint:
    name: str
    kind: str
    servo_ids: tuple[int, ...]
    config: Message
    q: float = 0.0
    q_r: float = 0.0
    torque: bool = False
    fault: int = 0


ARM_JOINTS = (("shoulder", (4, 5)), ("elbow", (8, 9)), ("gripper", (15,)))


class FakeBoard:
    """Answers the host like a board does; see the module doc. Thread-safe."""

    def __init__(
        self,
        *,
        name: str = "left_arm",
        role: m.BoardRole = m.BoardRole.ARM,
        joints: tuple[tuple[str, tuple[int, ...]], ...] = ARM_JOINTS,
        schema_hash: int | None = None,
        boot_id: int = 0x1234_5678,
        lift_axes: int = 0,
    ):
        self.name = name
        self.role = role
        self.schema_hash = CODEC.schema.hash if schema_hash is None else schema_hash
        self.boot_id = boot_id
        kind = "prismatic" if role == m.BoardRole.LIFT else "revolute"
        self.joints = [
            FakeJoint(n, kind, ids, joint_config(i, ids, kind)) for i, (n, ids) in enumerate(joints)
        ]
        self.lift = [{"state": m.LiftState.UNHOMED, "ticks": 0} for _ in range(lift_axes)]
        self.decoder = FrameDecoder(CODEC, receiver="board")
        self.lock = threading.RLock()
        self.received: list[Message] = []
        self.drop_replies = 0  # the next n replies are lost
        self.ignore = False  # a dead board: reads everything, answers nothing
        self.refuse: dict[str, str] = {}  # message name -> error code name
        self.info_on_boot = False  # send INFO unprompted after reboot()
        self.homing_ticks = 20
        self.overruns = 0
        self.pong_boot_id = True  # False: a firmware from before PONG.boot_id (sends 0)
        self.config_defaulted = False  # the status bit of a board running role defaults
        self._reset_state()

    def _reset_state(self) -> None:
        self.seq = 0
        self.tick_count = 0
        self.divider = 0
        self.health_period_ms = 0
        self.health_due_us = 0
        self.estop = False
        self.saved = [j.config for j in self.joints]
        for joint in self.joints:
            joint.torque, joint.fault, joint.q_r = False, 0, joint.q

    # -- what the host sends ----------------------------------------------------------------
    def receive(self, data: bytes) -> bytes:
        out = bytearray()
        with self.lock:
            for event in self.decoder.feed(data):
                if isinstance(event, Frame):
                    self.received.append(event.message)
                if self.ignore:
                    continue
                if isinstance(event, Rejection):
                    out += self._error(
                        event.seq, event.msg_id, event.code, event.field, event.index
                    )
                else:
                    out += self._handle(event)
        return bytes(out)

    def _frame(self, message: Message) -> bytes:
        frame = encode_frame(message, self.seq)
        self.seq = (self.seq + 1) & 0xFFFF
        return frame

    def _reply(self, message: Message) -> bytes:
        if self.drop_replies > 0:
            self.drop_replies -= 1
            return b""
        return self._frame(message)

    def _error(self, seq, msg_id, code, field=None, index=None) -> bytes:
        return self._reply(
            m.Error(
                ref_seq=0xFFFF if seq is None else seq,
                ref_id=0xFF if msg_id is None else msg_id,
                code=code,
                field=0xFF if field is None else field,
                index=0xFF if index is None else index,
            )
        )

    def _ack(self, frame: Frame) -> bytes:
        return self._reply(m.Ack(ref_seq=frame.seq, ref_id=frame.msg_id))

    def _handle(self, frame: Frame) -> bytes:
        msg, name = frame.message, frame.message.NAME
        refuse = lambda code, field=None: self._error(frame.seq, frame.msg_id, code, field)  # noqa: E731
        if name in self.refuse:
            return refuse(E[self.refuse[name].upper()])
        if name == "hello":
            return self._reply(self.info())
        if name == "ping":
            return self._reply(
                m.Pong(
                    ref_seq=frame.seq,
                    token=msg.token,
                    board_time_us=self.time_us,
                    tick=self.tick_count,
                    boot_id=self.boot_id if self.pong_boot_id else 0,
                )
            )
        if name == "joint_targets":
            if self.estop:
                return refuse(E.ESTOP_ACTIVE)
            for index, target in enumerate(msg.targets):
                if target.joint >= len(self.joints):
                    return self._error(frame.seq, frame.msg_id, E.BAD_JOINT, 1, index)
                if not self.joints[target.joint].torque:
                    return self._error(frame.seq, frame.msg_id, E.TORQUE_OFF, 1, index)
            for target in msg.targets:
                joint = self.joints[target.joint]
                joint.q_r = min(max(target.q_r, joint.config.q_min), joint.config.q_max)
            return b""  # a stream: errors only
        if name in ("set_torque", "clear_fault"):
            selected = [j for i, j in enumerate(self.joints) if msg.joint_mask & (1 << i)]
            if msg.joint_mask != 0xFF and len(selected) != bin(msg.joint_mask).count("1"):
                return refuse(E.BAD_JOINT, 0)
            if name == "clear_fault":
                self.estop = False
                for joint in selected:
                    joint.fault = 0
            elif msg.enable and self.estop:
                return refuse(E.ESTOP_ACTIVE)
            else:
                for joint in selected:
                    joint.torque = msg.enable
                    joint.q_r = joint.q
            return self._ack(frame)
        if name == "estop":
            self.estop = True
            for joint in self.joints:
                joint.torque = False
            return self._ack(frame)
        if name == "set_telemetry":
            self.divider, self.health_period_ms = msg.divider, msg.health_period_ms
            self.health_due_us = self.time_us
            return self._ack(frame)
        if name == "get_joint_config":
            if msg.joint >= len(self.joints):
                return refuse(E.BAD_JOINT, 0)
            return self._reply(self.joints[msg.joint].config)
        if name == "joint_config":
            if msg.joint >= len(self.joints):
                return refuse(E.BAD_JOINT, 0)
            self.joints[msg.joint].config = msg
            return self._ack(frame)
        if name == "save_config":
            self.saved = [j.config for j in self.joints]
            return self._ack(frame)
        if name == "restore_defaults":
            for i, joint in enumerate(self.joints):
                joint.config = joint_config(i, joint.servo_ids, joint.kind)
            return self._ack(frame)
        if name == "get_link_stats":
            return self._reply(self.link_stats())
        if name in ("lift_home", "get_lift_status"):
            if not self.lift:
                return refuse(E.NOT_SUPPORTED)
            if name == "get_lift_status":
                return self._reply(self.lift_status())
            for axis, state in enumerate(self.lift):
                if msg.axis_mask & (1 << axis):
                    state["state"], state["ticks"] = m.LiftState.HOMING, 0
            return self._ack(frame) + self._frame(self.lift_status())
        return refuse(E.NOT_SUPPORTED)

    def link_stats(self) -> Message:
        """Its decoder's counters; every servo answers every request."""
        servos = [
            m.ServoBusStats(servo_id=sid, requests=self.tick_count, timeouts=0,
                            checksum_errors=0, malformed=0, error_replies=0, error_bits=0)
            for joint in self.joints for sid in joint.servo_ids
        ]  # fmt: skip
        return m.LinkStats(
            **self.decoder.counters.as_dict(), seq_gaps=0, commands_refused=0,
            frames_sent=self.seq, frames_dropped=0, watchdog_trips=0, servos=servos,
        )  # fmt: skip

    # -- what the board sends on its own ----------------------------------------------------------
    def info(self) -> Message:
        return m.Info(
            protocol_version=CODEC.schema.version,
            schema_hash=self.schema_hash,
            firmware_version="fake-1.0",
            role=self.role,
            board_name=self.name,
            boot_id=self.boot_id,
            tick_period_us=TICK_US,
            servo_count=sum(len(j.servo_ids) for j in self.joints),
            joints=[
                m.JointInfo(
                    name=j.name,
                    kind=m.JointKind.PRISMATIC if j.kind == "prismatic" else m.JointKind.REVOLUTE,
                    motor_count=len(j.servo_ids),
                )
                for j in self.joints
            ],
        )

    def lift_status(self) -> Message:
        return m.LiftStatus(
            axes=[
                m.LiftAxis(
                    axis=i,
                    state=s["state"],
                    position=0.0,
                    switch_active=s["state"] == m.LiftState.HOMED,
                )
                for i, s in enumerate(self.lift)
            ]
        )

    @property
    def time_us(self) -> int:
        return (self.tick_count * TICK_US) & 0xFFFF_FFFF

    def tick(self) -> bytes:
        """One control tick: setpoints move toward targets; telemetry when due."""
        out = bytearray()
        with self.lock:
            self.tick_count += 1
            dt = TICK_US * 1e-6
            for joint in self.joints:
                if joint.torque:
                    step = joint.config.v_r * dt
                    joint.q += max(-step, min(step, joint.q_r - joint.q))
            for state in self.lift:
                if state["state"] == m.LiftState.HOMING:
                    state["ticks"] += 1
                    if state["ticks"] >= self.homing_ticks:
                        state["state"] = m.LiftState.HOMED
                        out += self._frame(self.lift_status())
            if self.ignore:
                return b""
            if self.divider and self.tick_count % self.divider == 0:
                out += self._frame(self.telemetry())
            if self.health_period_ms and self.time_us >= self.health_due_us:
                self.health_due_us = self.time_us + self.health_period_ms * 1000
                out += self._frame(self.health())
        return bytes(out)

    def telemetry(self) -> Message:
        joints, motors = [], []
        for joint in self.joints:
            status = m.JointStatus.HOMED
            if joint.torque:
                status |= m.JointStatus.TORQUE_ON
            if joint.q != joint.q_r:
                status |= m.JointStatus.MOVING
            else:
                status |= m.JointStatus.AT_TARGET
            pwm = round(max(-800, min(800, 1955.0 * (joint.q_r - joint.q)))) if joint.torque else 0
            joints.append(
                m.JointTelemetry(
                    q=joint.q,
                    q_s=joint.q,
                    v_s=0.0,
                    q_r=joint.q_r,
                    u_o=float(pwm),
                    status=status,
                    fault=m.JointFault(joint.fault),
                )
            )
            motors += [
                m.MotorPwm(pwm=pwm if k % 2 == 0 else -pwm) for k in range(len(joint.servo_ids))
            ]
        status = m.BoardStatus(0)
        if self.estop:
            status |= m.BoardStatus.ESTOP
        if any(j.fault for j in self.joints):
            status |= m.BoardStatus.FAULT
        if any(j.torque for j in self.joints):
            status |= m.BoardStatus.TORQUE
        if self.config_defaulted:
            status |= m.BoardStatus.CONFIG_DEFAULTED
        return m.Telemetry(
            tick=self.tick_count,
            time_us=self.time_us,
            status=status,
            joints=joints,
            motors=motors,
            tick_time_us=1840,
            bus_time_us=1700,
            overruns=self.overruns,
        )

    def health(self) -> Message:
        return m.ServoHealth(
            servos=[
                m.ServoState(
                    servo_id=sid,
                    temperature=31.0 + k,
                    voltage=12.1 - 0.1 * k,
                    load=0,
                    error=m.ServoError(0),
                    comm_errors=0,
                )
                for k, sid in enumerate(s for j in self.joints for s in j.servo_ids)
            ]
        )

    def reboot(self, boot_id: int | None = None) -> bytes:
        """A reset: new boot id, tick 0, torque and telemetry off."""
        with self.lock:
            self.boot_id = (self.boot_id + 1) & 0xFFFF_FFFF if boot_id is None else boot_id
            self.decoder.reset()
            self._reset_state()
            return self._frame(self.info()) if self.info_on_boot else b""


class FakeTransport(InProcessPort):
    """pyserial look-alike in front of a FakeBoard (read/write/in_waiting/timeout/close).

    With `tick_s` a thread runs board ticks every tick_s seconds of real time; without it
    the test calls `tick(n)`. `unplug()` makes reads and writes fail as pyserial does.
    """

    def __init__(self, board: FakeBoard, tick_s: float | None = 0.001):
        super().__init__("fake://board")
        self.board = board
        self.written = bytearray()
        self._unplugged = False
        self._ticker: threading.Thread | None = None
        if tick_s is not None:
            self._ticker = threading.Thread(target=self._run, args=(tick_s,), daemon=True)
            self._ticker.start()

    def _run(self, tick_s: float) -> None:
        while not self._closed and not self._unplugged:
            self.tick()
            time.sleep(tick_s)

    def tick(self, n: int = 1) -> None:
        for _ in range(n):
            self.feed(self.board.tick())

    def _check(self) -> None:
        if self._unplugged:
            raise serial.SerialException("device reports readiness to read but returned no data")
        super()._check()

    def write(self, data: bytes) -> int:
        self._check()
        self.written += data
        self.feed(self.board.receive(data))
        return len(data)

    def unplug(self) -> None:
        with self._cond:
            self._unplugged = True
            self._cond.notify_all()


class PtyServer:
    """Serves a FakeBoard behind a pseudo-terminal; `path` is the port for `aha --port`."""

    def __init__(self, board: FakeBoard, tick_s: float = 0.001):
        self.board = board
        self.pty = PtyEndpoint.open()  # the same pty plumbing as `aha sim`
        self.path = self.pty.path
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(tick_s,), daemon=True)
        self._thread.start()

    def _run(self, tick_s: float) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.pty.master_fd], [], [], tick_s)
            if ready:
                self.pty.write(self.board.receive(self.pty.read()))
            if time.monotonic() >= next_tick:
                next_tick += tick_s
                self.pty.write(self.board.tick())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.pty.close()

    def __enter__(self) -> PtyServer:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


# -- the fake itself ---------------------------------------------------------------------------
def test_fake_board_answers_hello_with_a_valid_info() -> None:
    board = FakeBoard()
    decoder = FrameDecoder(CODEC, receiver="host")
    reply = board.receive(encode_frame(m.Hello(protocol_version=1, schema_hash=0), 0))
    (frame,) = decoder.feed(reply)
    assert isinstance(frame, Frame) and frame.message.NAME == "info"
    assert [j.name for j in frame.message.joints] == ["shoulder", "elbow", "gripper"]


def test_fake_board_moves_a_joint_toward_its_target_at_v_r() -> None:
    board = FakeBoard()
    board.receive(encode_frame(m.SetTorque(joint_mask=0xFF, enable=True), 0))
    board.receive(encode_frame(m.JointTargets(targets=[m.JointTarget(joint=1, q_r=0.3)]), 1))
    for _ in range(5):
        board.tick()
    assert board.joints[1].q == pytest.approx(5 * 2.0 * TICK_US * 1e-6, abs=1e-9)


def sent(board: FakeBoard, name: str) -> list[Message]:
    """The messages of one kind the host sent to the fake board."""
    return [msg for msg in board.received if name == msg.NAME]
