"""The simulated cameras: a block of the scene appears where a pinhole camera at the head's
pan-tilt point predicts (the camera's pose worked out here from the description's head
joints, not with the renderer's code), panning and tilting move it the right way, frames
are deterministic, the wrist cameras see their own fingers; a webcam that cannot open is a
one-line error."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("cv2")

from aharobot.cameras import CAMERA_NAMES, CameraError, SimulatedCamera, Webcam, robot_cameras
from aharobot.cameras.scene import DEFAULT_SCENE
from aharobot.errors import EXIT_LINK
from aharobot.kinematics import load
from aharobot.teleop.camera import CameraIntrinsics
from aharobot.teleop.standin import KinematicRobot

DESCRIPTION = load()
RED = next(b for b in DEFAULT_SCENE.blocks if b.name == "red")
PIXEL_TOLERANCE = 3.0  # the centroid of a cube's visible faces vs its projected centre


def start_joints() -> dict[str, float]:
    """Both arms at the stand-in robot's working pose (above the table, beside the blocks)."""
    robot = KinematicRobot()
    return {f"{side}.{name}": float(v) for side, arm in robot.arms.items()
            for name, v in zip(arm.names, robot.q[side], strict=True)}  # fmt: skip


def predicted_pixel(point, pan: float, tilt: float, width: int, height: int) -> np.ndarray:
    """Pinhole projection of `point` (base frame) by the head camera: at the pan-tilt point,
    positive pan turning it to the robot's right (the pan axis points down), positive tilt
    looking down (below the horizontal), image x to the camera's right, y down."""
    eye = DESCRIPTION.head.joints[0].origin[:3, 3]
    forward = np.array([math.cos(tilt) * math.cos(pan), -math.cos(tilt) * math.sin(pan),
                        -math.sin(tilt)])  # fmt: skip
    right = np.array([-math.sin(pan), -math.cos(pan), 0.0])
    down = np.cross(forward, right)
    rel = np.asarray(point) - eye
    x, y, z = rel @ right, rel @ down, rel @ forward
    k = CameraIntrinsics.from_fov(width, height, DEFAULT_SCENE.camera_hfov_deg["head"])
    return np.array([k.fx * x / z + k.cx, k.fy * y / z + k.cy])


def red_centroid(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    mask = (r > 100) & (r > 2.5 * g) & (r > 2.5 * b)
    assert mask.sum() > 20, "the red block is not in the image"
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def head_view(pan: float, tilt: float, width: int = 320, height: int = 240) -> np.ndarray:
    joints = start_joints() | {"head.pan": pan, "head.tilt": tilt}
    return SimulatedCamera("head", lambda: joints, DESCRIPTION, width, height).read()


def looking_at_red() -> float:
    eye = DESCRIPTION.head.joints[0].origin[:3, 3]
    x, _, z = np.array(RED.centre) - eye
    return math.atan2(-z, x)


@pytest.mark.parametrize("pan", [0.0, 0.12, -0.2])
def test_a_block_appears_where_the_pinhole_projection_puts_it(pan: float) -> None:
    tilt = looking_at_red() - 0.1
    found = red_centroid(head_view(pan, tilt))
    expected = predicted_pixel(RED.centre, pan, tilt, 320, 240)
    assert np.linalg.norm(found - expected) < PIXEL_TOLERANCE, (found, expected)


def test_panning_right_moves_the_scene_left_and_tilting_down_moves_it_up() -> None:
    tilt = looking_at_red()
    centre = red_centroid(head_view(0.0, tilt))
    assert np.linalg.norm(centre - (159.5, 119.5)) < PIXEL_TOLERANCE  # looking straight at it
    panned = red_centroid(head_view(0.15, tilt))  # the camera turns right
    assert panned[0] < centre[0] - 10 and abs(panned[1] - centre[1]) < 10
    tilted = red_centroid(head_view(0.0, tilt + 0.15))  # the camera looks further down
    assert tilted[1] < centre[1] - 20 and abs(tilted[0] - centre[0]) < PIXEL_TOLERANCE


def test_frames_are_deterministic_rgb_uint8_of_the_asked_size() -> None:
    joints = start_joints() | {"head.tilt": 0.9}
    for name in CAMERA_NAMES:
        for width, height in ((320, 240), (160, 120)):
            first = SimulatedCamera(name, lambda: joints, DESCRIPTION, width, height).read()
            again = SimulatedCamera(name, lambda: joints, DESCRIPTION, width, height).read()
            assert first.shape == (height, width, 3) and first.dtype == np.uint8
            assert np.array_equal(first, again)
            assert len(np.unique(first.reshape(-1, 3), axis=0)) > 5  # a scene, not a blank


def test_a_wrist_camera_sees_its_fingers_at_the_bottom_and_follows_its_wrist() -> None:
    joints = start_joints()
    camera = SimulatedCamera("right_wrist", lambda: joints, DESCRIPTION)
    image = camera.read()
    fingers = np.all(image == DEFAULT_SCENE.gripper, axis=2)
    rows = np.nonzero(fingers)[0]
    assert len(rows) > 50 and rows.mean() > camera.height / 2
    turned = camera.render(joints | {"right.wrist_roll": joints["right.wrist_roll"] + 0.4})
    assert not np.array_equal(image, turned)


class _Stub:
    """What robot_cameras reads from a robot."""

    description = DESCRIPTION

    def __init__(self) -> None:
        self.reads = 0

    def positions(self) -> dict[str, float]:
        self.reads += 1
        return start_joints()


def test_robot_cameras_read_the_robots_positions_at_every_frame() -> None:
    robot = _Stub()
    cameras = robot_cameras(robot, 160, 120)  # type: ignore[arg-type]
    assert tuple(cameras) == CAMERA_NAMES
    for name, camera in cameras.items():
        assert camera.name == name and (camera.width, camera.height) == (160, 120)
        assert camera.read().shape == (120, 160, 3)
    assert robot.reads == len(CAMERA_NAMES)


def test_a_webcam_that_cannot_open_is_a_one_line_error(tmp_path) -> None:
    missing = str(tmp_path / "no-such-camera.mp4")
    with pytest.raises(CameraError, match="cannot open") as caught:
        Webcam(missing)
    assert "\n" not in str(caught.value) and missing in str(caught.value)
    assert caught.value.exit_code == EXIT_LINK


def test_a_webcam_over_a_video_file_gives_rgb_frames_of_the_asked_size(tmp_path) -> None:
    import cv2

    path = str(tmp_path / "red.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48))
    if not writer.isOpened():
        pytest.skip("this OpenCV build writes no MJPG video")
    bgr = np.zeros((48, 64, 3), np.uint8)
    bgr[..., 2] = 200  # red, in OpenCV's channel order
    for _ in range(5):
        writer.write(bgr)
    writer.release()
    camera = Webcam(path, name="file", width=32, height=24)
    try:
        frame = camera.read()
        assert frame.shape == (24, 32, 3) and frame.dtype == np.uint8
        r, g, b = frame[12, 16].astype(int)
        assert r > 150 and g < 40 and b < 40  # RGB out
    finally:
        camera.close()
