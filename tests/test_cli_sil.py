"""End to end against the real firmware: the host library and the `aha` CLI driving a
`SilBoard` (the firmware's board application compiled for the host, in lockstep with
the simulated servos).

The library tests use an in-process transport; the CLI tests go through a pseudo-terminal
as a user's `aha --port` does. Board time runs about 15 times faster than wall time.
"""

from __future__ import annotations

import csv
import math
import threading
import time

import numpy as np
import pytest
from aharobot import cli
from aharobot.board import Board
from aharobot.errors import (
    EXIT_BOARD,
    EXIT_OK,
    EXIT_USAGE,
    BoardError,
    BoardFaultError,
    BoardResetError,
    LimitError,
)
from aharobot.link import Link
from aharobot.sil.sil_board import SilBoard
from aharobot.units import RAD_PER_COUNT, parse_position
from conftest import need_sil_library
from test_host_fakeboard import FakeTransport, PtyServer


class SilDevice:
    """A SilBoard behind the receive/tick interface of the test transports."""

    def __init__(self) -> None:
        need_sil_library()
        self.sil = SilBoard.arm("left")
        self.lock = threading.Lock()

    def receive(self, data: bytes) -> bytes:
        with self.lock:
            self.sil.write_host(data)
            return self.sil.read_host()

    def tick(self) -> bytes:
        with self.lock:
            self.sil.step()
            return self.sil.read_host()

    def joint_angle(self, name: str) -> float:
        with self.lock:
            return float(self.sil.sim.plant.joint_angle_rad(name))


@pytest.fixture
def device() -> SilDevice:
    return SilDevice()


@pytest.fixture
def board(device: SilDevice):
    transport = FakeTransport(device, tick_s=0.001)  # type: ignore[arg-type]
    client = Board(Link(transport, timeout=0.25))
    yield client
    client.close()


# -- the library ------------------------------------------------------------------------------
def test_handshake_with_the_real_firmware(board: Board) -> None:
    info = board.info
    assert info.role == "arm" and info.name == "left_arm"
    assert info.joint_names[:2] == ["shoulder", "elbow"] and info.joint("elbow").motor_count == 4
    config = board.joint_config("elbow")
    assert config.q_min < 0 < config.q_max and [mo.servo_id for mo in config.motors] == [
        8,
        9,
        10,
        11,
    ]


def test_move_settles_within_one_count_on_the_simulated_joint(board: Board, device) -> None:
    board.enable("elbow")
    start = device.joint_angle("elbow")
    target = start + math.radians(10)
    result = board.move({"elbow": target}, tolerance=RAD_PER_COUNT, timeout=20.0)
    assert result.settled, result.states["elbow"]
    assert abs(result.error("elbow")) <= RAD_PER_COUNT
    assert abs(device.joint_angle("elbow") - target) <= 2 * RAD_PER_COUNT  # the plant, too


def test_the_firmware_refuses_targets_during_an_estop(board: Board) -> None:
    board.enable("elbow")
    board.estop()
    with pytest.raises(BoardError, match="estop_active"):
        board.enable("elbow")
    with pytest.raises(BoardFaultError, match=r"elbow: fault latched \(estop\)"):
        board.move({"elbow": 0.1}, tolerance=0.01, timeout=2.0)
    board.clear_fault()
    board.enable("elbow")


def test_a_firmware_reset_is_detected_and_can_be_acknowledged(board: Board, device) -> None:
    board.enable("elbow")
    board.ping()
    with device.lock:
        device.sil.reboot(boot_id=77)  # its boot log runs the tick back to 0
    deadline = time.monotonic() + 2
    while not board.link.reset_suspected and time.monotonic() < deadline:
        time.sleep(0.005)
    with pytest.raises(BoardResetError, match="0x00000001 -> 0x0000004d"):
        board.enable("elbow")
    assert board.acknowledge_reset().boot_id == 77
    board.enable("elbow")


