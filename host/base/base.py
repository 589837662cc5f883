"""`Base`: the two-wheel differential base driven by one ODrive over CAN.

    with Base.open("socketcan", "can0") as base:     # or a simulated one, see sim/
        base.enable()                                  # closed loop on both axes
        base.start()                                   # the loop thread, config.rate_hz
        base.drive(0.2, 0.0)                           # m/s, rad/s
        ...
        base.stop()                                    # setpoints stop; axes hold
        print(base.odometry(), base.status())

Position mode (the upstream host's scheme, the default): every tick each wheel's
position setpoint advances by its speed times the tick's time and is kept within
`max_lead_turns` of the wheel's measured position, and goes out as Set_Input_Pos to an
axis in POSITION_CONTROL with the TRAP_TRAJ input mode, whose trapezoid (traj vel/accel
limits) smooths the steps. Velocity mode sends Set_Input_Vel to VELOCITY_CONTROL with
VEL_RAMP. Either way every tick sends a frame to each axis, and that feeds the axis
watchdog (`axis.config.enable_watchdog`): when the host stops, the axes go IDLE.

The loop runs in a thread (`start()`), or a tick at a time (`tick()`, `run_for()`) on
an injected clock and sleep, which is how the simulator runs it in lockstep. Once
`enable()` returns the axes are armed and watched: start the loop (or tick) within the
ODrive's watchdog timeout, or they drop to IDLE.
"""

from __future__ import annotations

import contextlib
import enum
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from ..errors import AhaError, NoAnswerError, UsageError
from . import cansimple as cs
from .cansimple import AxisState, ControlMode, InputMode
from .diff_drive import DiffDriveGeometry, Pose, WheelOdometry, scale_to_limit
from .odrive_can import AxisFeedback, FrameCounters, ODriveCan, open_bus


class DriveMode(enum.Enum):
    POSITION = "position"
    VELOCITY = "velocity"


@dataclass(frozen=True)
class BaseConfig:
    left_node: int = 0  # ODrive axis0's default node id
    right_node: int = 1
    left_sign: int = 1  # +1: positive motor turns roll the wheel forward
    right_sign: int = -1  # the right motor is mounted mirrored
    geometry: DiffDriveGeometry = field(default_factory=DiffDriveGeometry)
    mode: DriveMode = DriveMode.POSITION
    rate_hz: float = 10.0  # upstream: Set_Input_Pos every 0.1 s
    max_lead_turns: float = 2.0  # setpoint kept within this of the measured position
    max_wheel_turns_s: float = 2.0  # wheel speed limit (0.87 m/s on 0.139 m wheels)
    traj_vel_limit: float = 2.5  # turn/s, above max_wheel_turns_s: the host sets the pace
    traj_accel_limit: float = 1.0  # turn/s^2
    traj_decel_limit: float = 1.0
    feedback_timeout_s: float = 0.5  # encoder estimates older than this: a fault

    def __post_init__(self) -> None:
        if self.left_node == self.right_node:
            raise UsageError(f"both wheels on ODrive node {self.left_node}")
        for node in (self.left_node, self.right_node):
            if not 0 <= node <= cs.MAX_NODE_ID:
                raise UsageError(f"ODrive node id {node} outside 0..{cs.MAX_NODE_ID}")
        if self.left_sign not in (1, -1) or self.right_sign not in (1, -1):
            raise UsageError("wheel signs must be +1 or -1")
        if not 0.0 < self.rate_hz <= 1000.0:
            raise UsageError(f"base rate {self.rate_hz} Hz outside (0, 1000]")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


class BaseFault(AhaError):
    """The base cannot drive: e-stopped, an axis out of closed loop, feedback lost."""


@dataclass(frozen=True)
class Odometry:
    pose: Pose
    v: float  # m/s, from the wheels' velocity estimates
    w: float  # rad/s
    distance_m: float  # path length driven


@dataclass(frozen=True)
class WheelStatus:
    name: str
    node_id: int
    state: str
    errors: list[str]  # decoded: axis, then motor, encoder and controller errors
    pos_turns: float | None
    vel_turns_s: float | None
    bus_voltage: float | None
    heartbeat_age_s: float | None


@dataclass(frozen=True)
class BaseStatus:
    enabled: bool
    estopped: bool
    fault: str | None
    wheels: list[WheelStatus]
    odometry: Odometry
    frames: FrameCounters


