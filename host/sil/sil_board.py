"""Software in the loop: the firmware's board application on a simulated board.

`SilBoard` runs the compiled board application (firmware/lib/app, through the C ABI of
firmware/src/sil/board_abi.cpp) against a `SimulatedBoard` (plant + virtual Feetech
bus). The simulator owns time. One `step()`:

1. the firmware tick runs once at t_k; its servo transport callbacks go to the virtual
   bus (`SimulatedBoard.transact`), and the board clock advances by the bus time the
   bus charges (request bytes, reply latencies, reply bytes, waited-out timeouts) and
   by the ESTIMATED compute time of a tick on the ESP32 (`compute_estimate`), once;
2. the plant advances by one tick period to t_k+1.

Host bytes go in with `write_host` (handled at once, at the current board time) and
come out with `read_host`. The configuration storage is two byte slots held here
(`SlotStorage`, optionally mirrored to a JSON file), with hooks to corrupt a slot or cut
a write short. Fault injection is the virtual bus's (`faults`).

    from aharobot.sil.sil_board import SilBoard, HostEnd
    board = SilBoard.arm()
    host = HostEnd(board)
    info = host.request(m.Hello(protocol_version=1, schema_hash=...))
    board.run(1.0)                    # simulated seconds
"""

from __future__ import annotations

import ctypes
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from aharobot.protocol import default_schema
from aharobot.sim.board import SimulatedBoard
from aharobot.sim.rail import EDGE_DTYPE, SimRail

from .binding import Binding, NativeObject
from .bus_link import NativeBusLink
from .compute_estimate import compute_us_per_tick as estimated_compute_us

ABI_VERSION = 2
TICK_PERIOD_US = 15_000  # the upstream firmware's period; 1/66 s is not a whole number of us
ROLES = {"arm": 1, "head": 2, "lift": 3}
WATCHDOG_ACTIONS = {"hold": 0, "torque_off": 1}
CONFIG_SOURCES = ("stored", "defaults_no_record", "defaults_fallback", "defaults_restored")
RECORD_STATUS = ("ok", "empty", "corrupt", "old_format", "wrong_role", "invalid")

_HOST_WRITE = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_SERVO_WRITE = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_SERVO_READ = ctypes.CFUNCTYPE(
    ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint32
)
_SERVO_FLUSH = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
_CLOCK = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p)
_STORAGE_READ = ctypes.CFUNCTYPE(
    ctypes.c_size_t, ctypes.c_void_p, ctypes.c_uint8, ctypes.c_void_p, ctypes.c_size_t
)
_STORAGE_WRITE = ctypes.CFUNCTYPE(
    ctypes.c_uint8, ctypes.c_void_p, ctypes.c_uint8, ctypes.c_void_p, ctypes.c_size_t
)
_LIFT_EDGE = ctypes.CFUNCTYPE(
    None, ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint8, ctypes.c_uint8, ctypes.c_uint32
)
_LIFT_CANCEL = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p, ctypes.c_uint8)
_LIFT_SWITCH = ctypes.CFUNCTYPE(ctypes.c_uint8, ctypes.c_void_p, ctypes.c_uint8)
LIFT_AXIS_NAMES = tuple(default_schema().conventions.lift_axis_names)


class _Callbacks(ctypes.Structure):
    _fields_ = [
        ("user", ctypes.c_void_p),
        ("host_write", _HOST_WRITE),
        ("servo_write", _SERVO_WRITE),
        ("servo_read", _SERVO_READ),
        ("servo_flush", _SERVO_FLUSH),
        ("clock_now", _CLOCK),
        ("storage_read", _STORAGE_READ),
        ("storage_write", _STORAGE_WRITE),
        ("lift_edge", _LIFT_EDGE),
        ("lift_cancel", _LIFT_CANCEL),
        ("lift_switch", _LIFT_SWITCH),
    ]


class _Options(ctypes.Structure):
    _fields_ = [
        ("role", ctypes.c_uint8),
        ("watchdog_action", ctypes.c_uint8),
        ("telemetry_divider", ctypes.c_uint8),
        ("fault_ticks", ctypes.c_uint8),
        ("health_period_ms", ctypes.c_uint16),
        ("max_retries", ctypes.c_uint8),
        ("max_sync_silences", ctypes.c_uint8),
        ("boot_id", ctypes.c_uint32),
        ("tick_period_us", ctypes.c_uint32),
        ("watchdog_timeout_us", ctypes.c_uint32),
        ("reply_timeout_us", ctypes.c_uint32),
        ("name", ctypes.c_char_p),
        ("lift_axes", ctypes.c_uint8),
        ("lift_home_on_start", ctypes.c_uint8),
    ]


