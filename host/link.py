"""The host end of one board's serial link: frames, sequence numbers, replies, streams.

A `Link` owns a byte transport (a pyserial port, or anything with the same `read`,
`write` and `close`), a reader thread that decodes frames, and the sequence counter of
the host's frames. `request` sends a command and waits for the reply that names it
(ACK, ERROR and PONG carry the request's sequence number; INFO, JOINT_CONFIG and
LIFT_STATUS are matched by type and content, which is unambiguous because a link has at
most one request in flight). Everything else the board sends (TELEMETRY, SERVO_HEALTH,
LOG, unsolicited LIFT_STATUS) goes to subscribers.

The link watches for a board reset (a new boot id in any INFO or PONG, or a control
tick that runs backwards) and for an unplugged port (the reader's read fails), reports both as
`LinkEvent`s to subscribers, and can `reconnect` to the same port.
"""

from __future__ import annotations

import contextlib
import errno
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import serial
from aharobot.protocol import (
    Frame,
    FrameDecoder,
    Message,
    ProtocolError,
    Rejection,
    SchemaMismatchError,
    check_board,
    default_codec,
    default_schema,
    encode_frame,
)

from .defaults import DEFAULT_BAUD, DEFAULT_TIMEOUT_S
from .errors import (
    NO_INDEX,
    BoardError,
    BoardSchemaError,
    LinkError,
    LinkLostError,
    NoAnswerError,
    PortAccessError,
    PortBusyError,
    PortNotFoundError,
    UsageError,
)

if TYPE_CHECKING:
    import logging


def _log() -> logging.Logger:
    """This module's logger; `logging` is imported on the first line logged (start-up)."""
    import logging

    return logging.getLogger(__name__)


DEFAULT_RETRIES = 2
HELLO_RETRIES = 4  # an ESP32 that was reset by opening its port needs a moment to boot
READ_POLL_S = 0.05  # how long the reader blocks in read(): bounds the delay of close()

# Commands whose repetition leaves the board exactly as one copy would (marked
# `idempotent` in the schema), so a request that timed out (its reply, or the command
# itself, may have been lost) may be sent again.
IDEMPOTENT = default_schema().idempotent

# Replies that name the request they answer in ref_seq.
_REPLIES_WITH_REF = frozenset({"ack", "error", "pong", "bus_reply"})

# The board could not read the frame at all: nothing was applied, any command may be resent.
_CORRUPTION = frozenset({"crc_mismatch", "bad_cobs", "short_frame", "frame_overrun"})

_TICK_SOURCES = frozenset({"telemetry", "pong", "log"})


class Transport(Protocol):
    """The part of pyserial's Serial a link uses."""

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...


class LinkEvent(NamedTuple):
    """Something that happened to the link rather than a message from the board.

    kind: "lost" (port gone), "reset" (new boot id), "reset_suspected" (tick went
    backwards; confirm with HELLO), "reconnected".
    """

    kind: str
    detail: str = ""
    old_boot_id: int | None = None
    new_boot_id: int | None = None


Listener = Callable[[Message | LinkEvent], None]


class Subscription:
    """A callback for some message names ("telemetry", "log"...), "event" or "*"."""

    def __init__(self, link: Link, kinds: frozenset[str], callback: Listener):
        self._link = link
        self.kinds = kinds
        self.callback = callback

    def close(self) -> None:
        self._link._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class QueueSubscription(Subscription):
    """Messages (and every LinkEvent) queued for a consumer thread; drops the oldest."""

    def __init__(self, link: Link, kinds: frozenset[str], maxsize: int):
        super().__init__(link, kinds, self._put)
        self.queue: queue.Queue[Message | LinkEvent] = queue.Queue(maxsize)
        self.dropped = 0

    def _put(self, item: Message | LinkEvent) -> None:
        while True:
            try:
                self.queue.put_nowait(item)
                return
            except queue.Full:
                try:
                    self.queue.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def get(self, timeout: float | None = None) -> Message | LinkEvent | None:
        """The next item, or None after `timeout` seconds without one."""
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def __enter__(self) -> QueueSubscription:
        return self


