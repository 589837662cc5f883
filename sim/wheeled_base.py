"""The simulated AhaRobot base: one simulated ODrive whose two axes drive the left and
right wheels, and the chassis pose those wheels really produce (the truth the host's
odometry is checked against; wheels roll without slipping).

    sim = SimWheeledBase.on_virtual_bus("base")      # python-can interface "virtual"
    base = Base(open_bus("virtual", "base"), clock=sim.clock, sleep=sim.advance)

With `clock=sim.clock, sleep=sim.advance` the host and the simulation run in lockstep
(deterministic, faster than real time); `sim.run_in_background()` instead steps it in
a thread at wall-clock pace, for a host on its own clock (`aha drive --sim`).
"""

from __future__ import annotations

from dataclasses import dataclass

import can
from aharobot.base.diff_drive import DiffDriveGeometry, Pose, advance

from .odrive import SUBSTEP_S, AxisParams, RealTimeRunner, SimAxis, SimODrive


@dataclass(frozen=True)
class WheelMount:
    """Which node drives a wheel and the motor's sign (+1: positive turns roll forward)."""

    node_id: int
    sign: int


# The defaults of `aharobot.base.BaseConfig`: ODrive axis0 (node 0) on the left wheel,
# axis1 (node 1) on the right one, mounted mirrored.
LEFT = WheelMount(0, 1)
RIGHT = WheelMount(1, -1)


class SimWheeledBase:
    def __init__(
        self,
        bus: can.BusABC,
        geometry: DiffDriveGeometry | None = None,
        left: WheelMount = LEFT,
        right: WheelMount = RIGHT,
        params: AxisParams | None = None,
    ) -> None:
        self.geometry = geometry or DiffDriveGeometry()
        self.left, self.right = left, right
        self.left_axis = SimAxis(left.node_id, params)
        self.right_axis = SimAxis(right.node_id, params)
        self.odrive = SimODrive(bus, [self.left_axis, self.right_axis])
        self.pose = Pose()
        self.distance_m = 0.0
        self._residual = 0.0
        self._runner: RealTimeRunner | None = None

    @classmethod
    def on_virtual_bus(cls, channel: str, **kwargs) -> SimWheeledBase:
        bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        return cls(bus, **kwargs)

    def clock(self) -> float:
        return self.odrive.time

    def wheel_turns(self) -> tuple[float, float]:
        """The wheels' true angles, in turns forward."""
        return (self.left.sign * self.left_axis.turns, self.right.sign * self.right_axis.turns)

    def wheel_speeds(self) -> tuple[float, float]:
        return (self.left.sign * self.left_axis.turns_s,
                self.right.sign * self.right_axis.turns_s)

    def advance(self, seconds: float) -> None:
        """Run the simulation for `seconds` (whole sub-steps; the rest is carried over)."""
        self._residual += seconds
        circumference = self.geometry.circumference_m
        while self._residual >= SUBSTEP_S * 0.5:
            self._residual -= SUBSTEP_S
            before = self.wheel_turns()
            self.odrive.step(SUBSTEP_S)
            after = self.wheel_turns()
            d_left = (after[0] - before[0]) * circumference
            d_right = (after[1] - before[1]) * circumference
            self.pose = advance(self.pose, d_left, d_right, self.geometry.wheelbase_m)
            self.distance_m += abs(d_left + d_right) / 2.0

    def run_in_background(self, speed: float = 1.0) -> None:
        if self._runner is None:
            self._runner = RealTimeRunner(self.advance, speed)

    def close(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None
        self.odrive.bus.shutdown()
