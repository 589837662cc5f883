"""End to end without a camera: a synthetic handle trajectory rendered (aharobot.teleop.render),
tracked (HandleTracker, unfiltered so that the check sees tracking error, not filter lag),
mapped through the session to joint targets of the kinematic stand-in, whose FK must follow
the handle's relative motion.

Tolerance: at 1280x720 (70 deg) and 0.45 m a tag of the 26-faced handle is about 38 px
wide; with sub-pixel corners off by up to 0.5 px (tests/test_teleop_tracker.py) one pose is
off by at most about 0.5 / 38 = 1.3 % of the distance, 6 mm, and a relative motion, the
difference of two poses, by twice that: 12 mm of position and 2 x 2 deg of turn. The IK and
FK add nothing measurable (1e-6 m, tests/test_teleop_mapping.py). The circle's diameter is
80 mm, so a wrong sign, axis or scale (precise mode would give half) fails by far more.
Measured: at most 2 mm per tracked pose.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from aharobot.kinematics.transforms import rotation_angle  # noqa: E402
from aharobot.teleop.camera import CameraIntrinsics  # noqa: E402
from aharobot.teleop.geometry import load_handle  # noqa: E402
from aharobot.teleop.mapping import CAMERA_FACING_OPERATOR, ArmMapping, Status  # noqa: E402
from aharobot.teleop.pedals import PedalState  # noqa: E402
from aharobot.teleop.render import Scene, render_handle  # noqa: E402
from aharobot.teleop.session import TeleopSession  # noqa: E402
from aharobot.teleop.standin import SIDES, KinematicRobot  # noqa: E402
from aharobot.teleop.tracker import HandleTracker  # noqa: E402
from aharobot.teleop.trajectory import CIRCLE_S, synthetic_pose  # noqa: E402

CAMERA = CameraIntrinsics.from_fov(1280, 720)
SCENE = Scene(blur_sigma_px=0.6, noise_sigma=2.0)
TILT_RAD = math.pi - 0.5  # the handle's top towards the camera and up: tags in view
FRAMES = 12  # over one circle: 21 mm and 0.1 rad per frame, below the jump thresholds
POSITION_TOL_M = 0.012
ROTATION_TOL_RAD = math.radians(4.0)


def test_a_rendered_and_tracked_handle_drives_the_arm_by_its_relative_motion() -> None:
    model = load_handle("handle26")
    tracker = HandleTracker(model, CAMERA, alpha=1.0)
    robot = KinematicRobot()
    session = TeleopSession(robot, {s: ArmMapping(s, robot.arms[s], robot) for s in SIDES})
    rng = np.random.default_rng(7)
    m = CAMERA_FACING_OPERATOR
    tool0 = truth0 = None
    compared, farthest = 0, 0.0
    for k in range(FRAMES):
        t = k * CIRCLE_S / FRAMES
        truth = synthetic_pose("right", t, TILT_RAD)
        image = render_handle(model, CAMERA, truth.rotation, truth.position, SCENE, rng)
        tracked = tracker.update(image, t)
        assert tracked is not None
        step = session.step(t, {"right": tracked, "left": None}, PedalState(dead_man=True))
        assert step.arms["left"].status == Status.LOST
        status = step.arms["right"].status
        if k == 0:
            assert status == Status.ENGAGED
            tool0, truth0 = robot.arm_pose("right"), truth
            continue
        assert status == Status.TRACKING, step.arms["right"].note
        tool = robot.arm_pose("right")
        expected_move = m @ (truth.position - truth0.position)
        error = np.linalg.norm((tool[:3, 3] - tool0[:3, 3]) - expected_move)
        assert error < POSITION_TOL_M, (k, error)
        expected_turn = m @ truth.rotation @ truth0.rotation.T @ m.T
        turn = tool[:3, :3] @ tool0[:3, :3].T
        assert float(rotation_angle(turn @ expected_turn.T)) < ROTATION_TOL_RAD
        compared += 1
        farthest = max(farthest, float(np.linalg.norm(expected_move)))
    assert compared == FRAMES - 1
    assert farthest > 0.07  # the motion checked spans most of the 80 mm circle
