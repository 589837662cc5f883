"""The C++ fast path of the virtual bus (firmware/src/sil/sim_bus.cpp, `NativeBusLink`)
answers exactly what the Python model (`ServoBus.transact`, the reference) answers: reply
bytes, timelines and bus time to the last bit, and the same control tables and plant
afterwards, on random exchanges, on the firmware's recorded traffic, under every fault
the bus can inject, and through the whole SIL board."""

from __future__ import annotations

import random

import numpy as np
import pytest
from aharobot.sim import control_table as ct
from aharobot.sim import feetech as ft
from aharobot.sim.board import SimulatedBoard
from aharobot.sim.bus_mirror import NOBODY, PYTHON
from aharobot.sim.params import load_params
from aharobot.sim.spec import arm_board_spec
from conftest import need_sil_library

pytestmark = pytest.mark.usefixtures("sil_library")


@pytest.fixture(scope="module")
def sil_library() -> None:
    need_sil_library()


def twins(seed: int = 0, noise_counts: float = 0.0) -> tuple[SimulatedBoard, SimulatedBoard]:
    """Two equal boards; with encoder noise, the readout draws from the plant's generator."""
    params = load_params(overrides={"encoder": {"noise_counts": noise_counts}})
    board = SimulatedBoard.arm
    return board(seed=seed, params=params), board(seed=seed, params=params)


def link_on(board: SimulatedBoard, *, fast: bool = True):
    from aharobot.sil.bus_link import NativeBusLink

    return NativeBusLink(board.bus, start_us=board.time_us, fast=fast)


def assert_same_state(a: SimulatedBoard, b: SimulatedBoard) -> None:
    assert a.bus.bus_time_us == b.bus.bus_time_us
    ta, tb = a.bus.last_transaction, b.bus.last_transaction
    assert (ta.request_bytes, ta.reply_bytes, ta.duration_us, ta.replies) == (
        tb.request_bytes, tb.reply_bytes, tb.duration_us, tb.replies,
    )  # fmt: skip
    for servo_id in a.plant.servo_ids:
        assert a.bus.table(servo_id) == b.bus.table(servo_id), servo_id
    for name in ("servo_state", "servo_cfg", "joint_state"):
        assert np.array_equal(getattr(a.plant, name), getattr(b.plant, name)), name


def test_the_native_side_assumes_the_python_register_map() -> None:
    from aharobot.sil.bus_link import native_constants

    assert native_constants() == [
        ct.TABLE_SIZE, ct.PRESENT_FIRST, ct.REG_WRITE_FLAG, ct.GOAL_TIME, ft.SYNC_READ,
        ft.SYNC_WRITE, ft.BROADCAST_ID, NOBODY, PYTHON,
    ]  # fmt: skip


def pwm_mode(board_transact, ids) -> None:
    """The firmware's start-up: unlock, PWM mode, lock, torque on."""
    for servo_id in ids:
        board_transact(ft.write(servo_id, ct.LOCK, [0]))
        board_transact(ft.write(servo_id, ct.MODE, [ct.MODE_PWM]))
        board_transact(ft.write(servo_id, ct.LOCK, [1]))
        board_transact(ft.write(servo_id, ct.TORQUE_ENABLE, [1]))


