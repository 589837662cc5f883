"""Differential-drive kinematics and wheel odometry of the AhaRobot base.

Wheel quantities are in wheel turns (turn, turn/s), positive when the wheel rolls the
robot forward; a motor's mounting sign is applied by the caller (`Base`). Body twist is
(v [m/s] forward, w [rad/s] counter-clockwise seen from above).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

# The robot description owns the base geometry (its [base] table, with the source); it is
# read here with tomllib alone, so that the base does not load the kinematics (numpy).
ROBOT_DESCRIPTION = Path(__file__).resolve().parent.parent / "kinematics" / "astra.toml"
with ROBOT_DESCRIPTION.open("rb") as _file:
    _BASE = tomllib.load(_file)["base"]
AHA_WHEELBASE_M = float(_BASE["wheelbase"])  # m between the wheels' contact points
AHA_WHEEL_DIAMETER_M = float(_BASE["wheel_diameter"])  # m


@dataclass(frozen=True)
class DiffDriveGeometry:
    wheelbase_m: float = AHA_WHEELBASE_M  # between the wheels' contact points
    wheel_diameter_m: float = AHA_WHEEL_DIAMETER_M

    def __post_init__(self) -> None:
        if not (self.wheelbase_m > 0 and self.wheel_diameter_m > 0):
            raise ValueError("wheelbase and wheel diameter must be > 0")

    @property
    def circumference_m(self) -> float:
        return math.pi * self.wheel_diameter_m

    def wheel_speeds(self, v: float, w: float) -> tuple[float, float]:
        """Body twist -> (left, right) wheel speeds in turn/s."""
        half = w * self.wheelbase_m / 2.0
        return (v - half) / self.circumference_m, (v + half) / self.circumference_m

    def body_twist(self, left: float, right: float) -> tuple[float, float]:
        """(left, right) wheel speeds in turn/s -> body twist (m/s, rad/s)."""
        left_m, right_m = left * self.circumference_m, right * self.circumference_m
        return (left_m + right_m) / 2.0, (right_m - left_m) / self.wheelbase_m


def scale_to_limit(left: float, right: float, limit: float) -> tuple[float, float]:
    """Both wheel speeds scaled by one factor so neither exceeds `limit`: the path's
    curvature is kept, only the speed along it drops."""
    peak = max(abs(left), abs(right))
    if peak <= limit or peak == 0.0:
        return left, right
    return left * limit / peak, right * limit / peak


@dataclass(frozen=True)
class Pose:
    x: float = 0.0  # [m]
    y: float = 0.0  # [m]
    theta: float = 0.0  # [rad], unwrapped (a full turn reads 2 pi)


def advance(pose: Pose, d_left_m: float, d_right_m: float, wheelbase_m: float) -> Pose:
    """The pose after the wheels rolled these distances: the exact arc when the heading
    change is not negligible, the straight step (its limit) otherwise."""
    ds = (d_left_m + d_right_m) / 2.0
    dth = (d_right_m - d_left_m) / wheelbase_m
    if abs(dth) < 1e-9:
        dx, dy = ds * math.cos(pose.theta), ds * math.sin(pose.theta)
    else:
        radius = ds / dth
        dx = radius * (math.sin(pose.theta + dth) - math.sin(pose.theta))
        dy = -radius * (math.cos(pose.theta + dth) - math.cos(pose.theta))
    return Pose(pose.x + dx, pose.y + dy, pose.theta + dth)


class WheelOdometry:
    """Pose integrated from the two wheels' absolute positions (turns), as the encoder
    estimates report them; the first reading sets the reference."""

    def __init__(self, geometry: DiffDriveGeometry) -> None:
        self.geometry = geometry
        self.pose = Pose()
        self.distance_m = 0.0  # path length, always growing
        self._last: tuple[float, float] | None = None

    def update(self, left_turns: float, right_turns: float) -> Pose:
        if self._last is not None:
            circumference = self.geometry.circumference_m
            d_left = (left_turns - self._last[0]) * circumference
            d_right = (right_turns - self._last[1]) * circumference
            self.pose = advance(self.pose, d_left, d_right, self.geometry.wheelbase_m)
            self.distance_m += abs(d_left + d_right) / 2.0
        self._last = (left_turns, right_turns)
        return self.pose

    def reset(self) -> None:
        self.pose = Pose()
        self.distance_m = 0.0
        self._last = None