def test_limits_come_from_the_boards_configuration(board: Board) -> None:
    q_max = board.joint_config("elbow").q_max
    with pytest.raises(LimitError):
        board.set_targets({"elbow": q_max + 0.1})


# -- the CLI through a pseudo-terminal -----------------------------------------------------------
@pytest.fixture
def port(device: SilDevice):
    with PtyServer(device, tick_s=0.001) as server:  # type: ignore[arg-type]
        yield server.path


def aha(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def measured(port: str, joint: str, ticks: int = 20) -> float:
    """The joint position the firmware measures (its encoders), read through the port and
    averaged over `ticks` (the dither makes a reading flicker by a count)."""
    with (
        Board.open(port) as board,
        board.link.queue("telemetry") as stream,
        board.telemetry_on(rate_hz=None),
    ):
        readings = [board.joint_states(board.next_telemetry(stream))[joint].q for _ in range(ticks)]
    return sum(readings) / len(readings)


def test_cli_jog_moves_the_simulated_joint_by_the_asked_amount(capsys, port, device) -> None:
    assert aha(capsys, "enable", "elbow", "--port", port)[0] == EXIT_OK
    for delta in ("5", "-3deg", "-0.02rad", "40c"):
        expected = parse_position(delta)
        before, plant_before = measured(port, "elbow"), device.joint_angle("elbow")
        code, _, err = aha(capsys, "jog", "elbow", delta, "--tolerance", "1c", "--port", port)
        assert code == EXIT_OK, err
        moved = measured(port, "elbow") - before
        # Settled within 1 count of the target; q is float32 radians, so a difference of
        # two readings carries up to one float32 spacing of rounding.
        rounding = float(np.spacing(np.float32(max(abs(before), abs(before + moved)))))
        assert abs(moved - expected) <= RAD_PER_COUNT + rounding, (delta, moved, err)
        plant_moved = device.joint_angle("elbow") - plant_before  # encoders quantise by floor
        assert abs(plant_moved - expected) <= 2 * RAD_PER_COUNT, (delta, plant_moved)


def test_cli_move_wait_settles_and_record_writes_the_csv(capsys, port, tmp_path) -> None:
    aha(capsys, "enable", "--port", port)
    code, _, err = aha(capsys, "move", "elbow", "15", "--wait", "--port", port)
    assert code == EXIT_OK and "settled in" in err, err
    path = tmp_path / "rec.csv"
    code, _, err = aha(capsys, "record", "--out", str(path), "--seconds", "0.5", "--port", port)
    assert code == EXIT_OK, err
    with path.open() as f:
        rows = list(csv.DictReader(f))
    ticks = sorted({int(r["tick"]) for r in rows})
    assert len(ticks) == 34 and ticks == list(range(ticks[0], ticks[0] + 34))
    elbow = [r for r in rows if r["joint"] == "elbow"]
    assert abs(float(elbow[-1]["q"]) - math.radians(15)) <= 3 * RAD_PER_COUNT
    assert elbow[-1]["pwm4"] != ""  # four motors
    gripper = [r for r in rows if r["joint"] == "gripper"]
    assert gripper[-1]["pwm1"] != "" and gripper[-1]["pwm2"] == ""


def test_cli_status_and_errors(capsys, port) -> None:
    code, out, _ = aha(capsys, "status", "--port", port)
    assert code == EXIT_OK and "elbow" in out and "shoulder" in out
    code, _, err = aha(capsys, "move", "elbow", "500", "--port", port)
    assert code == EXIT_USAGE and "beyond the joint's limits" in err
    code, _, err = aha(capsys, "jog", "knee", "5", "--port", port)
    assert code == EXIT_USAGE and "unknown joint 'knee'" in err
    aha(capsys, "estop", "--port", port)
    code, _, err = aha(capsys, "enable", "--port", port)
    assert code == EXIT_BOARD and "estop_active" in err
    assert aha(capsys, "clear", "--port", port)[0] == EXIT_OK