def random_request(rng: random.Random, ids: list[int]) -> bytes:
    """Mostly the per-tick exchanges, with every variation that must leave the fast path."""
    pick = rng.random()
    some = rng.sample([*ids, 1, 2, 40, 253], rng.randint(1, 8))
    if pick < 0.35:
        address = rng.choice([56, 56, 56, 58, 60, 62, 55, 63, 64, 66, 69, 80, 86])
        length = rng.choice([1, 2, 4, 6, 8, 8, 10, 0, 20])
        if rng.random() < 0.2:
            some = some + some[:2]  # an ID twice
        return ft.sync_read(address, length, some)
    if pick < 0.7:
        address = ct.GOAL_TIME if rng.random() < 0.85 else rng.choice([42, 46, 48])
        items = [(sid, ft.encode_u16(rng.randrange(0, 2048))) for sid in some]
        return ft.sync_write(address, items)
    if pick < 0.8:
        servo_id = rng.choice(ids)
        register = rng.choice([ct.MODE, ct.TORQUE_ENABLE, ct.GOAL_TIME, ct.POSITION_OFFSET])
        value = {ct.MODE: [rng.choice([0, 2])], ct.TORQUE_ENABLE: [rng.choice([0, 1, 1, 128])],
                 ct.GOAL_TIME: list(ft.encode_u16(rng.randrange(1024))),
                 ct.POSITION_OFFSET: [rng.choice([0, 0, 5]), 0]}[register]  # fmt: skip
        return ft.write(servo_id, register, value)
    if pick < 0.88:
        return ft.read(rng.choice(ids), rng.choice([56, 40, 65]), rng.choice([2, 8, 15]))
    frame = bytearray(ft.sync_read(56, 8, some))
    mangle = rng.choice(["checksum", "garbage", "two", "cut", "preamble"])
    if mangle == "checksum":
        frame[-1] ^= 0x01
    elif mangle == "garbage":
        frame = bytearray(rng.randbytes(3)) + frame
    elif mangle == "two":
        frame += ft.sync_write_pwm([(rng.choice(ids), 100)])
    elif mangle == "cut":
        frame = frame[:-1]
    else:
        frame = b"\xff" + frame
    return bytes(frame)


def random_event(rng: random.Random, boards, ids: list[int]) -> None:
    """The same fault, plant or supply change on both boards."""
    servo_id, kind = rng.choice(ids), rng.randrange(9)
    power_lost, volts, torque = rng.random() < 0.5, rng.choice([12.04, 3.5, 12.0]), rng.random()
    for board in boards:
        faults = board.bus.faults
        if kind == 0:
            faults.disconnect(servo_id, power_lost=power_lost)
        elif kind == 1:
            faults.set_error_bits(servo_id, ft.ERR_OVERHEAT)
        elif kind == 2:
            faults.drop_replies(servo_id, count=1)
        elif kind == 3:
            faults.corrupt_replies(servo_id, probability=0.3)
        elif kind == 4:
            faults.delay_replies(servo_id, 150.0)
        elif kind == 5:
            faults.clear()
        elif kind == 6:
            board.plant.supply_voltage_V = volts
        elif kind == 7:
            board.bus.power_cycle(servo_id)
        else:
            board.plant.set_external_torque("elbow", 2.0 * torque - 1.0)


@pytest.mark.parametrize(("seed", "noise_counts"), [(1, 0.0), (2, 0.0), (3, 0.0), (4, 0.8)])
def test_random_exchanges_match_the_python_model(seed: int, noise_counts: float) -> None:
    rng = random.Random(seed)
    native, reference = twins(seed, noise_counts)
    link = link_on(native)
    ids = list(native.plant.servo_ids)
    pwm_mode(link.transact, ids)
    pwm_mode(reference.bus.transact, ids)
    for k in range(1500):
        request = random_request(rng, ids)
        reply, timeline = link.transact(request)
        assert reply == reference.bus.transact(request), (k, request.hex())
        assert timeline == list(reference.bus.last_transaction.replies), (k, request.hex())
        if rng.random() < 0.3:
            native.step_us(15_000)
            reference.step_us(15_000)
        if rng.random() < 0.02:
            random_event(rng, (native, reference), ids)
        if k % 100 == 0:
            assert_same_state(native, reference)
    assert_same_state(native, reference)
    assert link.fast_count > 150  # the fast path was taken, and left, many times


def recorded_firmware_traffic(ticks: int) -> list[tuple[int, bytes]]:
    """Every request the firmware made, with the tick it made it in: a board with all
    joints enabled and moving, one servo muted and one with an error bit half-way."""
    from aharobot.protocol import messages as m
    from aharobot.sil.sil_board import HostEnd, SilBoard, joint_targets

    sim = SimulatedBoard.arm()
    record: list[tuple[int, bytes]] = []
    transact = sim.bus.transact
    tick = [0]

    def recording(request, reply_timeout_us=None):
        record.append((tick[0], bytes(request)))
        return transact(request, reply_timeout_us)

    sim.bus.transact = recording
    sil = SilBoard(sim, role="arm", telemetry_divider=1, native_bus=False)
    host = HostEnd(sil)
    host.request(m.SetTorque(joint_mask=0x3F, enable=True))
    host.send(joint_targets([0.05, -0.05, 0.1, 0.0, 0.02, 0.03], "one_shot"))
    for k in range(ticks):
        tick[0] = k
        if k == ticks // 3:
            sim.bus.faults.drop_replies(9, count=2)
        if k == ticks // 2:
            sim.bus.faults.set_error_bits(12, ft.ERR_OVERHEAT)
        sil.step()
    return record