_VP, _U8, _U16, _U32, _SIZE = (
    ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_size_t,
)
_library = Binding(
    {
        "aha_board_abi_version": (_U32, []),
        "aha_board_callbacks_size": (_SIZE, []),
        "aha_board_options_size": (_SIZE, []),
        "aha_board_firmware_version": (ctypes.c_char_p, []),
        "aha_board_new": (_VP, [ctypes.POINTER(_Callbacks), ctypes.POINTER(_Options)]),
        "aha_board_new_on_bus": (
            _VP, [ctypes.POINTER(_Callbacks), ctypes.POINTER(_Options), _VP]
        ),
        "aha_board_free": (None, [_VP]),
        "aha_board_start": (None, [_VP]),
        "aha_board_host_bytes": (None, [_VP, ctypes.c_char_p, _SIZE]),
        "aha_board_tick": (None, [_VP, _U32]),
        "aha_board_tick_at": (None, [_VP, ctypes.c_int64]),
        "aha_board_host_bytes_at": (None, [_VP, ctypes.c_int64, ctypes.c_char_p, _SIZE]),
        "aha_board_host_take": (_SIZE, [_VP, ctypes.c_void_p, _SIZE]),
        "aha_board_tick_period_us": (_U32, [_VP]),
        "aha_board_stat_count": (_SIZE, []),
        "aha_board_stat_name": (ctypes.c_char_p, [_SIZE]),
        "aha_board_stats": (_SIZE, [_VP, ctypes.POINTER(ctypes.c_uint64), _SIZE]),
        "aha_board_status_bits": (_U16, [_VP]),
        "aha_board_joint_count": (_U8, [_VP]),
        "aha_board_servo_count": (_U8, [_VP]),
        "aha_board_joint_fault": (_U16, [_VP, _U8]),
        "aha_board_joint_torque": (_U8, [_VP, _U8]),
        "aha_board_config_source": (_U8, [_VP]),
        "aha_board_slot_status": (_U8, [_VP, _U8]),
        "aha_board_sizeof": (_SIZE, []),
        "aha_board_lift_axis": (
            _U8,
            [_VP, _U8, ctypes.POINTER(_U8), ctypes.POINTER(_U8), ctypes.POINTER(ctypes.c_int32),
             ctypes.POINTER(ctypes.c_float)],
        ),
    },
    abi=("aha_board_abi_version", ABI_VERSION),
    struct_sizes=[
        ("aha_board_callbacks_size", (), _Callbacks), ("aha_board_options_size", (), _Options),
    ],
).library


class SlotStorage:
    """The board's two non-volatile record slots, held in Python.

    With `path`, the slots are mirrored to a JSON file (hex strings) after every write,
    replaced atomically, and loaded from it when it exists. A file that cannot be read as
    that (empty, cut short, not an object, a slot that is not hex, a directory) is what a
    bad flash record is to the board: the slot reads as empty, so the firmware starts from
    its defaults and flags it. The file is moved aside to `set_aside`, not overwritten.
    """

    SLOTS = 2

    def __init__(self, path: str | Path | None = None) -> None:
        self.slots: list[bytes] = [b""] * self.SLOTS
        self.path = Path(path) if path is not None else None
        self.set_aside: Path | None = None
        self.writes = 0
        self._cut_at: int | None = None
        if self.path is not None and (self.path.exists() or self.path.is_symlink()):
            self._load(self.path)

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            data = None
        keys = [str(slot) for slot in range(self.SLOTS)]
        records = ([_hex_record(data.get(key, "")) for key in keys] if isinstance(data, dict)
                   else [None] * self.SLOTS)
        self.slots = [record or b"" for record in records]
        if None in records:  # a bad slot reads as empty; the rest of the file is kept
            self.set_aside = _move_aside(path)

    # Faults -------------------------------------------------------------------------------

    def corrupt(self, slot: int, offset: int | None = None, xor: int = 0x5A) -> None:
        """Flip bits of one byte of a slot (by default one in the middle of the record)."""
        data = bytearray(self.slots[slot])
        if not data:
            raise ValueError(f"slot {slot} is empty")
        i = len(data) // 2 if offset is None else offset
        data[i] ^= xor
        self._store(slot, bytes(data))

    def cut_next_write(self, keep_bytes: int) -> None:
        """The next write stores only its first `keep_bytes` bytes and reports failure:
        the power went off while the slot was being written."""
        self._cut_at = keep_bytes

    # The firmware's view -------------------------------------------------------------------

    def read(self, slot: int) -> bytes:
        return self.slots[slot] if 0 <= slot < self.SLOTS else b""

    def write(self, slot: int, data: bytes) -> bool:
        if not 0 <= slot < self.SLOTS:
            return False
        self.writes += 1
        if self._cut_at is not None:
            keep, self._cut_at = self._cut_at, None
            self._store(slot, data[:keep])
            return False
        self._store(slot, data)
        return True

    def _store(self, slot: int, data: bytes) -> None:
        self.slots[slot] = data
        if self.path is not None:
            tmp = self.path.with_suffix(self.path.suffix + ".tmp")
            tmp.write_text(json.dumps({str(s): d.hex() for s, d in enumerate(self.slots)}))
            os.replace(tmp, self.path)


