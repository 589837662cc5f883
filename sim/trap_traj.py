"""A trapezoidal trajectory as ODrive's TRAP_TRAJ input mode plans it: from the present
setpoint (position and velocity) to a goal position at rest, within a velocity limit and
separate acceleration and deceleration limits. A new goal re-plans from wherever the
setpoint then is, so a goal that moves every 0.1 s gives a continuous motion.

The profile is a list of constant-acceleration segments; evaluating it at time t gives
(position, velocity, acceleration). Planning is in the goal's direction: a start moving
away from the goal, faster than the limit, or too fast to stop before the goal first
brakes, then the rest is an ordinary accelerate-cruise-decelerate (or triangle) profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Segment:
    duration: float
    accel: float


@dataclass
class TrapezoidalTrajectory:
    x0: float = 0.0
    v0: float = 0.0
    segments: list[Segment] = field(default_factory=list)

    @property
    def total_time(self) -> float:
        return sum(s.duration for s in self.segments)

    def eval(self, t: float) -> tuple[float, float, float]:
        """(position, velocity, acceleration) at t s after the plan started; past the
        end, the final position at rest."""
        x, v = self.x0, self.v0
        for segment in self.segments:
            if t <= segment.duration:
                return x + v * t + 0.5 * segment.accel * t * t, v + segment.accel * t, segment.accel
            x += v * segment.duration + 0.5 * segment.accel * segment.duration**2
            v += segment.accel * segment.duration
            t -= segment.duration
        return x, 0.0 if self.segments else v, 0.0


def plan(goal: float, x0: float, v0: float, v_max: float, a_max: float,
         d_max: float) -> TrapezoidalTrajectory:
    """The profile from (x0, v0) to `goal` at rest; limits must be > 0."""
    if not (v_max > 0 and a_max > 0 and d_max > 0):
        raise ValueError("trajectory limits must be > 0")
    segments: list[Segment] = []
    x, v = x0, v0
    for _ in range(4):  # at most: brake to the limit, brake past the goal, brake back, run
        direction = 1.0 if goal - x > 0 else -1.0 if goal - x < 0 else (-1.0 if v > 0 else 1.0)
        toward = v * direction  # speed toward the goal (negative: moving away)
        distance = abs(goal - x)
        if toward < 0 or toward > v_max:  # brake to 0 (away) or down to the limit
            target = 0.0 if toward < 0 else v_max
            brake = Segment(abs(toward - target) / d_max,
                            math.copysign(d_max, target - toward) * direction)
            x = _advance(x, v, brake)
            v = target * direction  # exactly: no rounding residue to brake again
            segments.append(brake)
            continue
        if toward * toward / (2.0 * d_max) > distance + 1e-12:  # cannot stop in time
            brake = Segment(toward / d_max, -d_max * direction)
            x, v = _advance(x, v, brake), 0.0
            segments.append(brake)
            continue
        segments += _run(distance, toward, v_max, a_max, d_max, direction)
        break
    return TrapezoidalTrajectory(x0, v0, [s for s in segments if s.duration > 0])


def _advance(x: float, v: float, segment: Segment) -> float:
    t = segment.duration
    return x + v * t + 0.5 * segment.accel * t * t


def _run(distance: float, v: float, v_max: float, a_max: float, d_max: float,
         direction: float) -> list[Segment]:
    """Accelerate from speed v (toward the goal, 0 <= v <= v_max), cruise, stop at the goal."""
    accel_distance = (v_max * v_max - v * v) / (2.0 * a_max)
    decel_distance = v_max * v_max / (2.0 * d_max)
    if accel_distance + decel_distance <= distance:
        peak = v_max
        cruise = (distance - accel_distance - decel_distance) / v_max
    else:  # triangle: the peak speed where the two ramps meet
        peak = math.sqrt((2.0 * a_max * d_max * distance + d_max * v * v) / (a_max + d_max))
        peak = max(peak, v)
        cruise = 0.0
    return [
        Segment((peak - v) / a_max, a_max * direction),
        Segment(cruise, 0.0),
        Segment(peak / d_max, -d_max * direction),
    ]
