"""`aha teleop ...`: the teleoperation handle: printable tags, camera intrinsics, tracking
of image files, the simulated accuracy bench, and the mapping of handle motion to the arms
(replayed from a trajectory file, or live from a webcam) on the kinematic stand-in robot, or
on the robot itself through the robot API (--sim: simulated in this process; --boards or
--ports: the real boards).

    aha teleop layout --handle handle26 --out handle26.svg
    aha teleop camera --width 1920 --height 1080 --hfov 70 --out camera.toml
    aha teleop calibrate-camera board*.png --out camera.toml
    aha teleop track --camera camera.toml frame*.png
    aha teleop bench --out bench/results/teleop
    aha teleop synth --seconds 4 --out circle.csv
    aha teleop replay circle.csv --precise
    aha teleop replay circle.csv --sim --every 10
    aha teleop live --camera 0 --intrinsics camera.toml
    aha teleop record --task "wave" --episodes 2 --episode-s 4 --out data/wave --sim
    aha teleop serve --sim
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import EXIT_OK, EXIT_USAGE, UsageError
from .common import EPILOG, Commands, progress_writer, write_text
from .options import Number, count
from .teleop_serve import SERVE_DETAILS, SERVE_EXAMPLES, SERVE_SUMMARY, add_serve, cmd_serve

# OpenCV and numpy are imported by the handlers only: `aha --help` stays fast.
EXAMPLES = __doc__.split("\n\n", 1)[1].rstrip() if __doc__ else ""
DEFAULT_HANDLE = "handle26"
PIXELS = count(16, 16384)
HFOV_DEG = Number(1.0, 179.0)
MILLIMETRES = Number(0.0, 1000.0)
FPS = Number(0.0, 10000.0)
TAG_ID = count(0, 999)


def _handle(a: argparse.Namespace):
    import cv2

    from ..teleop.geometry import load_handle

    try:
        model = load_handle(a.handle, a.first_id)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    size = len(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, model.dictionary)).bytesList)
    if model.tag_ids[-1] >= size:
        raise UsageError(f"--first-id {a.first_id}: {model.dictionary} has ids 0-{size - 1} only")
    return model


def cmd_layout(a: argparse.Namespace) -> int:
    from ..teleop.layout import layout_svg

    model = _handle(a)
    write_text(a.out, layout_svg(model))
    face = model.tagged[model.tag_ids[0]]
    print(f"{a.out}: {len(model.tag_ids)} tags {model.tag_ids[0]}-{model.tag_ids[-1]}, "
          f"face {face.edge_m * 1000:.2f} mm, tag {face.tag_size_m * 1000:.2f} mm "
          "(print at 100 %, check the 50 mm bar)")  # fmt: skip
    return EXIT_OK


def cmd_camera(a: argparse.Namespace) -> int:
    from ..teleop.camera import CameraIntrinsics

    camera = CameraIntrinsics.from_fov(a.width, a.height, a.hfov)
    write_text(a.out, camera.to_toml())
    print(f"{a.out}: pinhole {a.width}x{a.height}, fx = fy = {camera.fx:.1f} px, no distortion")
    return EXIT_OK


def _read_grey(paths: list[str]):
    import cv2

    for path in paths:
        image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise UsageError(f"cannot read image {path} (missing, or not an image)")
        yield path, image


def cmd_calibrate_camera(a: argparse.Namespace) -> int:
    from ..teleop.camera import CharucoBoardSpec, calibrate_charuco

    try:
        columns, rows = (int(v) for v in a.squares.lower().split("x"))
        if not (2 <= columns <= 100 and 2 <= rows <= 100):
            raise ValueError
    except ValueError:
        raise UsageError(f"--squares {a.squares!r}: give COLUMNSxROWS, 2 to 100 each, "
                         "e.g. 7x5") from None  # fmt: skip
    if a.marker_mm >= a.square_mm:
        raise UsageError("--marker-mm must be smaller than --square-mm")
    spec = CharucoBoardSpec((columns, rows), a.square_mm / 1000.0, a.marker_mm / 1000.0)
    images = [image for _, image in _read_grey(a.images)]
    if len({image.shape for image in images}) != 1:
        raise UsageError("the images differ in size: give images of one camera mode")
    try:
        camera, rms, used = calibrate_charuco(images, spec)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    write_text(a.out, camera.to_toml())
    print(f"{a.out}: {used} of {len(images)} views, RMS reprojection {rms:.3f} px, fx "
          f"{camera.fx:.1f} fy {camera.fy:.1f} cx {camera.cx:.1f} cy {camera.cy:.1f}")  # fmt: skip
    return EXIT_OK


def cmd_track(a: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from ..teleop.camera import load_camera
    from ..teleop.tracker import HandleTracker

    camera = load_camera(a.camera)
    tracker = HandleTracker(_handle(a), camera, alpha=a.alpha)
    print("image  x y z (mm)  rotation vector (deg)  tags  reprojection (px)  latency (ms)")
    for k, (path, image) in enumerate(_read_grey(a.images)):
        if image.shape != (camera.height, camera.width):
            raise UsageError(f"{path}: {image.shape[1]}x{image.shape[0]}, the camera file says "
                             f"{camera.width}x{camera.height}")  # fmt: skip
        pose = tracker.update(image, k / a.fps)
        if pose is None:
            print(f"{path}  not found")
            continue
        m = pose.measurement
        position, rotation = (m.position, m.rotation) if a.raw else (pose.position, pose.rotation)
        rvec = np.degrees(cv2.Rodrigues(rotation)[0].ravel())
        xyz = " ".join(f"{v * 1000:.2f}" for v in position)
        print(f"{path}  {xyz}  {' '.join(f'{v:.2f}' for v in rvec)}  "
              f"{','.join(map(str, m.tag_ids))}  {m.reprojection_px:.3f}  "
              f"{pose.latency_s * 1000:.1f}")  # fmt: skip
    return EXIT_OK


def cmd_bench(a: argparse.Namespace) -> int:
    from aharobot.bench import teleop_accuracy as bench

    settings = bench.QUICK if a.quick else bench.Settings()
    progress = bench.Progress(quiet=a.quiet)
    write = progress_writer()
    progress.say = lambda text: write(text, final=True)  # type: ignore[method-assign]
    if a.quiet:
        progress.say = lambda text: None  # type: ignore[method-assign]
    command = "aha teleop bench" + (" --quick" if a.quick else "")
    bench.run(Path(a.out), settings, progress, command)
    sys.stdout.write((Path(a.out) / "report.md").read_text())
    return EXIT_OK


def cmd_synth(a: argparse.Namespace) -> int:
    from ..teleop.trajectory import synthetic, write_trajectory

    frames = synthetic(a.seconds, a.rate)
    write_trajectory(Path(a.out), frames)
    print(f"{a.out}: {len(frames)} frames at {a.rate:g} Hz, both handles on a circle, "
          "dead-man held")  # fmt: skip
    return EXIT_OK


def _uses_robot_api(a: argparse.Namespace) -> bool:
    return bool(a.sim or a.boards or a.ports)


@contextmanager
def _session(a: argparse.Namespace) -> Iterator[tuple[Any, Any, Any]]:
    """(robot, session, timeline): the kinematic stand-in (no timeline: frames as fast as
    they come), or with --sim, --boards or --ports the robot API's robot, its arms first
    taken to the stand-in's start pose, frames paced on its timeline."""
    from ..teleop.mapping import ArmMapping
    from ..teleop.session import TeleopSession
    from ..teleop.standin import SIDES, KinematicRobot

    def session_of(robot: Any, arms: Any) -> TeleopSession:
        mappings = {side: ArmMapping(side, arms[side], robot) for side in SIDES}
        session = TeleopSession(robot, mappings)
        session.pedals.precise = a.precise  # the precise key toggles it from here
        return session

    if not _uses_robot_api(a):
        standin = KinematicRobot()
        yield standin, session_of(standin, standin.arms), None
        return
    from ..teleop.robot_arms import RobotArms, working_pose
    from .robot import opened_robot

    with opened_robot(a) as robot:
        write = progress_writer()
        write("both arms to the working pose in front of the robot")
        robot.move(working_pose(robot))
        write("both arms at the working pose", final=True)
        arms = RobotArms(robot)
        yield arms, session_of(arms, arms.arms), robot.timeline


