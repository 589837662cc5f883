"""The link and servo bus counters `aha status` shows move as the firmware sees garbage,
forged frames, a sequence jump and misbehaving servos (the firmware's host build behind a
pseudo-terminal, the simulated arm's bus)."""

from __future__ import annotations

import pytest
from aharobot import cli
from aharobot.errors import EXIT_OK
from aharobot.protocol import FrameDecoder, Rejection, encode_frame
from aharobot.protocol import messages as m
from aharobot.protocol.vectors import framed
from aharobot.status_table import BUS_HEADERS, LINK_HEADERS, REJECT_REASONS
from test_cli_sil import SilDevice
from test_host_fakeboard import PtyServer

MUTE_SERVO = 14  # wrist_roll: its replies are lost
DAMAGED_SERVO = 13  # wrist_pitch: a few replies with a wrong checksum
DAMAGED_REPLIES = 4

# Bytes no host sends: cut COBS blocks, a runt, a frame with a forged CRC, a board ->
# host message, an id the schema does not have.
FORGED = (
    b"\x05\x01\x02\x00"
    + b"\x02\x07\x00"
    + framed(0x03, 1234, b"\x01\x02\x03\x04", crc_xor=0x1)
    + encode_frame(m.Ack(ref_seq=1, ref_id=3), 77)
    + framed(0x7F, 78, b"")
)


@pytest.fixture
def device() -> SilDevice:
    return SilDevice()


@pytest.fixture
def port(device: SilDevice):
    with PtyServer(device, tick_s=0.001) as server:  # type: ignore[arg-type]
        yield server.path


def status(capsys, port: str) -> tuple[dict[str, int], str, dict[int, dict[str, str]]]:
    """`aha status`: the host-link counters, the rejections line and the servo bus rows."""
    code = cli.main(["status", "--port", port])
    out, err = capsys.readouterr()
    assert code == EXIT_OK, err
    lines = out.splitlines()
    at = lines.index(next(line for line in lines if line.startswith(LINK_HEADERS[0])))
    link = dict(zip(LINK_HEADERS, map(int, lines[at + 1].split()), strict=True))
    reasons = next(line for line in lines if line.startswith("rejected by reason:"))
    bus_at = lines.index(next(line for line in lines if line.split()[:2] == list(BUS_HEADERS[:2])))
    servos = {}
    for line in lines[bus_at + 1 :]:
        cells = line.split()
        if not cells or not cells[0].isdigit():
            break
        servos[int(cells[0])] = dict(zip(BUS_HEADERS, cells, strict=True))
    return link, reasons, servos


def expected_rejections() -> dict[str, int]:
    """What the protocol's own decoder (the same checks, in the same order) makes of FORGED."""
    counts = dict.fromkeys(REJECT_REASONS, 0)
    for event in FrameDecoder(receiver="board").feed(FORGED):
        assert isinstance(event, Rejection), event
        name = event.code.name.lower()
        key = name if name in counts else "bad_value"
        counts[key] += 1
    return counts


def test_status_shows_the_link_counters_move_with_forged_frames(capsys, port, device) -> None:
    before, reasons, _ = status(capsys, port)
    assert reasons == "rejected by reason: none"
    device.receive(FORGED)  # the board's ERROR replies go nowhere
    device.receive(encode_frame(m.Ping(token=1), 5000))  # a jump in the host's numbering
    after, reasons, _ = status(capsys, port)
    expected = expected_rejections()
    assert {"crc_mismatch", "bad_cobs", "short_frame", "wrong_direction"} <= {
        reason for reason, n in expected.items() if n
    }
    assert after["rejected"] - before["rejected"] == sum(expected.values())
    shown = ", ".join(f"{reason} {n}" for reason, n in expected.items() if n)
    assert reasons == f"rejected by reason: {shown}"
    # The PING, and this status's own frames, were accepted.
    assert after["frames accepted"] > before["frames accepted"] + 1
    # The PING's jump; this status's numbering starting again is no gap (after its HELLO).
    assert after["seq gaps"] - before["seq gaps"] == 1
    assert after["dropped"] == 0 and after["sent"] > before["sent"]


def test_status_shows_a_mute_servos_timeouts_and_damaged_replies(capsys, port, device) -> None:
    _, _, before = status(capsys, port)
    assert before[MUTE_SERVO]["joint"] == "wrist_roll" and before[MUTE_SERVO]["timeouts"] == "0"
    with device.lock:
        device.sil.faults.drop_replies(MUTE_SERVO, probability=1.0)
        device.sil.faults.corrupt_replies(DAMAGED_SERVO, count=DAMAGED_REPLIES)
        device.sil.run(0.3)
    _, _, after = status(capsys, port)
    assert int(after[MUTE_SERVO]["timeouts"]) >= 15  # one per tick's read at least
    damaged = int(after[DAMAGED_SERVO]["checksum"]) - int(before[DAMAGED_SERVO]["checksum"])
    assert damaged == DAMAGED_REPLIES
    for servo_id, row in after.items():
        if servo_id not in (MUTE_SERVO, DAMAGED_SERVO):
            assert row["timeouts"] == "0" and row["checksum"] == "0", row
        assert int(row["requests"]) > int(before[servo_id]["requests"])
