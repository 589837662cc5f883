"""The handle tracker: ArUco tags in a camera image to the handle's filtered 6-D pose.

Per frame: detect the tags (cv2.aruco.ArucoDetector, corners refined to sub-pixel), keep
the handle's tags, take the `max_tags` largest in the image, start from the best of
several guesses (a joint SQPnP of all their corners, IPPE on each tag alone, both of its
two solutions, and the previous pose; among guesses that fit equally well up to noise,
the one nearest the previous pose), refine all corners jointly with Levenberg-Marquardt
(solvePnPRefineLM), drop the tag with the worst reprojection error while it exceeds
`max_reprojection_px` (and take the next largest instead), then filter (filter.py).

    tracker = HandleTracker(load_handle("handle26"), load_camera("camera.toml"))
    pose = tracker.update(image, t)     # HandlePose, or None when the handle is not seen
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from .camera import CameraIntrinsics
from .filter import DEFAULT_ALPHA, PoseFilter, matrix_from_quat, quat_from_matrix
from .geometry import TAG_CORNER_SIGNS, HandleModel

DEFAULT_MAX_TAGS = 4  # the 4 largest tags in view enter the pose
DEFAULT_MAX_REPROJECTION_PX = 2.0  # a tag this far off the fitted pose is an outlier
DEFAULT_LOST_RESET_S = 0.5  # unseen longer than this: the filter restarts from scratch
# Initial guesses whose RMS error is within TIE_FACTOR x the best + TIE_PX fit equally well.
TIE_FACTOR = 1.5
TIE_PX = 0.3


@dataclass(frozen=True)
class Measurement:
    """One frame's pose of the handle in the camera frame (x right, y down, z forward)."""

    rotation: np.ndarray  # (3, 3) handle frame to camera frame
    position: np.ndarray  # (3,) m, the handle's centre
    tag_ids: tuple[int, ...]  # the tags the pose was fitted to
    reprojection_px: float  # RMS over their corners
    rejected_ids: tuple[int, ...]  # the handle's tags seen but dropped as outliers


@dataclass(frozen=True)
class HandlePose:
    t: float  # s, the caller's time stamp of the image
    position: np.ndarray  # (3,) m, filtered
    quaternion: np.ndarray  # (w, x, y, z), filtered
    measurement: Measurement  # this frame's unfiltered pose
    latency_s: float  # image in to pose out

    @property
    def rotation(self) -> np.ndarray:
        return matrix_from_quat(self.quaternion)


def _detector(dictionary: str) -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 3  # small tags: a wide window would reach the next cell
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.01
    aruco = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    return cv2.aruco.ArucoDetector(aruco, params)


def _area(corners: np.ndarray) -> float:
    return float(cv2.contourArea(corners.astype(np.float32)))