class _Pending:
    """The request in flight: the reply it waits for and its outcome."""

    __slots__ = ("done", "match", "outcome", "reply", "seqs")

    def __init__(self, reply: str, match: Callable[[Message], bool] | None) -> None:
        self.reply = reply  # message name of the expected reply
        self.match = match
        self.seqs: set[int] = set()
        self.done = threading.Event()
        self.outcome: Message | Rejection | LinkEvent | None = None

    def offer(self, item: Message | Rejection | LinkEvent) -> None:
        self.outcome = item
        self.done.set()


def open_serial(port: str, baudrate: int = DEFAULT_BAUD) -> serial.SerialBase:
    """Open a port or pyserial URL (loop://, socket://host:port), exclusively.

    Failures become PortNotFoundError, PortBusyError or PortAccessError with one line.
    """
    try:
        transport = serial.serial_for_url(
            port, baudrate=baudrate, timeout=READ_POLL_S, exclusive=True, do_not_open=True
        )
        # ESP32 dev boards wire DTR/RTS to EN/IO0: leave both released so opening the port
        # does not hold the board in reset or in its bootloader.
        transport.dtr = False
        transport.rts = False
        transport.open()
    except serial.SerialException as exc:
        raise _port_error(port, exc) from None
    except ValueError as exc:  # unknown URL scheme or bad settings
        raise PortNotFoundError(f"cannot open {port}: {exc}") from None
    return transport


def _port_error(port: str, exc: serial.SerialException) -> LinkError:
    code = exc.errno if isinstance(exc.errno, int) else None
    text = str(exc)
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in text:
        return PortBusyError(f"port {port} is busy: another program has it open")
    if code in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
        return PortNotFoundError(f"no such port {port} (`aha ports` lists the serial ports)")
    if code in (errno.EACCES, errno.EPERM):
        return PortAccessError(
            f"no permission to open {port} (on Linux: add yourself to the dialout group)"
        )
    return PortNotFoundError(f"cannot open {port}: {text}")


