"""The firmware's board application on the simulated arm and head boards (SIL), driven
through the host link by the Python protocol codec."""

from __future__ import annotations

import random

import pytest
from aharobot.protocol import check_board, default_schema, encode_frame
from aharobot.protocol import messages as m
from aharobot.sil.compute_estimate import compute_us_per_tick
from aharobot.sil.control_core import RAD_PER_COUNT
from aharobot.sil.sil_board import TICK_PERIOD_US, HostEnd, SilBoard, SlotStorage, joint_targets
from aharobot.sim import control_table as ct

BS = m.BoardStatus
JS = m.JointStatus
JF = m.JointFault
COUNT = RAD_PER_COUNT  # one encoder count, rad


def hello(host: HostEnd) -> m.Info:
    msg = m.Hello(protocol_version=1, schema_hash=default_schema().hash)
    infos = [x for x in host.request(msg) if isinstance(x, m.Info)]
    assert len(infos) == 1
    return infos[0]


def ack(host: HostEnd, message: object) -> None:
    seq = host.send(message)[0]
    replies = host.messages()
    acks = [r for r in replies if isinstance(r, m.Ack) and r.ref_seq == seq]
    assert acks, f"no ACK for {message}: {replies}"


def error(host: HostEnd, message: object) -> m.Error:
    seq = host.send(message)[0]
    errors = [r for r in host.messages() if isinstance(r, m.Error) and r.ref_seq == seq]
    assert errors, f"no ERROR for {message}"
    return errors[0]


def last_telemetry(host: HostEnd) -> m.Telemetry:
    tele = host.messages(m.Telemetry)
    assert tele, "no telemetry"
    return tele[-1]


def logs(messages: list[object]) -> list[str]:
    return [x.text for x in messages if isinstance(x, m.Log)]


@pytest.fixture
def arm(sil_arm: SilBoard) -> SilBoard:
    return sil_arm


@pytest.fixture
def host(arm: SilBoard) -> HostEnd:
    return HostEnd(arm)


def enable_all(board: SilBoard, host: HostEnd) -> None:
    ack(host, m.SetTorque(joint_mask=0xFF, enable=True))
    board.step(2)


def stream_to(board: SilBoard, host: HostEnd, goal: list[float], seconds: float) -> None:
    """Teleoperation-style stream: the goal resent every tick for `seconds`."""
    frame = joint_targets(goal)
    for _ in range(round(seconds * 1e6 / board.tick_period_us)):
        host.send(frame)
        board.step()


# Handshake and start-up --------------------------------------------------------------------


def test_handshake_info_matches_the_simulated_board(arm: SilBoard, host: HostEnd) -> None:
    boot = logs(host.messages())
    assert any(line.startswith("boot: arm 'left_arm'") for line in boot)
    info = hello(host)
    check_board(info)  # same schema hash as the host
    assert info.role == m.BoardRole.ARM
    assert info.board_name == "left_arm"
    assert info.tick_period_us == TICK_PERIOD_US
    assert info.servo_count == 12
    assert info.firmware_version == arm.firmware_version
    assert [j.name for j in info.joints] == [j.name for j in arm.sim.spec.joints]
    assert [j.motor_count for j in info.joints] == [len(j.servos) for j in arm.sim.spec.joints]
    seq = host.send(m.Ping(token=0xC0FFEE))[0]
    pong = host.messages(m.Pong)[0]
    assert (pong.ref_seq, pong.token) == (seq, 0xC0FFEE)
    assert pong.boot_id == info.boot_id  # so a reset shows on any PING


def test_boot_id_comes_from_the_glue() -> None:
    with SilBoard.head(boot_id=0xA5A5) as board:
        assert hello(HostEnd(board)).boot_id == 0xA5A5
        board.reboot(boot_id=7)
        assert hello(HostEnd(board)).boot_id == 7


