"""Is this board built from our schema? The host's check on INFO.

The board reports its protocol version, schema hash and firmware version as the first
three fields of INFO, a prefix frozen across all versions. `read_identity` reads only
that prefix, so a host can name any board it refuses, even one whose INFO layout (or
protocol version) it does not otherwise understand.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from aharobot import __version__ as HOST_VERSION

from .codec import Codec, Message, default_codec
from .errors import SchemaMismatchError
from .framing import Rejection


class BoardIdentity(NamedTuple):
    protocol_version: int
    schema_hash: int
    firmware_version: str
    board_name: str = ""

    def describe(self) -> str:
        name = f"board {self.board_name!r}" if self.board_name else "the board"
        firmware = self.firmware_version or "unknown"
        return (
            f"{name} speaks protocol v{self.protocol_version}, schema 0x{self.schema_hash:08x} "
            f"(firmware {firmware})"
        )


def read_identity(payload: bytes) -> BoardIdentity:
    """The frozen INFO prefix: protocol_version u8, schema_hash u32, firmware_version str."""
    if len(payload) < 6:
        raise ValueError("INFO payload too short for its identity prefix")
    version, schema_hash, length = struct.unpack_from("<BIB", payload)
    text = payload[6 : 6 + length]
    if len(text) < length:
        raise ValueError("INFO payload ends inside firmware_version")
    return BoardIdentity(version, schema_hash, text.decode("ascii", errors="replace"))


def identity_of(source: Message | Rejection) -> BoardIdentity:
    """Identity from a decoded INFO, or from an INFO frame the decoder rejected."""
    if isinstance(source, Rejection):
        if source.payload is None or source.msg_id != 0x02:
            raise ValueError(f"not an INFO frame with a verified CRC: {source}")
        return read_identity(source.payload)
    if source.NAME != "info":
        raise ValueError(f"expected INFO, got {source.NAME}")
    return BoardIdentity(
        source.protocol_version, source.schema_hash, source.firmware_version, source.board_name
    )


def check_board(
    source: Message | Rejection | BoardIdentity, codec: Codec | None = None
) -> BoardIdentity:
    """Refuse a board built from another schema; returns its identity when it matches.

    Raises SchemaMismatchError naming the board's and the host's versions and hashes.
    """
    codec = codec or default_codec()
    board = source if isinstance(source, BoardIdentity) else identity_of(source)
    schema = codec.schema
    if board.protocol_version == schema.version and board.schema_hash == schema.hash:
        return board
    host = (
        f"this host (aharobot {HOST_VERSION}) speaks protocol v{schema.version}, "
        f"schema {schema.hash_hex}"
    )
    raise SchemaMismatchError(
        f"refusing the board: {board.describe()}; {host}. "
        "Flash firmware built from this schema, or use the host release that matches the board."
    )
