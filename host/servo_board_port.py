"""The servo bus of an arm or head board, reached through its host link, as a port that
Feetech's SDK (`scservo_sdk`) drives like a USB bus adapter: `aha servo --board PORT`.

Each instruction packet the SDK writes goes to the board in one BUS_EXCHANGE; the board
checks it, sends it in the spare time of a tick and answers BUS_REPLY with the bytes the
servos gave back, which the SDK then reads. So every exchange is over before the SDK
reads, and an empty buffer means that nothing more will come: the SDK's reply timeout
ends at once instead of waiting out its wall-clock budget. A packet the board refuses
(torque on, e-stop, a write it does not pass) raises the board's reason as BoardError.

    board = Board.open("/dev/ttyACM0")
    bus = FeetechBus(BoardBusPort(board), DEFAULT_BUS_BAUD)   # servo_tool's bus
"""

from __future__ import annotations

from collections.abc import Sequence

from aharobot.protocol import messages as m

from .board import Board
from .errors import LinkError, UsageError

# The board's bus runs at the rate its firmware was built for (BusConfig: 1 Mbps).
BOARD_BUS_BAUD = 1_000_000
# Longest wait for BUS_REPLY: the board waits at most 8 ticks for spare time, then the
# exchange itself; this leaves room for a slow host link.
EXCHANGE_TIMEOUT_S = 1.0
SERVO_ROLES = ("arm", "head")


class BoardBusPort:
    """The part of `scservo_sdk.PortHandler` (the SDK's method names) its packet handler and
    `servo_tool.FeetechBus` use, over a board's BUS_EXCHANGE."""

    def __init__(self, board: Board, timeout_s: float = EXCHANGE_TIMEOUT_S) -> None:
        role = board.info.role
        if role not in SERVO_ROLES:
            raise UsageError(f"{board.name} is a {role} board: it has no servo bus")
        self.board = board
        self.port_name = board.link.name
        self.timeout_s = timeout_s
        self.is_open = True
        self.is_using = False  # the SDK's own busy flag
        self.baudrate = BOARD_BUS_BAUD
        self.exchanges = 0
        self._rx = bytearray()

    # Port handling ----------------------------------------------------------------------

    def openPort(self) -> bool:
        return True

    def closePort(self) -> None:
        self.is_open = False

    def setBaudRate(self, baudrate: int) -> bool:
        """Only the board's own rate: servos moved to another one would leave its bus."""
        return baudrate == BOARD_BUS_BAUD

    def getBaudRate(self) -> int:
        return self.baudrate

    def clearPort(self) -> None:
        self._rx.clear()

    # Bytes ------------------------------------------------------------------------------

    def writePort(self, packet: Sequence[int]) -> int:
        """One exchange on the board's bus; its reply bytes wait for readPort."""
        data = bytes(packet)
        request = m.BusExchange(packet=[m.BusByte(value=b) for b in data])
        try:
            reply = self.board.link.request(request, "bus_reply", timeout=self.timeout_s)
        except BaseException:
            self.is_using = False  # the SDK leaves its busy flag set when writePort raises
            raise
        self.exchanges += 1
        if reply.result == m.BusResult.NO_TIME:
            raise LinkError(f"{self.board.name}: no spare tick time for the bus pass-through")
        if reply.result == m.BusResult.SEND_FAILED:
            raise LinkError(f"{self.board.name}: the servo bus did not take the packet")
        self._rx += bytes(b.value for b in reply.reply)
        return len(data)

    def readPort(self, length: int) -> bytes:
        data = bytes(self._rx[:length])
        del self._rx[:length]
        return data

    def getBytesAvailable(self) -> int:
        return len(self._rx)

    # The SDK's reply timeout: the exchange is over once its bytes are here ----------------

    def setPacketTimeout(self, packet_length: int) -> None:
        pass

    def setPacketTimeoutMillis(self, msec: float) -> None:
        pass

    def isPacketTimeout(self) -> bool:
        return not self._rx
