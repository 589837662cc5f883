"""The joint loop's tick rate set at run time (SET_TICK_RATE) on the SIL arm board."""

from __future__ import annotations

import pytest
from aharobot.errors import UsageError
from aharobot.protocol import default_schema
from aharobot.protocol import messages as m
from aharobot.sil.control_core import RAD_PER_COUNT
from aharobot.sil.serve import tick_period_of
from aharobot.sil.sil_board import TICK_PERIOD_US, HostEnd, SilBoard, joint_targets

FAST_PERIOD_US = 5000  # 200 Hz


def reply_to(host: HostEnd, message: object) -> object:
    seq = host.send(message)[0]
    replies = [r for r in host.messages() if getattr(r, "ref_seq", None) == seq]
    assert len(replies) == 1, replies
    return replies[0]


def test_200_hz_set_at_run_time_ticks_at_5_ms_and_tracks_a_stair(sil_arm: SilBoard) -> None:
    host = HostEnd(sil_arm)
    assert sil_arm.tick_period_us == TICK_PERIOD_US
    assert isinstance(reply_to(host, m.SetTickRate(tick_period_us=FAST_PERIOD_US)), m.Ack)
    assert sil_arm.tick_period_us == FAST_PERIOD_US
    infos = host.request(m.Hello(protocol_version=1, schema_hash=default_schema().hash))
    assert [i.tick_period_us for i in infos if isinstance(i, m.Info)] == [FAST_PERIOD_US]

    ticks_before, t_before = sil_arm.stats().ticks, sil_arm.time_us
    sil_arm.run(1.0)
    assert sil_arm.stats().ticks - ticks_before == 200
    assert sil_arm.time_us - t_before == 1_000_000

    assert isinstance(reply_to(host, m.SetTorque(joint_mask=0xFF, enable=True)), m.Ack)
    plant = sil_arm.sim.plant
    for stair in (0.1, 0.2, 0.3):
        goal = [stair, -stair, 0.0, 0.0, 0.0, 0.0]
        frame = joint_targets(goal)
        for _ in range(round(1.5e6 / FAST_PERIOD_US)):
            host.send(frame)
            sil_arm.step()
        for name, q in zip(plant.joint_names[:2], goal, strict=False):
            assert plant.joint_angle_rad(name) == pytest.approx(q, abs=4 * RAD_PER_COUNT), name
    assert sil_arm.stats().overruns == 0
    # Powered joints: the rate stays.
    refused = reply_to(host, m.SetTickRate(tick_period_us=TICK_PERIOD_US))
    assert isinstance(refused, m.Error) and refused.code == m.ErrorCode.BUSY
    assert sil_arm.tick_period_us == FAST_PERIOD_US


def test_a_rate_the_servo_bus_cannot_serve_is_refused(sil_arm: SilBoard) -> None:
    host = HostEnd(sil_arm)
    sil_arm.step(70)  # a full window of measured bus time
    refused = reply_to(host, m.SetTickRate(tick_period_us=1000))
    assert isinstance(refused, m.Error) and refused.code == m.ErrorCode.OUT_OF_RANGE
    assert sil_arm.tick_period_us == TICK_PERIOD_US


def test_sim_rate_option() -> None:
    assert tick_period_of(200.0) == FAST_PERIOD_US
    assert tick_period_of(66.7) == TICK_PERIOD_US
    assert tick_period_of(400.0) == 2500
    with pytest.raises(UsageError):
        tick_period_of(0.0)
    with SilBoard.arm(tick_period_us=tick_period_of(200.0)) as board:
        assert board.tick_period_us == FAST_PERIOD_US



def test_aha_sim_paces_on_the_tick_period_set_at_run_time() -> None:
    """`aha sim`'s server moves its (wall-paced) time by each board's tick period as it is
    now: an arm at 15 ms beside a lift at 5 ms, then the arm set to 5 ms at run time."""
    from aharobot.sil.serve import BoardServer

    with SilBoard.arm() as arm, SilBoard.lift() as lift:
        server = BoardServer([("left_arm", arm), ("lift", lift)])
        try:
            arm_start_us, lift_ticks = arm.time_us, lift.stats().ticks
            for _ in range(6):
                server.step()
            assert server.time_us == 30_000 == arm.time_us - arm_start_us
            assert lift.stats().ticks - lift_ticks == 6
            host = HostEnd(arm)
            assert isinstance(reply_to(host, m.SetTickRate(tick_period_us=FAST_PERIOD_US)), m.Ack)
            ticks, start_us, arm_us = arm.stats().ticks, server.time_us, arm.time_us
            for _ in range(30):
                server.step()
            assert server.time_us - start_us == 30 * FAST_PERIOD_US == arm.time_us - arm_us
            assert arm.stats().ticks - ticks == 30
            assert server.period_us == FAST_PERIOD_US
        finally:
            server.close()
