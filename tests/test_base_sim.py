"""The base end to end against the simulated ODrive on python-can's virtual bus: the
host's Base and the simulation run in lockstep (the host's clock is the simulation's),
so a test drives seconds of motion in a fraction of a second, deterministically."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from aharobot.base import Base, BaseConfig, BaseFault, DriveMode
from aharobot.base.cansimple import AxisError, AxisState, Command, MotorError
from aharobot.base.odrive_can import open_bus
from aharobot.errors import NoAnswerError
from aharobot.sim.odrive import axis_params
from aharobot.sim.wheeled_base import SimWheeledBase

TOLERANCE = 0.02  # the 2 % the base must meet
_channels = itertools.count()


@contextmanager
def lockstep(config: BaseConfig | None = None,
             **sim_kwargs) -> Iterator[tuple[Base, SimWheeledBase]]:
    """An enabled base on a fresh simulated one, closed afterwards."""
    channel = f"test-base-{next(_channels)}"
    sim = SimWheeledBase.on_virtual_bus(channel, **sim_kwargs)
    base = Base(open_bus("virtual", channel), config, clock=sim.clock, sleep=sim.advance)
    try:
        base.enable()
        yield base, sim
    finally:
        base.close()
        sim.close()


@pytest.fixture
def rig() -> Iterator[tuple[Base, SimWheeledBase]]:
    with lockstep() as pair:
        yield pair


def _drive(base: Base, v: float, w: float, seconds: float) -> None:
    base.drive(v, w)
    base.run_for(seconds)
    base.stop()
    assert base.settle(3.0)


@pytest.mark.parametrize("mode", list(DriveMode))
def test_drives_one_metre_straight_and_turns_ninety_degrees(mode: DriveMode) -> None:
    with lockstep(BaseConfig(mode=mode)) as (base, sim):
        _drive(base, 0.2, 0.0, 5.0)  # 1 m
        truth, odometry = sim.pose, base.odometry().pose
        assert truth.x == pytest.approx(1.0, rel=TOLERANCE)
        assert abs(truth.y) < TOLERANCE and abs(truth.theta) < TOLERANCE
        assert odometry.x == pytest.approx(truth.x, rel=TOLERANCE)
        assert abs(odometry.theta - truth.theta) < TOLERANCE * math.pi / 2

        start_heading, start_x = truth.theta, truth.x
        base.reset_odometry()
        _drive(base, 0.0, math.pi / 6, 3.0)  # pi/2
        turned = sim.pose.theta - start_heading
        assert turned == pytest.approx(math.pi / 2, rel=TOLERANCE)
        assert base.odometry().pose.theta == pytest.approx(turned, rel=TOLERANCE)
        assert abs(sim.pose.x - start_x) < 0.01  # turned in place


def test_watchdog_trips_when_the_host_stops_feeding_it(rig) -> None:
    base, sim = rig
    base.drive(0.2, 0.0)
    base.run_for(2.0)  # fed every 0.1 s: no trip
    axes = (sim.left_axis, sim.right_axis)
    assert all(a.state == AxisState.CLOSED_LOOP_CONTROL for a in axes)
    timeout = sim.left_axis.params.watchdog_timeout_s
    base.tick()  # the last frames the axes get
    sim.advance(timeout * 0.8)  # the host is silent, not yet long enough
    assert all(a.state == AxisState.CLOSED_LOOP_CONTROL for a in axes)
    sim.advance(timeout * 0.4)
    for axis in axes:
        assert axis.state == AxisState.IDLE
        assert axis.error & AxisError.WATCHDOG_TIMER_EXPIRED
        assert axis.torque == 0.0
    sim.advance(0.2)  # a heartbeat carries the news
    with pytest.raises(BaseFault, match="watchdog_timer_expired"):
        base.run_for(0.2)
    with pytest.raises(BaseFault):
        base.drive(0.1, 0.0)
    assert "watchdog_timer_expired" in " ".join(base.status().wheels[0].errors)
    base.enable()  # clears the errors and closes the loop again
    assert all(a.state == AxisState.CLOSED_LOOP_CONTROL for a in axes)


def test_the_loop_feeds_an_armed_axis_while_enable_waits() -> None:
    """On a fast simulated clock the thread waiting in enable() may not run for longer
    than the watchdog's timeout; the loop, running meanwhile, keeps the armed axes fed."""
    channel = f"test-base-{next(_channels)}"
    sim = SimWheeledBase.on_virtual_bus(channel)
    starved_s = 2.5 * sim.left_axis.params.watchdog_timeout_s
    base: Base

    def starved_sleep(_: float) -> None:  # the waiting thread sleeps long, the loop runs
        for _ in range(round(starved_s / base.config.period_s)):
            sim.advance(base.config.period_s)
            base.tick()

    base = Base(open_bus("virtual", channel), clock=sim.clock, sleep=starved_sleep)
    try:
        base.enable()
        axes = (sim.left_axis, sim.right_axis)
        assert all(a.state == AxisState.CLOSED_LOOP_CONTROL for a in axes)
        assert all(a.error == AxisError.NONE for a in axes)
    finally:
        base.close()
        sim.close()


