"""Pinhole camera intrinsics (with OpenCV's 5 distortion coefficients), read from and
written to a small TOML file, and their calibration from ChArUco board images.

    width = 1920
    height = 1080
    fx = 1371.0      # px
    fy = 1371.0
    cx = 959.5
    cy = 539.5
    dist = [0.0, 0.0, 0.0, 0.0, 0.0]   # k1 k2 p1 p2 k3
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ConfigFileError

DEFAULT_HFOV_DEG = 70.0  # a common USB webcam's horizontal field of view
FIELDS = ("width", "height", "fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float = DEFAULT_HFOV_DEG):
        """Square pixels, principal point in the image's centre."""
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same lens at another resolution (same field of view)."""
        sx, sy = width / self.width, height / self.height
        return replace(self, width=width, height=height, fx=self.fx * sx, fy=self.fy * sy,
                       cx=(self.cx + 0.5) * sx - 0.5, cy=(self.cy + 0.5) * sy - 0.5)  # fmt: skip

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        return np.array(self.dist, dtype=np.float64)

    def to_toml(self) -> str:
        lines = [f"{name} = {getattr(self, name)!r}" for name in FIELDS]
        lines.append(f"dist = [{', '.join(repr(float(d)) for d in self.dist)}]  # k1 k2 p1 p2 k3")
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_toml())


def load_camera(path: str | Path) -> CameraIntrinsics:
    """Read a camera TOML; a missing, malformed or implausible file is a ConfigFileError."""
    name = str(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigFileError(name, None, None, exc.strerror or str(exc)) from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigFileError(name, None, None, f"not TOML: {exc}") from exc
    values = {}
    for key in FIELDS:
        value = data.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise ConfigFileError(name, None, key, "missing, or not a positive number")
        values[key] = int(value) if key in ("width", "height") else float(value)
    dist = data.get("dist", [0.0] * 5)
    if not isinstance(dist, list) or not all(isinstance(d, int | float) for d in dist):
        raise ConfigFileError(name, None, "dist", "not a list of numbers")
    return CameraIntrinsics(**values, dist=tuple(float(d) for d in dist))


@dataclass(frozen=True)
class CharucoBoardSpec:
    squares: tuple[int, int] = (7, 5)  # columns, rows
    square_m: float = 0.030
    marker_m: float = 0.022
    dictionary: str = "DICT_4X4_50"

    def board(self):
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            self.squares, self.square_m, self.marker_m, dictionary
        )


MIN_CORNERS_PER_VIEW = 6  # fewer ChArUco corners constrain a view too weakly


def calibrate_charuco(
    images: list[np.ndarray], spec: CharucoBoardSpec = CharucoBoardSpec()
) -> tuple[CameraIntrinsics, float, int]:
    """Intrinsics from grey images of a ChArUco board: (camera, RMS reprojection error in
    px, views used). ValueError when fewer than 3 views show the board."""
    import cv2

    board = spec.board()
    detector = cv2.aruco.CharucoDetector(board)
    object_points, image_points = [], []
    for image in images:
        corners, ids, _, _ = detector.detectBoard(image)
        if ids is None or len(ids) < MIN_CORNERS_PER_VIEW:
            continue
        obj, img = board.matchImagePoints(corners, ids)
        object_points.append(obj)
        image_points.append(img)
    if len(object_points) < 3:
        raise ValueError(f"the board was found in {len(object_points)} images; 3 are needed")
    height, width = images[0].shape[:2]
    rms, matrix, dist, _, _ = cv2.calibrateCamera(
        object_points, image_points, (width, height), None, None
    )
    camera = CameraIntrinsics(width, height, float(matrix[0, 0]), float(matrix[1, 1]),
                              float(matrix[0, 2]), float(matrix[1, 2]),
                              tuple(float(d) for d in dist.ravel()[:5]))  # fmt: skip
    return camera, float(rms), len(object_points)
