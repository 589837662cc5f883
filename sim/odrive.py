"""A simulated ODrive (v3.x, firmware 0.5.x behaviour) on a python-can bus: its axes
answer the CAN Simple protocol of `aharobot.base.cansimple` frame for frame.

Each axis is a calibrated motor driving one wheel: the cascaded position / velocity
controller of ODrive (pos_gain, vel_gain, vel_integrator_gain, torque limit), the input
modes PASSTHROUGH, VEL_RAMP and TRAP_TRAJ (`trap_traj`), a wheel with inertia and
Coulomb plus viscous rolling resistance, an incremental encoder (quantised to its cpr)
read through ODrive's PLL estimator, the axis watchdog (fed by every frame addressed to
the axis, checked in every state; expiry sets WATCHDOG_TIMER_EXPIRED and an armed axis
drops to IDLE) and the cyclic heartbeat and encoder-estimate frames.

Modelled simplifications: the axis knows only IDLE and CLOSED_LOOP_CONTROL (it starts
calibrated unless `calibrated=False`, which refuses closed loop with INVALID_STATE as an
uncalibrated ODrive does; other states are refused with INVALID_STATE); closed loop is
also refused while an error is latched (clear it first, as on the real board, where the closed loop
exits at once); each wheel carries half the robot's mass, so the wheels do not couple
through the chassis.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass, replace

import can
from aharobot.base import cansimple as cs
from aharobot.base.cansimple import AxisError, AxisState, Command, ControlMode, InputMode

from .trap_traj import TrapezoidalTrajectory, plan

SUBSTEP_S = 0.001  # the simulated control loop (ODrive runs at 8 kHz; 1 kHz is enough here)
OVERSPEED_TOLERANCE = 1.2  # controller.config.vel_limit_tolerance default


@dataclass(frozen=True)
class AxisParams:
    """One simulated axis: motor, wheel load, controller and encoder (SI, turns)."""

    inertia_kg_m2: float = 0.075  # wheel + rotor + half of a 30 kg robot at r = 0.0695 m
    coulomb_nm: float = 0.2  # rolling resistance at the wheel
    viscous_nm_per_turn_s: float = 0.05
    torque_limit_nm: float = 8.0
    pos_gain: float = 5.0  # (turn/s)/turn
    vel_gain: float = 10.0  # Nm/(turn/s)
    vel_integrator_gain: float = 50.0  # Nm/turn
    vel_limit: float = 4.0  # turn/s
    vel_ramp_rate: float = 2.0  # turn/s^2, VEL_RAMP
    traj_vel_limit: float = 2.0  # turn/s
    traj_accel_limit: float = 1.0  # turn/s^2
    traj_decel_limit: float = 1.0
    # An 8192-cpr incremental encoder (CUI AMT102-V class). Hall sensors of a 15
    # pole-pair hub motor give 90 cpr: then the integrator hunts a count at rest.
    encoder_cpr: int = 8192
    encoder_bandwidth: float = 200.0  # rad/s, ODrive's PLL (bounded by the 1 ms sub-step)
    enable_watchdog: bool = True
    watchdog_timeout_s: float = 0.5
    bus_voltage: float = 24.0
    calibrated: bool = True  # False: closed loop is refused with INVALID_STATE


class SimAxis:
    """One axis: state machine, controller, wheel and encoder."""

    def __init__(self, node_id: int, params: AxisParams | None = None) -> None:
        self.node_id = node_id
        self.params = params or AxisParams()
        p = self.params
        self.state = AxisState.IDLE
        self.error = AxisError.NONE
        self.motor_error = cs.MotorError.NONE
        self.encoder_error = cs.EncoderError.NONE
        self.controller_error = cs.ControllerError.NONE
        self.control_mode = ControlMode.POSITION_CONTROL
        self.input_mode = InputMode.PASSTHROUGH
        self.traj_limits = (p.traj_vel_limit, p.traj_accel_limit, p.traj_decel_limit)
        self.vel_limit = p.vel_limit
        self.input_pos = self.input_vel = self.input_torque = 0.0
        self.pos_setpoint = self.vel_setpoint = self.torque_setpoint = 0.0
        self.trajectory: TrapezoidalTrajectory | None = None
        self.trajectory_time = 0.0
        self.integrator = 0.0
        self.torque = 0.0
        self.turns = 0.0  # truth: the wheel's angle
        self.turns_s = 0.0
        self.pos_estimate = self.vel_estimate = 0.0
        self.watchdog_left = p.watchdog_timeout_s

    @property
    def trajectory_done(self) -> bool:
        return self.trajectory is None

    # -- frames ----------------------------------------------------------------------
    def handle(self, command: int, data: bytes, rtr: bool) -> list[tuple[Command, bytes]]:
        """Apply one frame addressed to this axis; the frames it answers with."""
        self.watchdog_left = self.params.watchdog_timeout_s  # every frame feeds it
        request = rtr or not data
        if command == Command.ESTOP:
            self.error |= AxisError.ESTOP_REQUESTED
        elif command == Command.SET_AXIS_REQUESTED_STATE:
            self._request_state(cs.unpack(Command.SET_AXIS_REQUESTED_STATE, data)[0])
        elif command == Command.SET_CONTROLLER_MODES:
            self._set_modes(*cs.unpack(Command.SET_CONTROLLER_MODES, data))
        elif command == Command.SET_INPUT_POS:
            pos, vel_ff, torque_ff = cs.unpack(Command.SET_INPUT_POS, data)
            if math.isfinite(pos):
                self.input_pos = pos
                self.input_vel, self.input_torque = vel_ff * cs.FF_SCALE, torque_ff * cs.FF_SCALE
                if self.input_mode == InputMode.TRAP_TRAJ:
                    self._plan()
        elif command == Command.SET_INPUT_VEL:
            vel, torque_ff = cs.unpack(Command.SET_INPUT_VEL, data)
            if math.isfinite(vel) and math.isfinite(torque_ff):
                self.input_vel, self.input_torque = vel, torque_ff
        elif command == Command.SET_TRAJ_VEL_LIMIT:
            (vel,) = cs.unpack(Command.SET_TRAJ_VEL_LIMIT, data)
            if vel > 0:
                self.traj_limits = (vel, *self.traj_limits[1:])
        elif command == Command.SET_TRAJ_ACCEL_LIMITS:
            accel, decel = cs.unpack(Command.SET_TRAJ_ACCEL_LIMITS, data)
            if accel > 0 and decel > 0:
                self.traj_limits = (self.traj_limits[0], accel, decel)
        elif command == Command.SET_LIMITS:
            vel, _current = cs.unpack(Command.SET_LIMITS, data)
            if vel > 0:
                self.vel_limit = vel
        elif request:
            return self._answer(command)
        return []

    def _answer(self, command: int) -> list[tuple[Command, bytes]]:
        values: dict[int, tuple] = {
            Command.GET_MOTOR_ERROR: (int(self.motor_error),),
            Command.GET_ENCODER_ERROR: (int(self.encoder_error),),
            Command.GET_CONTROLLER_ERROR: (int(self.controller_error),),
            Command.GET_ENCODER_ESTIMATES: (self.pos_estimate, self.vel_estimate),
            Command.GET_BUS_VOLTAGE_CURRENT: (self.params.bus_voltage, 0.0),
        }
        if command not in values:
            return []
        return [(Command(command), cs.pack(Command(command), *values[command]))]

    def _request_state(self, requested: int) -> None:
        if requested == AxisState.IDLE:
            self.state = AxisState.IDLE
        elif requested == AxisState.CLOSED_LOOP_CONTROL:
            if not self.params.calibrated:
                self.error |= AxisError.INVALID_STATE
            elif self.error == AxisError.NONE and self.state != AxisState.CLOSED_LOOP_CONTROL:
                self._start_closed_loop()
        elif requested != AxisState.UNDEFINED:
            self.error |= AxisError.INVALID_STATE
            self.state = AxisState.IDLE

    def _start_closed_loop(self) -> None:
        # As ODrive's start_closed_loop_control: hold where the wheel is.
        self.state = AxisState.CLOSED_LOOP_CONTROL
        self.input_pos = self.pos_setpoint = self.pos_estimate
        self.vel_setpoint = self.torque_setpoint = self.integrator = 0.0
        self.input_vel = self.input_torque = 0.0
        self.trajectory = None
        self.watchdog_left = self.params.watchdog_timeout_s

    def _set_modes(self, control: int, input_mode: int) -> None:
        try:
            self.control_mode, self.input_mode = ControlMode(control), InputMode(input_mode)
        except ValueError:
            self.controller_error |= cs.ControllerError.INVALID_INPUT_MODE
            self.error |= AxisError.CONTROLLER_FAILED
            return
        self.input_pos = self.pos_setpoint
        self.trajectory = None

    def _plan(self) -> None:
        v_max, a_max, d_max = self.traj_limits
        self.trajectory = plan(self.input_pos, self.pos_setpoint, self.vel_setpoint,
                               v_max, a_max, d_max)
        self.trajectory_time = 0.0

    # -- time ------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        p = self.params
        if p.enable_watchdog:
            self.watchdog_left -= dt
            if self.watchdog_left <= 0.0:
                self.watchdog_left = 0.0
                self.error |= AxisError.WATCHDOG_TIMER_EXPIRED
        if self.state == AxisState.CLOSED_LOOP_CONTROL and self.error != AxisError.NONE:
            self.state = AxisState.IDLE  # the motor disarms on any error
        self.torque = self._control(dt) if self.state == AxisState.CLOSED_LOOP_CONTROL else 0.0
        if self.state != AxisState.CLOSED_LOOP_CONTROL:
            self.integrator = 0.0
        self._move_wheel(dt)
        self._estimate(dt)

    def _setpoints(self, dt: float) -> None:
        if self.input_mode == InputMode.TRAP_TRAJ:
            if self.trajectory is not None:
                self.trajectory_time += dt
                if self.trajectory_time >= self.trajectory.total_time:
                    self.pos_setpoint, self.vel_setpoint = self.trajectory.eval(1e30)[:2]
                    self.trajectory = None
                else:
                    self.pos_setpoint, self.vel_setpoint, _ = self.trajectory.eval(
                        self.trajectory_time)
            self.torque_setpoint = 0.0
        elif self.input_mode == InputMode.VEL_RAMP:
            step = self.params.vel_ramp_rate * dt
            self.vel_setpoint += max(-step, min(step, self.input_vel - self.vel_setpoint))
            self.torque_setpoint = self.input_torque
        elif self.input_mode == InputMode.PASSTHROUGH:
            self.pos_setpoint, self.vel_setpoint = self.input_pos, self.input_vel
            self.torque_setpoint = self.input_torque

    def _control(self, dt: float) -> float:
        p = self.params
        self._setpoints(dt)
        vel_desired = self.vel_setpoint
        if self.control_mode == ControlMode.POSITION_CONTROL:
            vel_desired += p.pos_gain * (self.pos_setpoint - self.pos_estimate)
        vel_desired = max(-self.vel_limit, min(self.vel_limit, vel_desired))
        vel_error = vel_desired - self.vel_estimate
        torque = self.torque_setpoint + p.vel_gain * vel_error + self.integrator
        if abs(torque) > p.torque_limit_nm:
            torque = math.copysign(p.torque_limit_nm, torque)
            self.integrator *= 0.99  # ODrive's anti-windup while saturated
        else:
            self.integrator += p.vel_integrator_gain * vel_error * dt
        if abs(self.vel_estimate) > self.vel_limit * OVERSPEED_TOLERANCE:
            self.controller_error |= cs.ControllerError.OVERSPEED
            self.error |= AxisError.CONTROLLER_FAILED
        return torque

    def _move_wheel(self, dt: float) -> None:
        p = self.params
        inertia_turns = p.inertia_kg_m2 * 2.0 * math.pi  # Nm per turn/s^2
        drive = self.torque - p.viscous_nm_per_turn_s * self.turns_s
        if self.turns_s == 0.0 and abs(drive) <= p.coulomb_nm:
            return  # static: rolling resistance holds it
        friction = p.coulomb_nm * (math.copysign(1.0, self.turns_s) if self.turns_s
                                   else math.copysign(1.0, drive))
        new_speed = self.turns_s + (drive - friction) * dt / inertia_turns
        if self.turns_s != 0.0 and new_speed * self.turns_s < 0.0 and abs(drive) <= p.coulomb_nm:
            new_speed = 0.0  # friction stops it within the step; it does not reverse it
        self.turns += 0.5 * (self.turns_s + new_speed) * dt
        self.turns_s = new_speed

    def _estimate(self, dt: float) -> None:
        # ODrive's encoder PLL on the quantised count: kp = 2 bw, ki = kp^2 / 4.
        p = self.params
        counts = math.floor(self.turns * p.encoder_cpr)
        kp = 2.0 * p.encoder_bandwidth
        ki = 0.25 * kp * kp
        self.pos_estimate += dt * self.vel_estimate
        delta = counts / p.encoder_cpr - self.pos_estimate
        self.pos_estimate += dt * kp * delta
        self.vel_estimate += dt * ki * delta

    def heartbeat(self) -> bytes:
        return cs.Heartbeat(
            axis_error=self.error,
            state=self.state,
            motor_error=self.motor_error != cs.MotorError.NONE,
            encoder_error=self.encoder_error != cs.EncoderError.NONE,
            controller_error=self.controller_error != cs.ControllerError.NONE,
            trajectory_done=self.trajectory_done,
        ).encode()

    def clear_errors(self) -> None:
        self.error = AxisError.NONE
        self.motor_error = cs.MotorError.NONE
        self.encoder_error = cs.EncoderError.NONE
        self.controller_error = cs.ControllerError.NONE


class SimODrive:
    """Axes on one python-can bus, stepped in simulated time: frames in, control loop,
    cyclic frames out (heartbeat every 100 ms, encoder estimates every 10 ms)."""

    def __init__(self, bus: can.BusABC, axes: list[SimAxis]) -> None:
        self.bus = bus
        self.axes = {axis.node_id: axis for axis in axes}
        self.time = 0.0
        self.frames_in = 0
        self.frames_out = 0
        self._next_heartbeat = 0.0
        self._next_estimate = 0.0

    def step(self, dt: float = SUBSTEP_S) -> None:
        self._receive()
        for axis in self.axes.values():
            axis.step(dt)
        self.time += dt
        if self.time + 1e-9 >= self._next_estimate:
            self._next_estimate += cs.ENCODER_PERIOD_S
            for axis in self.axes.values():
                self._send(axis.node_id, Command.GET_ENCODER_ESTIMATES, cs.pack(
                    Command.GET_ENCODER_ESTIMATES, axis.pos_estimate, axis.vel_estimate))
        if self.time + 1e-9 >= self._next_heartbeat:
            self._next_heartbeat += cs.HEARTBEAT_PERIOD_S
            for axis in self.axes.values():
                self._send(axis.node_id, Command.HEARTBEAT, axis.heartbeat())

    def _receive(self) -> None:
        message = self.bus.recv(0.0)
        while message is not None:
            self.frames_in += 1
            node_id, command = cs.split_id(message.arbitration_id)
            axis = self.axes.get(node_id)
            if axis is not None and not message.is_extended_id:
                if command == Command.CLEAR_ERRORS:  # clears the whole ODrive
                    axis.watchdog_left = axis.params.watchdog_timeout_s
                    for each in self.axes.values():
                        each.clear_errors()
                try:
                    replies = axis.handle(command, bytes(message.data), message.is_remote_frame)
                except struct.error:  # a malformed frame is dropped, as the firmware does
                    replies = []
                for reply_command, payload in replies:
                    self._send(node_id, reply_command, payload)
            message = self.bus.recv(0.0)

    def _send(self, node_id: int, command: Command, payload: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=cs.arbitration_id(node_id, command),
                                  is_extended_id=False, data=payload))
        self.frames_out += 1


def axis_params(**changes: float | int | bool) -> AxisParams:
    """The default parameters with some changed (`AxisParams` field names)."""
    return replace(AxisParams(), **changes)


class RealTimeRunner:
    """Steps a simulation in a thread so that its time follows the wall clock (times
    `speed`); `close()` stops it."""

    def __init__(self, advance, speed: float = 1.0) -> None:
        self._advance = advance
        self._speed = speed
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-odrive", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        start = time.monotonic()
        simulated = 0.0
        while not self._stop.is_set():
            behind = (time.monotonic() - start) * self._speed - simulated
            if behind > 0.0:
                chunk = min(behind, 0.05)  # catch up, but never freeze the loop for long
                self._advance(chunk)
                simulated += chunk
            else:
                self._stop.wait(0.001)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
