"""`aha teleop serve`: the teleoperation page (camera feeds, the robot's status, pedal and
keyboard input, the e-stop, latencies) served by this host for a browser.

    aha teleop serve --sim                          # the simulated robot, its rendered cameras
    aha teleop serve --ports /dev/ttyUSB0 /dev/ttyUSB1 --camera head=0 --camera left_wrist=2
    aha teleop serve --sim --host 0.0.0.0 --port-http 8443 --token "$TOKEN"
"""

from __future__ import annotations

import argparse
import ipaddress
import sys
import time
from typing import TYPE_CHECKING

from ..errors import EXIT_OK, UsageError
from .options import Number, count

if TYPE_CHECKING:
    from ..cameras import FrameSource
    from ..robot import Robot

SERVE_EXAMPLES = __doc__.split("\n\n", 1)[1].rstrip() if __doc__ else ""
SERVE_SUMMARY = "serve the teleoperation page: camera feeds, status, pedals and keys, e-stop"
SERVE_DETAILS = f"""\
{SERVE_SUMMARY[0].upper()}{SERVE_SUMMARY[1:]}.

Moving the robot needs the token (printed); watching and the e-stop do not. With --sim
the simulated robot runs in real time (--sim-speed 1)."""
HTTP_PORT = count(0, 65535)
FEED_FPS = Number(0.0, 60.0)
DEFAULT_HTTP_PORT = 8080
DEFAULT_FEED_FPS = 10.0
MIN_TOKEN_CHARS = 8
TRACKING_FEED = "tracking"  # the feed of the handle-tracking webcam
DEFAULT_SIM_SPEED = 1.0  # the page drives the simulated robot in real time


def camera_device(text: str) -> int | str:
    """A cv2.VideoCapture index ("0") or path."""
    return int(text) if text.isdigit() else text


def camera_arg(text: str) -> tuple[str, int | str]:
    """NAME=DEVICE: a cv2.VideoCapture index or path for the camera shown as NAME."""
    name, sep, device = text.partition("=")
    if not sep or not name or not device:
        raise argparse.ArgumentTypeError(f"{text!r}: give NAME=DEVICE, e.g. head=0")
    return name, camera_device(device)


def camera_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give WIDTHxHEIGHT, e.g. 320x240") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise argparse.ArgumentTypeError(f"{text!r}: each side 16 to 4096 px")
    return width, height


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def cameras_of(robot: Robot, a: argparse.Namespace) -> dict[str, FrameSource]:
    """The webcams given, else the simulated robot's rendered head and wrist cameras."""
    from ..cameras import Webcam, robot_cameras

    width, height = a.camera_size
    if not a.camera:
        return robot_cameras(robot, width, height) if a.sim else {}
    cameras: dict[str, FrameSource] = {}
    try:
        for name, device in a.camera:
            cameras[name] = Webcam(device, name, width, height)
    except BaseException:
        for camera in cameras.values():
            camera.close()
        raise
    return cameras


def tracked_handles(a: argparse.Namespace, cameras: dict[str, FrameSource]):
    """With --track-camera: both handles tracked in that webcam's frames, which also
    become a feed ("tracking"); without: None (no handle, the arms hold)."""
    if a.track_camera is None:
        return None
    from ..cameras import Webcam
    from ..teleop.camera import load_camera
    from ..teleop.geometry import load_handle
    from ..teleop.tracker import HandleTracker
    from ..teleop.web.handles import TrackedHandles

    intrinsics = load_camera(a.intrinsics)
    try:
        models = {"right": load_handle(a.handle), "left": load_handle(a.handle, a.left_first_id)}
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    trackers = {side: HandleTracker(model, intrinsics) for side, model in models.items()}
    source = Webcam(a.track_camera, TRACKING_FEED, intrinsics.width, intrinsics.height)
    cameras[TRACKING_FEED] = source
    return TrackedHandles(source, trackers)


def cmd_serve(a: argparse.Namespace) -> int:
    if a.token is not None and len(a.token) < MIN_TOKEN_CHARS:
        raise UsageError(f"--token: at least {MIN_TOKEN_CHARS} characters")
    if a.track_camera is not None and a.intrinsics is None:
        raise UsageError("--track-camera needs --intrinsics (aha teleop camera writes one)")
    try:
        from ..teleop.web.run import page_server
        from ..teleop.web.server import new_token
    except ImportError as exc:
        raise UsageError(f"the page needs aiohttp: pip install 'aharobot[web]' ({exc})") from None
    from .robot import opened_robot

    token = a.token or new_token()
    with opened_robot(a) as robot:
        cameras: dict[str, FrameSource] = {}
        try:
            cameras.update(cameras_of(robot, a))
            handles = tracked_handles(a, cameras)
            serving = page_server(robot, cameras, token, host=a.host, port=a.port_http,
                                  fps=a.fps, handles=handles)  # fmt: skip
            server = serving.__enter__()
        except BaseException as exc:
            for camera in cameras.values():
                camera.close()
            if isinstance(exc, OSError):  # the address is taken, or not this machine's
                raise UsageError(f"--host {a.host} --port-http {a.port_http}: "
                                 f"{exc.strerror or exc}") from None  # fmt: skip
            raise
        try:
            print(f"teleop page: {server.url}#token={token}")
            print(f"token: {token} (needed to move the robot; the e-stop needs none)")
            print(f"{len(cameras)} camera feeds: {', '.join(cameras) or 'none'}; Ctrl-C stops")
            if not is_loopback(a.host):
                print(f"note: served on {a.host}, beyond this machine: the traffic, the "
                      "token included, is not encrypted", file=sys.stderr)  # fmt: skip
            sys.stdout.flush()
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            print("stopped: the arms hold where they are")
        finally:
            serving.__exit__(None, None, None)
    return EXIT_OK


def add_serve(p: argparse.ArgumentParser) -> None:
    from .robot import add_robot_options

    add_robot_options(p, sim_speed=DEFAULT_SIM_SPEED)
    group = p.add_argument_group("the page")
    group.add_argument("--host", default="127.0.0.1",
                       help="address to serve on (127.0.0.1: this machine only)")  # fmt: skip
    group.add_argument("--port-http", type=HTTP_PORT, default=DEFAULT_HTTP_PORT, metavar="N",
                       help=f"TCP port ({DEFAULT_HTTP_PORT}; 0: any free one)")  # fmt: skip
    group.add_argument("--token", help="the token the page must give to move the robot "
                       "(default: a new random one, printed)")  # fmt: skip
    group.add_argument("--camera", action="append", type=camera_arg, metavar="NAME=DEVICE",
                       help="a webcam (cv2.VideoCapture index or path) shown as NAME; "
                            "repeatable (default with --sim: the rendered head and wrist "
                            "cameras)")  # fmt: skip
    group.add_argument("--camera-size", type=camera_size, default=(320, 240),
                       metavar="WxH", help="camera frame size (320x240)")  # fmt: skip
    group.add_argument("--fps", type=FEED_FPS, default=DEFAULT_FEED_FPS,
                       help=f"camera frames per s on the page ({DEFAULT_FEED_FPS:g})")  # fmt: skip
    track = p.add_argument_group("the handles (without them the arms hold)")
    track.add_argument("--track-camera", type=camera_device, metavar="DEVICE",
                       help="webcam that sees the handles (cv2.VideoCapture index or path)")
    track.add_argument("--intrinsics", metavar="TOML", help="its intrinsics file")
    track.add_argument("--handle", default="handle26", help="handle shape (handle26)")
    track.add_argument("--left-first-id", type=count(0, 999), default=17,
                       help="first tag id of the left hand's handle (17)")  # fmt: skip
