"""The servo set-up's done criterion, end to end: `aha servo setup arm` through a USB bus
adapter (the virtual bus on its pty bridge) numbers twelve factory-fresh servos plugged in
one at a time, and the firmware's arm board then boots on that same bus (the servos keep
their registers) with every joint found."""

from __future__ import annotations

import pytest
from aharobot import servo_tool
from aharobot.cli.main import main
from aharobot.protocol import default_schema
from aharobot.protocol import messages as m
from aharobot.sim.bus_pty import FACTORY_ID, BusBridge, board_for
from conftest import need_sil_library

pytest.importorskip("scservo_sdk")
from test_servo_tool import tolerant_sdk  # noqa: F401 - a fixture


@pytest.mark.usefixtures("tolerant_sdk")
def test_setup_then_the_arm_board_boots_with_every_joint(monkeypatch, capsys):
    need_sil_library()
    from aharobot.sil.sil_board import HostEnd, SilBoard

    sim = board_for(board="arm", factory=True)
    assert {sim.bus.table(w)[5] for w in sim.plant.servo_ids} == {FACTORY_ID}  # register 5: ID
    prompts: list[str] = []
    with BusBridge(sim) as bridge:
        bridge.unplug_all()
        boxes = iter(bridge.wiring_ids)

        def plug_the_next_one(prompt: str) -> str:
            prompts.append(prompt)
            bridge.plug(next(boxes))
            return ""

        monkeypatch.setattr("builtins.input", plug_the_next_one)
        assert main(["servo", "--port", bridge.path, "setup", "arm"]) == 0
    slots = servo_tool.layout_slots("arm")
    assert len(prompts) == len(slots) == 12
    assert capsys.readouterr().out.count(": ready") == 12

    # The arm is assembled and switched on: the servos power up with what setup kept.
    sim.bus.power_cycle()
    board = SilBoard(sim, role="arm", name="left_arm", telemetry_divider=1)
    try:
        host = HostEnd(board)
        answer = host.request(m.Hello(protocol_version=1, schema_hash=default_schema().hash))
        (info,) = [x for x in answer if isinstance(x, m.Info)]
        logs = [x.text for x in answer if isinstance(x, m.Log)]
        assert logs[0].startswith("boot: arm 'left_arm'") and "12 servos" in logs[0]
        assert not [line for line in logs if "missing" in line or " fault " in line], logs
        board.step(3)
        assert info.servo_count == 12
        assert [j.name for j in info.joints] == list(dict.fromkeys(j for _, j in slots))
        assert all(board.joint_fault(j) == 0 for j in range(board.joint_count))
        telemetry = host.messages(m.Telemetry)[-1]
        assert all(j.fault == 0 for j in telemetry.joints)
        assert all(p.raw >= 0 for p in telemetry.positions)  # every servo read this tick
        assert not telemetry.status & m.BoardStatus.FAULT
        # And it drives them: the elbow's four servos take torque.
        host.send(m.SetTorque(joint_mask=1 << 1, enable=True))
        board.step(2)
        assert board.joint_torque(1) and board.joint_fault(1) == 0
    finally:
        board.close()