def _step_line(step, robot) -> str:
    if step.stopped:
        return f"{step.t:8.3f}  E-STOP: nothing is sent any more"
    mode = step.commands.mode.value + (" precise" if step.commands.precise else "")
    arms = []
    for side, arm in step.arms.items():
        xyz = " ".join(f"{v * 1000:.0f}" for v in robot.arm_pose(side)[:3, 3])
        arms.append(f"{side} {arm.status.value} [{xyz}]" + (f" ({arm.note})" if arm.note else ""))
    return f"{step.t:8.3f}  {mode}  " + "  ".join(arms)


def cmd_replay(a: argparse.Namespace) -> int:
    from collections import Counter

    from ..teleop.session import replay
    from ..teleop.trajectory import read_trajectory

    try:
        frames = read_trajectory(Path(a.trajectory))
    except OSError as exc:
        raise UsageError(f"cannot read {a.trajectory}: {exc.strerror}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    counts: dict[str, Counter] = {}
    sent = 0
    with _session(a) as (robot, session, timeline):
        print("t (s)  mode  per arm: status [tool x y z, mm, base frame] (why)")
        start = timeline.clock() if timeline is not None else 0.0
        for k, step in enumerate(replay(session, _paced(frames, timeline, start))):
            for side, arm in step.arms.items():
                counts.setdefault(side, Counter())[arm.status.value] += 1
                sent += arm.q is not None
            if k % a.every == 0 or step.stopped:
                print(_step_line(step, robot))
            if step.stopped:
                break
    for side, counter in counts.items():
        print(f"{side}: " + ", ".join(f"{n} {status}" for status, n in counter.most_common()))
    print(f"{sent} joint targets sent (every one within the joint limits)")
    return EXIT_OK


def _paced(frames, timeline, start: float):
    """Each frame at its time on the robot's timeline (none: at once)."""
    for frame in frames:
        if timeline is not None:
            timeline.sleep(start + frame.t - timeline.clock())
        yield frame


KEY_NAMES = {" ": "space", "\t": "tab", "\x1b": "escape"}


def cmd_live(a: argparse.Namespace) -> int:
    """Webcam frames through the tracker and the mapping, keyboard pedals (a terminal)."""
    import cv2

    from ..teleop.camera import load_camera
    from ..teleop.geometry import load_handle
    from ..teleop.tracker import HandleTracker

    camera = load_camera(a.intrinsics)
    trackers = {"right": HandleTracker(load_handle(a.handle), camera),
                "left": HandleTracker(load_handle(a.handle, a.left_first_id), camera)}  # fmt: skip
    capture = cv2.VideoCapture(a.camera)
    if not capture.isOpened():
        raise UsageError(f"--camera {a.camera}: no such camera (or it is busy)")
    capture.set(cv2.CAP_PROP_FRAME_WIDTH, camera.width)
    capture.set(cv2.CAP_PROP_FRAME_HEIGHT, camera.height)
    with _session(a) as (robot, session, _):
        return _live_loop(a, capture, camera, trackers, robot, session)


def _live_loop(a, capture, camera, trackers, robot, session) -> int:
    import select
    import termios
    import time
    import tty

    import cv2

    from ..teleop.pedals import KeyboardPedals, KeyEvent

    keys = KeyboardPedals()
    print("space: dead-man (hold), w/s: lift or drive, a/d: gripper or turn, tab: mode, "
          "p: precise, esc or x: e-stop, Ctrl-C: quit", file=sys.stderr)  # fmt: skip
    saved = termios.tcgetattr(sys.stdin) if sys.stdin.isatty() else None
    try:
        if saved is not None:
            tty.setcbreak(sys.stdin)
        start = time.monotonic()
        while True:
            ok, image = capture.read()
            t = time.monotonic() - start
            while select.select([sys.stdin], [], [], 0.0)[0]:
                char = sys.stdin.read(1)
                keys.feed(KeyEvent(KEY_NAMES.get(char, char), t))
            if not ok:
                raise UsageError(f"--camera {a.camera}: no more frames")
            grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            if grey.shape != (camera.height, camera.width):
                grey = cv2.resize(grey, (camera.width, camera.height))
            handles = {side: tr.update(grey, t) for side, tr in trackers.items()}
            step = session.step(t, handles, keys.read(t))
            sys.stdout.write("\r" + _step_line(step, robot)[:150].ljust(150))
            sys.stdout.flush()
            if step.stopped:
                print()
                return EXIT_OK
    finally:
        if saved is not None:
            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, saved)
        capture.release()


