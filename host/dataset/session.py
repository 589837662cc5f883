"""Recording demonstrations from the Python API, as `aha teleop record` does:

    from aharobot import Robot
    from aharobot.dataset import RecordSettings, record
    from aharobot.teleop.trajectory import read_trajectory

    with Robot.simulated(speed=1.0) as robot:
        robot.enable()
        done = record(robot, "data/pick", RecordSettings("pick the cube", episodes=2),
                      read_trajectory("circle.csv"))

The robot's cameras: on a simulated robot its rendered views (aharobot.cameras: head and
wrists), on a real one the `cameras` given (webcams, say).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .pilot import Pilot, TrajectoryHandles, teleop_session
from .recorder import Recorder, RecordResult, RecordSettings
from .robot_io import RecordingArms, RobotIO
from .writer import DEFAULT_VCODEC, DatasetWriter, WriterStats, dataset_features, require_lerobot

if TYPE_CHECKING:
    from ..cameras import FrameSource
    from ..robot import Robot
    from ..teleop.pedals import PedalSource
    from ..teleop.trajectory import Frame

CAMERA_SIZE = (320, 240)  # width, height of the simulated views


@dataclass(frozen=True)
class DatasetOptions:
    use_videos: bool = True
    vcodec: str = DEFAULT_VCODEC
    streaming_encoding: bool = False  # encode while recording instead of at each save
    repo_id: str | None = None  # default: local/<folder name>


@dataclass(frozen=True)
class Recording:
    root: Path
    result: RecordResult
    writer: WriterStats
    state_names: list[str]
    action_names: list[str]
    cameras: list[str]


def simulated_cameras(robot: Robot, positions: Callable[[], Mapping[str, float]],
                      size: tuple[int, int] = CAMERA_SIZE) -> dict[str, FrameSource]:
    """The head and wrist views rendered from `positions` (the robot's newest joints)."""
    from ..cameras import CAMERA_NAMES, SimulatedCamera

    width, height = size
    return {name: SimulatedCamera(name, positions, robot.description, width, height)
            for name in CAMERA_NAMES}  # fmt: skip


def open_io(robot: Robot, fps: int, cameras: Mapping[str, FrameSource] | None = None,
            camera_size: tuple[int, int] | None = CAMERA_SIZE) -> RobotIO:
    """The robot's state, action and cameras: `cameras`, or with None the simulated views
    on a simulated robot (`camera_size` None: no cameras)."""
    io = RobotIO(robot, fps)
    try:
        if cameras is not None:
            io.add_cameras(cameras)
        elif robot.sim is not None and camera_size is not None:
            io.add_cameras(simulated_cameras(robot, io.telemetry.positions, camera_size),
                           paced=True)
    except BaseException:
        io.close()
        raise
    return io


def record(robot: Robot, out: str | Path, settings: RecordSettings, handles: list[Frame], *,
           buttons: PedalSource | None = None, cameras: Mapping[str, FrameSource] | None = None,
           camera_size: tuple[int, int] | None = CAMERA_SIZE,
           options: DatasetOptions = DatasetOptions(),
           say: Callable[[str], None] = lambda text: None) -> Recording:
    """Teleoperate `robot` from the handle trajectory `handles` and record
    `settings.episodes` episodes as a LeRobot dataset at `out` (a new folder). The robot
    must be enabled; its arms are first moved to the working pose in front of it."""
    require_lerobot()
    from ..teleop.robot_arms import RobotArms, working_pose

    say("both arms to the working pose in front of the robot")
    robot.move(working_pose(robot))  # where the mapping starts
    io = open_io(robot, settings.fps, cameras, camera_size)
    try:
        arms = RobotArms(robot)
        session = teleop_session(RecordingArms(arms, io), robot)
        pilot = Pilot(session, TrajectoryHandles(handles, buttons))
        features = dataset_features(io.state_names, io.action_names, io.cameras.shapes,
                                    options.use_videos)  # fmt: skip
        writer = DatasetWriter(Path(out), settings.fps, features, repo_id=options.repo_id,
                               use_videos=options.use_videos, vcodec=options.vcodec,
                               streaming_encoding=options.streaming_encoding,
                               clock=robot.timeline.clock)  # fmt: skip
        try:
            result = Recorder(io, writer, settings, pilot, arms.commanded, say,
                              robot.timeline).run()
            if not result.stopped:
                for side in session.mappings:
                    arms.hold(side)  # end the streams quietly: the arms stay, no watchdog trip
        finally:
            say("finishing the dataset (the last videos)")
            writer.close()
        return Recording(Path(out), result, writer.stats, io.state_names, io.action_names,
                         list(io.cameras.pumps))  # fmt: skip
    finally:
        io.close()
