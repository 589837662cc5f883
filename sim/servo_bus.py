"""A virtual Feetech STS3215 bus: byte-exact packets, control tables, timing and faults.

`ServoBus.transact(request)` takes the bytes a bus master (the firmware) puts on the
half-duplex line and returns the bytes the servos would put back. Every servo parses the
stream as a servo does: it hunts for FF FF, drops frames with a bad checksum, a bad length
or an unknown instruction without a word, and ignores frames for other IDs. Broadcast
(ID 0xFE) instructions get no reply, except SYNC_READ, answered in the order of its IDs.

Servo behaviour modelled from the control table:
- mode 33 (written only with torque off and EEPROM unlocked): 2 = open-loop PWM from
  register 44 (bit-10 sign) drives the plant; 0 = the servo's own position loop on goal
  42 with P/D (21/22), dead zone (26/27) and minimum start-up PWM (24); 1 and 3 are not
  modelled and leave the motor coasting;
- torque enable 40 (0 coasts the motor; 128 makes the present position read 2048 by
  setting the offset 31), torque limit 48 and max torque 16 cap the duty;
- lock 55: EEPROM (addresses < 40) writes are ignored while it is 1 (power-up value);
- status return level 8: 0 answers only PING and READ;
- present position/speed/load/voltage/temperature/status/moving/current from the plant
  (load = applied duty, as the STS reports it);
- protections: overload (duty above register 36 % for register 35 x 10 ms) latches the
  overload bit and caps the duty at register 34 % until torque enable is written again;
  overheat (above register 13) sets its bit and, if register 19 says so, releases torque;
  a supply outside registers 15..14 sets the voltage bit.
Ignored writes are acknowledged normally: an STS status byte has no instruction-error bit.

Timing: each byte costs `bits_per_byte / baud` on the wire; each reply starts a servo
reply latency (plus 2 us x return-delay register 7, plus any injected delay) after the
request or the previous reply ends. `last_transaction` has the timeline of the last call
and `bus_time_us` the running total, so a firmware tick can be charged for its traffic.

`mirror` (`bus_mirror.BusMirror`) publishes, as numpy arrays, what a compiled harness
needs to answer the firmware's per-tick sensor SYNC_READ and PWM SYNC_WRITE exactly as
`transact` would; the bus keeps it up to date whatever path changes its state.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import control_table as ct
from . import feetech as ft
from .bus_mirror import NOBODY, PYTHON, BusMirror
from .dynamics import K_SUPPLY, S_DUTY, S_MEAN_CURRENT, S_TEMPERATURE, njit, sense
from .plant import BoardPlant, Readout

_PRESENT_SIZE = ct.PRESENT_END - ct.PRESENT_FIRST


class ReplyTiming(NamedTuple):
    servo_id: int
    start_us: float  # from the start of the transaction
    end_us: float


class Transaction:
    """Timeline of one `transact` call, times in us from its start."""

    __slots__ = ("_timeline", "duration_us", "reply_bytes", "request_bytes")

    def __init__(
        self,
        request_bytes: int,
        reply_bytes: int,
        duration_us: float,
        timeline: list[tuple[int, float, float]],
    ) -> None:
        self.request_bytes = request_bytes
        self.reply_bytes = reply_bytes
        self.duration_us = duration_us  # wire busy time, replies and waited-out timeouts included
        self._timeline = timeline

    @property
    def replies(self) -> tuple[ReplyTiming, ...]:
        return tuple(ReplyTiming(*t) for t in self._timeline)

    def __repr__(self) -> str:
        return (
            f"Transaction({self.request_bytes} B out, {self.reply_bytes} B back, "
            f"{self.duration_us:.1f} us, replies={self.replies})"
        )


@dataclass
class ServoFaults:
    """Injected misbehaviour of one servo (see `FaultInjector`)."""

    drop_count: int = 0  # drop this many of the next replies
    drop_probability: float = 0.0
    corrupt_count: int = 0  # corrupt the checksum of this many of the next replies
    corrupt_probability: float = 0.0
    extra_delay_us: float = 0.0
    error_bits: int = 0  # OR-ed into every status byte and register 65
    disconnected: bool = False


@dataclass(eq=False)
class _Servo:
    index: int  # in the plant
    wiring_id: int  # the plant's name for it (its ID at power-up)
    table: bytearray
    faults: ServoFaults = field(default_factory=ServoFaults)
    pending: tuple[int, bytes] | None = None  # REG_WRITE waiting for ACTION
    overload_latched: bool = False
    overheated: bool = False
    hears: bool = True  # connected and at the bus baud rate
    pwm_direct: bool = False  # mode 2, torque on: a PWM write goes straight to the plant
    present_step: int = -1  # plant step whose values registers 56..70 hold
    delay_us: float = 0.0  # reply latency + return delay + injected delay
    error_bits: int = 0  # status error byte, kept up to date by the bus
    has_offset: bool = False  # position offset register 31 non-zero
    saved: bytearray = field(default_factory=bytearray)  # EEPROM (and factory) kept at power-off
    overcurrent_latched: bool = False
    # Goal profile (modes 0, 1 and 3), raw counts: where the loop's goal is now, how fast
    # it moves, and where it is heading.
    setpoint: float = 0.0
    profile_speed: float = 0.0
    target: float = 0.0


class FaultInjector:
    """Make servos misbehave: lost, corrupt or late replies, error bits, disappearing.

    Servos are named by their wiring ID (their ID at power-up).
    """

    def __init__(self, bus: ServoBus, seed: int) -> None:
        self._bus = bus
        self.rng = random.Random(seed)

    def _servo(self, servo_id: int) -> _Servo:
        return self._bus._servo_by_wiring_id(servo_id)

    def drop_replies(self, servo_id: int, count: int = 0, probability: float = 0.0) -> None:
        """Lose the next `count` replies, and/or each reply with `probability`."""
        f = self._servo(servo_id).faults
        f.drop_count, f.drop_probability = count, probability
        self._bus._faults_changed()

    def corrupt_replies(self, servo_id: int, count: int = 0, probability: float = 0.0) -> None:
        """Send the next `count` replies (and/or each with `probability`) with a wrong checksum."""
        f = self._servo(servo_id).faults
        f.corrupt_count, f.corrupt_probability = count, probability
        self._bus._faults_changed()

    def delay_replies(self, servo_id: int, extra_us: float) -> None:
        """Answer `extra_us` later than normal (a late reply)."""
        self._servo(servo_id).faults.extra_delay_us = extra_us
        self._bus._faults_changed()

    def set_error_bits(self, servo_id: int, bits: int) -> None:
        """Force status error bits, e.g. `feetech.ERR_OVERHEAT | feetech.ERR_VOLTAGE`."""
        self._servo(servo_id).faults.error_bits = bits
        self._bus._faults_changed()

    def disconnect(self, servo_id: int, *, power_lost: bool = True) -> None:
        """The servo disappears from the bus; with `power_lost` its motor also stops driving."""
        servo = self._servo(servo_id)
        servo.faults.disconnected = True
        if power_lost:
            self._bus.plant.release(servo.wiring_id)
        self._bus._faults_changed()

    def reconnect(self, servo_id: int) -> None:
        servo = self._servo(servo_id)
        servo.faults.disconnected = False
        self._bus._faults_changed()
        self._bus._apply_drive(servo)

    def clear(self) -> None:
        for servo in self._bus._servos:
            was_disconnected = servo.faults.disconnected
            servo.faults = ServoFaults()
            if was_disconnected:
                self._bus._apply_drive(servo)
        self._bus._faults_changed()


class ServoBus:
    """The servos of a `BoardPlant` on one half-duplex bus."""

    def __init__(
        self,
        plant: BoardPlant,
        *,
        baud: int | None = None,
        fault_seed: int = 0,
        ids: Mapping[int, int] | None = None,
    ) -> None:
        """`ids` maps wiring IDs to the IDs the servos have at power-up (e.g. all 1, as
        servos come from the factory); by default each servo has its wiring ID."""
        self.plant = plant
        bus_params = plant.params.bus
        self._baud = baud if baud is not None else bus_params.baud
        self.reply_latency_us = bus_params.reply_latency_us
        self._bits_per_byte = bus_params.bits_per_byte
        ids = ids or {}
        self._servos = [
            _Servo(i, sid, ct.default_table(ids.get(sid, sid)))
            for i, sid in enumerate(plant.servo_ids)
        ]
        for servo in self._servos:
            servo.saved = bytearray(servo.table)
        self.mirror = BusMirror(len(self._servos), _PRESENT_SIZE)
        self.mirror.byte_us[0] = self.byte_time_us
        self._by_id: dict[int, _Servo] = {}  # the hearing servo of each ID
        self._shared_ids: dict[int, list[_Servo]] = {}  # IDs that several hearing servos have
        self._profiled: list[_Servo] = []  # servos whose goal moves along a speed profile
        self.faults = FaultInjector(self, fault_seed)
        self._any_fault = False
        self._last_transaction = Transaction(0, 0, 0.0, [])
        self._fast_seen = 0  # mirror.fast_serial when _last_transaction was current
        self._volts_tenths = -1
        self._supply_seen = math.nan  # mirror.supply_seen, as a Python float
        n = len(self._servos)
        self._present_step = -1
        self._present_block = b""
        self._present_rows = np.zeros((n, _PRESENT_SIZE), dtype=np.uint8)
        encoder = plant.params.encoder
        self._noise_free = not encoder.noise_counts > 0.0
        self._moving_threshold = float(encoder.moving_threshold_counts_per_s)
        # noise (none), position, speed and moving: the sensing kernel's work arrays
        self._sensed = (
            np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.bool_),
        )  # fmt: skip
        mirror = self.mirror
        mirror.plant_version = plant.sensor_version_array
        mirror.consts, mirror.supply_index = plant.consts, K_SUPPLY
        mirror.duty = plant.duty_command
        mirror.tables = [servo.table for servo in self._servos]
        mirror.present_rows = self._present_rows
        # The protections' settings and timers, one column each, and their flags: two
        # arrays, so that the per-step scan is a call with few arguments (numba's dispatch
        # costs per argument); the names are views of their columns.
        self._limits = np.zeros((n, 7))
        self._flags = np.zeros((n, 3), dtype=np.bool_)
        (
            self._overload_fraction,  # register 36 as a duty fraction
            self._protection_time_s,  # register 35
            self._overload_time_s,
            self._max_temperature_C,
            self._overcurrent_A,  # register 28 in A, inf while its protection is off
            self._overcurrent_time_s,  # register 38
            self._overcurrent_timer_s,
        ) = self._limits.T
        self._overload_latched, self._overheated, self._overcurrent_latched = self._flags.T
        self._sample_supply()
        for servo in self._servos:
            self._servo_settings_changed(servo)
            self._set_goal_to_present(servo)
        self._reindex()

    # Public helpers ------------------------------------------------------------------------

    @property
    def baud(self) -> int:
        return self._baud

    @baud.setter
    def baud(self, baud: int) -> None:
        """The master's baud rate; servos set to another rate (register 6) stop hearing it."""
        self._baud = baud
        self.mirror.byte_us[0] = self.byte_time_us
        for servo in self._servos:
            self._servo_settings_changed(servo)
        self._reindex()

    @property
    def byte_time_us(self) -> float:
        return self._bits_per_byte * 1e6 / self._baud

    @property
    def bus_time_us(self) -> float:
        """Running total of bus time (also of the transactions a fast path answered)."""
        return float(self.mirror.bus_time_us[0])

    @property
    def last_transaction(self) -> Transaction:
        """Timeline of the last transaction, here or on the fast path."""
        serial = int(self.mirror.fast_serial[0])
        if serial != self._fast_seen:
            self._fast_seen = serial
            self._last_transaction = Transaction(*self.mirror.last_transaction())
        return self._last_transaction

    def table(self, servo_id: int) -> bytes:
        """A copy of the control table of the servo wired as `servo_id`, present values fresh."""
        servo = self._servo_by_wiring_id(servo_id)
        self._sample_supply()
        self._refresh_present(servo)
        return bytes(servo.table)

    def refresh_present_block(self) -> None:
        """Encode the present values of every servo for this plant state (what a sensor
        SYNC_READ does first when the plant has moved); `mirror.present_rows` holds them."""
        if self._present_step != self.plant.sensor_version:
            self._encode_present()

    def reply_delay_us(self, servo_id: int) -> float:
        """Time from the end of a request to the first byte of this servo's (current ID) reply."""
        servo = self._by_id.get(servo_id)
        return servo.delay_us if servo is not None else self.reply_latency_us

    def wire_time_us(self, request: bytes, reply: bytes) -> float:
        """Bus time of `request` and its `reply`: bytes on the wire plus each reply's delay."""
        delays = sum(self.reply_delay_us(p.servo_id) for p in ft.iter_packets(reply))
        return (len(request) + len(reply)) * self.byte_time_us + delays

    def after_step(self, dt_s: float) -> None:
        """Run the servos' protections on the new plant state; call after each plant step."""
        plant = self.plant
        self._sample_supply()
        changed = _scan_packed_protections(plant.servo_state, self._limits, self._flags, dt_s)
        if changed:
            for servo in self._servos:
                i = servo.index
                flags = (
                    bool(self._overload_latched[i]),
                    bool(self._overheated[i]),
                    bool(self._overcurrent_latched[i]),
                )
                if flags != (servo.overload_latched, servo.overheated, servo.overcurrent_latched):
                    servo.overload_latched, servo.overheated, servo.overcurrent_latched = flags
                    self._update_error_bits(servo)
                    self._apply_drive(servo)
        if self._profiled:
            for servo in tuple(self._profiled):
                self._advance_profile(servo, dt_s)

    def power_cycle(self, servo_id: int | None = None) -> None:
        """Switch a servo (wiring ID; all when None) off and on: SRAM back to its defaults,
        EEPROM to what was written while unlocked, protections and faults cleared."""
        servos = self._servos if servo_id is None else [self._servo_by_wiring_id(servo_id)]
        for servo in servos:
            table = ct.default_table(servo.saved[ct.ID])
            table[: ct.EEPROM_END] = servo.saved[: ct.EEPROM_END]
            table[ct.FACTORY_FIRST :] = servo.saved[ct.FACTORY_FIRST :]
            servo.table[:] = table
            servo.pending = None
            i = servo.index
            servo.overload_latched = servo.overcurrent_latched = False
            self._overload_latched[i] = self._overcurrent_latched[i] = False
            self._overload_time_s[i] = self._overcurrent_timer_s[i] = 0.0
            servo.present_step = -1
            self._servo_settings_changed(servo)
            self._set_goal_to_present(servo)
            self._apply_drive(servo)
        self._reindex()

    # Transactions ------------------------------------------------------------------------------

    def transact(self, request: bytes | bytearray, reply_timeout_us: float | None = None) -> bytes:
        """Put `request` on the bus; the servos' reply bytes, in the order they would arrive.

        Several packets in one request are handled in turn, each followed by its replies.
        With `reply_timeout_us`, a reply ending later than that after its request is lost
        (the master stopped listening) and the wait is charged to the bus time, as is the
        wait for an addressed reply that never comes.
        """
        byte_us = self.byte_time_us
        self._sample_supply()
        out = bytearray()
        timeline: list[tuple[int, float, float]] = []
        now = 0.0
        consumed = 0
        for packet in ft.iter_packets(request):
            now += (packet.end - consumed) * byte_us
            consumed = packet.end
            request_end = now
            expected, replies = self._execute(packet)
            received = 0
            for servo, frame in replies:
                start = now + servo.delay_us
                end = start + len(frame) * byte_us
                if reply_timeout_us is not None and end - request_end > reply_timeout_us:
                    break
                out += frame
                timeline.append((frame[2], start, end))
                received += 1
                now = end
            if reply_timeout_us is not None and received < expected:
                now = max(now, request_end + reply_timeout_us)
        now += (len(request) - consumed) * byte_us
        self._last_transaction = Transaction(len(request), len(out), now, timeline)
        self._fast_seen = int(self.mirror.fast_serial[0])
        self.mirror.bus_time_us[0] += now
        return bytes(out)

    def _listening(self, servo_id: int) -> _Servo | None:
        servo = self._by_id.get(servo_id)
        return servo if servo is not None and servo.hears else None

    def _execute(self, packet: ft.Packet) -> tuple[int, list[tuple[_Servo, bytes]]]:
        """Apply one well-formed instruction; (number of replies expected, replies)."""
        instruction, params = packet.code, packet.params
        if packet.servo_id in self._shared_ids:
            return self._execute_shared(packet)
        if packet.servo_id == ft.BROADCAST_ID:
            if instruction == ft.PING and not params:
                return self._broadcast_ping()
            if instruction == ft.SYNC_READ:
                return self._sync_read(params)
            if instruction == ft.SYNC_WRITE:
                self._sync_write(params)
            elif instruction in (ft.WRITE, ft.REG_WRITE) and len(params) >= 2:
                for servo in self._servos:
                    if servo.hears:
                        self._write_instruction(servo, instruction, params)
            elif instruction == ft.ACTION and not params:
                for servo in self._servos:
                    if servo.hears:
                        self._action(servo)
            return 0, []
        return self._execute_single(packet)

    def _execute_single(self, packet: ft.Packet) -> tuple[int, list[tuple[_Servo, bytes]]]:
        instruction, params = packet.code, packet.params
        servo = self._listening(packet.servo_id)
        if instruction == ft.PING:
            if params:
                return 0, []
            return 1, self._reply(servo, b"", always=True)
        if instruction == ft.READ:
            if len(params) != 2:
                return 0, []
            data = self._read(servo, params[0], params[1]) if servo is not None else None
            return 1, ([] if data is None else self._reply(servo, data, always=True))
        if instruction in (ft.WRITE, ft.REG_WRITE, ft.ACTION):
            malformed = bool(params) if instruction == ft.ACTION else len(params) < 2
            if malformed:
                return 0, []
            if servo is None:
                return 1, []  # the master waits for an acknowledgement that never comes
            if instruction == ft.ACTION:
                self._action(servo)
            else:
                self._write_instruction(servo, instruction, params)
            acknowledged = servo.table[ct.STATUS_RETURN_LEVEL] != 0
            # The acknowledgement carries the ID the instruction was sent to, also when
            # it changed that ID (so a bus master sees the reply it waits for).
            return int(acknowledged), self._reply(servo, b"", reply_id=packet.servo_id)
        return 0, []  # unknown instruction, or a sync instruction not sent to broadcast

    def _broadcast_ping(self) -> tuple[int, list[tuple[_Servo, bytes]]]:
        """Every hearing servo answers a broadcast PING, in ID order; servos sharing an ID
        answer together and their replies collide."""
        replies: list[tuple[_Servo, bytes]] = []
        for servo_id in sorted(self._by_id):
            group = self._shared_ids.get(servo_id, [self._by_id[servo_id]])
            replies += _collide([r for s in group for r in self._reply(s, b"", always=True)])
        return len(replies), replies

    def _execute_shared(self, packet: ft.Packet) -> tuple[int, list[tuple[_Servo, bytes]]]:
        """An instruction for an ID that several servos have: each obeys, the replies collide."""
        expected, replies = 0, []
        for servo in self._shared_ids[packet.servo_id]:
            self._by_id[packet.servo_id] = servo
            n, servo_replies = self._execute_single(packet)
            expected, replies = max(expected, n), replies + servo_replies
        self._reindex()
        return expected, _collide(replies)

    def _reply(
        self,
        servo: _Servo | None,
        data: bytes,
        *,
        always: bool = False,
        reply_id: int | None = None,
    ) -> list[tuple[_Servo, bytes]]:
        if servo is None or (not always and servo.table[ct.STATUS_RETURN_LEVEL] == 0):
            return []
        servo_id = servo.table[ct.ID] if reply_id is None else reply_id
        error = servo.error_bits
        length = len(data) + 2
        frame = (
            b"\xff\xff"
            + bytes((servo_id, length, error))
            + data
            + bytes((~(servo_id + length + error + sum(data)) & 0xFF,))
        )
        if self._any_fault:
            f = servo.faults
            rng = self.faults.rng
            if f.drop_count > 0:
                f.drop_count -= 1
                if not f.drop_count:
                    self._publish_routes()
                return []
            if f.drop_probability and rng.random() < f.drop_probability:
                return []
            if f.corrupt_count > 0 or (
                f.corrupt_probability and rng.random() < f.corrupt_probability
            ):
                f.corrupt_count = max(0, f.corrupt_count - 1)
                if not f.corrupt_count:
                    self._publish_routes()
                frame = frame[:-1] + bytes(((frame[-1] + 1) & 0xFF,))
        return [(servo, frame)]

    def _sync_read(self, params: bytes) -> tuple[int, list[tuple[_Servo, bytes]]]:
        if len(params) < 3:
            return 0, []
        address, length = params[0], params[1]
        end = address + length
        expected = len(params) - 2
        if length == 0 or end > ct.TABLE_SIZE:
            return expected, []
        replies: list[tuple[_Servo, bytes]] = []
        by_id = self._by_id
        # The per-tick case (present position and friends, no faults) is built inline.
        sensor_block = (
            address >= ct.PRESENT_FIRST and end <= ct.REG_WRITE_FLAG and not self._any_fault
        )
        if sensor_block and self._present_step != self.plant.sensor_version:
            self._encode_present()
        block = self._present_block
        size = length + 2
        for servo_id in params[2:]:
            servo = by_id.get(servo_id)
            if servo is None or not servo.hears:
                continue
            if sensor_block and not servo.has_offset:
                start = servo.index * _PRESENT_SIZE - ct.PRESENT_FIRST
                data = block[start + address : start + end]
                error = servo.error_bits
                head = bytes((servo_id, size, error))
                replies.append(
                    (
                        servo,
                        b"\xff\xff"
                        + head
                        + data
                        + bytes((~(servo_id + size + error + sum(data)) & 0xFF,)),
                    )
                )
            else:
                data = self._read(servo, address, length)
                if data is not None:
                    replies += self._reply(servo, data, always=True)
        return expected, replies

    def _sync_write(self, params: bytes) -> None:
        if len(params) < 2:
            return
        address, length = params[0], params[1]
        block = length + 1
        if length == 0 or (len(params) - 2) % block:
            return  # malformed: a servo cannot find its block
        by_id = self._by_id
        pwm_goal = address == ct.GOAL_TIME and length == 2
        set_duty = self.plant.set_duty_at
        for k in range(2, len(params), block):
            servo = by_id.get(params[k])
            if servo is None or not servo.hears:
                continue
            if pwm_goal and servo.pwm_direct:  # the per-tick PWM write, inline
                lo, hi = params[k + 1], params[k + 2]
                table = servo.table
                table[ct.GOAL_TIME] = lo
                table[ct.GOAL_TIME + 1] = hi
                pwm = min(lo | ((hi & 0x03) << 8), 1000)
                set_duty(servo.index, -pwm * 0.001 if hi & 0x04 else pwm * 0.001)
            else:
                self._write(servo, address, params[k + 1 : k + block])

    # Register access ------------------------------------------------------------------------

    def _read(self, servo: _Servo, address: int, length: int) -> bytes | None:
        end = address + length
        if length == 0 or end > ct.TABLE_SIZE:
            return None
        if end > ct.PRESENT_FIRST and address < ct.PRESENT_END:
            if address >= ct.PRESENT_FIRST and end <= ct.REG_WRITE_FLAG and not servo.has_offset:
                # Position/speed/load/voltage/temperature straight from this step's sensor block.
                if self._present_step != self.plant.sensor_version:
                    self._encode_present()
                start = servo.index * _PRESENT_SIZE - ct.PRESENT_FIRST
                return self._present_block[start + address : start + end]
            self._refresh_present(servo)
        return bytes(servo.table[address:end])

    def _write_instruction(self, servo: _Servo, instruction: int, params: bytes) -> None:
        if instruction == ft.WRITE:
            self._write(servo, params[0], params[1:])
        else:
            servo.pending = (params[0], bytes(params[1:]))
            servo.table[ct.REG_WRITE_FLAG] = 1

    def _action(self, servo: _Servo) -> None:
        if servo.pending is not None:
            address, data = servo.pending
            servo.pending = None
            servo.table[ct.REG_WRITE_FLAG] = 0
            self._write(servo, address, data)

    def _write(self, servo: _Servo, address: int, data: bytes) -> None:
        table = servo.table
        end = address + len(data)
        if end > ct.TABLE_SIZE:
            return
        if address == ct.GOAL_TIME and len(data) == 2:  # the PWM the firmware writes every tick
            table[ct.GOAL_TIME] = data[0]
            table[ct.GOAL_TIME + 1] = data[1]
            if servo.pwm_direct:
                raw = data[0] | (data[1] << 8)
                pwm = min(raw & 0x3FF, 1000)
                self.plant.set_duty_at(servo.index, -pwm * 0.001 if raw & 0x400 else pwm * 0.001)
            else:
                self._apply_drive(servo)
            return
        old_id = table[ct.ID]
        keep = table[ct.LOCK] == 0  # EEPROM writes apply either way; kept only when unlocked
        torque_on = table[ct.TORQUE_ENABLE] != 0
        touched_drive = False
        for offset, value in enumerate(data):
            a = address + offset
            if not ct.WRITABLE[a]:
                continue
            if a == ct.MODE and (torque_on or value > ct.MODE_STEP):
                continue
            if a == ct.ID and value > ft.MAX_ID:
                continue
            if a == ct.TORQUE_ENABLE:
                self._write_torque_enable(servo, value)
                touched_drive = True
                continue
            table[a] = value
            if keep and (a < ct.EEPROM_END or a >= ct.FACTORY_FIRST):
                servo.saved[a] = value
            touched_drive = touched_drive or a in ct.DRIVE_REGISTERS
        if (
            table[ct.MODE] == ct.MODE_STEP
            and address < ct.GOAL_POSITION + 2
            and end > ct.GOAL_POSITION
        ):
            # Step mode: the goal written is a move relative to the present goal.
            servo.target += ft.decode_sign_magnitude(ct.u16(table, ct.GOAL_POSITION), 15)
        if table[ct.ID] != old_id:
            self._reindex()
        if address < ct.EEPROM_END:
            self._servo_settings_changed(servo)
        if touched_drive:
            self._apply_drive(servo)

    def _write_torque_enable(self, servo: _Servo, value: int) -> None:
        if servo.overload_latched or servo.overcurrent_latched:
            servo.overload_latched = servo.overcurrent_latched = False
            self._overload_latched[servo.index] = self._overcurrent_latched[servo.index] = False
            self._update_error_bits(servo)
        self._overload_time_s[servo.index] = self._overcurrent_timer_s[servo.index] = 0.0
        if not servo.table[ct.TORQUE_ENABLE] and value in (ct.TORQUE_ON, ct.TORQUE_DAMPING):
            # A profile starts where the servo is.
            servo.setpoint = servo.target = self._raw_position(servo)
            servo.profile_speed = 0.0
        if value == ct.CALIBRATE_MIDDLE:
            raw = (self._present_position(servo) + self._offset(servo)) % ct.COUNTS_PER_TURN
            offset = raw - ct.MIDDLE_COUNTS
            servo.table[ct.POSITION_OFFSET : ct.POSITION_OFFSET + 2] = ft.encode_u16(
                ft.encode_sign_magnitude(offset, 11)
            )
            servo.has_offset = offset != 0
            servo.present_step = -1
            self._publish_routes()
        elif value in (ct.TORQUE_OFF, ct.TORQUE_ON, ct.TORQUE_DAMPING):
            servo.table[ct.TORQUE_ENABLE] = value

    def _offset(self, servo: _Servo) -> int:
        return ft.decode_sign_magnitude(ct.u16(servo.table, ct.POSITION_OFFSET), 11)

    def _raw_position(self, servo: _Servo) -> float:
        """Present position in the loop's frame (offset added back)."""
        return float(self._present_position(servo) + self._offset(servo))

    def _present_position(self, servo: _Servo) -> int:
        self._refresh_present(servo)
        return ct.u16(servo.table, ct.PRESENT_POSITION)

    def _set_goal_to_present(self, servo: _Servo) -> None:
        """At power-up the goal is where the servo is, so enabling torque in mode 0 holds it."""
        position = self._present_position(servo)
        servo.table[ct.GOAL_POSITION : ct.GOAL_POSITION + 2] = ft.encode_u16(position)
        servo.table[ct.PRESENT_GOAL : ct.PRESENT_GOAL + 2] = ft.encode_u16(position)
        servo.setpoint = servo.target = self._raw_position(servo)
        servo.profile_speed = 0.0

    def _apply_drive(self, servo: _Servo) -> None:
        """Tell the plant what this servo's motor does, from its control table."""
        was_direct = servo.pwm_direct
        servo.pwm_direct = False
        self._drive_servo(servo)
        if servo.pwm_direct != was_direct:
            self._publish_routes()

    def _drive_servo(self, servo: _Servo) -> None:
        table = servo.table
        plant = self.plant
        wid = servo.wiring_id
        if servo in self._profiled:
            self._profiled.remove(servo)
        if servo.faults.disconnected:
            return  # it keeps (or has lost, with power) whatever it was doing
        unload = (servo.overheated and table[ct.UNLOAD_CONDITIONS] & ft.ERR_OVERHEAT) or (
            servo.overcurrent_latched
        )
        torque = table[ct.TORQUE_ENABLE]
        if not torque or unload:
            plant.release(wid)
            return
        if torque == ct.TORQUE_DAMPING:
            plant.drive_pwm(wid, 0.0)  # the bridge shorts the motor: back-EMF brakes it
            return
        limit = min(ct.u16(table, ct.TORQUE_LIMIT), ct.u16(table, ct.MAX_TORQUE), 1000)
        if servo.overload_latched:
            limit = min(limit, 10 * table[ct.PROTECTIVE_TORQUE])
        plant.set_pwm_limit(wid, limit)
        mode = table[ct.MODE]
        if mode == ct.MODE_PWM:
            plant.drive_pwm(wid, ft.decode_sign_magnitude(ct.u16(table, ct.GOAL_TIME), 10))
            servo.pwm_direct = True
            return
        if mode == ct.MODE_POSITION:
            goal = ft.decode_sign_magnitude(ct.u16(table, ct.GOAL_POSITION), 15)
            low, high = ct.u16(table, ct.MIN_ANGLE), ct.u16(table, ct.MAX_ANGLE)
            if low or high:  # both 0 means multi-turn: no clamp
                goal = min(max(goal, low), high)
            servo.target = float(goal + self._offset(servo))
        elif mode not in (ct.MODE_SPEED, ct.MODE_STEP):
            plant.release(wid)
            return
        speed = ft.decode_sign_magnitude(ct.u16(table, ct.GOAL_SPEED), 15)
        if mode == ct.MODE_POSITION and not speed and not table[ct.ACCELERATION]:
            servo.setpoint = servo.target  # no profile: the goal jumps
            self._drive_to_setpoint(servo)
        else:
            self._profiled.append(servo)
            self._drive_to_setpoint(servo)

    def _drive_to_setpoint(self, servo: _Servo) -> None:
        table = servo.table
        loop = self.plant.params.position_loop
        self.plant.drive_position(
            servo.wiring_id,
            servo.setpoint,
            kp_pwm_per_count=table[ct.P_GAIN] * loop.pwm_per_count_per_p,
            kd_pwm_per_count_per_s=table[ct.D_GAIN] * loop.pwm_per_count_per_ms_per_d * 1e-3,
            dead_zone_counts=(table[ct.CW_DEAD_ZONE], table[ct.CCW_DEAD_ZONE]),
            min_pwm=table[ct.MIN_STARTUP],
        )
        goal = round(servo.setpoint - self._offset(servo)) % ct.COUNTS_PER_TURN
        table[ct.PRESENT_GOAL : ct.PRESENT_GOAL + 2] = ft.encode_u16(goal)

    def _advance_profile(self, servo: _Servo, dt_s: float) -> None:
        """Move the loop's goal along the speed profile of registers 41 and 46 for `dt_s`."""
        table = servo.table
        speed = ft.decode_sign_magnitude(ct.u16(table, ct.GOAL_SPEED), 15)
        acceleration = table[ct.ACCELERATION] * ct.ACCELERATION_UNIT or math.inf
        if table[ct.MODE] == ct.MODE_SPEED:
            wanted = float(max(-ct.FULL_SPEED_COUNTS_PER_S, min(speed, ct.FULL_SPEED_COUNTS_PER_S)))
        else:
            top = min(abs(speed), ct.FULL_SPEED_COUNTS_PER_S) or ct.FULL_SPEED_COUNTS_PER_S
            distance = servo.target - servo.setpoint
            wanted = math.copysign(
                min(top, math.sqrt(2.0 * acceleration * abs(distance))), distance
            )
        change = acceleration * dt_s
        v = servo.profile_speed
        v = wanted if abs(wanted - v) <= change else v + math.copysign(change, wanted - v)
        new = servo.setpoint + v * dt_s
        if (
            table[ct.MODE] != ct.MODE_SPEED
            and (new - servo.target) * (servo.setpoint - servo.target) <= 0
        ):
            new, v = servo.target, 0.0
            self._profiled.remove(servo)  # arrived: the goal stays put
        servo.setpoint, servo.profile_speed = new, v
        self._drive_to_setpoint(servo)

    # Present values ------------------------------------------------------------------------------

    def _update_error_bits(self, servo: _Servo) -> None:
        bits = servo.faults.error_bits
        if servo.overheated:
            bits |= ft.ERR_OVERHEAT
        if servo.overload_latched:
            bits |= ft.ERR_OVERLOAD
        if servo.overcurrent_latched:
            bits |= ft.ERR_OVERCURRENT
        table = servo.table
        if not table[ct.MIN_VOLTAGE] <= self._volts_tenths <= table[ct.MAX_VOLTAGE]:
            bits |= ft.ERR_VOLTAGE
        servo.error_bits = bits
        self.mirror.error_bits[servo.index] = bits
        table[ct.STATUS] = bits  # register 65 and the replies' error byte agree at once

    def _refresh_present(self, servo: _Servo) -> None:
        step = self.plant.sensor_version
        if servo.present_step == step:
            return
        if self._present_step != step:
            self._encode_present()
        start = servo.index * _PRESENT_SIZE
        table = servo.table
        flag = table[ct.REG_WRITE_FLAG]
        table[ct.PRESENT_FIRST : ct.PRESENT_END] = self._present_block[
            start : start + _PRESENT_SIZE
        ]
        table[ct.REG_WRITE_FLAG] = flag
        if table[ct.POSITION_OFFSET] or table[ct.POSITION_OFFSET + 1]:
            position = ct.u16(table, ct.PRESENT_POSITION) - self._offset(servo)
            position %= ct.COUNTS_PER_TURN
            table[ct.PRESENT_POSITION : ct.PRESENT_POSITION + 2] = ft.encode_u16(position)
        table[ct.STATUS] = servo.error_bits
        servo.present_step = step

    def _encode_present(self) -> None:
        plant = self.plant
        if self._noise_free:  # the readout is a pure function of the state: one kernel
            _sense_present_rows(
                plant.servo_state, plant.servo_cfg, plant.joint_of, plant.joint_state,
                plant.consts, *self._sensed,
                self._moving_threshold, self._volts_tenths, ct.CURRENT_UNIT_A, self._present_rows,
            )  # fmt: skip
        else:  # the readout draws the noise of this state: it must be the plant's
            self._encode_readout(plant.readout())
        self._present_block = self._present_rows.tobytes()
        self._present_step = plant.sensor_version
        self.mirror.present_version[0] = self._present_step

    def _encode_readout(self, r: Readout) -> None:
        _encode_present_rows(
            r.position_counts, r.speed_counts_per_s, r.duty, r.current_A, r.temperature_C, r.moving,
            self._volts_tenths, ct.CURRENT_UNIT_A, self._present_rows,
        )  # fmt: skip

    # Bookkeeping -------------------------------------------------------------------------------

    def _sample_supply(self) -> None:
        """Supply voltage in register units (0.1 V), read when the servos would measure it."""
        supply = float(self.plant.consts[K_SUPPLY])
        if supply != self._supply_seen:
            self._supply_seen = self.mirror.supply_seen[0] = supply
        volts = round(supply * 10.0)
        if volts != self._volts_tenths:
            self._volts_tenths = volts
            for servo in self._servos:
                self._update_error_bits(servo)
                servo.present_step = -1

    def _servo_by_wiring_id(self, servo_id: int) -> _Servo:
        return self._servos[self.plant.index(servo_id)]

    def _servo_settings_changed(self, servo: _Servo) -> None:
        """Recompute what is cached from the EEPROM registers and the injected faults."""
        table = servo.table
        servo.hears = (
            not servo.faults.disconnected and ct.BAUD_CODES.get(table[ct.BAUD]) == self._baud
        )
        servo.has_offset = bool(table[ct.POSITION_OFFSET] or table[ct.POSITION_OFFSET + 1])
        servo.delay_us = (
            self.reply_latency_us + 2.0 * table[ct.RETURN_DELAY] + servo.faults.extra_delay_us
        )
        protections = table[ct.UNLOAD_CONDITIONS]
        i = servo.index
        self._overload_fraction[i] = (
            table[ct.OVERLOAD_TORQUE] / 100.0 if protections & ft.ERR_OVERLOAD else math.inf
        )
        self._protection_time_s[i] = 0.01 * table[ct.PROTECTION_TIME]
        self._overcurrent_A[i] = (
            ct.u16(table, ct.PROTECTION_CURRENT) * ct.CURRENT_UNIT_A
            if protections & ft.ERR_OVERCURRENT
            else math.inf
        )
        self._overcurrent_time_s[i] = 0.01 * table[ct.OVERCURRENT_TIME]
        self._max_temperature_C[servo.index] = table[ct.MAX_TEMPERATURE]
        self.mirror.delay_us[i] = servo.delay_us
        self._update_error_bits(servo)
        self._publish_routes()

    def _faults_changed(self) -> None:
        self._any_fault = any(s.faults != ServoFaults() for s in self._servos)
        self.mirror.any_fault[0] = self._any_fault
        for servo in self._servos:
            self._servo_settings_changed(servo)
            servo.present_step = -1  # register 65 shows forced error bits at once
        self._reindex()

    def _reindex(self) -> None:
        """Which hearing servo has which ID (a servo that cannot hear cannot answer)."""
        groups: dict[int, list[_Servo]] = {}
        for servo in self._servos:
            if servo.hears:
                groups.setdefault(servo.table[ct.ID], []).append(servo)
        self._by_id = {servo_id: group[0] for servo_id, group in groups.items()}
        self._shared_ids = {servo_id: g for servo_id, g in groups.items() if len(g) > 1}
        self._publish_routes()

    def _publish_routes(self) -> None:
        """Which servo a fast path may answer for, by ID (see `bus_mirror`): a sensor read
        for a hearing servo without a position offset whose replies are neither dropped nor
        corrupted (those draw on the fault generator), a PWM write for one in PWM drive."""
        read, write = self.mirror.read_route, self.mirror.write_route
        read.fill(NOBODY)
        write.fill(NOBODY)
        for servo_id, servo in self._by_id.items():
            if servo.hears:
                f = servo.faults
                lossy = f.drop_count or f.drop_probability or f.corrupt_count or (
                    f.corrupt_probability
                )
                read[servo_id] = PYTHON if servo.has_offset or lossy else servo.index
                write[servo_id] = servo.index if servo.pwm_direct else PYTHON


