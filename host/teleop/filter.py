"""The pose filter: an exponential average of the position and a slerp of the rotation,
each step moving the estimate the fraction `alpha` of the way to the new measurement.

Quaternions are (w, x, y, z), unit norm, kept in the hemisphere of the previous estimate.
"""

from __future__ import annotations

import numpy as np

DEFAULT_ALPHA = 0.1  # the fraction of each new measurement taken in


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    trace = np.trace(r)
    diag = np.array([trace, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(diag))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m])
        q = [0.0] * 4
        q[0] = (r[m, j] - r[j, m]) / s
        q[1 + i] = s / 4
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + m] = (r[m, i] + r[i, m]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _arc(q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, float]:
    """q1 in q0's hemisphere, and the angle between them on the unit sphere (atan2: exact
    also for nearly equal quaternions, where arccos of the dot product loses digits)."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    return q1, float(np.arctan2(np.linalg.norm(q1 - dot * q0), dot))


def slerp(q0: np.ndarray, q1: np.ndarray, fraction: float) -> np.ndarray:
    """The unit quaternion `fraction` of the way from q0 to q1 along the shorter arc."""
    q1, angle = _arc(q0, q1)
    if angle < 1e-9:  # equal to the last digits: sin(angle) would divide 0 by 0
        q = q0 + fraction * (q1 - q0)
    else:
        q = (np.sin((1 - fraction) * angle) * q0 + np.sin(fraction * angle) * q1) / np.sin(angle)
    return q / np.linalg.norm(q)


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """The angle in rad of the rotation between two unit quaternions."""
    return 2.0 * _arc(q0, q1)[1]


class PoseFilter:
    """position += alpha * (measured - position); rotation = slerp(rotation, measured, alpha).
    The first measurement (and the first after `reset`) is taken as it is."""

    def __init__(self, alpha: float = DEFAULT_ALPHA) -> None:
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        self.alpha = alpha
        self.position: np.ndarray | None = None
        self.quaternion: np.ndarray | None = None

    def reset(self) -> None:
        self.position = self.quaternion = None

    def update(self, position: np.ndarray, quaternion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        position = np.asarray(position, dtype=np.float64)
        quaternion = np.asarray(quaternion, dtype=np.float64)
        if self.position is None or self.quaternion is None:
            self.position = position.copy()
            self.quaternion = quaternion / np.linalg.norm(quaternion)
        else:
            self.position = self.position + self.alpha * (position - self.position)
            self.quaternion = slerp(self.quaternion, quaternion, self.alpha)
        return self.position.copy(), self.quaternion.copy()
