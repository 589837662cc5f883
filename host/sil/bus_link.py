"""The firmware's servo link on the virtual bus, in C++ (firmware/src/sil/sim_bus.cpp).

`NativeBusLink` owns one `aha::sil::SimBus`: the link the SIL board's firmware writes its
servo requests to and reads replies from, with the bus timeline and the board clock. It
answers the two exchanges of every tick (the sensor SYNC_READ and the PWM SYNC_WRITE)
itself, from the state the Python bus publishes (`sim.bus_mirror.BusMirror`), and passes
every other request to `ServoBus.transact`, so that no Python runs for a steady tick's bus
traffic. With `fast=False` every request goes to Python (the reference, for the tests).

    link = NativeBusLink(board.bus, start_us=board.time_us)
    reply, timeline = link.transact(request)   # what ServoBus.transact would answer
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np
from aharobot.sim.bus_mirror import BusMirror

from .binding import Binding, NativeObject

ABI_VERSION = 2
NO_BUS_BYTE_US = 10.0  # a board without servos (the lift role): 1 Mbaud, 10 bits a byte

_TRANSACT = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_REFRESH = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
_P = ctypes.c_void_p


class _Mirror(ctypes.Structure):
    """aha_simbus_mirror: the addresses of a BusMirror's arrays."""

    _fields_ = [
        ("read_route", _P), ("write_route", _P), ("error_bits", _P), ("delay_us", _P),
        ("present_rows", _P), ("present_version", _P), ("plant_version", _P), ("supply", _P),
        ("supply_seen", _P), ("any_fault", _P), ("byte_us", _P), ("bus_time_us", _P),
        ("fast_serial", _P), ("last_tx", _P), ("tables", _P), ("duty", _P),
        ("duty_stride", ctypes.c_int64), ("servo_count", ctypes.c_uint32),
        ("present_size", ctypes.c_uint32),
    ]  # fmt: skip


_SIZE, _DOUBLE_P = ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)
_library = Binding(
    {
        "aha_simbus_abi_version": (ctypes.c_uint32, []),
        "aha_simbus_mirror_size": (_SIZE, []),
        "aha_simbus_constants": (_SIZE, [ctypes.POINTER(ctypes.c_int32), _SIZE]),
        "aha_simbus_new": (
            _P, [ctypes.POINTER(_Mirror), _TRANSACT, _REFRESH, _P, ctypes.c_double,
                 ctypes.c_int64, ctypes.c_uint8],
        ),
        "aha_simbus_free": (None, [_P]),
        "aha_simbus_set_reply": (None, [_P, ctypes.c_char_p, _SIZE, _DOUBLE_P, _SIZE]),
        "aha_simbus_transact": (
            _SIZE, [_P, ctypes.c_char_p, _SIZE, ctypes.c_void_p, _SIZE, _DOUBLE_P, _SIZE,
                    ctypes.POINTER(_SIZE)],
        ),
        "aha_simbus_write": (ctypes.c_uint8, [_P, ctypes.c_char_p, _SIZE]),
        "aha_simbus_read": (_SIZE, [_P, ctypes.c_void_p, _SIZE, ctypes.c_uint32]),
        "aha_simbus_flush": (None, [_P]),
        "aha_simbus_begin": (None, [_P, ctypes.c_int64]),
        "aha_simbus_begin_tick": (None, [_P, ctypes.c_int64]),
        "aha_simbus_set_compute_us": (None, [_P, ctypes.c_uint32]),
        "aha_simbus_clock_now": (ctypes.c_uint32, [_P]),
        "aha_simbus_elapsed_us": (ctypes.c_double, [_P]),
        "aha_simbus_fast_count": (ctypes.c_uint64, [_P]),
    },
    abi=("aha_simbus_abi_version", ABI_VERSION),
    struct_sizes=[("aha_simbus_mirror_size", (), _Mirror)],
).library


def native_constants() -> list[int]:
    """The register map and codes the C++ assumes (see aha_simbus_constants)."""
    out = (ctypes.c_int32 * 16)()
    n = _library().aha_simbus_constants(out, len(out))
    return list(out[:n])


def _address(array: np.ndarray) -> int:
    return int(array.ctypes.data)


def _no_bus_mirror() -> BusMirror:
    """A mirror of an empty bus, for a board without servos."""
    mirror = BusMirror(0, 1)
    mirror.plant_version = np.zeros(1, dtype=np.int64)
    mirror.consts, mirror.supply_index = np.zeros(1), 0
    mirror.duty = np.zeros(1)
    mirror.tables = []
    mirror.present_rows = np.zeros((1, 1), dtype=np.uint8)
    return mirror


