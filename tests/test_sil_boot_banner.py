"""The ESP32 ROM's boot banner on UART0, the host link, before the first HELLO.

The ROM bootloader prints its banner at 115200 baud on UART0 at every reset, before the
firmware starts; the link runs at 921600. The host therefore sees the banner bytes
mis-framed before the board's first reply, and a host that was already writing may have
had its bytes cut by the reset. Both must leave the first HELLO working (on the board's
side through the delimiter the host's Link puts before its first frame, which ends any
partial frame the board holds).
"""

from __future__ import annotations

import pytest
from aharobot.board import Board
from aharobot.link import Link
from aharobot.sil.sil_board import SilBoard
from aharobot.sil.sil_transport import SilTransport

pytestmark = pytest.mark.usefixtures("sil_library")

ROM_BAUD = 115200
LINK_BAUD = 921600

# The shape of the ESP32 ROM's banner (power-on reset, boot from flash); the bootloader
# that follows prints nothing at the log level of the Arduino core's sdkconfig.
ROM_BANNER = (
    b"ets Jun  8 2016 00:22:57\r\n\r\n"
    b"rst:0x1 (POWERON_RESET),boot:0x13 (SPI_FAST_FLASH_BOOT)\r\n"
    b"configsip: 0, SPIWP:0xee\r\n"
    b"clk_drv:0x00,q_drv:0x00,d_drv:0x00,cs0_drv:0x00,hd_drv:0x00,wp_drv:0x00\r\n"
    b"mode:DIO, clock div:1\r\n"
    b"load:0x3fff0030,len:1184\r\n"
    b"load:0x40078000,len:13260\r\n"
    b"load:0x40080400,len:3028\r\n"
    b"entry 0x400805e4\r\n"
)


def received_at(data: bytes, sent_baud: int, read_baud: int) -> bytes:
    """What an 8N1 receiver at read_baud makes of bytes sent 8N1 at sent_baud: the line is
    sampled in the middle of each receiver bit; bytes with a bad stop bit are dropped, as
    a UART with framing-error checking does."""
    line: list[int] = []
    for byte in data:
        line += [0, *((byte >> i) & 1 for i in range(8)), 1]
    line += [1] * 10
    duration = len(line) / sent_baud

    def level(t: float) -> int:
        i = int(t * sent_baud)
        return line[i] if i < len(line) else 1

    out = bytearray()
    bit = 1.0 / read_baud
    t = 0.0
    while t < duration:
        if level(t) == 1:
            t += bit / 16  # idle: look for the start bit's falling edge
            continue
        samples = [level(t + (k + 0.5) * bit) for k in range(10)]
        if samples[0] == 0 and samples[9] == 1:
            out.append(sum(b << i for i, b in enumerate(samples[1:9])))
        t += 10 * bit
    return bytes(out)


NOISE = received_at(ROM_BANNER, ROM_BAUD, LINK_BAUD)


def test_the_banner_arrives_at_the_host_as_line_noise() -> None:
    assert NOISE and NOISE != ROM_BANNER
    # The model itself: at equal rates the bytes come through as they were sent.
    assert received_at(ROM_BANNER, LINK_BAUD, LINK_BAUD) == ROM_BANNER


@pytest.mark.parametrize("banner", [ROM_BANNER, NOISE], ids=["as-text", "at-link-baud"])
@pytest.mark.parametrize("into", ["host", "board", "both"])
def test_first_hello_succeeds_after_the_banner(banner: bytes, into: str) -> None:
    """The host's Link and Board over the SIL firmware; the banner is in the host's input
    (where the ROM sends it), in the board's (bytes before the host's first frame), or
    in both, before the first HELLO, which must be answered without a retry."""
    sil = SilBoard.arm()
    transport = SilTransport(sil)
    if into in ("host", "both"):
        transport.feed(banner)
    if into in ("board", "both"):
        sil.write_host(banner)
        sil.step()
    board = Board(Link(transport))
    try:
        info = board.hello(timeout=2.0, retries=0)
        assert info.name == "left_arm"
    finally:
        board.close()
        sil.close()


def test_a_bare_hello_glued_to_garbage_is_refused_whole_and_the_next_one_answered() -> None:
    """Without a delimiter before it, a HELLO that follows stray bytes is the tail of one
    frame that fails its checks: the board answers ERROR and applies nothing (it does not
    retry from later bytes, which could find a frame inside another one's payload). The
    failed frame ended at the HELLO's own delimiter, so the next HELLO is answered."""
    from aharobot.protocol import FrameDecoder, Rejection, default_schema, encode_frame
    from aharobot.protocol import messages as m

    sil = SilBoard.arm()
    try:
        schema = default_schema()
        hello = encode_frame(m.Hello(protocol_version=schema.version, schema_hash=schema.hash), 0)
        decoder = FrameDecoder(receiver="host")
        decoder.feed(sil.read_host())  # the boot LOG lines
        sil.write_host(ROM_BANNER + hello)
        first = [e.message for e in decoder.feed(sil.read_host()) if not isinstance(e, Rejection)]
        assert [msg.NAME for msg in first] == ["error"]
        assert first[0].code in (m.ErrorCode.BAD_COBS, m.ErrorCode.CRC_MISMATCH)
        sil.write_host(hello)
        second = [e.message.NAME for e in decoder.feed(sil.read_host())]
        assert second and second[0] == "info"
    finally:
        sil.close()
