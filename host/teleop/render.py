"""Synthetic camera images of a handle, for the bench and the tests.

A pinhole camera without distortion; each face turned towards the camera is painted from
far to near (painter's order, back faces culled): a square face is its printed tile (the
real tag bitmap of cv2.aruco's dictionary in a white margin) warped with
cv2.warpPerspective, a triangle a flat white polygon, both with Lambert shading.
Edges are anti-aliased (the warped coverage mask); blur and noise are optional.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np

from .camera import CameraIntrinsics
from .geometry import MARKER_CELLS, Face, HandleModel

TILE_CELL_PX = (2, 4, 8, 16, 32, 64)  # texture levels: the smallest not minified is used
WHITE = 235.0  # printed paper
GRIP_GREY = 60.0  # the grip's face


@dataclass(frozen=True)
class Scene:
    """Lighting and image degradation of a render."""

    background: float = 110.0
    ambient: float = 0.35
    light_dir: tuple[float, float, float] = (-0.3, -0.5, -1.0)  # towards the light, camera frame
    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.0  # grey levels


@cache
def _tile(dictionary: str, tag_id: int | None, cell_px: int, margin_cells: int) -> np.ndarray:
    """The printed face: the tag in a white margin (a blank grip face without a tag)."""
    cells = MARKER_CELLS + 2 * margin_cells
    size = cells * cell_px
    if tag_id is None:
        return np.full((size, size), GRIP_GREY, np.float32)
    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    marker = cv2.aruco.generateImageMarker(aruco, tag_id, MARKER_CELLS * cell_px)
    tile = np.full((size, size), 255, np.uint8)
    m = margin_cells * cell_px
    tile[m : m + marker.shape[0], m : m + marker.shape[1]] = marker
    return tile.astype(np.float32) * (WHITE / 255.0)


def project(camera: CameraIntrinsics, points_cam: np.ndarray) -> np.ndarray:
    """(n, 2) pixel coordinates (pixel centres at integers) of (n, 3) camera-frame points."""
    z = points_cam[:, 2:3]
    return np.hstack([camera.fx * points_cam[:, :1] / z + camera.cx,
                      camera.fy * points_cam[:, 1:2] / z + camera.cy])  # fmt: skip


def _roi(corners: np.ndarray, width: int, height: int) -> tuple[int, int, int, int] | None:
    x0, y0 = np.floor(corners.min(axis=0)).astype(int) - 2
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int) + 2
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def _paint_square(image: np.ndarray, face: Face, model: HandleModel, corners: np.ndarray,
                  shade: float, margin_cells: int) -> None:  # fmt: skip
    edge_px = float(np.max(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)))
    cells = MARKER_CELLS + 2 * margin_cells
    cell_px = next((c for c in TILE_CELL_PX if c * cells >= edge_px), TILE_CELL_PX[-1])
    tile = _tile(model.dictionary, face.tag_id, cell_px, margin_cells)
    roi = _roi(corners, image.shape[1], image.shape[0])
    if roi is None:
        return
    x0, y0, x1, y1 = roi
    n = tile.shape[0] - 0.5
    source = np.float32([[-0.5, -0.5], [n, -0.5], [n, n], [-0.5, n]])
    homography = cv2.getPerspectiveTransform(source, np.float32(corners - [x0, y0]))
    size = (x1 - x0, y1 - y0)
    flags = cv2.INTER_LINEAR
    colour = cv2.warpPerspective(tile, homography, size, flags=flags, borderValue=0.0)
    cover = cv2.warpPerspective(np.ones_like(tile), homography, size, flags=flags, borderValue=0.0)
    patch = image[y0:y1, x0:x1]
    patch *= 1.0 - cover
    patch += shade * colour


def _paint_polygon(image: np.ndarray, corners: np.ndarray, value: float) -> None:
    shift = 4  # sub-pixel vertices: 1/16 px
    cover = np.zeros(image.shape, np.uint8)
    cv2.fillConvexPoly(cover, np.round(corners * (1 << shift)).astype(np.int32), 255,
                       lineType=cv2.LINE_AA, shift=shift)  # fmt: skip
    alpha = cover.astype(np.float32) / 255.0
    image *= 1.0 - alpha
    image += value * alpha


def render_handle(
    model: HandleModel,
    camera: CameraIntrinsics,
    rotation: np.ndarray,
    translation: np.ndarray,
    scene: Scene = Scene(),
    rng: np.random.Generator | None = None,
    margin_cells: int = 1,
) -> np.ndarray:
    """A grey uint8 image of the handle at (rotation, translation): handle frame to camera
    frame (x right, y down, z forward), m."""
    image = np.full((camera.height, camera.width), scene.background, np.float32)
    light = np.asarray(scene.light_dir, dtype=np.float64)
    light /= np.linalg.norm(light)
    visible = []
    for face in model.faces:
        centre = rotation @ face.centre + translation
        normal = rotation @ face.normal
        polygon = face.polygon if face.tag_id is None else face.tile_corners()
        points = polygon @ rotation.T + translation
        if np.dot(normal, centre) >= 0.0 or np.any(points[:, 2] <= 1e-3):
            continue  # turned away from the camera, or behind it
        shade = scene.ambient + (1.0 - scene.ambient) * max(0.0, float(normal @ light))
        visible.append((float(np.linalg.norm(centre)), face, project(camera, points), shade))
    for _, face, corners, shade in sorted(visible, key=lambda v: -v[0]):
        if len(face.polygon) == 4:
            _paint_square(image, face, model, corners, shade, margin_cells)
        else:
            _paint_polygon(image, corners, shade * WHITE)
    if scene.blur_sigma_px > 0.0:
        image = cv2.GaussianBlur(image, (0, 0), scene.blur_sigma_px)
    if scene.noise_sigma > 0.0:
        rng = rng or np.random.default_rng(0)
        image += rng.normal(0.0, scene.noise_sigma, image.shape).astype(np.float32)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def render_board(
    board_image: np.ndarray,
    board_size_m: tuple[float, float],
    camera: CameraIntrinsics,
    rotation: np.ndarray,
    translation: np.ndarray,
    background: float = 110.0,
) -> np.ndarray:
    """A grey uint8 image of a flat printed board (e.g. ChArUco's generateImage) whose
    top-left corner is the board frame's origin, x along its rows, y down its columns
    (OpenCV's board convention), at (rotation, translation) in the camera frame."""
    width_m, height_m = board_size_m
    plane = np.array([[0.0, 0.0, 0.0], [width_m, 0.0, 0.0],
                      [width_m, height_m, 0.0], [0.0, height_m, 0.0]])  # fmt: skip
    corners = project(camera, plane @ rotation.T + translation)
    rows, cols = board_image.shape[:2]
    source = np.float32([[-0.5, -0.5], [cols - 0.5, -0.5], [cols - 0.5, rows - 0.5],
                         [-0.5, rows - 0.5]])  # fmt: skip
    homography = cv2.getPerspectiveTransform(source, np.float32(corners))
    size = (camera.width, camera.height)
    texture = board_image.astype(np.float32)
    colour = cv2.warpPerspective(texture, homography, size, flags=cv2.INTER_AREA)
    cover = cv2.warpPerspective(np.ones_like(texture), homography, size, flags=cv2.INTER_AREA)
    image = background * (1.0 - cover) + colour
    return np.clip(np.round(image), 0, 255).astype(np.uint8)