class NativeBusLink(NativeObject):
    """One C++ SimBus over `bus` (a `sim.servo_bus.ServoBus`; None: no servos at all)."""

    _destroy = "aha_simbus_free"

    def __init__(self, bus: Any | None, *, start_us: int = 0, fast: bool = True) -> None:
        self.bus = bus
        lib = _library()
        mirror = bus.mirror if bus is not None else _no_bus_mirror()
        self._mirror = mirror
        # Kept alive with the link: the C++ holds their addresses. A table exported this
        # way cannot be resized, which the bus never does.
        self._tables = [(ctypes.c_char * len(t)).from_buffer(t) for t in mirror.tables]
        self._table_pointers = (ctypes.c_void_p * max(1, len(self._tables)))(
            *(ctypes.addressof(t) for t in self._tables)
        )
        duty = mirror.duty
        self._struct = _Mirror(
            _address(mirror.read_route), _address(mirror.write_route),
            _address(mirror.error_bits), _address(mirror.delay_us),
            _address(mirror.present_rows), _address(mirror.present_version),
            _address(mirror.plant_version),
            _address(mirror.consts) + mirror.supply_index * mirror.consts.itemsize,
            _address(mirror.supply_seen), _address(mirror.any_fault), _address(mirror.byte_us),
            _address(mirror.bus_time_us), _address(mirror.fast_serial), _address(mirror.last_tx),
            ctypes.addressof(self._table_pointers), _address(duty),
            duty.strides[0] // duty.itemsize, mirror.servo_count, mirror.present_size,
        )  # fmt: skip
        self._callbacks = (_TRANSACT(self._transact), _REFRESH(self._refresh))
        byte_us = bus.byte_time_us if bus is not None else NO_BUS_BYTE_US
        self._open(
            lib, "aha_simbus_new", ctypes.byref(self._struct), *self._callbacks, None,
            byte_us, start_us, int(fast and bus is not None),
        )  # fmt: skip

    # Called from C++ ----------------------------------------------------------------------

    def _transact(self, _user: int, data: int, n: int) -> None:
        if self.bus is None:
            reply, timeline = b"", ()
        else:
            reply = self.bus.transact(ctypes.string_at(data, n))
            timeline = self.bus.last_transaction.replies
        flat = (ctypes.c_double * max(1, 3 * len(timeline)))(*(v for r in timeline for v in r))
        self._lib.aha_simbus_set_reply(self.handle, reply, len(reply), flat, len(timeline))

    def _refresh(self, _user: int) -> None:
        self.bus.refresh_present_block()

    # For the tests -----------------------------------------------------------------------

    def transact(self, request: bytes) -> tuple[bytes, list[tuple[int, float, float]]]:
        """One request on the bus as the firmware's link makes it: (reply, timeline)."""
        size, replies = 1 << 16, 1024
        out = ctypes.create_string_buffer(size)
        timeline = (ctypes.c_double * (3 * replies))()
        count = ctypes.c_size_t()
        n = self._lib.aha_simbus_transact(
            self.handle, request, len(request), out, size, timeline, replies, ctypes.byref(count)
        )
        rows = [tuple(timeline[3 * k : 3 * k + 3]) for k in range(min(count.value, replies))]
        return out.raw[: min(n, size)], [(int(i), s, e) for i, s, e in rows]

    def write(self, request: bytes) -> None:
        self._lib.aha_simbus_write(self.handle, request, len(request))

    def read(self, max_bytes: int, timeout_us: int) -> bytes:
        out = ctypes.create_string_buffer(max(1, max_bytes))
        n = self._lib.aha_simbus_read(self.handle, out, max_bytes, timeout_us)
        return out.raw[:n]

    @property
    def elapsed_us(self) -> float:
        """Bus time of the link so far: requests, replies and waited-out timeouts."""
        return float(self._lib.aha_simbus_elapsed_us(self.handle))

    def set_compute_us(self, us: int) -> None:
        """The firmware's compute time charged to the board clock once per tick (an estimate,
        `compute_estimate`): the ticks started by `aha_board_tick_at`."""
        self._lib.aha_simbus_set_compute_us(self.handle, us)

    @property
    def fast_count(self) -> int:
        """Requests answered in C++ so far (the others went to `ServoBus.transact`)."""
        count: int = self._lib.aha_simbus_fast_count(self.handle)
        return count
