"""`aha servo` through an arm board's bus pass-through (BUS_EXCHANGE / BUS_REPLY): the
same tool code, through Feetech's SDK, against the firmware's host build serving a
simulated arm on a pty, and the board's refusals (packets, torque on, e-stop)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
from aharobot import servo_tool
from aharobot.board import Board
from aharobot.errors import EXIT_BOARD, EXIT_USAGE, BoardError
from aharobot.protocol import messages as m
from aharobot.servo_board_port import BoardBusPort
from aharobot.sim import control_table as ct
from aharobot.sim.bus_pty import board_for
from conftest import need_sil_library

pytest.importorskip("scservo_sdk")

SPEED = 4.0  # simulated seconds per wall second while a test talks to the board


class ServedBoard:
    """A SIL board behind a pty, ticking in a thread; `lock` keeps bus changes (plugging
    servos) between ticks."""

    def __init__(self, sil) -> None:
        from aharobot.sil.serve import BoardServer

        self.sil = sil
        self.server = BoardServer([("board", sil)])
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def path(self) -> str:
        return str(self.server.endpoints[0].path)

    def _run(self) -> None:
        period_s = self.server.period_us * 1e-6 / SPEED
        while not self._stop.is_set():
            with self.lock:
                self.server.step()
            time.sleep(period_s)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.server.close()


def serve(sim=None, **kwargs) -> Iterator[ServedBoard]:
    need_sil_library()
    from aharobot.sil.sil_board import SilBoard

    sil = SilBoard(sim, role="arm", name="left_arm", **kwargs)
    served = ServedBoard(sil)
    yield served
    served.close()
    sil.close()


@pytest.fixture
def served() -> Iterator[ServedBoard]:
    yield from serve()


@pytest.fixture
def board(served) -> Iterator[Board]:
    with Board.open(served.path, timeout=1.0) as opened:
        yield opened


@pytest.fixture
def bus(board) -> Iterator[servo_tool.FeetechBus]:
    with servo_tool.FeetechBus(BoardBusPort(board)) as opened:
        yield opened


def arm_ids() -> list[int]:
    return [servo_id for servo_id, _ in servo_tool.layout_slots("arm")]


def test_scan_read_and_write_through_the_board(board, bus):
    servos, garbled = servo_tool.scan(bus)
    assert not garbled
    assert [s.servo_id for s in servos] == arm_ids()
    assert {s.model for s in servos} == {ct.MODEL_STS3215}
    assert {s.mode for s in servos} == {ct.MODE_PWM}  # the board put them in PWM mode
    address, size = servo_tool.register_address("torque_limit")
    bus.write_kept(12, address, size, 321)
    assert bus.read(12, address, size) == 321
    # The board probed servo 12 again after the writes and goes on using it.
    time.sleep(0.2)
    assert board.current_states()["wrist_yaw"].fault == 0


def test_writes_to_a_powered_joint_are_refused_reads_are_not(board, bus):
    board.enable("elbow")  # servos 8-11
    try:
        address, size = servo_tool.register_address("torque_limit")
        with pytest.raises(BoardError, match="torque_on"):
            bus.write(8, address, size, 500)
        bus.write(12, address, size, 500)  # wrist_yaw has torque off
        assert bus.read(8, ct.MODEL, 2) == ct.MODEL_STS3215
        # Renumbering and broadcast writes need every joint off.
        with pytest.raises(BoardError, match="torque_on"):
            servo_tool.set_id(bus, 12, 30)
        with pytest.raises(BoardError, match="torque_on"):
            bus.write(servo_tool.BROADCAST_ID, ct.RETURN_DELAY, 1, 0)
    finally:
        board.disable("elbow")
    bus.write(8, address, size, 500)
    assert bus.read(8, address, size) == 500


def test_the_pass_through_never_switches_torque_on(board, bus):
    with pytest.raises(BoardError, match="not_supported"):
        bus.write(12, ct.TORQUE_ENABLE, 1, 1)
    bus.write(12, ct.TORQUE_ENABLE, 1, 0)
    board.estop()
    with pytest.raises(BoardError, match="estop_active"):
        bus.write(12, ct.RETURN_DELAY, 1, 0)
    assert bus.read(12, ct.PRESENT_VOLTAGE, 1) > 0  # reading is fine during an e-stop
    board.clear_fault()


def test_a_servo_renumbered_away_faults_its_joint_until_it_is_back(board, bus):
    servo_tool.set_id(bus, 15, 30)  # the gripper's servo
    time.sleep(0.3)
    assert board.current_states()["gripper"].fault != 0
    servo_tool.set_id(bus, 30, 15)
    board.clear_fault("gripper")
    assert board.current_states()["gripper"].fault == 0


@pytest.fixture
def served_unplugged() -> Iterator[ServedBoard]:
    """An arm board whose twelve servos are factory-fresh (all id 1) and not connected."""
    sim = board_for(board="arm", factory=True)
    for wiring_id in sim.plant.servo_ids:
        sim.bus.faults.disconnect(wiring_id)
    yield from serve(sim)


def test_setup_through_the_board_of_twelve_factory_fresh_servos(served_unplugged):
    """The servos come fresh from the box, one at a time, numbered through the board's own
    pass-through; CLEAR_FAULT then finds every joint."""
    sim = served_unplugged.sil.sim
    boxes = iter(sim.plant.servo_ids)

    def plug_the_next_one(message: str) -> None:
        with served_unplugged.lock:
            wiring_id = next(boxes)
            sim.bus.faults.reconnect(wiring_id)
            sim.bus.power_cycle(wiring_id)

    with Board.open(served_unplugged.path, timeout=1.0) as board:
        assert all(s.fault != 0 for s in board.current_states().values())  # all missing
        with servo_tool.FeetechBus(BoardBusPort(board)) as bus:
            done = servo_tool.setup(bus, "arm", plug_the_next_one, say=lambda _: None)
        assert done == arm_ids()
        board.clear_fault()
        assert all(s.fault == 0 for s in board.current_states().values())


def test_bad_packets_are_refused_whole(sil_arm):
    from aharobot.sil.sil_board import HostEnd

    host = HostEnd(sil_arm)

    def exchange(*data: int) -> list:
        host.send(m.BusExchange(packet=[m.BusByte(value=b) for b in data]))
        sil_arm.step()
        return [x for x in host.messages() if x.NAME in ("error", "bus_reply")]

    def packet(*data: int) -> list[int]:
        return [*data, ~sum(data[2:]) & 0xFF]

    def refused(answer: list, code: str, index: int | None) -> bool:
        (error,) = answer
        return error.NAME == "error" and error.code == m.ErrorCode[code.upper()] and (
            index is None or error.index == index)  # fmt: skip

    ping = packet(0xFF, 0xFF, 4, 2, 0x01)
    (reply,) = exchange(*ping)
    assert reply.NAME == "bus_reply" and reply.result == m.BusResult.OK
    assert bytes(b.value for b in reply.reply) == bytes(packet(0xFF, 0xFF, 4, 2, 0))
    assert refused(exchange(*ping[:-1], ping[-1] ^ 1), "inconsistent", 5)  # checksum
    assert refused(exchange(0xFE, *ping[1:]), "inconsistent", 0)  # header
    assert refused(exchange(*packet(0xFF, 0xFF, 4, 3, 0x01, 0)), "inconsistent", 3)  # a param
    assert refused(exchange(*packet(0xFF, 0xFF, 0xFE, 4, 0x02, 56, 2)), "inconsistent", 2)
    assert refused(exchange(*packet(0xFF, 0xFF, 4, 4, 0x02, 56, 0)), "out_of_range", 6)
    reg_write, write = 0x04, 0x03
    assert refused(exchange(*packet(0xFF, 0xFF, 4, 4, reg_write, 55, 0)), "not_supported", 4)
    assert refused(exchange(*packet(0xFF, 0xFF, 4, 5, write, 39, 0, 1)), "not_supported", 7)
    assert refused(exchange(*packet(0xFF, 0xFF, 0xFE, 4, 0x03, 5, 9)), "inconsistent", 2)
    assert refused(exchange(*packet(0xFF, 0xFF, 4, 4, 0x03, 5, 12)), "inconsistent", 6)  # taken
    (none,) = exchange(*packet(0xFF, 0xFF, 30, 2, 0x01))  # no servo 30
    assert none.result == m.BusResult.NO_REPLY and none.reply == []


def test_a_lift_board_has_no_bus_to_pass_through():
    need_sil_library()
    from aharobot.sil.sil_board import HostEnd, SilBoard

    lift = SilBoard.lift()
    try:
        host = HostEnd(lift)
        host.send(m.BusExchange(packet=[m.BusByte(value=b) for b in (255, 255, 1, 2, 1, 251)]))
        (error,) = [x for x in host.messages() if x.NAME == "error"]
        assert error.code == m.ErrorCode.NOT_SUPPORTED
    finally:
        lift.close()


def test_the_cli_reaches_the_bus_through_the_board(served, capsys):
    from aharobot.cli.main import main

    assert main(["servo", "--board", served.path, "scan"]) == 0
    assert capsys.readouterr().out.count("model 777") == len(arm_ids())
    assert main(["servo", "--board", served.path, "write", "13", "return_delay", "0"]) == 0
    assert main(["servo", "--board", served.path, "read", "13", "return_delay"]) == 0
    assert capsys.readouterr().out.strip() == "0"
    # One way to the bus at a time, and only at the board's own rate.
    assert main(["servo", "--board", served.path, "--port", "/dev/null", "scan"]) == EXIT_USAGE
    assert "not both" in capsys.readouterr().err
    assert main(["servo", "--board", served.path, "--bus-baud", "500000", "scan"]) == EXIT_USAGE
    assert "runs at 1000000 baud" in capsys.readouterr().err


def test_aha_servo_through_aha_sim(tmp_path):
    """The two commands as a user runs them: `aha sim` serves the arm, `aha servo --board`
    scans it and is refused a write while the joint is on."""
    from test_cli_sim import _serve, aha

    for _, link in _serve(tmp_path):
        scan = aha("servo", "--board", str(link), "scan")
        assert scan.returncode == 0, scan.stderr
        assert scan.stdout.count("model 777") == len(arm_ids())
        assert aha("enable", "gripper", port=link).returncode == 0
        refused = aha("servo", "--board", str(link), "write", "15", "return_delay", "0")
        assert refused.returncode == EXIT_BOARD
        assert "board refused BUS_EXCHANGE: torque_on" in refused.stderr