@njit(cache=True, nogil=True)
def _encode_present_rows(
    position, speed, duty, current, temperature, moving, volts_tenths, current_unit, rows
):
    """Registers 56..70 of every servo (one 15-byte row each) from the plant's sensors."""
    for i in range(rows.shape[0]):
        p = position[i]
        rows[i, 0] = p & 0xFF
        rows[i, 1] = p >> 8
        v = speed[i]
        m = min(abs(v), 0x7FFF) | (0x8000 if v < 0 else 0)
        rows[i, 2] = m & 0xFF
        rows[i, 3] = m >> 8
        d = round(duty[i] * 1000.0)
        m = min(abs(d), 0x3FF) | (0x400 if d < 0 else 0)
        rows[i, 4] = m & 0xFF
        rows[i, 5] = m >> 8
        rows[i, 6] = min(max(volts_tenths, 0), 255)
        rows[i, 7] = min(max(round(temperature[i]), 0), 255)
        rows[i, 10] = 1 if moving[i] else 0
        c = round(current[i] / current_unit)
        m = min(abs(c), 0x7FFF) | (0x8000 if c < 0 else 0)
        rows[i, 13] = m & 0xFF
        rows[i, 14] = m >> 8


@njit(cache=True, nogil=True)
def _sense_present_rows(
    servo_state, servo_cfg, joint_of, joint_state, consts, noise, position, speed, moving,
    moving_threshold, volts_tenths, current_unit, rows,
):  # fmt: skip
    """`BoardPlant.readout` without noise, encoded by `_encode_present_rows`, in one call."""
    sense(servo_state, servo_cfg, joint_of, joint_state, consts, noise, position, speed)
    for i in range(moving.shape[0]):
        moving[i] = abs(speed[i]) >= moving_threshold
    _encode_present_rows(
        position, speed, servo_state[:, S_DUTY], servo_state[:, S_MEAN_CURRENT],
        servo_state[:, S_TEMPERATURE], moving, volts_tenths, current_unit, rows,
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _latch_if_held(over, i, dt, timer, time_limit, latched):
    """One protection: `over` held for `time_limit[i]` latches it; True when it latches."""
    if not over:
        timer[i] = 0.0
        return False
    timer[i] += dt
    if latched[i] or timer[i] < time_limit[i]:
        return False
    latched[i] = True
    return True


@njit(cache=True, nogil=True)
def _scan_protections(
    state,
    duty_col,
    temp_col,
    current_col,
    dt,
    overload_fraction,
    protection_time,
    overload_time,
    latched,
    max_temp,
    overheated,
    overcurrent_A,
    overcurrent_time,
    overcurrent_timer,
    overcurrent_latched,
):
    """Advance the overload and overcurrent timers and overheat flags; True if any servo's
    flags changed."""
    changed = False
    for i in range(state.shape[0]):
        changed |= _latch_if_held(
            abs(state[i, current_col]) > overcurrent_A[i],
            i, dt, overcurrent_timer, overcurrent_time, overcurrent_latched,
        )  # fmt: skip
        changed |= _latch_if_held(
            abs(state[i, duty_col]) > overload_fraction[i],
            i, dt, overload_time, protection_time, latched,
        )  # fmt: skip
        hot = state[i, temp_col] > max_temp[i]
        if hot != overheated[i]:
            overheated[i] = hot
            changed = True
    return changed


@njit(cache=True, nogil=True)
def _scan_packed_protections(state, limits, flags, dt):
    """`_scan_protections` on the bus's packed arrays (columns in the order of their
    names in `ServoBus.__init__`)."""
    return _scan_protections(
        state, S_DUTY, S_TEMPERATURE, S_MEAN_CURRENT, dt,
        limits[:, 0], limits[:, 1], limits[:, 2], flags[:, 0], limits[:, 3], flags[:, 1],
        limits[:, 4], limits[:, 5], limits[:, 6], flags[:, 2],
    )  # fmt: skip


def _collide(replies: list[tuple[_Servo, bytes]]) -> list[tuple[_Servo, bytes]]:
    """Replies of several servos at once on one wire. The line is low while any sender pulls
    it low, and two servos never start within a bit time of each other (1 us at 1 Mbaud):
    the master gets the frames AND-ed, each later sender one bit behind, so even equal
    replies arrive garbled."""
    if len(replies) < 2:
        return replies
    size = max(len(frame) for _, frame in replies)
    merged = bytearray(b"\xff" * size)
    for lag, (_, frame) in enumerate(replies):
        for k, byte in enumerate(frame):
            merged[k] &= ((byte << lag) | ((1 << lag) - 1)) & 0xFF
    return [(replies[0][0], bytes(merged))]