@pytest.mark.parametrize(("rate_hz", "trips"), [(2.5, False), (1.5, True)])
def test_a_slow_host_loop_trips_the_watchdog(rate_hz: float, trips: bool) -> None:
    with lockstep(BaseConfig(rate_hz=rate_hz, feedback_timeout_s=2.0)) as (base, sim):
        base.drive(0.1, 0.0)
        period = 1.0 / rate_hz  # 0.4 s or 0.67 s against a 0.5 s watchdog
        assert (period > sim.left_axis.params.watchdog_timeout_s) == trips
        if trips:
            with pytest.raises(BaseFault, match="watchdog"):
                base.run_for(3.0)
        else:
            base.run_for(3.0)
            assert sim.left_axis.error == AxisError.NONE


def test_estop_stops_both_axes(rig) -> None:
    base, sim = rig
    base.drive(0.3, 0.0)
    base.run_for(2.0)
    assert min(abs(s) for s in sim.wheel_speeds()) > 0.5  # turn/s: really moving
    base.estop()
    sim.advance(0.005)  # the frames are handled on the ODrive's next loop
    for axis in (sim.left_axis, sim.right_axis):
        assert axis.state == AxisState.IDLE
        assert axis.error & AxisError.ESTOP_REQUESTED
        assert axis.torque == 0.0
    with pytest.raises(BaseFault, match="e-stopped"):
        base.drive(0.3, 0.0)
    base.run_for(2.0)  # coasting to rest on rolling resistance; nothing sent
    assert sim.wheel_speeds() == (0.0, 0.0)
    assert all(w.state == "idle" and any("estop_requested" in e for e in w.errors)
               for w in base.status().wheels)
    sent = base.status().frames.sent
    base.run_for(1.0)
    assert base.status().frames.sent == sent  # an e-stopped base sends nothing
    base.enable()
    _drive(base, 0.1, 0.0, 1.0)
    assert sim.left_axis.state == AxisState.CLOSED_LOOP_CONTROL


def test_every_tick_sends_each_axis_its_setpoint(rig) -> None:
    base, _ = rig
    base.drive(0.2, 0.0)
    before = base.odrive.counters.sent
    base.run_for(1.0)
    ticks = round(1.0 * base.config.rate_hz)
    assert base.odrive.counters.sent - before == len(base.nodes) * ticks  # one frame each


def test_setpoint_stays_within_the_lead_of_a_blocked_wheel() -> None:
    config = BaseConfig()
    with lockstep(config, params=axis_params(coulomb_nm=50.0)) as (base, sim):  # stuck wheels
        base.drive(0.5, 0.0)
        base.run_for(8.0)  # 4.6 turns of setpoint if nothing held it back
        assert max(abs(t) for t in sim.wheel_turns()) < 0.01  # the torque limit cannot move it
        for node in base.nodes:
            measured = base.odrive.axes[node].pos_turns
            assert abs(base._setpoints[node] - measured) <= config.max_lead_turns + 1e-6
            assert abs(base._setpoints[node] - measured) > config.max_lead_turns * 0.9


