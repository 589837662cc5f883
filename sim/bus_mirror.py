"""What the virtual bus publishes for a compiled bus master's fast path.

`ServoBus` stays the one model of the bus. A compiled harness (the SIL board's C++ link,
`host/sil/bus_link.py`) answers the firmware's two per-tick exchanges itself, a SYNC_READ
of the sensor registers and a SYNC_WRITE of PWM to servos in open-loop PWM mode, and
hands every other request to `ServoBus.transact`. This mirror is what it reads for that:
plain numpy arrays, kept up to date by the bus whenever what they reflect changes, so no
Python runs for those two exchanges. Nothing here imports the harness.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NOBODY = -1  # route: no servo that hears the bus has this ID
PYTHON = -2  # route: the bus's Python code must answer (offset, shared state, other mode)
ROUTES = 256  # one per ID byte
MAX_TIMELINE = 256  # replies of one transaction recorded by the fast path


@dataclass(eq=False)
class BusMirror:
    """Views for the fast path; arrays of length one are shared scalars."""

    servo_count: int
    present_size: int
    read_route: np.ndarray = field(init=False)  # by ID: index answering a sensor SYNC_READ
    write_route: np.ndarray = field(init=False)  # by ID: index taking a PWM SYNC_WRITE
    error_bits: np.ndarray = field(init=False)  # status error byte per servo
    delay_us: np.ndarray = field(init=False)  # reply delay per servo
    present_version: np.ndarray = field(init=False)  # plant sensor version of the rows
    supply_seen: np.ndarray = field(init=False)  # supply (V) at the bus's last sample
    any_fault: np.ndarray = field(init=False)  # an injected fault somewhere on the bus
    byte_us: np.ndarray = field(init=False)  # wire time of one byte
    bus_time_us: np.ndarray = field(init=False)  # running total of bus time
    fast_serial: np.ndarray = field(init=False)  # transactions the fast path answered
    last_tx: np.ndarray = field(init=False)  # request, reply bytes, duration, count, timeline
    # Set by the bus: the plant's arrays the fast path reads or writes, and the tables.
    plant_version: np.ndarray = field(init=False)  # the plant's sensor version, shape (1,)
    consts: np.ndarray = field(init=False)  # the plant's constants (supply at supply_index)
    supply_index: int = field(init=False)
    duty: np.ndarray = field(init=False)  # the plant's duty command per servo (a view)
    tables: list[bytearray] = field(init=False)  # each servo's control table
    present_rows: np.ndarray = field(init=False)  # (servo_count, present_size) uint8

    def __post_init__(self) -> None:
        n = self.servo_count
        self.read_route = np.full(ROUTES, NOBODY, dtype=np.int16)
        self.write_route = np.full(ROUTES, NOBODY, dtype=np.int16)
        self.error_bits = np.zeros(n, dtype=np.uint8)
        self.delay_us = np.zeros(n)
        self.present_version = np.full(1, -1, dtype=np.int64)
        self.supply_seen = np.full(1, np.nan)
        self.any_fault = np.zeros(1, dtype=np.uint8)
        self.byte_us = np.zeros(1)
        self.bus_time_us = np.zeros(1)
        self.fast_serial = np.zeros(1, dtype=np.int64)
        self.last_tx = np.zeros(4 + 3 * MAX_TIMELINE)

    def last_transaction(self) -> tuple[int, int, float, list[tuple[int, float, float]]]:
        """The fast path's last transaction: request and reply bytes, duration, timeline."""
        tx = self.last_tx
        count = int(tx[3])
        rows = tx[4 : 4 + 3 * count].reshape(count, 3)
        timeline = [(int(sid), float(start), float(end)) for sid, start, end in rows]
        return int(tx[0]), int(tx[1]), float(tx[2]), timeline
