"""Frames on the wire: COBS(header + payload + CRC-32) followed by one 0x00.

Header (4 bytes): protocol version u8, message id u8, sequence number u16 little-endian.
CRC: CRC-32/ISO-HDLC (zlib.crc32) over header + payload, appended little-endian.
The incremental `FrameDecoder` takes arbitrary chunks and reports every frame as a
`Frame` or a `Rejection`, with the same codes, order and counters as the C++ decoder.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import NamedTuple

from cobs import cobs

from .codec import Codec, Message, default_codec
from .errors import ProtocolError

HEADER = struct.Struct("<BBH")
CRC = struct.Struct("<I")
DELIMITER = b"\x00"
RECEIVERS = ("board", "host", "any")


def crc32(data: bytes | bytearray | memoryview) -> int:
    """CRC-32/ISO-HDLC: poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF."""
    return zlib.crc32(data) & 0xFFFF_FFFF


def encode_raw_frame(
    msg_id: int, seq: int, payload: bytes, *, version: int | None = None, codec: Codec | None = None
) -> bytes:
    """Frame arbitrary payload bytes (no schema check): for tests and tools."""
    codec = codec or default_codec()
    version = codec.schema.version if version is None else version
    body = HEADER.pack(version, msg_id, seq & 0xFFFF) + payload
    if len(body) + CRC.size > codec.schema.max_frame_bytes:
        raise ValueError(
            f"frame of {len(body) + CRC.size} bytes exceeds {codec.schema.max_frame_bytes}"
        )
    return cobs.encode(body + CRC.pack(crc32(body))) + DELIMITER


def encode_frame(message: Message, seq: int, *, validate: bool = True) -> bytes:
    """The complete wire frame of `message` (COBS, delimiter included)."""
    codec = message.CODEC
    payload = codec.encode_payload(message, validate=validate)
    return encode_raw_frame(message.ID, seq, payload, codec=codec)


class Frame(NamedTuple):
    """A frame that passed every check."""

    seq: int
    message: Message

    @property
    def msg_id(self) -> int:
        return self.message.ID


class Rejection(NamedTuple):
    """A frame that was rejected, with what an ERROR reply would carry.

    `seq` and `msg_id` come from the header when at least 4 bytes were decoded; after a
    CRC mismatch they are unverified. `payload` is kept when the CRC matched, so a host
    can still read the identity of a board that speaks another protocol version.
    """

    code: IntEnum
    seq: int | None = None
    msg_id: int | None = None
    field: int | None = None
    index: int | None = None
    version: int | None = None
    payload: bytes | None = None
    detail: str = ""


@dataclass(slots=True)
class Counters:
    """Frames seen by a decoder, by outcome (the names match the C++ decoder)."""

    frames_ok: int = 0
    crc_mismatch: int = 0
    frame_overrun: int = 0
    bad_cobs: int = 0
    short_frame: int = 0
    bad_version: int = 0
    unknown_message: int = 0
    wrong_direction: int = 0
    bad_length: int = 0
    bad_value: int = 0  # bad_text, not_finite, out_of_range, bad_enum, duplicate_key, inconsistent

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def count(self, code_name: str) -> None:
        name = code_name if code_name in _FRAMING_COUNTERS else "bad_value"
        setattr(self, name, getattr(self, name) + 1)


_FRAMING_COUNTERS = frozenset(f.name for f in fields(Counters)) - {"frames_ok", "bad_value"}


def cobs_decoded_length(encoded: bytes | bytearray) -> int:
    """Bytes a COBS decoder holds after `encoded` (possibly cut short or malformed).

    Mirrors the C++ byte-at-a-time decoder: data bytes, plus one zero between blocks
    unless the earlier block was full (code 0xFF).
    """
    length, pos, end, previous = 0, 0, len(encoded), 0
    while pos < end:
        code = encoded[pos]
        if pos and previous != 0xFF:
            length += 1
        length += min(code - 1, end - pos - 1)
        pos += code
        previous = code
    return length


def cobs_decode_prefix(encoded: bytes | bytearray, wanted: int) -> bytes:
    """The first `wanted` decoded bytes of a possibly malformed COBS block sequence."""
    out = bytearray()
    pos, end = 0, len(encoded)
    previous = 0
    while pos < end and len(out) < wanted:
        code = encoded[pos]
        if pos and previous != 0xFF:
            out.append(0)
        out += encoded[pos + 1 : min(pos + code, end)]
        pos += code
        previous = code
    return bytes(out[:wanted])


class FrameDecoder:
    """Incremental frame decoder over arbitrary chunks of a byte stream.

    `receiver` is "host" (accepts to_host and both), "board" or "any". Memory is bounded:
    an unterminated frame is dropped once it cannot fit, and reported at its delimiter.
    """

    def __init__(self, codec: Codec | None = None, receiver: str = "host"):
        if receiver not in RECEIVERS:
            raise ValueError(f"receiver must be one of {RECEIVERS}")
        self.codec = codec or default_codec()
        self.receiver = receiver
        self.counters = Counters()
        schema = self.codec.schema
        self._max_frame = schema.max_frame_bytes
        # Any longer COBS text decodes to more than max_frame bytes, even with no zeros.
        self._max_encoded = schema.max_frame_bytes + (schema.max_frame_bytes + 253) // 254
        self._buffer = bytearray()
        self._overrun = False
        self._min_frame = schema.header_bytes + schema.crc_bytes
        self._version = schema.version
        self._accepted = frozenset(
            msg_id for msg_id, spec in schema.by_id.items() if spec.accepted_by(receiver)
        )

    @property
    def buffered(self) -> int:
        """Bytes of an unfinished frame held right now (bounded by the frame limit)."""
        return len(self._buffer)

    def reset(self) -> None:
        """Forget a partial frame (counters are kept)."""
        self._buffer.clear()
        self._overrun = False

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame | Rejection]:
        """Consume a chunk; return the frames completed in it, in order."""
        events: list[Frame | Rejection] = []
        data = data if type(data) is bytes else bytes(data)
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._hold(data[start:])
                return events
            if self._buffer or self._overrun:
                self._hold(data[start:end])
                encoded, overrun = bytes(self._buffer), self._overrun
                self.reset()
            else:  # the whole frame is in this chunk: no copy through the buffer
                encoded = data[start:end]
                overrun = len(encoded) > self._max_encoded
            if encoded or overrun:  # back-to-back delimiters are allowed (a flush)
                events.append(self._finish(encoded, overrun))
            start = end + 1

    def _hold(self, chunk: bytes) -> None:
        """Keep the COBS text of an unfinished frame, bounded by the frame limit."""
        if not self._overrun:
            self._buffer += chunk
            if len(self._buffer) > self._max_encoded:
                self._overrun = True
                del self._buffer[16:]  # enough COBS text to recover the header

    def _finish(self, encoded: bytes, overrun: bool) -> Frame | Rejection:
        if overrun or (
            len(encoded) > self._max_frame + 1 and cobs_decoded_length(encoded) > self._max_frame
        ):
            return self._reject("frame_overrun", cobs_decode_prefix(encoded, 4))
        try:
            body = cobs.decode(encoded)
        except cobs.DecodeError:
            return self._reject("bad_cobs", cobs_decode_prefix(encoded, 4))
        if len(body) < self._min_frame:
            return self._reject("short_frame", body)
        content, (crc,) = body[:-4], CRC.unpack_from(body, len(body) - 4)
        if crc32(content) != crc:
            return self._reject("crc_mismatch", body)
        version, msg_id, seq = HEADER.unpack_from(content)
        if version == self._version and msg_id in self._accepted:
            try:
                message = self.codec.decode_payload(msg_id, content[HEADER.size :])
            except ProtocolError as exc:
                return self._reject(
                    exc.code.name.lower(), content, payload=content[HEADER.size :], error=exc
                )
            self.counters.frames_ok += 1
            return Frame(seq, message)
        payload = content[HEADER.size :]
        if version != self._version:
            return self._reject("bad_version", content, payload=payload)
        if msg_id not in self.codec.by_id:
            return self._reject("unknown_message", content, payload=payload)
        return self._reject("wrong_direction", content, payload=payload)

    def _reject(
        self,
        code_name: str,
        head: bytes,
        *,
        payload: bytes | None = None,
        error: ProtocolError | None = None,
    ) -> Rejection:
        self.counters.count(code_name)
        version = msg_id = seq = None
        if len(head) >= HEADER.size:
            version, msg_id, seq = HEADER.unpack_from(head)
        return Rejection(
            code=self.codec.ErrorCode[code_name.upper()],
            seq=seq,
            msg_id=msg_id,
            field=error.field if error else None,
            index=error.index if error else None,
            version=version,
            payload=payload,
            detail=str(error) if error else "",
        )