def test_the_firmwares_recorded_traffic_matches_the_python_model() -> None:
    record = recorded_firmware_traffic(120)
    native, reference = twins()
    link = link_on(native)
    tick = 0
    for k, request in record:
        while tick < k:
            native.step_us(15_000)
            reference.step_us(15_000)
            tick += 1
        reply, timeline = link.transact(request)
        assert reply == reference.bus.transact(request)
        assert timeline == list(reference.bus.last_transaction.replies)
    assert_same_state(native, reference)
    assert link.fast_count > 150


def test_reads_and_timeouts_on_the_native_link_match_the_python_link() -> None:
    from aharobot.sil.sil_board import _TimedLink

    rng = random.Random(7)
    native, reference = twins()
    link, python_link = link_on(native), _TimedLink(reference.bus)
    ids = list(native.plant.servo_ids)
    pwm_mode(link.write, ids)
    pwm_mode(python_link.write, ids)
    for _ in range(600):
        request = random_request(rng, ids)
        link.write(request)
        python_link.write(request)
        for _ in range(rng.randint(0, 4)):
            size, timeout = rng.choice([1, 5, 8, 14, 40, 200]), rng.choice([0, 30, 100, 1000])
            assert link.read(size, timeout) == python_link.read(size, timeout)
            assert link.elapsed_us == python_link.elapsed_us
        if rng.random() < 0.2:
            native.step_us(15_000)
            reference.step_us(15_000)
    assert_same_state(native, reference)


@pytest.mark.parametrize("fault", ["none", "mute", "error_bits", "offset"])
def test_the_sil_board_runs_the_same_on_both_links(fault: str) -> None:
    """The firmware on the C++ link and on the Python link: same host bytes, board stats,
    plant and bus, tick for tick, also when a servo goes mute or reports an error."""
    from aharobot.protocol import messages as m
    from aharobot.sil.sil_board import HostEnd, SilBoard, joint_targets

    boards = [
        SilBoard(SimulatedBoard(arm_board_spec()), role="arm", telemetry_divider=1,
                 health_period_ms=100, native_bus=native)
        for native in (True, False)
    ]  # fmt: skip
    hosts = [HostEnd(b) for b in boards]
    for host in hosts:
        host.send(m.SetTorque(joint_mask=0x3F, enable=True))
    for k in range(240):
        for board, host in zip(boards, hosts, strict=True):
            if k % 60 == 0:
                sign = 1 if k % 120 == 0 else -1
                host.send(joint_targets([sign * 0.05] * 6, "one_shot"))
            if k == 80:
                if fault == "mute":
                    board.faults.disconnect(9)
                elif fault == "error_bits":
                    board.faults.set_error_bits(13, ft.ERR_OVERHEAT)
                elif fault == "offset":
                    board.sim.bus.transact(ft.write(12, ct.TORQUE_ENABLE, [ct.CALIBRATE_MIDDLE]))
            board.step()
        native, python = boards
        assert native.read_host() == python.read_host(), k
    assert native.stats().values == python.stats().values
    assert_same_state(native.sim, python.sim)
    assert native._bus_link.fast_count > 300  # the per-tick exchanges went through C++


def test_the_one_kernel_sensor_encoding_equals_the_plants_readout() -> None:
    """The bus encodes a noise-free plant's present values in one kernel; they are what
    encoding `BoardPlant.readout()` gives, in every state of a moving, loaded board."""
    board = SimulatedBoard.arm()
    bus, plant = board.bus, board.plant
    rng = random.Random(5)
    pwm_mode(bus.transact, list(plant.servo_ids))
    for _ in range(60):
        pwm = [(sid, rng.randint(-1000, 1000)) for sid in plant.servo_ids]
        bus.transact(ft.sync_write_pwm(pwm))
        plant.set_external_torque("shoulder", rng.uniform(-3.0, 3.0))
        board.step_us(15_000)
        bus.refresh_present_block()
        fused = bus.mirror.present_rows.copy()
        bus._encode_readout(plant.readout())
        assert np.array_equal(fused, bus.mirror.present_rows)