def test_status_decodes_motor_errors(rig) -> None:
    base, sim = rig
    sim.left_axis.motor_error = MotorError.CURRENT_LIMIT_VIOLATION
    sim.left_axis.error |= AxisError.MOTOR_FAILED
    sim.advance(0.2)
    base.request_errors()
    base.tick()
    sim.advance(0.01)
    base.tick()
    left, right = base.status().wheels
    assert left.state == "idle"
    assert left.errors[0] == "motor_failed (see the motor error)"
    assert left.errors[1].startswith("motor: current_limit_violation (")
    assert right.errors == [] and right.bus_voltage == sim.right_axis.params.bus_voltage
    stopped = r"left axis \(node 0\) left closed loop: idle \(motor_failed"
    with pytest.raises(BaseFault, match=stopped):
        base.run_for(0.1)


def test_requests_are_answered_by_the_addressed_axis_only(rig) -> None:
    base, sim = rig
    by_command = base.odrive.counters.by_command
    before = by_command.get(Command.GET_CONTROLLER_ERROR, 0)
    base.odrive.request(base.nodes[0], Command.GET_CONTROLLER_ERROR)
    sim.advance(0.01)
    base.tick()
    assert by_command[Command.GET_CONTROLLER_ERROR] - before == 1


def test_enable_without_an_odrive_on_the_bus_is_no_answer() -> None:
    base = Base(open_bus("virtual", f"test-base-empty-{next(_channels)}"))
    try:
        with pytest.raises(NoAnswerError, match=r"no heartbeat from left .* and right"):
            base.enable(timeout=0.2)
    finally:
        base.close()


def test_background_loop_in_real_time() -> None:
    channel = f"test-base-{next(_channels)}"
    sim = SimWheeledBase.on_virtual_bus(channel)
    sim.run_in_background()
    base = Base(open_bus("virtual", channel), BaseConfig(rate_hz=20.0))
    try:
        base.enable()
        base.start()
        base.drive(0.2, 0.0)
        time.sleep(1.0)
        base.stop()
        time.sleep(1.0)
        odometry, truth = base.odometry().pose, sim.pose
        assert 0.15 < truth.x < 0.3  # about 0.2 m; the threads' timing is the machine's
        assert odometry.x == pytest.approx(truth.x, rel=TOLERANCE)
    finally:
        base.close()
        assert base._thread is None
        time.sleep(0.05)
        assert sim.left_axis.state == AxisState.IDLE  # close() left both axes idle
        sim.close()


def test_a_reader_that_never_enabled_leaves_the_axes_as_they_were(rig) -> None:
    base, sim = rig
    base.drive(0.1, 0.0)
    base.run_for(0.5)
    reader = Base(open_bus("virtual", sim.odrive.bus.channel_id), clock=sim.clock,
                  sleep=sim.advance)
    reader.request_errors()
    reader.run_for(0.2)
    assert reader.status().wheels[0].state == "closed_loop_control"
    reader.close()
    base.run_for(0.5)
    assert sim.left_axis.state == sim.right_axis.state == AxisState.CLOSED_LOOP_CONTROL


def test_enable_fails_on_an_uncalibrated_axis_and_leaves_both_idle() -> None:
    channel = f"test-base-{next(_channels)}"
    sim = SimWheeledBase.on_virtual_bus(channel)
    sim.right_axis.params = axis_params(calibrated=False)
    base = Base(open_bus("virtual", channel), clock=sim.clock, sleep=sim.advance)
    try:
        with pytest.raises(BaseFault, match=r"right idle: invalid_state \(a state was requested"):
            base.enable(timeout=0.3)  # within the other axis's watchdog
        sim.advance(0.01)
        assert sim.left_axis.state == sim.right_axis.state == AxisState.IDLE
        assert sim.left_axis.error == AxisError.NONE  # idled by the host, not by its watchdog
    finally:
        base.close()
        sim.close()