def _mapping_options(p: argparse.ArgumentParser) -> None:
    from .robot import add_robot_options

    p.add_argument("--precise", action="store_true", help="precise mode: half the motion")
    p.add_argument("--boards", action="store_true", help="the real robot through the robot "
                   "API: its boards found by probing the serial ports, or on --ports (default, "
                   "without --sim, --boards or --ports: the kinematic stand-in)")  # fmt: skip
    add_robot_options(p, sim_speed=1.0)  # the frames come at their times: real time


def _handle_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--handle", default=DEFAULT_HANDLE, help="handle of handles.toml: "
                   f"handle26 or handle6 ({DEFAULT_HANDLE})")  # fmt: skip
    p.add_argument("--first-id", type=TAG_ID, help="renumber the tags from this id "
                   "(a second handle of the same shape; default: handles.toml's)")  # fmt: skip


def register(commands: Commands) -> None:
    teleop = commands.add(
        "teleop",
        "the teleoperation handle: tags, camera, tracking, bench, mapping onto the arms",
        "A handle with ArUco tags on its faces is tracked by a camera (6-D pose, filtered).",
        EXAMPLES,
        lambda a: _usage(teleop),
        uses_port=False,
    )
    sub = teleop.add_subparsers(dest="teleop_command", metavar="ACTION")

    def action(name: str, summary: str, handler) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=summary,
            description=f"{summary[0].upper()}{summary[1:]}.\n\nexamples:\n{EXAMPLES}",
            epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.set_defaults(handler=handler)
        return p

    p = action("layout", "write the handle's tags as a true-scale SVG with cut lines", cmd_layout)
    _handle_options(p)
    p.add_argument("--out", required=True, metavar="SVG", help="output file")
    p = action("camera", "write a pinhole camera TOML from a field of view", cmd_camera)
    p.add_argument("--width", type=PIXELS, required=True, help="image width, px")
    p.add_argument("--height", type=PIXELS, required=True, help="image height, px")
    p.add_argument("--hfov", type=HFOV_DEG, default=70.0, help="horizontal field of view, deg (70)")
    p.add_argument("--out", required=True, metavar="TOML", help="output file")
    p = action("calibrate-camera", "camera intrinsics from images of a ChArUco board",
               cmd_calibrate_camera)  # fmt: skip
    p.add_argument("images", nargs="+", metavar="IMAGE", help="board images (3 or more views)")
    p.add_argument("--squares", default="7x5", help="board squares COLUMNSxROWS (7x5)")
    p.add_argument("--square-mm", type=MILLIMETRES, default=30.0, help="square side, mm (30)")
    p.add_argument("--marker-mm", type=MILLIMETRES, default=22.0, help="marker side, mm (22)")
    p.add_argument("--out", required=True, metavar="TOML", help="output file")
    p = action("track", "the handle's pose in each image file (camera frame)", cmd_track)
    p.add_argument("images", nargs="+", metavar="IMAGE", help="frames, in time order")
    p.add_argument("--camera", required=True, metavar="TOML", help="camera intrinsics file")
    _handle_options(p)
    p.add_argument("--fps", type=FPS, default=30.0, help="frame rate of the images (30)")
    p.add_argument("--alpha", type=Number(0.0, 1.0), default=0.1,
                   help="filter: fraction of each new pose taken in, (0, 1] (0.1)")  # fmt: skip
    p.add_argument("--raw", action="store_true", help="print the unfiltered poses")
    p = action("bench", "tracking accuracy and rate on simulated images", cmd_bench)
    p.add_argument("--out", default="bench/results/teleop", metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true", help="a few frames only (a smoke test)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p = action("synth", "write a synthetic handle trajectory (CSV) to replay", cmd_synth)
    p.add_argument("--seconds", type=Number(0.1, 3600.0), default=4.0, help="duration, s (4)")
    p.add_argument("--rate", type=Number(1.0, 1000.0), default=30.0, help="frames per s (30)")
    p.add_argument("--out", required=True, metavar="CSV", help="output file")
    p = action("replay", "map a handle trajectory (CSV) onto the arms of the kinematic "
               "stand-in robot, or of the robot (--sim, --boards)", cmd_replay)  # fmt: skip
    p.add_argument("trajectory", metavar="CSV", help="t,arm,x,y,z,qw,qx,qy,qz[,pedals] rows")
    _mapping_options(p)
    p.add_argument("--every", type=count(1, 100000), default=1, help="print every Nth frame (1)")
    p = action("live", "map a webcam's handles onto the stand-in robot (or --sim, --boards), "
               "keyboard pedals",
               cmd_live)  # fmt: skip
    p.add_argument("--camera", type=count(0, 99), default=0, help="cv2.VideoCapture index (0)")
    p.add_argument("--intrinsics", required=True, metavar="TOML", help="camera intrinsics file")
    p.add_argument("--handle", default=DEFAULT_HANDLE, help=f"handle shape ({DEFAULT_HANDLE})")
    p.add_argument("--left-first-id", type=TAG_ID, default=17,
                   help="first tag id of the left hand's handle (17)")  # fmt: skip
    _mapping_options(p)
    from .dataset import add_record_action, cmd_record

    add_record_action(action("record", "record teleoperated episodes as a LeRobot dataset",
                             cmd_record))  # fmt: skip
    p = sub.add_parser(
        "serve",
        help=SERVE_SUMMARY,
        description=f"{SERVE_DETAILS}\n\nexamples:\n{SERVE_EXAMPLES}",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(handler=cmd_serve)
    add_serve(p)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return EXIT_USAGE