def test_start_up_leaves_every_servo_in_pwm_mode_with_torque_off(arm: SilBoard) -> None:
    for sid in arm.sim.spec.servo_ids:
        table = arm.sim.bus.table(sid)
        assert table[ct.MODE] == ct.MODE_PWM
        assert table[ct.TORQUE_ENABLE] == 0
    assert arm.status_bits & BS.TORQUE == 0


# Torque, targets, telemetry ------------------------------------------------------------------


def test_streamed_targets_are_reached(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    goal = [0.4, -0.3, 0.5, -0.4, 0.6, 0.3]
    stream_to(arm, host, goal, 2.5)
    plant = arm.sim.plant
    for name, q in zip(plant.joint_names, goal, strict=True):
        tol = 4 * COUNT if name in ("shoulder", "elbow") else 12 * COUNT
        assert plant.joint_angle_rad(name) == pytest.approx(q, abs=tol), name
    tele = last_telemetry(host)
    for j, q in enumerate(goal):
        assert tele.joints[j].q_r == pytest.approx(q)
        # Sampled at the last tick, one plant step before the plant's present angle.
        angle = plant.joint_angle_rad(plant.joint_names[j])
        assert tele.joints[j].q == pytest.approx(angle, abs=3 * COUNT)
    assert tele.joints[1].status & JS.AT_TARGET
    assert arm.stats().watchdog_trips == 0


def test_telemetry_content(arm: SilBoard, host: HostEnd) -> None:
    ack(host, m.SetTelemetry(divider=2, health_period_ms=0))
    ack(host, m.SetTorque(joint_mask=0b10, enable=True))  # elbow only
    host.send(joint_targets([(1, 0.5)]))
    arm.step(10)
    tele = host.messages(m.Telemetry)
    assert len(tele) == 5
    assert [t.tick for t in tele] == [0, 2, 4, 6, 8]
    assert [t.time_us for t in tele] == [0, 30_000, 60_000, 90_000, 120_000]
    t = tele[-1]
    assert t.status & BS.TORQUE and not t.status & BS.FAULT
    assert len(t.joints) == 6 and len(t.motors) == 12
    elbow = t.joints[1]
    assert elbow.status & JS.TORQUE_ON and elbow.status & JS.MOVING and elbow.status & JS.HOMED
    assert 0 < elbow.q_s < 0.5 and elbow.v_s > 0 and elbow.q_r == pytest.approx(0.5)
    assert elbow.u_o > 0
    # Servos 8..11 (motors 4..7) mounted +,-,+,-: the PWM signs alternate.
    pwm = [x.pwm for x in t.motors[4:8]]
    assert pwm[0] > 0 and pwm[1] < 0 and pwm[2] > 0 and pwm[3] < 0
    assert all(x.pwm == 0 for x in t.motors[:4])  # shoulder torque off
    assert not t.joints[0].status & JS.TORQUE_ON


def test_servo_health_at_its_period(arm: SilBoard, host: HostEnd) -> None:
    ack(host, m.SetTelemetry(divider=0, health_period_ms=300))
    arm.run(1.0)
    health = host.messages(m.ServoHealth)
    assert 3 <= len(health) <= 5
    last = health[-1]
    assert sorted(s.servo_id for s in last.servos) == sorted(arm.sim.spec.servo_ids)
    for s in last.servos:
        assert s.voltage == pytest.approx(12.0, abs=0.2)
        assert 10 < s.temperature < 60
        assert s.error == 0 and s.comm_errors == 0

def test_head_board_in_servo_position_mode() -> None:
    with SilBoard.head(telemetry_divider=5) as board:
        host = HostEnd(board)
        for sid in (1, 2):
            assert board.sim.bus.table(sid)[ct.MODE] == ct.MODE_POSITION
        enable_all(board, host)
        host.send(joint_targets([0.5, -0.4]))
        board.run(2.0)
        plant = board.sim.plant
        assert plant.joint_angle_rad("pan") == pytest.approx(0.5, abs=0.02)
        assert plant.joint_angle_rad("tilt") == pytest.approx(-0.4, abs=0.02)


# Watchdog -------------------------------------------------------------------------------------


def test_watchdog_stops_streaming_joints_when_the_host_goes_silent(
    arm: SilBoard, host: HostEnd
) -> None:
    enable_all(arm, host)
    # A ramp toward 1.2 rad at 0.8 rad/s, cut off after 0.5 s.
    for k in range(33):
        host.send(joint_targets([(1, min(1.2, 0.8 * 0.015 * k))]))
        arm.step()
    host.messages()
    arm.run(0.29)
    assert not arm.status_bits & BS.COMMAND_TIMEOUT
    arm.run(0.03)
    assert arm.status_bits & BS.COMMAND_TIMEOUT
    assert any("command watchdog" in line for line in logs(host.messages()))
    arm.run(1.0)
    t = last_telemetry(host)
    elbow = t.joints[1]
    assert elbow.status & JS.TORQUE_ON  # hold, not limp
    assert elbow.fault & JF.COMMAND_TIMEOUT
    assert elbow.q_r < 0.45  # stopped short of the 0.4 rad the stream had reached
    assert elbow.v_s == 0
    angle = arm.sim.plant.joint_angle_rad("elbow")
    assert angle == pytest.approx(elbow.q_r, abs=4 * COUNT)
    arm.run(1.0)
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(angle, abs=2 * COUNT)
    # Streaming again resumes the joint.
    stream_to(arm, host, [0.0, 0.1], 1.5)
    assert not arm.status_bits & BS.COMMAND_TIMEOUT
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(0.1, abs=4 * COUNT)


def test_one_shot_target_completes_after_the_host_goes_silent(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    host.send(joint_targets([(1, 0.8)]))  # one frame, as `aha move` sends before exiting
    arm.run(2.5)
    assert not arm.status_bits & BS.COMMAND_TIMEOUT
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(0.8, abs=4 * COUNT)
    assert arm.joint_torque(1)  # torque stays as the user set it
    assert arm.stats().watchdog_trips == 0


def test_two_one_shot_targets_100_ms_apart_run_to_their_end(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    host.send(joint_targets([(1, 0.6)], "one_shot"))
    arm.run(0.1)  # well within the watchdog time: the timing guess would see a stream
    host.send(joint_targets([(1, 0.3)], "one_shot"))
    arm.run(2.5)  # then silence
    assert arm.stats().watchdog_trips == 0
    assert not arm.status_bits & BS.COMMAND_TIMEOUT
    assert arm.joint_fault(1) == 0
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(0.3, abs=4 * COUNT)
    assert arm.joint_torque(1)


def test_a_stream_that_stops_trips_the_watchdog_and_holds(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    for k in range(20):  # a ramp at 0.8 rad/s, marked as a stream, cut off after 0.3 s
        host.send(joint_targets([(1, 0.8 * 0.015 * k)], "stream"))
        arm.step()
    arm.run(0.5)
    assert arm.status_bits & BS.COMMAND_TIMEOUT
    assert arm.stats().watchdog_trips == 1
    arm.run(1.0)
    elbow = last_telemetry(host).joints[1]
    assert elbow.status & JS.TORQUE_ON and elbow.fault & JF.COMMAND_TIMEOUT
    assert elbow.v_s == 0 and elbow.q_r < 0.8 * 0.015 * 19 + 0.05
    held = arm.sim.plant.joint_angle_rad("elbow")
    assert held == pytest.approx(elbow.q_r, abs=4 * COUNT)
    arm.run(1.0)
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(held, abs=2 * COUNT)


def test_telemetry_carries_the_boards_tick_timing(arm: SilBoard, host: HostEnd) -> None:
    arm.run(0.3)
    t = last_telemetry(host)
    stats = arm.stats()
    assert 1000 < t.bus_time_us <= t.tick_time_us < arm.tick_period_us
    assert t.bus_time_us == pytest.approx(stats.last_bus_us, rel=0.2)
    assert t.overruns == stats.overruns == 0
    assert t.status & BS.CONFIG_DEFAULTED  # nothing stored yet
    ack(host, m.SaveConfig())
    arm.step()
    assert not last_telemetry(host).status & BS.CONFIG_DEFAULTED

# E-stop and faults ------------------------------------------------------------------------------

def test_a_servo_that_stops_answering(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    stream_to(arm, host, [0.0, 0.3, 0.0, 0.0, 0.0, 0.2], 1.5)
    arm.faults.disconnect(9)  # one of the four elbow servos
    arm.faults.disconnect(15)  # the gripper's only servo
    arm.run(0.1)
    # A frame naming the faulted gripper is refused whole...
    err = error(host, joint_targets([0.0, 0.4, 0.0, 0.0, 0.0, 0.2]))
    assert err.code == m.ErrorCode.FAULT_ACTIVE and err.index == 5
    # ...so the host streams the healthy joints only.
    stream_to(arm, host, [0.0, 0.4, 0.0, 0.0, 0.0], 1.5)
    t = last_telemetry(host)
    assert t.joints[1].fault == 0  # measured by the other three
    assert t.joints[1].status & JS.TORQUE_ON
    assert arm.sim.plant.joint_angle_rad("elbow") == pytest.approx(0.4, abs=6 * COUNT)
    assert t.joints[5].fault & JF.SERVO_TIMEOUT
    assert not t.joints[5].status & JS.TORQUE_ON
    assert t.motors[11].pwm == 0
    assert t.status & BS.SERVO_BUS_ERROR
    assert arm.stats().sync_read_failures > 0
    assert arm.stats().overruns == 0  # the silent last servo costs 3 timeouts, within budget


def test_fault_log_lines_for_a_lost_servo(arm: SilBoard, host: HostEnd) -> None:
    enable_all(arm, host)
    host.messages()
    arm.faults.disconnect(15)
    arm.run(0.2)
    lines = logs(host.messages())
    assert any("servo 15 (gripper) dropped" in line for line in lines)
    assert any("joint gripper fault" in x and "no valid position reading" in x for x in lines)
    assert error(host, joint_targets([(5, 0.1)])).code == m.ErrorCode.FAULT_ACTIVE
    arm.faults.reconnect(15)
    ack(host, m.ClearFault(joint_mask=1 << 5))
    ack(host, m.SetTorque(joint_mask=1 << 5, enable=True))

def test_missing_servo_at_start_up_faults_only_its_joint() -> None:
    board = SilBoard.arm(telemetry_divider=1, start=False)
    board.faults.disconnect(12)
    board.start()
    host = HostEnd(board)
    assert board.joint_fault(2) & JF.SERVO_TIMEOUT
    assert error(host, m.SetTorque(joint_mask=0b100, enable=True)).code == m.ErrorCode.FAULT_ACTIVE
    ack(host, m.SetTorque(joint_mask=0b011, enable=True))
    stream_to(board, host, [0.2, 0.2], 1.5)
    assert board.sim.plant.joint_angle_rad("shoulder") == pytest.approx(0.2, abs=4 * COUNT)
    hello(host)
    assert board.stats().overruns == 0
    board.close()


# Host link ---------------------------------------------------------------------------------------


def test_garbage_on_the_host_link(arm: SilBoard, host: HostEnd) -> None:
    rng = random.Random(5)
    host.messages()
    for _ in range(50):
        arm.write_host(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80))))
        arm.step()
    events = host.receive()
    assert all(isinstance(e.message, (m.Error, m.Telemetry)) for e in events)
    assert any(isinstance(e.message, m.Error) for e in events)
    for sid in arm.sim.spec.servo_ids:
        assert arm.sim.bus.table(sid)[ct.TORQUE_ENABLE] == 0
    arm.write_host(b"\x00")  # end whatever partial frame the noise left
    host.messages()
    hello(host)
    wire = bytearray(encode_frame(m.SetTorque(joint_mask=0xFF, enable=True), 99))
    wire[2] ^= 0x01
    arm.write_host(bytes(wire))
    errs = host.messages(m.Error)
    assert errs[0].code == m.ErrorCode.CRC_MISMATCH
    assert arm.stats().frames_rejected > 0

# Configuration and storage ---------------------------------------------------------------------


def get_config(host: HostEnd, joint: int) -> m.JointConfig:
    host.send(m.GetJointConfig(joint=joint))
    return host.messages(m.JointConfig)[0]

def test_storage_file_survives_the_process(tmp_path) -> None:
    path = tmp_path / "nvs.json"
    with SilBoard.head(storage_path=path) as board:
        host = HostEnd(board)
        cfg = get_config(host, 0)
        cfg.q_max = 1.25
        ack(host, cfg)
        ack(host, m.SaveConfig())
    storage = SlotStorage(path)
    assert storage.slots[0]
    with SilBoard.head(storage=storage) as board:
        assert board.config_source == "stored"
        assert get_config(HostEnd(board), 0).q_max == pytest.approx(1.25)


# Timing -----------------------------------------------------------------------------------------


def test_tick_and_bus_time_figures() -> None:
    with SilBoard.arm() as board:
        board.run(1.0)
        s = board.stats()
        assert s.ticks == 67 and s.overruns == 0 and s.late_ticks == 0
        # SYNC_READ (20 + 12 x 8 bytes) + SYNC_WRITE (44 bytes) = 1600 us on the wire,
        # plus 12 x 20 us reply latency.
        assert s.last_wire_us == 1600
        assert s.last_bus_us == 1840
        assert s.max_bus_us == 1840
        # The board clock advances by bus time and the estimated compute time of a tick.
        compute = compute_us_per_tick("arm")
        assert board.compute_us_per_tick == compute > 0
        assert s.last_tick_us == s.max_tick_us == 1840 + compute
        assert s.mean_tick_us == pytest.approx(s.mean_bus_us + compute)
    with SilBoard.arm(health_period_ms=1000) as board:
        board.run(1.0)
        s = board.stats()
        assert s.max_bus_us == 1840 + 250 + 20  # one 11-byte health read per tick
    with SilBoard.arm(tick_period_us=1840 + compute) as board:
        board.run(0.5)
        assert board.stats().overruns == 0
    # Between the bus time and the tick time: every tick overruns, as the compute
    # estimate says it would on the ESP32; on bus time alone none did.
    between = 1840 + compute // 2
    for charged, overrun_every_tick in ((None, True), (0, False)):
        with SilBoard.arm(tick_period_us=between, compute_us_per_tick=charged) as board:
            board.run(0.2)
            s = board.stats()
            assert s.overruns == (s.ticks if overrun_every_tick else 0)
    with SilBoard.arm(tick_period_us=1500) as board:
        board.run(0.2)
        assert board.stats().overruns == board.stats().ticks


@pytest.mark.parametrize("native_bus", [True, False])
def test_the_compute_estimate_is_charged_once_a_tick_and_reported(native_bus: bool) -> None:
    """The C++ link and its Python reference charge it alike; TELEMETRY reports it in the
    tick time beside the bus time, and a long tick carries the clock into the next one."""
    compute = 500
    period = 2000  # 1840 us of bus time + 500: each tick 340 us too long
    with SilBoard.arm(
        tick_period_us=period, compute_us_per_tick=compute, native_bus=native_bus,
        telemetry_divider=1,
    ) as board:  # fmt: skip
        host = HostEnd(board)
        board.step(10)
        t = [x for x in host.messages() if isinstance(x, m.Telemetry)][-1]
        assert t.tick_time_us == t.bus_time_us + compute == 1840 + compute
        s = board.stats()
        assert s.overruns == s.ticks and s.late_ticks == 0
        assert s.mean_tick_us == pytest.approx(s.mean_bus_us + compute)
        with pytest.raises(ValueError):
            SilBoard.arm(compute_us_per_tick=-1)
