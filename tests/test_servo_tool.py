"""`aha servo` end to end: the tool, through Feetech's SDK, against the virtual bus on its
pty bridge, including a board of twelve factory-fresh servos plugged in one at a time."""

import argparse

import pytest
from aharobot import servo_tool
from aharobot.errors import UsageError
from aharobot.sim import control_table as ct
from aharobot.sim.bus_pty import BusBridge, board_for

sdk = pytest.importorskip("scservo_sdk")
# The SDK's reply wait beyond the bytes' wire time (ms) in the long set-ups: the pty bridge
# answers from a thread of this process, on a shared machine later than a real adapter.
SLOW_BRIDGE_LATENCY_MS = 500


@pytest.fixture
def tolerant_sdk(monkeypatch):
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", SLOW_BRIDGE_LATENCY_MS)


@pytest.fixture
def bridge():
    with BusBridge(board_for([1, 2, 3])) as served:
        yield served


@pytest.fixture
def bus(bridge):
    with servo_tool.FeetechBus(bridge.path) as opened:
        yield opened


def test_scan_lists_every_servo(bus):
    servos, garbled = servo_tool.scan(bus)
    assert not garbled
    assert [s.servo_id for s in servos] == [1, 2, 3]
    first = servos[0]
    assert (first.model, first.firmware, first.mode) == (ct.MODEL_STS3215, "3.9", 0)
    assert (first.voltage_V, first.temperature_C) == (12.0, 25)
    pinged, _ = servo_tool.scan(bus, ids=range(0, 5))
    assert pinged == servos


def test_set_id_renumbers_and_refuses_a_taken_id(bridge, bus):
    servo_tool.set_id(bus, 3, 7)
    with pytest.raises(servo_tool.ServoToolError, match="taken"):
        servo_tool.set_id(bus, 1, 2)
    with pytest.raises(servo_tool.ServoToolError, match="no servo"):
        servo_tool.set_id(bus, 9, 10)
    bridge.power_cycle()  # the new id is kept
    assert [s.servo_id for s in servo_tool.scan(bus)[0]] == [1, 2, 7]


def test_read_and_write_by_register_name(bridge, bus):
    address, size = servo_tool.register_address("max_temperature")
    bus.write_kept(2, address, size, 60)
    bridge.power_cycle()
    assert bus.read(2, address, size) == 60
    assert bus.read(2, *servo_tool.register_address("protection_current")) == 511
    assert servo_tool.register_address("42") == (ct.GOAL_POSITION, 2)
    with pytest.raises(servo_tool.ServoToolError, match="unknown register"):
        servo_tool.register_address("speed_of_light")


def test_twelve_factory_fresh_servos_set_up_one_at_a_time(tolerant_sdk):
    with BusBridge(board_for(board="arm", factory=True)) as bridge:
        bridge.unplug_all()
        boxes = iter(bridge.wiring_ids)  # the user's box of identical servos
        prompts: list[str] = []

        def plug_the_next_one(message: str) -> None:
            prompts.append(message)
            bridge.plug(next(boxes))

        with servo_tool.FeetechBus(bridge.path) as bus:
            done = servo_tool.setup(bus, "arm", plug_the_next_one, say=lambda _: None)
            assert done == list(range(4, 16))
            assert len(prompts) == 12
            assert prompts[0].startswith("connect the servo of shoulder (it becomes id 4)")
            servos, garbled = servo_tool.scan(bus)
            assert not garbled
            assert [s.servo_id for s in servos] == list(range(4, 16))
            assert {s.mode for s in servos} == {ct.MODE_PWM}
            bridge.power_cycle()  # everything was written with the EEPROM unlocked
            assert all(servo_tool.is_configured(bus, i) for i in range(4, 16))
            # A second run finds everything done and asks nothing.
            assert servo_tool.setup(bus, "arm", prompts.append, say=lambda _: None) == done
            assert len(prompts) == 12


def test_setup_refuses_two_new_servos_at_once_and_keeps_the_factory_id_last():
    bridge = BusBridge(board_for(board="head", factory=True))
    with bridge, servo_tool.FeetechBus(bridge.path) as bus:
        # Both fresh servos plugged together: both at id 1, their replies collide.
        prompts: list[str] = []
        with pytest.raises(servo_tool.ServoToolError, match="setup stopped at tilt"):
            servo_tool.setup(bus, "head", prompts.append, say=lambda _: None)
        assert "two servos answer at once" in prompts[0]
        assert servo_tool.scan(bus)[0] == []  # nothing renumbered
        bridge.unplug(2)
        prompts.clear()

        def plug_the_other(message: str) -> None:
            prompts.append(message)
            bridge.plug(2)

        # Tilt first (id 2); pan keeps the factory id 1, so it comes last.
        assert servo_tool.setup(bus, "head", plug_the_other, say=lambda _: None) == [2, 1]
        assert prompts == ["connect the servo of pan (it becomes id 1)"]
        assert [s.servo_id for s in servo_tool.scan(bus)[0]] == [1, 2]


def test_register_builds_the_servo_command(bridge, capsys):
    from aharobot.cli.common import Commands, Parser

    parser = Parser(prog="aha")
    servo_tool.register(Commands(parser))
    args = parser.parse_args(["servo", "--port", bridge.path, "scan"])
    assert args.handler(args) == 0
    assert capsys.readouterr().out.count("model 777") == 3
    args = parser.parse_args(["servo", "--port", bridge.path, "write", "2", "torque_limit", "321"])
    assert args.handler(args) == 0
    args = parser.parse_args(["servo", "--port", bridge.path, "read", "2", "torque_limit"])
    assert args.handler(args) == 0
    assert capsys.readouterr().out.strip() == "321"
    with pytest.raises(UsageError):
        parser.parse_args(["servo", "--port", bridge.path, "scan", "--ids", "7-300"])
    assert isinstance(servo_tool._id_range("0-3"), list)
    with pytest.raises(argparse.ArgumentTypeError):
        servo_tool._id_range("x")
