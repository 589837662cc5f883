"""Handle trajectories to replay through the mapping without a camera: a CSV file (recorded,
or written by `synthetic`), one row per arm and frame, and the pedals with each frame.

Columns: t (s), arm (right/left), x y z (m, camera frame; empty: not tracked), qw qx qy qz
(handle to camera), then optionally the pedals: axis0 axis1 (-1..1), mode dead_man estop
(0/1). Without pedal columns the dead-man is held and the axes rest (arm mode).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .filter import matrix_from_quat, quat_from_matrix
from .pedals import PedalState

POSE_COLUMNS = ("t", "arm", "x", "y", "z", "qw", "qx", "qy", "qz")
PEDAL_COLUMNS = ("axis0", "axis1", "mode", "dead_man", "estop")
ARMS = ("right", "left")


@dataclass(frozen=True)
class Pose:
    """A handle pose in the camera frame (the part of `HandlePose` the mapping reads)."""

    position: np.ndarray
    quaternion: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        return matrix_from_quat(self.quaternion)


@dataclass(frozen=True)
class Frame:
    t: float
    handles: dict[str, Pose | None]
    pedals: PedalState


def _number(row: dict[str, str], name: str, where: str) -> float:
    try:
        value = float(row[name])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{where}: column {name!r} must be a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: column {name!r} must be finite")
    return value


def _pose(row: dict[str, str], where: str) -> Pose | None:
    if not (row.get("x") or "").strip():
        return None
    p = np.array([_number(row, c, where) for c in ("x", "y", "z")])
    q = np.array([_number(row, c, where) for c in ("qw", "qx", "qy", "qz")])
    if not 0.5 < np.linalg.norm(q) < 1.5:
        raise ValueError(f"{where}: the quaternion is not of unit length")
    return Pose(p, q / np.linalg.norm(q))


def _pedals(row: dict[str, str], where: str) -> PedalState:
    if not (row.get("dead_man") or "").strip():
        return PedalState(dead_man=True)
    axes = tuple(max(-1.0, min(1.0, _number(row, c, where))) for c in ("axis0", "axis1"))
    flags = [_number(row, c, where) != 0.0 for c in ("mode", "dead_man", "estop")]
    return PedalState((axes[0], axes[1]), *flags)


def read_trajectory(path: Path) -> list[Frame]:
    """Frames in time order; ValueError names the file, line and column of bad input."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in POSE_COLUMNS if c not in (reader.fieldnames or ())]
        if missing:
            raise ValueError(f"{path}: missing columns {', '.join(missing)}")
        frames: dict[float, Frame] = {}
        for line, row in enumerate(reader, start=2):
            where = f"{path}:{line}"
            t = _number(row, "t", where)
            if row["arm"] not in ARMS:
                raise ValueError(f"{where}: arm must be right or left, not {row['arm']!r}")
            frame = frames.setdefault(t, Frame(t, {}, _pedals(row, where)))
            frame.handles[row["arm"]] = _pose(row, where)
    if not frames:
        raise ValueError(f"{path}: no frames")
    return [frames[t] for t in sorted(frames)]


def write_trajectory(path: Path, frames: Iterable[Frame]) -> None:
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(POSE_COLUMNS + PEDAL_COLUMNS)
        for frame in frames:
            s = frame.pedals
            pedals = [f"{s.axes[0]:g}", f"{s.axes[1]:g}", *(str(int(b)) for b in
                      (s.mode_pressed, s.dead_man, s.estop))]  # fmt: skip
            for arm, pose in frame.handles.items():
                values = (["", "", "", "", "", "", ""] if pose is None else
                          [f"{v:.6f}" for v in (*pose.position, *pose.quaternion)])  # fmt: skip
                out.writerow([f"{frame.t:.4f}", arm, *values, *pedals])


# The synthetic motion: each handle 0.45 m from the camera draws a circle of CIRCLE_M
# radius in the image plane, once per CIRCLE_S, nodding by NOD_RAD about the camera's x.
DISTANCE_M = 0.45
CIRCLE_M = 0.04
CIRCLE_S = 4.0
NOD_RAD = 0.2
HANDLE_SPACING_M = 0.25  # between the two handles, along the camera's x


def synthetic_pose(side: str, t: float, tilt_rad: float = 0.0) -> Pose:
    """Where the synthetic handle of arm `side` is at time t; `tilt_rad` turns it about
    the camera's x axis (the renderer needs a view from above the grip's plane)."""
    phase = 2.0 * math.pi * t / CIRCLE_S
    centre_x = HANDLE_SPACING_M / 2 * (1.0 if side == "left" else -1.0)
    p = np.array([centre_x + CIRCLE_M * (1.0 - math.cos(phase)), CIRCLE_M * math.sin(phase),
                  DISTANCE_M])  # fmt: skip
    angle = tilt_rad + NOD_RAD * math.sin(phase)
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return Pose(p, quat_from_matrix(rotation))


def synthetic(seconds: float, rate_hz: float, arms: Sequence[str] = ARMS) -> list[Frame]:
    """The synthetic handles at `rate_hz` for `seconds`, dead-man held throughout."""
    count = max(1, round(seconds * rate_hz))
    return [Frame(k / rate_hz, {a: synthetic_pose(a, k / rate_hz) for a in arms},
                  PedalState(dead_man=True)) for k in range(count)]  # fmt: skip
