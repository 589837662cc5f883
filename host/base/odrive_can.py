"""An ODrive spoken to over python-can with the CAN Simple protocol (`cansimple`): the
commands the base sends and the feedback it keeps per axis (heartbeat, encoder
estimates, error words), updated by `poll()` from the frames waiting on the bus."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import can

from ..errors import LinkError
from . import cansimple as cs
from .cansimple import Command


@dataclass
class AxisFeedback:
    """What one axis (one CAN node) last said, with the host clock's time of it."""

    node_id: int
    heartbeat: cs.Heartbeat | None = None
    heartbeat_time: float | None = None
    pos_turns: float | None = None
    vel_turns_s: float | None = None
    estimate_time: float | None = None
    estimates: int = 0  # encoder-estimate frames received
    motor_error: cs.MotorError | None = None
    encoder_error: cs.EncoderError | None = None
    controller_error: cs.ControllerError | None = None
    bus_voltage: float | None = None
    bus_current: float | None = None

    @property
    def state(self) -> cs.AxisState | int | None:
        return None if self.heartbeat is None else self.heartbeat.state

    @property
    def axis_error(self) -> cs.AxisError:
        return cs.AxisError.NONE if self.heartbeat is None else self.heartbeat.axis_error


def open_bus(interface: str, channel: str, bitrate: int = cs.DEFAULT_BITRATE) -> can.BusABC:
    """A python-can bus; a missing interface or channel is one-line LinkError."""
    try:
        if interface == "virtual":
            return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise LinkError(f"cannot open CAN {interface} channel {channel!r}: {exc}") from None


@dataclass
class FrameCounters:
    sent: int = 0
    received: int = 0
    ignored: int = 0  # frames of other nodes or commands the base does not read
    send_failures: int = 0
    by_command: dict[int, int] = field(default_factory=dict)


class ODriveCan:
    """The host end of the CAN Simple protocol for a set of ODrive axes (node ids)."""

    def __init__(
        self,
        bus: can.BusABC,
        node_ids: Iterable[int],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.axes = {node: AxisFeedback(node) for node in node_ids}
        self.counters = FrameCounters()

    # -- sending ---------------------------------------------------------------------
    def send(self, node_id: int, command: Command, data: bytes = b"", rtr: bool = False) -> None:
        message = can.Message(
            arbitration_id=cs.arbitration_id(node_id, command),
            is_extended_id=False,
            is_remote_frame=rtr,
            dlc=8 if rtr else len(data),
            data=None if rtr else data,
        )
        try:
            self.bus.send(message)
        except can.CanError as exc:
            self.counters.send_failures += 1
            raise LinkError(f"CAN send to node {node_id} failed: {exc}") from None
        self.counters.sent += 1

    def request(self, node_id: int, command: Command) -> None:
        """A Get_* request (RTR frame); the answer arrives through poll()."""
        self.send(node_id, command, rtr=True)

    def set_axis_state(self, node_id: int, state: cs.AxisState) -> None:
        self.send(node_id, Command.SET_AXIS_REQUESTED_STATE, cs.pack(
            Command.SET_AXIS_REQUESTED_STATE, int(state)))

    def set_controller_modes(
        self, node_id: int, control: cs.ControlMode, input_mode: cs.InputMode
    ) -> None:
        self.send(node_id, Command.SET_CONTROLLER_MODES, cs.pack(
            Command.SET_CONTROLLER_MODES, int(control), int(input_mode)))

    def set_input_pos(self, node_id: int, pos_turns: float) -> None:
        self.send(node_id, Command.SET_INPUT_POS, cs.input_pos_payload(pos_turns))

    def set_input_vel(self, node_id: int, vel_turns_s: float, torque_ff: float = 0.0) -> None:
        self.send(node_id, Command.SET_INPUT_VEL, cs.pack(
            Command.SET_INPUT_VEL, vel_turns_s, torque_ff))

    def set_traj_limits(self, node_id: int, vel: float, accel: float, decel: float) -> None:
        self.send(node_id, Command.SET_TRAJ_VEL_LIMIT, cs.pack(Command.SET_TRAJ_VEL_LIMIT, vel))
        self.send(node_id, Command.SET_TRAJ_ACCEL_LIMITS, cs.pack(
            Command.SET_TRAJ_ACCEL_LIMITS, accel, decel))

    def estop(self, node_id: int) -> None:
        self.send(node_id, Command.ESTOP)

    def clear_errors(self, node_id: int) -> None:
        self.send(node_id, Command.CLEAR_ERRORS)

    def request_errors(self, node_id: int) -> None:
        """Ask one axis for its motor, encoder and controller errors and its bus voltage."""
        for command in (Command.GET_MOTOR_ERROR, Command.GET_ENCODER_ERROR,
                        Command.GET_CONTROLLER_ERROR, Command.GET_BUS_VOLTAGE_CURRENT):
            self.request(node_id, command)

    # -- receiving -------------------------------------------------------------------
    def poll(self, timeout: float = 0.0) -> int:
        """Read every frame waiting (the first may be waited for up to `timeout` s) into
        the axes' feedback; the number of frames read."""
        count = 0
        message = self.bus.recv(timeout)
        while message is not None:
            count += 1
            self._take(message)
            message = self.bus.recv(0.0)
        return count

    def _take(self, message: can.Message) -> None:
        self.counters.received += 1
        node_id, command = cs.split_id(message.arbitration_id)
        axis = self.axes.get(node_id)
        if axis is None or message.is_extended_id or message.is_remote_frame:
            self.counters.ignored += 1
            return
        self.counters.by_command[command] = self.counters.by_command.get(command, 0) + 1
        now = self.clock()
        data = message.data
        if command == Command.HEARTBEAT:
            axis.heartbeat = cs.Heartbeat.decode(data)
            axis.heartbeat_time = now
        elif command == Command.GET_ENCODER_ESTIMATES:
            axis.pos_turns, axis.vel_turns_s = cs.unpack(Command.GET_ENCODER_ESTIMATES, data)
            axis.estimate_time = now
            axis.estimates += 1
        elif command == Command.GET_MOTOR_ERROR:
            axis.motor_error = cs.MotorError(cs.unpack(Command.GET_MOTOR_ERROR, data)[0])
        elif command == Command.GET_ENCODER_ERROR:
            axis.encoder_error = cs.EncoderError(cs.unpack(Command.GET_ENCODER_ERROR, data)[0])
        elif command == Command.GET_CONTROLLER_ERROR:
            axis.controller_error = cs.ControllerError(
                cs.unpack(Command.GET_CONTROLLER_ERROR, data)[0])
        elif command == Command.GET_BUS_VOLTAGE_CURRENT:
            axis.bus_voltage, axis.bus_current = cs.unpack(Command.GET_BUS_VOLTAGE_CURRENT, data)
        else:
            self.counters.ignored += 1

    def close(self) -> None:
        self.bus.shutdown()