class Base:
    def __init__(
        self,
        bus: can.BusABC,
        config: BaseConfig | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config or BaseConfig()
        self.clock, self.sleep = clock, sleep
        c = self.config
        self.odrive = ODriveCan(bus, (c.left_node, c.right_node), clock)
        self._signs = {c.left_node: c.left_sign, c.right_node: c.right_sign}
        self._odometry = WheelOdometry(c.geometry)
        self._lock = threading.RLock()
        self._target = (0.0, 0.0)
        self._setpoints: dict[int, float] = {}
        self._integrated_to: float | None = None  # setpoints integrated up to this time
        self._enabled = False
        self._estopped = False
        self._arming = False  # enable() waiting for closed loop: tick() feeds the watchdogs
        self._fault: str | None = None
        self._thread: threading.Thread | None = None
        self._stop_thread = threading.Event()
        self._closed = False
        self._ever_enabled = False  # close() idles only axes this object enabled

    @classmethod
    def open(cls, interface: str, channel: str, config: BaseConfig | None = None,
             bitrate: int = cs.DEFAULT_BITRATE, **kwargs) -> Base:
        return cls(open_bus(interface, channel, bitrate), config, **kwargs)

    @property
    def nodes(self) -> tuple[int, int]:
        return self.config.left_node, self.config.right_node

    # -- bring-up --------------------------------------------------------------------
    def enable(self, timeout: float = 2.0) -> None:
        """Clear errors, set the modes and limits, request closed loop on both axes and
        wait until both report it and their positions arrived."""
        c = self.config
        with self._lock:
            self._estopped = False
            self._fault = None
            self._arming = True
            for node in self.nodes:
                self.odrive.clear_errors(node)
                if c.mode is DriveMode.POSITION:
                    self.odrive.set_controller_modes(node, ControlMode.POSITION_CONTROL,
                                                     InputMode.TRAP_TRAJ)
                    self.odrive.set_traj_limits(node, c.traj_vel_limit, c.traj_accel_limit,
                                                c.traj_decel_limit)
                else:
                    self.odrive.set_controller_modes(node, ControlMode.VELOCITY_CONTROL,
                                                     InputMode.VEL_RAMP)
                self.odrive.set_axis_state(node, AxisState.CLOSED_LOOP_CONTROL)
            asked = self.clock()
        try:
            self._wait(lambda: all(self._closed_loop_since(node, asked) for node in self.nodes),
                       timeout, "closed loop")
        except AhaError:
            self.disable()  # an axis that did arm is not left armed alone
            raise
        finally:
            with self._lock:
                self._arming = False
        with self._lock:
            self._setpoints = {node: self._axis(node).pos_turns or 0.0 for node in self.nodes}
            self._target = (0.0, 0.0)
            self._integrated_to = self.clock()
            self._enabled = self._ever_enabled = True

    def _closed_loop_since(self, node: int, since: float) -> bool:
        axis = self._axis(node)
        return (axis.state == AxisState.CLOSED_LOOP_CONTROL
                and axis.heartbeat_time is not None and axis.heartbeat_time > since
                and axis.estimate_time is not None and axis.estimate_time > since)

    def _wait(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = self.clock() + timeout
        while True:
            with self._lock:
                if self._thread is None:
                    self.odrive.poll()
                if done():
                    return
            if self.clock() >= deadline:
                break
            self.sleep(min(0.01, self.config.period_s))
        wheels = self.status().wheels
        silent = [f"{w.name} (node {w.node_id})" for w in wheels if w.heartbeat_age_s is None]
        if silent:
            raise NoAnswerError(f"base: no heartbeat from {' and '.join(silent)} within "
                                f"{timeout:g} s (bus up? node ids? bitrate?)")
        problems = "; ".join(f"{w.name} {w.state}" + (f": {', '.join(w.errors)}" if w.errors
                                                      else "") for w in wheels)
        raise BaseFault(f"base: no {what} within {timeout:g} s ({problems})")

    def disable(self) -> None:
        """Both axes IDLE (the wheels free-wheel)."""
        with self._lock:
            self._enabled = False
            for node in self.nodes:
                self.odrive.set_axis_state(node, AxisState.IDLE)

    # -- commands --------------------------------------------------------------------
    def drive(self, v: float, w: float) -> None:
        """Body twist target: v m/s forward, w rad/s counter-clockwise; the faster wheel
        is held to `max_wheel_turns_s` (the curvature kept)."""
        if not (math.isfinite(v) and math.isfinite(w)):
            raise UsageError(f"drive: v and w must be finite, got {v}, {w}")
        with self._lock:
            if self._estopped:
                raise BaseFault("base is e-stopped: enable() clears it")
            if self._fault:
                raise BaseFault(f"base fault: {self._fault}")
            if not self._enabled:
                raise BaseFault("base is not enabled: call enable() first")
            self._integrate(self.clock())  # the old target up to now, the new one from now
            self._target = (v, w)

    def stop(self) -> None:
        """Controlled stop: the setpoints stop where they are, the axes hold there."""
        with self._lock:
            if self._enabled:
                self._integrate(self.clock())
            self._target = (0.0, 0.0)
            if self._enabled:
                self._send_setpoints()

    def estop(self) -> None:
        """ODrive Estop to both axes at once: they latch ESTOP_REQUESTED and go IDLE."""
        with self._lock:
            self._estopped = True
            self._enabled = False
            self._target = (0.0, 0.0)
            for node in self.nodes:
                self.odrive.estop(node)

    def request_errors(self) -> None:
        """Ask both axes for their motor, encoder and controller errors (status() shows
        the answers once they arrived)."""
        with self._lock:
            for node in self.nodes:
                self.odrive.request_errors(node)

    # -- the loop --------------------------------------------------------------------
    def tick(self) -> None:
        """One control step: read feedback, update odometry, check the axes, send each
        axis its setpoint (which also feeds its watchdog)."""
        with self._lock:
            self.odrive.poll()
            now = self.clock()
            left, right = (self._axis(node) for node in self.nodes)
            if left.pos_turns is not None and right.pos_turns is not None:
                self._odometry.update(self.config.left_sign * left.pos_turns,
                                      self.config.right_sign * right.pos_turns)
            if not self._enabled:
                if self._arming:  # an axis already armed must not time out before enable()
                    for node in self.nodes:  # returns: any frame to a node feeds its watchdog
                        self.odrive.request(node, cs.Command.GET_ENCODER_ESTIMATES)
                return
            problem = self._check(now)
            if problem:
                self._fault = problem
                self._enabled = False  # stop feeding: the watchdog takes the axes down
                return
            self._integrate(now)
            self._send_setpoints()

    def _check(self, now: float) -> str | None:
        for name, node in zip(("left", "right"), self.nodes, strict=True):
            axis = self._axis(node)
            if axis.state != AxisState.CLOSED_LOOP_CONTROL:
                errors = ", ".join(cs.describe_errors(axis.axis_error)) or "no error"
                return f"{name} axis (node {node}) left closed loop: {_state_name(axis)} ({errors})"
            if axis.estimate_time is None or now - axis.estimate_time > \
                    self.config.feedback_timeout_s:
                return f"{name} axis (node {node}): no encoder estimates for " \
                       f"{self.config.feedback_timeout_s:g} s"
        return None

    def _motor_speeds(self) -> dict[int, float]:
        """Each node's motor speed [turn/s] for the target twist."""
        c = self.config
        wheels = scale_to_limit(*c.geometry.wheel_speeds(*self._target), c.max_wheel_turns_s)
        return {node: self._signs[node] * speed
                for node, speed in zip(self.nodes, wheels, strict=True)}

    def _integrate(self, now: float) -> None:
        """Advance the position setpoints by the target's wheel speeds over the time since
        the last integration (at most three periods: a stalled host does not jump), each
        kept within max_lead_turns of its wheel's measured position."""
        if self._integrated_to is None:
            self._integrated_to = now
        dt = max(0.0, min(now - self._integrated_to, 3.0 * self.config.period_s))
        self._integrated_to = now
        lead = self.config.max_lead_turns
        for node, speed in self._motor_speeds().items():
            measured = self._axis(node).pos_turns or 0.0
            setpoint = self._setpoints.get(node, measured) + speed * dt
            self._setpoints[node] = max(measured - lead, min(measured + lead, setpoint))

    def _send_setpoints(self) -> None:
        if self.config.mode is DriveMode.VELOCITY:
            for node, speed in self._motor_speeds().items():
                self.odrive.set_input_vel(node, speed)
            return
        for node in self.nodes:
            self.odrive.set_input_pos(node, self._setpoints[node])

    def run_for(self, seconds: float, on_tick: Callable[[float], None] | None = None) -> None:
        """Tick at the configured rate for `seconds` on this thread (`on_tick` gets the
        time run so far after each tick); a fault ends it early with BaseFault."""
        start = self.clock()
        end = start + seconds
        while self.clock() < end - 1e-9:
            started = self.clock()
            self.tick()
            if self._fault:
                raise BaseFault(f"base fault: {self._fault}")
            if on_tick is not None:
                on_tick(self.clock() - start)
            self.sleep(max(0.0, self.config.period_s - (self.clock() - started)))

    def settle(self, timeout: float = 2.0, still_turns_s: float = 0.005) -> bool:
        """Tick until both wheels are still (|velocity estimate| below `still_turns_s`)
        or `timeout` s passed; whether they are."""
        start = self.clock()
        while True:
            self.tick()
            speeds = [self._axis(node).vel_turns_s for node in self.nodes]
            if all(s is not None and abs(s) < still_turns_s for s in speeds):
                return True
            if self.clock() - start >= timeout:
                return False
            self.sleep(self.config.period_s)

    def start(self) -> None:
        """Run the loop in a background thread until close()."""
        if self._thread is not None:
            return
        self._stop_thread.clear()
        self._thread = threading.Thread(target=self._loop, name="base-loop", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        period = self.config.period_s
        next_time = self.clock()
        while not self._stop_thread.is_set():
            self.tick()
            next_time += period
            delay = next_time - self.clock()
            if delay < -period:  # fell behind (a stall): restart the schedule
                next_time = self.clock()
            self._stop_thread.wait(max(0.0, delay))

    def stop_thread(self) -> None:
        self._stop_thread.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    # -- reading ---------------------------------------------------------------------
    def _axis(self, node: int) -> AxisFeedback:
        return self.odrive.axes[node]

    def odometry(self) -> Odometry:
        with self._lock:
            left, right = (self._axis(node) for node in self.nodes)
            v = w = 0.0
            if left.vel_turns_s is not None and right.vel_turns_s is not None:
                v, w = self.config.geometry.body_twist(self.config.left_sign * left.vel_turns_s,
                                                       self.config.right_sign * right.vel_turns_s)
            return Odometry(self._odometry.pose, v, w, self._odometry.distance_m)

    def reset_odometry(self) -> None:
        with self._lock:
            self._odometry.reset()

    def status(self) -> BaseStatus:
        with self._lock:
            now = self.clock()
            wheels = [self._wheel_status(name, node, now)
                      for name, node in zip(("left", "right"), self.nodes, strict=True)]
            counters = FrameCounters(**{**vars(self.odrive.counters),
                                        "by_command": dict(self.odrive.counters.by_command)})
            return BaseStatus(self._enabled, self._estopped, self._fault, wheels,
                              self.odometry(), counters)

    def _wheel_status(self, name: str, node: int, now: float) -> WheelStatus:
        axis = self._axis(node)
        errors = cs.describe_errors(axis.axis_error)
        for word, label in ((axis.motor_error, "motor"), (axis.encoder_error, "encoder"),
                            (axis.controller_error, "controller")):
            if word:
                errors += [f"{label}: {text}" for text in cs.describe_errors(word)]
        age = None if axis.heartbeat_time is None else now - axis.heartbeat_time
        return WheelStatus(name, node, _state_name(axis), errors, axis.pos_turns,
                           axis.vel_turns_s, axis.bus_voltage, age)

    # -- closing ---------------------------------------------------------------------
    def close(self, idle: bool = True) -> None:
        """Stop the loop thread, put both axes IDLE if this object enabled them (unless
        `idle` is False) and release the bus. Closing twice is harmless."""
        if self._closed:
            return
        self.stop_thread()
        if idle and self._ever_enabled:
            with contextlib.suppress(AhaError):  # a bus gone: the watchdog stops the axes
                self.disable()
        self._closed = True
        self.odrive.close()

    def __enter__(self) -> Base:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _state_name(axis: AxisFeedback) -> str:
    state = axis.state
    if state is None:
        return "unknown (no heartbeat)"
    return state.name.lower() if isinstance(state, AxisState) else f"state {state}"