class Link:
    """Frames over one transport, with a reader thread; see the module doc.

    `timeout` (s) and `retries` are the defaults of `request`; retries apply only to
    the commands in IDEMPOTENT. `opener` reopens the transport for `reconnect`.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        name: str = "",
        opener: Callable[[], Transport] | None = None,
        timeout: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
    ):
        self.name = name or getattr(transport, "port", None) or "link"
        self.timeout = timeout
        self.retries = retries
        self.codec = default_codec()
        self.decoder = FrameDecoder(self.codec, receiver="host")
        self.boot_id: int | None = None
        self.last_tick: int | None = None
        self.lost: str | None = None  # why the link went down, None while it is up
        self.reset_seen: LinkEvent | None = None  # latched until acknowledge_reset()
        self.reset_suspected = False
        self.stream_errors: OrderedDict[int, Message] = OrderedDict()
        self._opener = opener
        self._seq = 0
        self._streamed: OrderedDict[int, str] = OrderedDict()  # seq -> name, unacknowledged
        self._write_lock = threading.Lock()
        self._request_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._pending: _Pending | None = None
        self._subscriptions: tuple[Subscription, ...] = ()
        self._transport: Transport | None = None
        self._reader: threading.Thread | None = None
        self._start(transport)

    @classmethod
    def open(cls, port: str, *, baudrate: int = DEFAULT_BAUD, **kwargs: Any) -> Link:
        """A link over a serial port or pyserial URL; raises PortNotFoundError, PortBusyError."""

        def opener() -> Transport:
            return open_serial(port, baudrate)

        return cls(opener(), name=port, opener=opener, **kwargs)

    # -- lifecycle ------------------------------------------------------------------------
    def _start(self, transport: Transport) -> None:
        self._transport = transport
        # Each reader has its own stop flag: one that outlives a reconnect cannot touch
        # the new transport's state.
        self._stop = threading.Event()
        self.decoder.reset()
        self._flush_pending = True
        self._reader = threading.Thread(
            target=self._read_loop,
            args=(transport, self._stop),
            name=f"aha-link {self.name}",
            daemon=True,
        )
        self._reader.start()

    def _stop_reader(self) -> None:
        self._stop.set()
        transport = self._transport
        cancel = getattr(transport, "cancel_read", None)
        if cancel is not None:
            # already closed or unplugged: the reader ends either way
            with contextlib.suppress(Exception):
                cancel()
        reader = self._reader
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=1.0)
        if transport is not None:
            with contextlib.suppress(Exception):
                transport.close()

    def close(self) -> None:
        """Stop the reader and close the transport; pending requests fail as lost."""
        self._stop_reader()
        if self.lost is None:
            self.lost = "closed"
        self._fail_pending(LinkEvent("lost", "link closed"))

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def reconnect(self, timeout: float = 5.0, interval: float = 0.2) -> None:
        """Reopen the port (after an unplug), retrying for up to `timeout` seconds."""
        if self._opener is None:
            raise LinkError(f"{self.name}: this link cannot reopen its transport")
        self._stop_reader()
        deadline = time.monotonic() + timeout
        while True:
            try:
                transport = self._opener()
                break
            except LinkError as exc:
                if time.monotonic() >= deadline:
                    raise LinkLostError(f"{self.name}: could not reopen the port: {exc}") from None
                time.sleep(interval)
        self.lost = None
        self.last_tick = None
        self.reset_suspected = False
        self._start(transport)
        self._publish(LinkEvent("reconnected", self.name))

    # -- sending --------------------------------------------------------------------------
    def check_up(self) -> None:
        """Raise LinkLostError when the port is gone (or the link closed)."""
        if self.lost is not None:
            raise LinkLostError(f"{self.name}: link lost ({self.lost})")

    def _write(self, message: Message, pending: _Pending | None = None) -> int:
        """Frame and write `message`; its sequence number is registered before the write,
        so a reply racing back through the reader always finds its request."""
        self.check_up()
        with self._write_lock:
            seq = self._seq
            try:
                frame = encode_frame(message, seq)
            except ProtocolError as exc:
                raise UsageError(f"cannot send {message.NAME.upper()}: {exc}") from None
            if self._flush_pending:
                frame = b"\x00" + frame  # ends any partial frame the board holds
            if pending is not None:
                pending.seqs.add(seq)
            else:
                with self._state_lock:
                    self._streamed[seq] = message.NAME
                    while len(self._streamed) > 256:
                        self._streamed.popitem(last=False)
            self._seq = (seq + 1) & 0xFFFF
            transport = self._transport
            assert transport is not None
            try:
                transport.write(frame)
            except Exception as exc:  # unplugged: pyserial raises SerialException or OSError
                self._mark_lost(str(exc) or type(exc).__name__)
                raise LinkLostError(f"{self.name}: link lost ({self.lost})") from None
            self._flush_pending = False
            return seq

    def send(self, message: Message) -> int:
        """Send without waiting (streams such as JOINT_TARGETS); returns the sequence number.

        An ERROR the board sends back for it is kept for `take_stream_error(seq)` and goes
        to "error" subscribers.
        """
        return self._write(message)

    def handshake(self, *, timeout: float | None = None, retries: int | None = None) -> Message:
        """HELLO -> the board's INFO; refuses a board of another schema (BoardSchemaError).

        What every client does first (Board.hello, and `aha estop` without the rest of
        a Board)."""
        schema = self.codec.schema
        try:
            reply = self.request(
                self.codec.messages["hello"](
                    protocol_version=schema.version, schema_hash=schema.hash
                ),
                "info",
                timeout=timeout,
                retries=retries,
            )
        except NoAnswerError:
            raise NoAnswerError(
                f"no answer from {self.name}: is it an AhaRobot board, powered and "
                "running its firmware?"
            ) from None
        try:
            check_board(reply)
        except SchemaMismatchError as exc:
            raise BoardSchemaError(str(exc)) from None
        if isinstance(reply, Rejection):
            raise LinkError(
                f"{self.name}: the board sent an INFO this host cannot read "
                f"({reply.code.name.lower()})"
            )
        return reply

    def request(
        self,
        message: Message,
        reply: str = "ack",
        *,
        match: Callable[[Message], bool] | None = None,
        timeout: float | None = None,
        retries: int | None = None,
    ) -> Any:
        """Send `message` and return its reply (the message named `reply`).

        ERROR replies raise BoardError with the firmware's reason. Without an answer
        within `timeout` s an idempotent command is resent up to `retries` times, then
        NoAnswerError. A frame the board could not decode (CRC, COBS) is resent whatever
        the command, since the board applied nothing of it. For reply="info" a rejected
        INFO frame (a board of another schema) is returned as the decoder's Rejection.
        """
        timeout = self.timeout if timeout is None else timeout
        retries = self.retries if retries is None else retries
        if message.NAME not in IDEMPOTENT:
            retries = 0
        corrupt_resends = 0
        pending = _Pending(reply, match)
        with self._request_lock:
            self._pending = pending
            try:
                attempt = 0
                while True:
                    pending.done.clear()
                    pending.outcome = None
                    self._write(message, pending)
                    if not pending.done.wait(timeout):
                        if attempt < retries:
                            attempt += 1
                            continue
                        tries = f" ({attempt + 1} tries)" if attempt else ""
                        raise NoAnswerError(
                            f"{self.name}: no answer to {message.NAME.upper()} within "
                            f"{timeout * 1000:.0f} ms{tries}"
                        )
                    outcome = pending.outcome
                    if isinstance(outcome, LinkEvent):
                        raise LinkLostError(f"{self.name}: link lost ({outcome.detail})")
                    if isinstance(outcome, Message) and outcome.NAME == "error":
                        if _code_name(outcome.code) in _CORRUPTION and corrupt_resends < 2:
                            corrupt_resends += 1
                            continue
                        raise self.board_error(outcome)
                    return outcome
            finally:
                self._pending = None

    def board_error(self, error: Message) -> BoardError:
        """The exception for an ERROR reply, naming the refused message and field."""
        spec = self.codec.schema.by_id.get(error.ref_id)
        field_path = None
        if spec is not None and error.field != NO_INDEX:
            field_path = spec.field_path(error.field)
        index = None if error.index == NO_INDEX else error.index
        return BoardError(error.code, spec.name if spec else None, field_path, index)

    # -- subscribing ----------------------------------------------------------------------
    def subscribe(self, kinds: str | Iterable[str], callback: Listener) -> Subscription:
        """Call `callback` (in the reader thread: keep it short) for these message names.

        "event" subscribes to LinkEvents, "*" to everything.
        """
        sub = Subscription(self, _kinds(kinds), callback)
        self._add(sub)
        return sub

    def queue(self, kinds: str | Iterable[str], maxsize: int = 4096) -> QueueSubscription:
        """A queue of these messages plus every LinkEvent (use as a context manager)."""
        sub = QueueSubscription(self, _kinds(kinds) | {"event"}, maxsize)
        self._add(sub)
        return sub

    def _add(self, sub: Subscription) -> None:
        with self._state_lock:
            self._subscriptions = (*self._subscriptions, sub)

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._state_lock:
            self._subscriptions = tuple(s for s in self._subscriptions if s is not sub)

    def _publish(self, item: Message | LinkEvent) -> None:
        kind = "event" if isinstance(item, LinkEvent) else item.NAME
        for sub in self._subscriptions:
            if kind in sub.kinds or "*" in sub.kinds:
                try:
                    sub.callback(item)
                except Exception:  # a subscriber's bug must not stop the reader
                    _log().exception("subscriber of %s failed", kind)

    # -- resets ---------------------------------------------------------------------------
    def acknowledge_reset(self) -> None:
        """Forget a reported reset (after the caller re-established its board state)."""
        self.reset_seen = None
        self.reset_suspected = False

    def take_stream_error(self, seq: int) -> Message | None:
        """The ERROR the board sent for streamed frame `seq`, if any (removed)."""
        with self._state_lock:
            return self.stream_errors.pop(seq, None)

    # -- the reader -----------------------------------------------------------------------
    def _read_loop(self, transport: Transport, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                waiting = getattr(transport, "in_waiting", 0)
                data = transport.read(waiting or 1)
            except Exception as exc:  # unplugged or closed under us
                if not stop.is_set():
                    self._mark_lost(str(exc) or type(exc).__name__)
                return
            if data and not stop.is_set():
                for event in self.decoder.feed(data):
                    self._dispatch(event)

    def _mark_lost(self, reason: str) -> None:
        if self.lost is not None:
            return
        self.lost = reason
        event = LinkEvent("lost", reason)
        self._fail_pending(event)
        self._publish(event)

    def _fail_pending(self, event: LinkEvent) -> None:
        pending = self._pending
        if pending is not None:
            pending.offer(event)

    def _dispatch(self, event: Frame | Rejection) -> None:
        pending = self._pending
        if isinstance(event, Rejection):
            if (
                pending is not None
                and pending.reply == "info"
                and event.msg_id == self.codec.messages["info"].ID
                and event.payload is not None
            ):
                pending.offer(event)  # a board of another schema: let the caller name it
            else:
                _log().debug("%s: rejected a frame: %s", self.name, event.code.name.lower())
            return
        message = event.message
        name = message.NAME
        if name in _TICK_SOURCES:
            self._note_tick(message.tick)
        # PONG boot id 0: a firmware from before the field (its default), so it says nothing.
        if name == "info" or (name == "pong" and message.boot_id):
            self._note_boot(message.boot_id)
        if pending is not None and self._answers(pending, message):
            pending.offer(message)
            return
        if name == "error":
            self._note_stream_error(message)
        self._publish(message)

    def _answers(self, pending: _Pending, message: Message) -> bool:
        if message.NAME in _REPLIES_WITH_REF:
            if message.ref_seq not in pending.seqs:
                return False
            return message.NAME in (pending.reply, "error")
        if pending.reply != message.NAME:
            return False
        return pending.match is None or pending.match(message)

    def _note_stream_error(self, error: Message) -> None:
        with self._state_lock:
            if self._streamed.pop(error.ref_seq, None) is None:
                return
            self.stream_errors[error.ref_seq] = error
            while len(self.stream_errors) > 64:
                self.stream_errors.popitem(last=False)

    def _note_tick(self, tick: int) -> None:
        last = self.last_tick
        self.last_tick = tick
        # A u32 tick at 66 Hz wraps after two years; a step back is a reboot.
        stepped_back = last is not None and tick < last and last - tick < 1 << 31
        if stepped_back and not self.reset_suspected:
            self.reset_suspected = True
            self._publish(LinkEvent("reset_suspected", f"tick {last} -> {tick}"))

    def _note_boot(self, boot_id: int) -> None:
        old = self.boot_id
        self.boot_id = boot_id
        if old is not None and boot_id != old:
            event = LinkEvent(
                "reset",
                f"boot id 0x{old:08x} -> 0x{boot_id:08x}",
                old_boot_id=old,
                new_boot_id=boot_id,
            )
            self.reset_seen = event
            self.last_tick = None
            self._publish(event)


def _kinds(kinds: str | Iterable[str]) -> frozenset[str]:
    return frozenset({kinds} if isinstance(kinds, str) else kinds)


def _code_name(code: int) -> str:
    try:
        return default_codec().ErrorCode(int(code)).name.lower()
    except ValueError:
        return ""
