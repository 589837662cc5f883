"""`aha teleop record` and `aha replay`: demonstrations as LeRobot datasets (the `lerobot`
extra). Recording teleoperates the robot (simulated: in this process, in real time) from
a handle trajectory and writes observation.state, action, the camera videos and the task;
replay sends an episode's actions to the robot and reports the error of the replayed
trajectory against the recorded observations.

    aha teleop record --task "wave both arms" --episodes 2 --episode-s 4 --out data/wave --sim
    aha teleop record --task "pick" --trajectory circle.csv --start-on-press --out data/pick --sim
    aha replay data/wave --episode 1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import EXIT_OK, UsageError
from .common import Commands, progress_writer
from .options import Number, count
from .robot import add_robot_options, opened_robot

EXAMPLES = __doc__.split("\n\n", 1)[1].rstrip() if __doc__ else ""
FPS = count(1, 120)
EPISODES = count(1, 10000)
EPISODE_S = Number(0.1, 3600.0)
RESET_S = Number(0.0, 3600.0)
RECORD_SIM_SPEED = 1.0  # recording runs the simulated robot in real time


def _camera_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give WIDTHxHEIGHT, e.g. 320x240") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise argparse.ArgumentTypeError(f"{text!r}: 16 to 4096 px each")
    return width, height


def _handles(a: argparse.Namespace):
    from ..teleop.trajectory import read_trajectory, synthetic

    if a.trajectory is None:
        return synthetic(a.episode_s, a.fps)
    try:
        return read_trajectory(Path(a.trajectory))
    except OSError as exc:
        raise UsageError(f"cannot read {a.trajectory}: {exc.strerror}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def cmd_record(a: argparse.Namespace) -> int:
    from ..dataset import DatasetOptions, RecordSettings, record
    from ..dataset.pilot import TerminalKeys, ThreadedPedals
    from ..dataset.writer import require_lerobot
    from ..teleop.pedals import LinePedals

    require_lerobot()
    out = Path(a.out)
    if out.exists() and any(out.iterdir()):
        raise UsageError(f"--out {out}: exists and is not empty: give a new folder")
    handles = _handles(a)
    settings = RecordSettings(a.task, a.episodes, a.fps, a.episode_s, a.reset_s,
                              a.start_on_press)  # fmt: skip
    options = DatasetOptions(not a.no_videos, a.vcodec, a.streaming_encoding)
    write = progress_writer()
    device = None
    if a.pedals:
        try:
            device = open(a.pedals)  # noqa: SIM115 (closed below; read in its own thread)
        except OSError as exc:
            raise UsageError(f"--pedals {a.pedals}: {exc.strerror}") from None
    print("enter: end the episode (saved) or start the next, backspace: discard and "
          "record it again, esc or x: e-stop", file=sys.stderr)  # fmt: skip
    try:
        with opened_robot(a) as robot, TerminalKeys() as keys:
            buttons = ThreadedPedals(LinePedals(device)) if device is not None else keys
            done = record(robot, out, settings, handles, buttons=buttons,
                          camera_size=None if a.no_cameras else a.camera_size,
                          options=options, say=lambda text: write(text, final=True))  # fmt: skip
    finally:
        if device is not None:
            device.close()
    timing = done.result.timing.summary() if done.result.timing else {}
    print(f"{out}: {len(done.writer.saved)} episodes, {done.writer.frames} frames at {a.fps} "
          f"Hz ({done.result.discarded} discarded), cameras: "
          f"{', '.join(done.cameras) or 'none'}")  # fmt: skip
    print(f"loop: frame interval {timing['interval_ms_mean']:.2f} +- "
          f"{timing['interval_ms_std']:.2f} ms (max {timing['interval_ms_max']:.1f}), "
          f"{timing['dropped']} frames dropped, {timing['repeated_images']} of "
          f"{timing['images']} camera images repeated")  # fmt: skip
    if a.timing_json:
        Path(a.timing_json).write_text(json.dumps(timing, indent=2) + "\n")
    return EXIT_OK


def cmd_replay(a: argparse.Namespace) -> int:
    from ..dataset import load_episode, open_io, replay
    from ..dataset.replay import error_lines

    episode = load_episode(Path(a.dataset), a.episode)
    with opened_robot(a) as robot:
        io = open_io(robot, episode.fps, camera_size=None)
        try:
            print(f"episode {episode.index} ({episode.task!r}): {len(episode.actions)} frames "
                  f"at {episode.fps} Hz, moving to its first state, then replaying",
                  file=sys.stderr)  # fmt: skip
            result = replay(io, episode)
            lines = error_lines(result, io)
        finally:
            io.close()
    timing = result.timing.summary()
    print(f"replayed episode {episode.index}: {len(episode.actions)} frames, frame interval "
          f"{timing['interval_ms_mean']:.2f} +- {timing['interval_ms_std']:.2f} ms")  # fmt: skip
    print("error of the replayed state against the recorded observation.state:")
    print("\n".join(lines))
    return EXIT_OK


def add_record_action(p: argparse.ArgumentParser) -> None:
    """The options of `aha teleop record` (its sub-parser is made by the teleop module)."""
    p.add_argument("--task", required=True, help="the task in words, stored with every frame")
    p.add_argument("--out", required=True, metavar="DIR", help="the dataset's folder (new)")
    p.add_argument("--episodes", type=EPISODES, default=1, help="episodes to record (1)")
    p.add_argument("--fps", type=FPS, default=30, help="frames per s (30)")
    p.add_argument("--episode-s", type=EPISODE_S, default=20.0,
                   help="an episode ends after this long, or at enter (20)")  # fmt: skip
    p.add_argument("--reset-s", type=RESET_S, default=0.0,
                   help="pause between episodes, teleop going on (0)")  # fmt: skip
    p.add_argument("--start-on-press", action="store_true",
                   help="each episode starts at enter (or the record pedal)")  # fmt: skip
    p.add_argument("--trajectory", metavar="CSV", help="the handles' trajectory, looped "
                   "(default: the synthetic circle of `aha teleop synth`)")  # fmt: skip
    p.add_argument("--pedals", metavar="DEVICE", help="a pedal device writing lines "
                   "'AXIS0 AXIS1 MODE DEADMAN ESTOP RECORD DISCARD' (default: the keyboard)")
    p.add_argument("--camera-size", type=_camera_size, default=(320, 240), metavar="WxH",
                   help="the simulated cameras' image size (320x240)")  # fmt: skip
    p.add_argument("--no-cameras", action="store_true", help="record no camera images")
    p.add_argument("--no-videos", action="store_true",
                   help="store the images as PNG, not as videos")  # fmt: skip
    p.add_argument("--vcodec", default="libsvtav1", help="LeRobot's video codec (libsvtav1; "
                   "h264, hevc)")  # fmt: skip
    p.add_argument("--streaming-encoding", action="store_true",
                   help="encode the videos while recording (LeRobot's streaming encoder)")
    p.add_argument("--timing-json", metavar="FILE", help="write the loop's timing there")
    add_robot_options(p)
    p.set_defaults(sim_speed=RECORD_SIM_SPEED)


def register(commands: Commands) -> None:
    p = commands.add(
        "replay",
        "send a recorded episode's actions to the robot and report the tracking error",
        "The episode of a LeRobot dataset (recorded by `aha teleop record` or lerobot-record"
        " with --robot.type=aharobot) is sent at its rate to the robot, simulated unless\n"
        "--real; the replayed state is compared with the recorded observation.state.",
        EXAMPLES,
        cmd_replay,
        uses_port=False,
    )
    p.add_argument("dataset", metavar="DIR", help="the dataset's folder")
    p.add_argument("--episode", type=count(0, 10**6), default=0, help="episode index (0)")
    add_robot_options(p)
    p.add_argument("--real", dest="sim", action="store_false",
                   help="the real robot (boards on the serial ports) instead of the simulation")
    p.set_defaults(sim=True, sim_speed=RECORD_SIM_SPEED)