def _hex_record(value: object) -> bytes | None:
    """One slot of the storage file; None when it is not a hex string."""
    if not isinstance(value, str):
        return None
    try:
        return bytes.fromhex(value)
    except ValueError:
        return None


def _move_aside(path: Path) -> Path:
    """Renames an unreadable storage file to the first free `<name>.bad[N]` next to it."""
    for n in range(1000):
        aside = path.with_name(f"{path.name}.bad{n or ''}")
        if not (aside.exists() or aside.is_symlink()):
            os.replace(path, aside)
            return aside
    raise FileExistsError(f"{path}: too many set-aside copies next to it")


class _TimedLink:
    """The firmware's servo transport on the virtual bus, on the bus's own timeline.

    A write puts the request on the bus and schedules each reply at the time the bus says
    it starts. A read returns the bytes that arrive, up to `max`, as long as each next
    byte comes within `timeout_us` of the previous one (the driver asks for exactly what
    it expects, so a read normally returns a whole SYNC_READ answer at once); nothing
    within the timeout costs the timeout. `elapsed_us` is the bus time so far.
    """

    __slots__ = ("_arrivals", "_bus", "_byte_us", "_closed", "_t")

    def __init__(self, bus: Any) -> None:
        self._bus = bus
        self._byte_us = bus.byte_time_us
        self._closed = 0.0  # bus time of finished transactions
        self._t = 0.0  # within the current transaction, from its first request byte
        self._arrivals: list[list[Any]] = []  # [start_us, frame, next byte index]

    @property
    def elapsed_us(self) -> float:
        return self._closed + self._t

    def write(self, data: bytes) -> bool:
        self._closed += self._t
        reply = self._bus.transact(data)
        byte_us = self._byte_us
        self._t = len(data) * byte_us
        arrivals = []
        offset = 0
        for _sid, start, end in self._bus.last_transaction.replies:
            n = round((end - start) / byte_us)
            arrivals.append([start, reply[offset : offset + n], 0])
            offset += n
        if offset < len(reply):
            arrivals.append([self._t, reply[offset:], 0])
        self._arrivals = arrivals
        return True

    def read(self, max_bytes: int, timeout_us: int) -> bytes:
        out = b""
        arrivals = self._arrivals
        byte_us = self._byte_us
        t = self._t
        while arrivals and len(out) < max_bytes:
            start, frame, pos = arrivals[0]
            begin = max(t, start + pos * byte_us)
            if begin - t > timeout_us:
                break
            take = min(max_bytes - len(out), len(frame) - pos)
            out += frame[pos : pos + take]
            t = begin + take * byte_us
            if pos + take >= len(frame):
                arrivals.pop(0)
            else:
                arrivals[0][2] = pos + take
        self._t = t if out else t + timeout_us
        return out

    def flush(self) -> None:
        self._arrivals = []


class _NoBus:
    """Stands in for the servo bus of a board without servos (the lift role)."""

    byte_time_us = 10.0

    class _Tx:
        replies: tuple[tuple[int, float, float], ...] = ()

    last_transaction = _Tx()

    def transact(self, request: bytes) -> bytes:
        return b""


