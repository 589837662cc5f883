"""Straight-line Cartesian moves: the tool point on a line and its orientation turning
about one fixed axis, both timed by one trapezoid of the path parameter, sampled into a
joint stream (one row per sample) for the drives the description names."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .description import Drive
from .transforms import Array, axis_rotation, rotation_log, transform


@dataclass(frozen=True)
class Trapezoid:
    """A rest-to-rest trapezoid over [0, length]: acceleration, cruise, deceleration (a
    triangle when the length is too short to reach v_max)."""

    length: float
    v_max: float
    a_max: float

    def __post_init__(self) -> None:
        if not (self.length >= 0 and self.v_max > 0 and self.a_max > 0):
            raise ValueError("a trapezoid needs length >= 0 and v_max, a_max > 0")

    @property
    def peak_speed(self) -> float:
        return min(self.v_max, math.sqrt(self.length * self.a_max))

    @property
    def ramp_time(self) -> float:
        return self.peak_speed / self.a_max

    @property
    def duration(self) -> float:
        if self.length == 0.0:
            return 0.0
        return (
            2.0 * self.ramp_time
            + (self.length - self.peak_speed * self.ramp_time) / self.peak_speed
        )

    def position(self, t: Array) -> Array:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        v, ramp, end = self.peak_speed, self.ramp_time, self.duration
        accel = 0.5 * self.a_max * t**2
        cruise = 0.5 * v * ramp + v * (t - ramp)
        decel = self.length - 0.5 * self.a_max * (end - t) ** 2
        return np.where(t < ramp, accel, np.where(t <= end - ramp, cruise, decel))


@dataclass(frozen=True)
class Limits:
    """Task-space speed and acceleration of a Cartesian move."""

    speed: float = 0.10  # m/s of the tool point
    acceleration: float = 0.30  # m/s^2
    turn_rate: float = 1.0  # rad/s of the tool's orientation
    turn_acceleration: float = 3.0  # rad/s^2


def path_timing(start: Array, end: Array, limits: Limits) -> Trapezoid:
    """One trapezoid of the path parameter s in [0, 1] that keeps both the line and the
    turn within their limits."""
    distance = float(np.linalg.norm(end[:3, 3] - start[:3, 3]))
    angle = float(np.linalg.norm(rotation_log(end[:3, :3] @ start[:3, :3].T)))
    v_s = min(limits.speed / max(distance, 1e-12), limits.turn_rate / max(angle, 1e-12))
    a_s = min(
        limits.acceleration / max(distance, 1e-12), limits.turn_acceleration / max(angle, 1e-12)
    )
    return Trapezoid(1.0 if distance or angle else 0.0, v_s, a_s)


def interpolate(start: Array, end: Array, s: Array) -> Array:
    """Poses (K, 4, 4) at path parameters s (K,): the line and the one-axis turn."""
    turn = rotation_log(end[:3, :3] @ start[:3, :3].T)
    out = np.empty((len(s), 4, 4))
    for i, si in enumerate(np.asarray(s, dtype=float)):
        rotation = axis_rotation(
            turn / max(np.linalg.norm(turn), 1e-300), np.linalg.norm(turn) * si
        )
        out[i] = transform(
            rotation @ start[:3, :3], start[:3, 3] + si * (end[:3, 3] - start[:3, 3])
        )
    return out


@dataclass(frozen=True)
class JointStream:
    """Joint targets sampled in time: q[k] at t[k] for the robot joints `names`, each moved
    by `drives[i]`; `poses` the tool poses they were solved for, `deviation` the largest
    tool-point distance (m) from the line where a damped step stood in for the closed form."""

    t: Array
    q: Array
    names: tuple[str, ...]
    drives: tuple[Drive, ...]
    poses: Array
    deviation: float = 0.0
    damped_samples: int = 0

    def by_board(self, k: int) -> dict[str, dict[str, float]]:
        """Sample k as {board: {board joint: value}}: one target message per board."""
        out: dict[str, dict[str, float]] = {}
        for drive, value in zip(self.drives, self.q[k], strict=True):
            out.setdefault(drive.board, {})[drive.joint] = float(value)
        return out
