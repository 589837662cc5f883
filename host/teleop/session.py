"""One teleoperation step for the whole robot: the pedals (mode, dead-man, e-stop), each
arm's mapping, the grippers, the lifts, the base and the head.

The head tilts to look at the lifts' carriage height LOOK_AHEAD_M in front of the head,
so the hands stay in view as the lifts move: tilt = atan2(head z - carriage z, LOOK_AHEAD_M).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..kinematics import Description, load
from .mapping import ArmMapping, ArmRobot, ArmStep, HandleLike
from .pedals import Commands, Mode, PedalCommands, PedalState

LOOK_AHEAD_M = 0.45  # where the hands work, in front of the head
MAX_STEP_S = 0.1  # a longer gap between steps (a stalled loop) integrates this much only


@dataclass(frozen=True)
class HeadGeometry:
    head_z: float  # m, the tilt axis above the base frame
    carriage_z: float  # m, the lift carriage with the lift at 0

    @classmethod
    def of(cls, description: Description | None = None) -> HeadGeometry:
        d = description or load()
        if d.head is None:
            raise ValueError("the description has no head")
        lift = d.arm("right").chain.joints[0]
        return cls(float(d.head.joints[0].origin[2, 3]), float(lift.origin[2, 3]))

    def tilt(self, lift_m: float) -> float:
        """rad below the horizontal that looks at the carriage at lift height `lift_m`."""
        return math.atan2(self.head_z - (self.carriage_z + lift_m), LOOK_AHEAD_M)


@dataclass(frozen=True)
class SessionStep:
    t: float
    commands: Commands
    arms: dict[str, ArmStep]
    stopped: bool = False


@dataclass
class TeleopSession:
    robot: ArmRobot
    mappings: dict[str, ArmMapping]
    head: HeadGeometry = field(default_factory=HeadGeometry.of)
    pedals: PedalCommands = field(default_factory=PedalCommands)

    def __post_init__(self) -> None:
        self.stopped = False
        self.grippers = {side: 0.0 for side in self.mappings}
        self._t: float | None = None

    def step(
        self, t: float, handles: dict[str, HandleLike | None], state: PedalState
    ) -> SessionStep:
        """Handle poses (camera frame, None where not tracked) and pedals at time t (s)."""
        dt = 0.0 if self._t is None else min(MAX_STEP_S, max(0.0, t - self._t))
        self._t = t
        if self.stopped or state.estop:
            if not self.stopped:
                self.robot.estop()  # latched: a new session is needed to move again
                self.stopped = True
            return SessionStep(t, Commands(self.pedals.mode, self.pedals.precise), {}, stopped=True)
        commands = self.pedals.update(state)
        for mapping in self.mappings.values():
            mapping.precise = commands.precise  # a change re-engages: the arm does not move
        arms = {side: m.step(handles.get(side), state.dead_man, commands.lift_speed * dt)
                for side, m in self.mappings.items()}  # fmt: skip
        for side in self.mappings:
            closure = min(1.0, max(0.0, self.grippers[side] + commands.gripper_rate * dt))
            if closure != self.grippers[side]:
                self.grippers[side] = closure
                self.robot.set_gripper(side, closure)
        self.robot.drive(commands.v, commands.w)  # zero outside base mode or without dead-man
        lift = float(np.mean([m.q[0] for m in self.mappings.values()]))
        self.robot.set_head_tilt(self.head.tilt(lift))
        return SessionStep(t, commands, arms)

    @property
    def mode(self) -> Mode:
        return self.pedals.mode


class FrameLike(Protocol):
    t: float
    handles: dict[str, HandleLike | None]
    pedals: PedalState


def replay(session: TeleopSession, frames: Iterable[FrameLike]) -> Iterator[SessionStep]:
    """Each frame of a trajectory through the session, in order."""
    for frame in frames:
        yield session.step(frame.t, frame.handles, frame.pedals)
