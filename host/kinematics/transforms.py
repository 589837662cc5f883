"""Rotations and rigid transforms as numpy arrays (4x4 homogeneous matrices, SI units).

Roll, pitch, yaw are fixed-axis angles as in URDF: R = Rz(yaw) @ Ry(pitch) @ Rx(roll).
Functions take a single value or a batch (leading axes) where their signature says so.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

TWO_PI = 2.0 * np.pi


def skew(v: ArrayLike) -> Array:
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def axis_rotation(axis: ArrayLike, angle: float) -> Array:
    """Rotation by `angle` about the unit vector `axis` (Rodrigues)."""
    k = skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def axis_rotations(axis: Array, angles: Array) -> Array:
    """Rotations about one unit `axis` by each of `angles` (shape (...,)): (..., 3, 3)."""
    k = skew(axis)
    s = np.sin(angles)[..., None, None]
    c = np.cos(angles)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Array:
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rotation: ArrayLike) -> Array:
    """(roll, pitch, yaw) of a rotation matrix; at pitch +-90 deg the roll is taken as 0."""
    r = np.asarray(rotation, dtype=float)
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: only roll - yaw (or +) is defined
        return np.array([0.0, pitch, np.arctan2(-r[0, 1], r[1, 1])])
    return np.array([np.arctan2(r[2, 1], r[2, 2]), pitch, np.arctan2(r[1, 0], r[0, 0])])


def transform(rotation: ArrayLike | None = None, translation: ArrayLike | None = None) -> Array:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    if translation is not None:
        out[:3, 3] = translation
    return out


def pose(xyz: ArrayLike, rpy: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
    """The transform of a frame at `xyz` (m) turned by `rpy` (rad)."""
    return transform(rpy_matrix(*np.asarray(rpy, dtype=float)), xyz)


def inverse(t: Array) -> Array:
    """Inverse of rigid transforms (..., 4, 4)."""
    out = np.zeros_like(t)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def rotation_angle(rotation: Array) -> Array:
    """The angle (rad) of rotations (..., 3, 3), robust near 0 and pi."""
    trace = np.trace(rotation, axis1=-2, axis2=-1)
    skew_part = rotation - np.swapaxes(rotation, -1, -2)
    sine = 0.5 * np.linalg.norm(
        np.stack([skew_part[..., 2, 1], skew_part[..., 0, 2], skew_part[..., 1, 0]], -1), axis=-1
    )
    return np.arctan2(sine, 0.5 * (trace - 1.0))


def rotation_log(rotation: Array) -> Array:
    """Rotation vector (axis * angle) of a rotation matrix; exact up to angles near pi."""
    angle = float(rotation_angle(rotation))
    w = 0.5 * np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    if angle < 1e-9:
        return w
    if np.pi - angle < 1e-6:  # sin ~ 0: the axis from the symmetric part
        sym = 0.5 * (rotation + np.eye(3))
        axis = sym[np.argmax(np.diag(sym))]
        axis = axis / np.linalg.norm(axis)
        if axis @ w < 0:
            axis = -axis
        return axis * angle
    return w * (angle / np.sin(angle))


def pose_error(target: Array, actual: Array) -> Array:
    """6-vector from `actual` to `target`: position difference, then rotation vector, both
    in the base frame (the twist a Jacobian step has to make)."""
    dp = target[:3, 3] - actual[:3, 3]
    dw = rotation_log(target[:3, :3] @ actual[:3, :3].T)
    return np.concatenate([dp, dw])


def wrap_angle(angle: Array | float) -> Array:
    """Angles into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % TWO_PI - np.pi


MIRROR_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def mirror_y(t: Array) -> Array:
    """A transform seen in the frame mirrored in the base's x-z plane (S T S, S = diag(1,
    -1, 1)): positions reflected, frames kept right-handed."""
    return MIRROR_Y @ t @ MIRROR_Y