class HandleTracker:
    def __init__(
        self,
        model: HandleModel,
        camera: CameraIntrinsics,
        *,
        alpha: float = DEFAULT_ALPHA,
        max_tags: int = DEFAULT_MAX_TAGS,
        max_reprojection_px: float = DEFAULT_MAX_REPROJECTION_PX,
        lost_reset_s: float = DEFAULT_LOST_RESET_S,
    ) -> None:
        self.model = model
        self.camera = camera
        self.max_tags = max_tags
        self.max_reprojection_px = max_reprojection_px
        self.lost_reset_s = lost_reset_s
        self.filter = PoseFilter(alpha)
        self._detector = _detector(model.dictionary)
        self._matrix = camera.matrix
        self._dist = camera.dist_coeffs
        self._last: Measurement | None = None
        self._last_seen_t: float | None = None
        self._tag_frames = {i: np.column_stack([f.x_axis, f.y_axis, f.normal])
                            for i, f in model.tagged.items()}  # fmt: skip

    def update(self, image: np.ndarray, t: float) -> HandlePose | None:
        """The filtered pose at time t (s), or None when the handle is not found."""
        start = time.perf_counter()
        if self._last_seen_t is not None and t - self._last_seen_t > self.lost_reset_s:
            self.filter.reset()  # and the last pose no longer breaks ties between fits
            self._last = None
        measurement = self.measure(image)
        if measurement is None:
            return None
        self._last_seen_t = t
        position, quaternion = self.filter.update(
            measurement.position, quat_from_matrix(measurement.rotation)
        )
        return HandlePose(t, position, quaternion, measurement, time.perf_counter() - start)

    def detect(self, image: np.ndarray) -> dict[int, np.ndarray]:
        """The handle's tags in the image: id -> (4, 2) corners, largest first."""
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return {}
        found = {int(i): c.reshape(4, 2).astype(np.float64)
                 for i, c in zip(ids.ravel(), corners, strict=True)
                 if int(i) in self._tag_frames}  # fmt: skip
        return dict(sorted(found.items(), key=lambda kv: -_area(kv[1])))

    def measure(self, image: np.ndarray) -> Measurement | None:
        """This frame's unfiltered pose (the filter is left alone)."""
        found = self.detect(image)
        rejected: list[int] = []
        while found:
            chosen = list(found)[: self.max_tags]
            rvec, tvec = self._fit(chosen, found)
            errors = self._tag_errors(chosen, found, rvec, tvec)
            worst = int(np.argmax(errors))
            if errors[worst] <= self.max_reprojection_px:
                rotation = cv2.Rodrigues(rvec)[0]
                rms = float(np.sqrt(np.mean(errors**2)))
                self._last = Measurement(
                    rotation, tvec.ravel().copy(), tuple(chosen), rms, tuple(rejected)
                )
                return self._last
            rejected.append(chosen[worst])
            del found[chosen[worst]]
        return None

    def _fit(self, chosen: list[int], found: dict[int, np.ndarray]) -> tuple[np.ndarray, ...]:
        objects = self.model.object_points(chosen)
        pixels = np.concatenate([found[i] for i in chosen])
        guesses = self._guesses(chosen, found, objects, pixels)
        errors = [self._rms(objects, pixels, *g) for g in guesses]
        best = guesses[int(np.argmin(errors))]
        if self._last is not None:
            # Fits as good as the best up to noise (one small tag's two mirror poses): take
            # the one nearest the last pose, so the pose does not flip between frames.
            near = [g for g, e in zip(guesses, errors, strict=True)
                    if e <= TIE_FACTOR * min(errors) + TIE_PX]  # fmt: skip
            best = min(near, key=self._turn_from_last)
        rvec, tvec = cv2.solvePnPRefineLM(objects, pixels, self._matrix, self._dist,
                                          best[0].copy(), best[1].copy())  # fmt: skip
        return rvec, tvec

    def _guesses(self, chosen, found, objects, pixels) -> list[tuple[np.ndarray, np.ndarray]]:
        guesses = []
        ok, rvec, tvec = cv2.solvePnP(objects, pixels, self._matrix, self._dist,
                                      flags=cv2.SOLVEPNP_SQPNP)  # fmt: skip
        if ok:
            guesses.append((rvec, tvec))
        half = self.model.tag_size_m / 2.0
        square = np.hstack([TAG_CORNER_SIGNS * half, np.zeros((4, 1))])
        for tag in chosen:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(square, found[tag], self._matrix, self._dist,
                                                     flags=cv2.SOLVEPNP_IPPE_SQUARE)  # fmt: skip
            face_to_handle = self._tag_frames[tag]
            centre = self.model.tagged[tag].centre
            for k in range(n):
                rotation = cv2.Rodrigues(rvecs[k])[0] @ face_to_handle.T
                position = tvecs[k] - (rotation @ centre)[:, None]
                guesses.append((cv2.Rodrigues(rotation)[0], position))
        if self._last is not None:
            guesses.append((cv2.Rodrigues(self._last.rotation)[0], self._last.position[:, None]))
        return guesses

    def _turn_from_last(self, guess: tuple[np.ndarray, np.ndarray]) -> float:
        assert self._last is not None
        relative = cv2.Rodrigues(guess[0])[0] @ self._last.rotation.T
        return float(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))

    def _rms(self, objects: np.ndarray, pixels: np.ndarray, rvec, tvec) -> float:
        projected, _ = cv2.projectPoints(objects, rvec, tvec, self._matrix, self._dist)
        return float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - pixels) ** 2, axis=1))))

    def _tag_errors(self, chosen, found, rvec, tvec) -> np.ndarray:
        return np.array([self._rms(self.model.object_points([i]), found[i], rvec, tvec)
                         for i in chosen])  # fmt: skip