@dataclass(frozen=True)
class BoardStats:
    """The firmware's own counters and timing (aha::app::BoardStats)."""

    values: dict[str, int]

    def __getattr__(self, name: str) -> int:
        try:
            return self.values[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def mean_tick_us(self) -> float:
        return self.values["sum_tick_us"] / max(1, self.values["ticks"])

    @property
    def mean_bus_us(self) -> float:
        return self.values["sum_bus_us"] / max(1, self.values["ticks"])


class SilBoard(NativeObject):
    """The firmware board application in lockstep with a simulated board."""

    _destroy = "aha_board_free"
    _create_error = RuntimeError

    def __init__(
        self,
        sim: SimulatedBoard | None = None,
        *,
        role: str = "arm",
        name: str | None = None,
        boot_id: int = 1,
        tick_period_us: int = TICK_PERIOD_US,
        watchdog_timeout_us: int = 300_000,
        watchdog_action: str = "hold",
        telemetry_divider: int = 0,
        health_period_ms: int = 0,
        fault_ticks: int = 3,
        reply_timeout_us: int = 1000,
        max_retries: int = 2,
        max_sync_silences: int = 3,
        storage: SlotStorage | None = None,
        storage_path: str | Path | None = None,
        start: bool = True,
        rails: Sequence[Any] = (),
        lift_home_on_start: bool = True,
        native_bus: bool = True,
        compute_us_per_tick: int | None = None,
    ) -> None:
        """`compute_us_per_tick`: the firmware's compute time charged to each tick's clock
        (None: the role's ESTIMATE for the ESP32, `compute_estimate`; 0: bus time only)."""
        if role not in ROLES:
            raise ValueError(f"role must be one of {sorted(ROLES)}: {role!r}")
        if watchdog_action not in WATCHDOG_ACTIONS:
            raise ValueError(f"watchdog_action must be one of {sorted(WATCHDOG_ACTIONS)}")
        if sim is None and role != "lift":
            sim = SimulatedBoard.arm() if role == "arm" else SimulatedBoard.head()
        self.sim = sim
        self.role = role
        if rails and role != "lift":
            raise ValueError("rails are for the lift role")
        if len(rails) > 2:
            raise ValueError("a lift board has at most 2 rails")
        self.rails = list(rails)
        self._edges: list[list[tuple[int, int, int, int]]] = [[] for _ in self.rails]
        self.storage = storage if storage is not None else SlotStorage(storage_path)
        self._lib = _library()
        self._options = dict(
            role=ROLES[role], watchdog_action=WATCHDOG_ACTIONS[watchdog_action],
            telemetry_divider=telemetry_divider, fault_ticks=fault_ticks,
            health_period_ms=health_period_ms, max_retries=max_retries,
            max_sync_silences=max_sync_silences, boot_id=boot_id & 0xFFFFFFFF,
            tick_period_us=tick_period_us, watchdog_timeout_us=watchdog_timeout_us,
            reply_timeout_us=reply_timeout_us, lift_axes=len(self.rails),
            lift_home_on_start=int(lift_home_on_start),
        )  # fmt: skip
        self._name = name.encode("ascii") if name is not None else None
        self._host_out = bytearray()
        self._host_buffer = ctypes.create_string_buffer(1 << 14)  # read_host's, on the C++ link
        self._link = _TimedLink(sim.bus if sim is not None else _NoBus())
        self._epoch_us = sim.time_us if sim is not None else 0
        # The servo link and clock in C++ (bus_link), or, with native_bus=False, in Python
        # below (the reference the C++ is tested against).
        self._bus_link = (
            NativeBusLink(sim.bus if sim is not None else None, start_us=self._epoch_us)
            if native_bus
            else None
        )
        self.compute_us_per_tick = (
            estimated_compute_us(role) if compute_us_per_tick is None else int(compute_us_per_tick)
        )
        if self.compute_us_per_tick < 0:
            raise ValueError(f"compute_us_per_tick must be >= 0: {self.compute_us_per_tick}")
        if self._bus_link is not None:
            self._bus_link.set_compute_us(self.compute_us_per_tick)
        # The Python reference link charges it as SimBus::begin_tick does.
        self._compute_due = 0
        self._start_read = False
        self._epoch_elapsed = 0.0
        self._clock_us = self._epoch_us
        self._time_us = self._epoch_us  # simulation time when there is no plant
        self._make_callbacks()
        self._create()
        if start:
            self.start()

    @classmethod
    def arm(cls, side: str = "left", seed: int = 0, **kwargs: Any) -> SilBoard:
        kwargs.setdefault("name", f"{side}_arm")
        return cls(SimulatedBoard.arm(side, seed), role="arm", **kwargs)

    @classmethod
    def head(cls, seed: int = 0, **kwargs: Any) -> SilBoard:
        return cls(SimulatedBoard.head(seed), role="head", **kwargs)

    @classmethod
    def lift(
        cls, rails: Sequence[Any] | int = 2, *, tick_period_us: int = 5000, **kwargs: Any
    ) -> SilBoard:
        """A lift board driving simulated rails (`sim.rail.SimRail`, one per axis; an int
        makes that many default rails) in lockstep: each tick the firmware's step/dir
        edges for that tick go to the rail, and the rail's switch level comes back."""
        if isinstance(rails, int):
            rails = [SimRail() for _ in range(rails)]
        kwargs.setdefault("name", "lift")
        return cls(None, role="lift", rails=rails, tick_period_us=tick_period_us, **kwargs)

    # Lifecycle -----------------------------------------------------------------------------

    def _make_callbacks(self) -> None:
        link = self._link
        host_out = self._host_out
        storage = self.storage

        def host_write(_user: int, data: int, n: int) -> int:
            host_out.extend(ctypes.string_at(data, n))
            return 1

        def servo_write(_user: int, data: int, n: int) -> int:
            return 1 if link.write(ctypes.string_at(data, n)) else 0

        def servo_read(_user: int, out: int, max_bytes: int, timeout_us: int) -> int:
            chunk = link.read(max_bytes, timeout_us)
            if chunk:
                ctypes.memmove(out, chunk, len(chunk))
            return len(chunk)

        def servo_flush(_user: int) -> None:
            link.flush()

        def clock_now(_user: int) -> int:
            if self._compute_due:  # charged at the tick's first read after its start time
                if self._start_read:
                    self._start_read = False
                else:
                    self._epoch_us += self._compute_due
                    self._compute_due = 0
            now = self._epoch_us + int(link.elapsed_us - self._epoch_elapsed)
            if now > self._clock_us:
                self._clock_us = now
            return self._clock_us & 0xFFFFFFFF

        def storage_read(_user: int, slot: int, out: int, max_bytes: int) -> int:
            data = storage.read(slot)[:max_bytes]
            if data:
                ctypes.memmove(out, data, len(data))
            return len(data)

        def storage_write(_user: int, slot: int, data: int, n: int) -> int:
            return 1 if storage.write(slot, ctypes.string_at(data, n)) else 0

        rails, edges = self.rails, self._edges

        def lift_edge(_user: int, axis: int, kind: int, level: int, t_ns: int) -> None:
            if axis < len(edges):
                edges[axis].append((t_ns, kind, level, 0))

        def lift_cancel(_user: int, axis: int) -> int:
            # Host commands come between ticks: every edge of the last tick was output.
            if axis >= len(edges):
                return 0
            return sum(1 for e in self._last_edges[axis] if e[1] == 0)

        def lift_switch(_user: int, axis: int) -> int:
            return 1 if axis < len(rails) and rails[axis].switch_level() else 0

        self._last_edges: list[list[tuple[int, int, int, int]]] = [[] for _ in rails]
        lift_cbs: tuple[Any, ...] = (
            (_LIFT_EDGE(lift_edge), _LIFT_CANCEL(lift_cancel), _LIFT_SWITCH(lift_switch))
            if rails else (_LIFT_EDGE(), _LIFT_CANCEL(), _LIFT_SWITCH())
        )  # fmt: skip
        # On the C++ bus link the board keeps its host bytes until read_host takes them.
        host_sink = _HOST_WRITE() if self._bus_link is not None else _HOST_WRITE(host_write)
        # Kept on the instance: ctypes does not hold references to callback objects.
        self._callbacks = _Callbacks(
            None, host_sink, _SERVO_WRITE(servo_write), _SERVO_READ(servo_read),
            _SERVO_FLUSH(servo_flush), _CLOCK(clock_now), _STORAGE_READ(storage_read),
            _STORAGE_WRITE(storage_write), *lift_cbs,
        )  # fmt: skip

    def _create(self) -> None:
        options = _Options(**self._options, name=self._name)
        link = self._bus_link
        self._open(
            self._lib, "aha_board_new_on_bus", ctypes.byref(self._callbacks),
            ctypes.byref(options), None if link is None else link.handle,
        )  # fmt: skip

    @property
    def tick_period_us(self) -> int:
        """The firmware's tick period now (SET_TICK_RATE changes it between ticks)."""
        return int(self._lib.aha_board_tick_period_us(self.handle))

    def start(self) -> None:
        """Configuration load and servo probe (done by the first step otherwise)."""
        self._lib.aha_board_start(self.handle)

    def reboot(self, boot_id: int | None = None) -> None:
        """Reset the firmware (new board object), keeping the plant, servos and storage.

        The servos keep their state across it, as they do when only the ESP32 resets.
        """
        self.close()
        if boot_id is not None:
            self._options["boot_id"] = boot_id & 0xFFFFFFFF
        self._host_out.clear()
        self._create()
        self.start()

    # Time ----------------------------------------------------------------------------------

    @property
    def time_us(self) -> int:
        """Simulation time: the time of the next tick."""
        return self.sim.time_us if self.sim is not None else self._time_us

    def step(self, n: int = 1) -> None:
        """n firmware ticks, each followed by one tick period of plant time."""
        lib, h, link, sim = self._lib, self.handle, self._link, self.sim
        period = self.tick_period_us
        if self._bus_link is not None and sim is not None and not self.rails:
            for _ in range(n):  # the steady case, kept lean
                lib.aha_board_tick_at(h, sim.time_us)
                sim.step_us(period)
            return
        for _ in range(n):
            t_k = sim.time_us if sim is not None else self._time_us
            # Each tick's clock starts at t_k, or later if bus time of earlier work
            # (host commands, an overrun) has carried the clock past it.
            self._epoch_us = max(t_k, self._clock_us)
            self._epoch_elapsed = link.elapsed_us
            self._compute_due, self._start_read = self.compute_us_per_tick, True
            for axis_edges in self._edges:
                axis_edges.clear()
            if self._bus_link is not None:
                lib.aha_board_tick_at(h, t_k)
            else:
                lib.aha_board_tick(h, t_k & 0xFFFFFFFF)
            if self.rails:
                self._play_edges(t_k * 1000)
            if sim is not None:
                sim.step_us(period)
            else:
                self._time_us += period

    def _play_edges(self, tick_start_ns: int) -> None:
        for axis, rail in enumerate(self.rails):
            got = self._edges[axis]
            self._last_edges[axis] = list(got)
            if got:
                rail.consume(np.array(got, dtype=EDGE_DTYPE), tick_start_ns)

    def run_until(self, done: Any, max_s: float) -> bool:
        """Ticks until `done()` or `max_s` simulated seconds; returns done()."""
        for _ in range(round(max_s * 1e6 / self.tick_period_us)):
            if done():
                return True
            self.step()
        return bool(done())

    def lift_axis(self, axis: int) -> dict[str, Any]:
        """The firmware's view of a lift axis: state, fault (lib/lift numbers), emitted
        steps and command position in mm."""
        st, fault = ctypes.c_uint8(), ctypes.c_uint8()
        steps, pos = ctypes.c_int32(), ctypes.c_float()
        ok = self._lib.aha_board_lift_axis(
            self.handle, axis, ctypes.byref(st), ctypes.byref(fault), ctypes.byref(steps),
            ctypes.byref(pos),
        )  # fmt: skip
        if not ok:
            raise IndexError(f"no lift axis {axis}")
        return {"state": st.value, "fault": fault.value, "emitted_steps": steps.value,
                "position_mm": pos.value}  # fmt: skip

    def zero_error_steps(self, axis: int) -> float:
        """Where the firmware's zero lies on the rail minus the switch's true position
        (`SimRail.switch_mm`), in steps."""
        rail = self.rails[axis]
        zero_pulses = rail.pulses - self.lift_axis(axis)["emitted_steps"]
        return zero_pulses - rail.switch_mm / rail.mm_per_pulse

    def run(self, seconds: float) -> None:
        """Whole ticks covering `seconds` of simulated time."""
        self.step(max(1, round(seconds * 1e6 / self.tick_period_us)))

    # Host link -----------------------------------------------------------------------------

    def write_host(self, data: bytes | bytearray) -> None:
        """Bytes from the host, handled at once at the current board time."""
        if self._bus_link is not None:
            data = bytes(data)
            self._lib.aha_board_host_bytes_at(self.handle, self.time_us, data, len(data))
            return
        self._epoch_us = max(self.time_us, self._clock_us)
        self._epoch_elapsed = self._link.elapsed_us
        self._compute_due = 0
        data = bytes(data)
        self._lib.aha_board_host_bytes(self.handle, data, len(data))

    def read_host(self) -> bytes:
        """Everything the board sent since the last call."""
        if self._bus_link is not None:
            return self._take_host() if self._h is not None else b""
        out = bytes(self._host_out)
        self._host_out.clear()
        return out

    def _take_host(self) -> bytes:
        buffer, size = self._host_buffer, len(self._host_buffer)
        chunks = []
        while True:
            n = self._lib.aha_board_host_take(self.handle, buffer, size)
            chunks.append(ctypes.string_at(buffer, n))
            if n < size:
                return b"".join(chunks)

    # State ----------------------------------------------------------------------------------

    @property
    def faults(self) -> Any:
        """Fault injection on the virtual servo bus (`ServoBus.faults`)."""
        if self.sim is None:
            raise RuntimeError("no servo bus on this board")
        return self.sim.bus.faults

    def stats(self) -> BoardStats:
        lib = self._lib
        n = lib.aha_board_stat_count()
        buf = (ctypes.c_uint64 * n)()
        lib.aha_board_stats(self.handle, buf, n)
        names = [lib.aha_board_stat_name(i).decode() for i in range(n)]
        return BoardStats(dict(zip(names, (int(v) for v in buf), strict=True)))

    @property
    def status_bits(self) -> int:
        return int(self._lib.aha_board_status_bits(self.handle))

    @property
    def joint_count(self) -> int:
        return int(self._lib.aha_board_joint_count(self.handle))

    @property
    def servo_count(self) -> int:
        return int(self._lib.aha_board_servo_count(self.handle))

    def joint_fault(self, joint: int) -> int:
        return int(self._lib.aha_board_joint_fault(self.handle, joint))

    def joint_torque(self, joint: int) -> bool:
        return bool(self._lib.aha_board_joint_torque(self.handle, joint))

    @property
    def config_source(self) -> str:
        return CONFIG_SOURCES[self._lib.aha_board_config_source(self.handle)]

    def slot_status(self, slot: int) -> str:
        return RECORD_STATUS[self._lib.aha_board_slot_status(self.handle, slot)]

    @property
    def firmware_version(self) -> str:
        return self._lib.aha_board_firmware_version().decode()


class HostEnd:
    """The host side of a `SilBoard` link, with the Python protocol codec: encodes
    messages with its own sequence numbers, decodes what the board sends."""

    def __init__(self, board: SilBoard) -> None:
        from aharobot.protocol import FrameDecoder

        self.board = board
        self.decoder = FrameDecoder(receiver="host")
        self.seq = 0

    def send(self, *messages: Any) -> list[int]:
        """Send messages; returns their sequence numbers."""
        from aharobot.protocol import encode_frame

        seqs = []
        wire = bytearray()
        for msg in messages:
            wire += encode_frame(msg, self.seq)
            seqs.append(self.seq)
            self.seq = (self.seq + 1) & 0xFFFF
        self.board.write_host(wire)
        return seqs

    def send_raw(self, data: bytes) -> None:
        self.board.write_host(data)

    def receive(self) -> list[Any]:
        """Frames and rejections decoded from everything the board sent so far."""
        return self.decoder.feed(self.board.read_host())

    def messages(self, kind: type | None = None) -> list[Any]:
        """Messages received so far (of one class if given), rejections dropped."""
        from aharobot.protocol import Frame

        out = [e.message for e in self.receive() if isinstance(e, Frame)]
        return out if kind is None else [msg for msg in out if isinstance(msg, kind)]

    def request(self, message: Any) -> list[Any]:
        """Send one message and return the messages the board answered at once."""
        self.send(message)
        return self.messages()


def joint_targets(
    targets: Iterable[tuple[int, float]] | Sequence[float], kind: str = "auto"
) -> Any:
    """JOINT_TARGETS from (joint, q) pairs or from a list of q for joints 0..n-1; `kind`
    is "auto", "stream" or "one_shot"."""
    from aharobot.protocol import messages as m

    items = list(targets)
    if items and not isinstance(items[0], tuple):
        items = list(enumerate(items))
    return m.JointTargets(
        targets=[m.JointTarget(joint=j, q_r=float(q)) for j, q in items],
        kind=m.TargetKind[kind.upper()],
    )
