"""A powered joint is watched, on the real firmware against the simulated elbow: the
mis-wired elbow (servos 10 and 11 mounted the other way than the defaults say) stops
itself with a stall fault within 0.5 s of its first move, and a well-wired one does not;
an open-loop drive (MOTOR_DRIVE) whose motors fight faults stall after the drive's stall
time, and the same drive of a well-wired elbow moves."""

from __future__ import annotations

import pytest
from aharobot.bench.session import Session, SimSetup
from aharobot.protocol import default_schema
from aharobot.protocol import messages as m
from aharobot.units import RAD_PER_COUNT
from conftest import need_sil_library

ELBOW = "elbow"


def first_fault_after_move(setup: SimSetup, move_counts: float, ticks: int) -> tuple[int, int]:
    """Enable the elbow, hold 20 ticks, then target move_counts away: (fault bits, tick of
    the first fault after the move, -1 if none)."""
    with Session.sim(setup) as s:
        board = s.board
        board.enable(ELBOW)
        with board.link.queue("telemetry", maxsize=4 * ticks) as stream, board.telemetry_on(None):
            state = None
            for k in range(20 + ticks):
                if k == 20:
                    assert state is not None and not state.fault
                    board.set_targets({ELBOW: state.q + move_counts * RAD_PER_COUNT})
                s.transport.step()  # one firmware tick, one TELEMETRY frame
                state = board.joint_states(board.next_telemetry(stream))[ELBOW]
                if k >= 20 and state.fault:
                    return int(state.fault), k - 20
    return 0, -1


@pytest.fixture(autouse=True)
def _sil() -> None:
    need_sil_library()


def test_the_mis_wired_elbow_faults_stall_within_half_a_second_of_its_first_move() -> None:
    fault, tick = first_fault_after_move(SimSetup(flip_servos=(10, 11)), 50.0, 100)
    assert fault & m.JointFault.STALL, fault
    assert 0 <= tick * 0.015 < 0.5


def test_a_well_wired_elbow_moves_without_a_fault_on_a_high_friction_plant() -> None:
    fault, _ = first_fault_after_move(SimSetup(friction_scale=2.0, backlash_deg=2.0), 300.0, 200)
    assert fault == 0


def drive_elbow(setup: SimSetup, pwm: int, ticks: int) -> tuple[int, int, str, float]:
    """A MOTOR_DRIVE renewed every tick (as calibration drives) of +pwm in the joint's
    direction by the configured mounts: (fault bits, ticks until the drive ended or
    faulted, the board's last LOG line, the drive's stall time in s: the schema's factor
    times the joint's stall_ms)."""
    with Session.sim(setup) as s:
        board = s.board
        config = board.joint_config(ELBOW)
        stall_s = default_schema().conventions.drive_stall_factor * config.stall_ms / 1000
        duties = [int(mc.mount) * pwm for mc in config.motors]
        logs: list[str] = []
        with (
            board.link.queue(("telemetry", "log"), maxsize=4 * ticks) as stream,
            board.telemetry_on(None),
        ):
            s.transport.step()  # a first reading: a drive starts from where the motors are
            board.next_telemetry(stream)
            for k in range(ticks):
                board.motor_drive(ELBOW, duties, 0.3)
                s.transport.step()
                tel = board.next_telemetry(stream, on_other=lambda msg: logs.append(msg.text))
                state = board.joint_states(tel)[ELBOW]
                if state.fault or not state.driving:
                    return int(state.fault), k, logs[-1] if logs else "", stall_s
    return 0, ticks, "", stall_s


def test_a_drive_whose_motors_fight_faults_stall_after_the_drive_stall_time() -> None:
    """Servos 10 and 11 mounted the other way than configured: a drive by the configured
    mounts has them push against servos 8 and 9, so the shaft stands still at 400 PWM."""
    fault, tick, log, stall_s = drive_elbow(SimSetup(flip_servos=(10, 11)), 400, 600)
    assert fault & m.JointFault.STALL, (fault, tick, log)
    assert stall_s - 0.1 <= tick * 0.015 <= stall_s + 0.1, (tick, stall_s)
    assert "drive: a motor at high PWM without motion" in log


def test_the_same_drive_of_a_well_wired_elbow_moves_and_ends_without_a_fault() -> None:
    fault, tick, log, _ = drive_elbow(SimSetup(), 400, 600)
    assert fault == 0 and tick < 200, (fault, tick, log)
    assert "turned farther than the drive allows" in log
