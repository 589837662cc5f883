"""The handle tracker on synthetic images of a known pose (aharobot.teleop.render).

Tolerance: at 640x360 and 0.25 m a tag of the 26-faced handle is ~34 px wide; the
sub-pixel corners of rendered tags are off by up to ~0.5 px (an L-corner's refinement
pulls inwards, plus blur and noise). One tag alone then has a relative depth error of
about 0.5 / 34 = 1.5 % and an attitude error of about 0.5 / 34 rad = 0.8 deg (more when
seen obliquely); fusing several tags only helps. So the bounds are 1.5 % of the distance
and 2 deg; measured over 40 random poses: at most 0.84 % and 1.3 deg.
"""

from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from aharobot.teleop.camera import CameraIntrinsics  # noqa: E402
from aharobot.teleop.filter import DEFAULT_ALPHA, quat_from_matrix, rotation_angle  # noqa: E402
from aharobot.teleop.geometry import load_handle  # noqa: E402
from aharobot.teleop.render import Scene, render_handle  # noqa: E402
from aharobot.teleop.tracker import DEFAULT_MAX_TAGS, HandleTracker  # noqa: E402

CAMERA = CameraIntrinsics.from_fov(640, 360)
SCENE = Scene(blur_sigma_px=0.6, noise_sigma=2.0)
RELATIVE_POSITION_TOL = 0.015
ROTATION_TOL_DEG = 2.0


def random_pose(rng: np.random.Generator, distance: float) -> tuple[np.ndarray, np.ndarray]:
    rotation = cv2.Rodrigues(rng.normal(size=3))[0]
    return rotation, np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.02), distance])


def assert_close(measured_r, measured_t, rotation, position) -> None:
    distance = np.linalg.norm(position)
    assert np.linalg.norm(measured_t - position) < RELATIVE_POSITION_TOL * distance
    angle = rotation_angle(quat_from_matrix(measured_r), quat_from_matrix(rotation))
    assert np.degrees(angle) < ROTATION_TOL_DEG


@pytest.mark.parametrize(("name", "distance", "seed"),
                         [("handle26", 0.25, 1), ("handle26", 0.25, 2), ("handle26", 0.3, 3),
                          ("handle6", 0.35, 4)])  # fmt: skip
def test_a_handle_at_a_known_pose_is_found(name: str, distance: float, seed: int) -> None:
    model = load_handle(name)
    rng = np.random.default_rng(seed)
    rotation, position = random_pose(rng, distance)
    image = render_handle(model, CAMERA, rotation, position, SCENE, rng)
    m = HandleTracker(model, CAMERA).measure(image)
    assert m is not None
    assert_close(m.rotation, m.position, rotation, position)
    assert 1 <= len(m.tag_ids) <= DEFAULT_MAX_TAGS
    assert m.reprojection_px < 1.0


def test_the_largest_tags_are_used() -> None:
    model = load_handle("handle26")
    rotation, position = random_pose(np.random.default_rng(1), 0.25)
    image = render_handle(model, CAMERA, rotation, position, SCENE)
    tracker = HandleTracker(model, CAMERA, max_tags=2)
    found = tracker.detect(image)
    assert len(found) > 2
    m = tracker.measure(image)
    assert m is not None and list(m.tag_ids) == list(found)[:2]
    areas = [cv2.contourArea(c.astype(np.float32)) for c in found.values()]
    assert areas == sorted(areas, reverse=True)


def test_a_stray_tag_with_the_handles_id_is_rejected() -> None:
    model = load_handle("handle26")
    rotation, position = random_pose(np.random.default_rng(2), 0.25)
    image = render_handle(model, CAMERA, rotation, position, SCENE)
    tracker = HandleTracker(model, CAMERA)
    seen = set(tracker.detect(image))
    stray = next(i for i in model.tag_ids if i not in seen)  # a face turned away
    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, model.dictionary))
    marker = cv2.aruco.generateImageMarker(aruco, stray, 60)
    image[0:100, 0:100] = 255  # a white margin of two cells around it
    image[20:80, 20:80] = marker  # larger than the handle's own tags: chosen first
    m = tracker.measure(image)
    assert m is not None and stray in m.rejected_ids and stray not in m.tag_ids
    assert_close(m.rotation, m.position, rotation, position)


def test_update_filters_times_and_forgets_after_a_loss() -> None:
    model = load_handle("handle26")
    rotation, position = random_pose(np.random.default_rng(3), 0.25)
    tracker = HandleTracker(model, CAMERA)
    first = tracker.update(render_handle(model, CAMERA, rotation, position), 0.0)
    assert first is not None and first.latency_s > 0.0
    moved = position + np.array([0.01, 0.0, 0.0])
    second = tracker.update(render_handle(model, CAMERA, rotation, moved), 1 / 30)
    assert second is not None
    raw = second.measurement.position
    expected = first.position + DEFAULT_ALPHA * (raw - first.position)
    np.testing.assert_allclose(second.position, expected, atol=1e-12)
    blank = np.full((CAMERA.height, CAMERA.width), 110, np.uint8)
    assert tracker.update(blank, 2 / 30) is None
    later = tracker.update(render_handle(model, CAMERA, rotation, moved),
                           2 / 30 + tracker.lost_reset_s + 0.1)  # fmt: skip
    assert later is not None  # unseen too long: the filter restarted from this measurement
    np.testing.assert_allclose(later.position, later.measurement.position)
