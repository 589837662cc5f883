"""Replay a recorded episode: its actions sent to the robot at the dataset's rate, the
robot's state read each frame as when it was recorded, and the replayed trajectory
compared with the recorded observations.

The robot is first moved to the episode's first recorded joint positions (a planned move,
all joints arriving together), so both start from the same place. The base's pose is
compared relative to where each run started (its odometry starts wherever the base is).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import UsageError
from .recorder import LoopTiming
from .robot_io import BASE_STATE

if TYPE_CHECKING:
    from .robot_io import RobotIO

RELATIVE = ("base.x", "base.y", "base.theta")  # compared from the start of each run


@dataclass(frozen=True)
class Episode:
    index: int
    fps: int
    task: str
    state_names: list[str]
    action_names: list[str]
    states: np.ndarray  # (frames, len(state_names))
    actions: np.ndarray  # (frames, len(action_names))


def load_episode(root: Path, index: int, repo_id: str | None = None) -> Episode:
    """Episode `index` of the LeRobot dataset at `root` (read with LeRobotDataset, offline)."""
    from .writer import require_lerobot

    require_lerobot()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise UsageError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    dataset = LeRobotDataset(repo_id or f"local/{root.name}", root=root, download_videos=False)
    if not 0 <= index < dataset.meta.total_episodes:
        raise UsageError(f"--episode {index}: the dataset has episodes 0-"
                         f"{dataset.meta.total_episodes - 1}")  # fmt: skip
    meta = dataset.meta.episodes[index]
    rows = dataset.hf_dataset.select(range(meta["dataset_from_index"], meta["dataset_to_index"]))
    columns = rows.with_format("numpy")
    tasks = meta["tasks"]
    features = dataset.meta.features
    return Episode(index, dataset.meta.fps, tasks[0] if tasks else "",
                   list(features["observation.state"]["names"]),
                   list(features["action"]["names"]),
                   np.asarray(columns["observation.state"], dtype=float),
                   np.asarray(columns["action"], dtype=float))  # fmt: skip


class JointError(NamedTuple):
    """One state name's error over the episode (rad, m, m/s or rad/s)."""

    name: str
    rms: float
    max_abs: float


@dataclass(frozen=True)
class ReplayResult:
    """What was replayed, the state read each frame, the errors and the loop's timing."""

    episode: Episode
    replayed: np.ndarray  # (frames, len(state_names)) the state read while replaying
    errors: list[JointError]  # per state name, in the dataset's order
    timing: LoopTiming


def compare(names: list[str], recorded: np.ndarray, replayed: np.ndarray) -> list[JointError]:
    """Per name: RMS and largest |replayed - recorded| (base pose from each run's start)."""
    errors = []
    for j, name in enumerate(names):
        a, b = recorded[:, j], replayed[:, j]
        if name in RELATIVE:
            a, b = a - a[0], b - b[0]
        d = b - a
        errors.append(JointError(name, float(np.sqrt(np.mean(d**2))), float(np.abs(d).max())))
    return errors


def replay(io: RobotIO, episode: Episode, *, settle_first: bool = True) -> ReplayResult:
    """Send `episode`'s actions to the robot of `io` at the episode's rate."""
    missing = [n for n in episode.action_names if n not in io.action_names]
    if missing:
        raise UsageError(f"the robot has no {', '.join(missing)} (the dataset's actions)")
    state_index = {n: i for i, n in enumerate(episode.state_names)}
    if settle_first:
        first = {n: float(episode.states[0, state_index[n]]) for n in io.joints
                 if n in state_index}  # fmt: skip
        io.robot.move(first)
    period = 1.0 / episode.fps
    timing = LoopTiming(episode.fps)
    replayed = np.full_like(episode.states, np.nan)
    timeline = io.robot.timeline  # the simulator's clock in simulation, as when recording
    start = timeline.clock()
    for k, action in enumerate(episode.actions):
        due = start + k * period
        delay = due - timeline.clock()
        if delay > 0:
            timeline.sleep(delay)
        began, wall = timeline.clock(), time.monotonic()
        state = io.state()
        replayed[k] = [state.get(n, np.nan) for n in episode.state_names]
        io.send(dict(zip(episode.action_names, map(float, action), strict=True)))
        timing.starts.append(began)
        timing.lateness_s.append(began - due)
        timing.work_s.append(time.monotonic() - wall)
    if io.has_base:
        io.send({**io.action(), "base.v": 0.0, "base.w": 0.0})
    known = [j for j, n in enumerate(episode.state_names) if n in io.state_names]
    names = [episode.state_names[j] for j in known]
    errors = compare(names, episode.states[:, known], replayed[:, known])
    return ReplayResult(episode, replayed, errors, timing)


def error_lines(result: ReplayResult, io: RobotIO) -> list[str]:
    """One line per state name: RMS and max error (deg for revolute joints, mm for the lifts,
    m, rad, m/s, rad/s for the base)."""
    from ..units import PRISMATIC

    base_units = dict(zip(BASE_STATE, ("m", "m", "rad", "m/s", "rad/s"), strict=True))
    lines = []
    for e in result.errors:
        if e.name in base_units:
            unit, scale = base_units[e.name], 1.0
        elif io.robot.joint(e.name)[1].kind == PRISMATIC:
            unit, scale = "mm", 1000.0
        else:
            unit, scale = "deg", float(np.degrees(1.0))
        lines.append(f"  {e.name:<16} rms {e.rms * scale:8.3f} {unit:<5}  max "
                     f"{e.max_abs * scale:8.3f} {unit}")  # fmt: skip
    return lines
