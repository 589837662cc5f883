"""A camera on the simulated (or real) robot: the scene of `scene.py` and the robot's own
arms drawn through a pinhole camera whose pose is the forward kinematics of the joints it
is fed (the head's pan-tilt frame, or a wrist frame), with OpenCV's filled polygons and
lines, far to near (painter's order). A few hundred microseconds to a few milliseconds a
frame at 320x240 (bench/camera_render.py measures it).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..teleop.camera import CameraIntrinsics
from .scene import DEFAULT_SCENE, HEAD_MOUNT, RGB, WRIST_MOUNT, Box, Scene
from .source import CAMERA_NAMES, require_cv2

if TYPE_CHECKING:
    from ..kinematics import Chain, Description

Tube = tuple[np.ndarray, np.ndarray, float, RGB]  # start, end (m, base frame), radius, colour
# The faces of a Box (corner indices of Box.corners, counter-clockwise seen from outside)
# and their outward normals.
BOX_FACES = (
    ((0, 4, 6, 2), (-1.0, 0.0, 0.0)), ((1, 3, 7, 5), (1.0, 0.0, 0.0)),
    ((0, 1, 5, 4), (0.0, -1.0, 0.0)), ((2, 6, 7, 3), (0.0, 1.0, 0.0)),
    ((0, 2, 3, 1), (0.0, 0.0, -1.0)), ((4, 5, 7, 6), (0.0, 0.0, 1.0)),
)  # fmt: skip


def camera_pose(name: str, description: Description, joints: Mapping[str, float]) -> np.ndarray:
    """The camera `name` (one of CAMERA_NAMES) in the base frame (4x4, OpenCV axes) with
    the robot at `joints` (robot joint names; a joint not given is at zero)."""
    if name == "head":
        if description.head is None:
            raise ValueError("the description has no head: no head camera")
        return _end_frame(description.head, "head", joints) @ HEAD_MOUNT.matrix
    if name in ("left_wrist", "right_wrist"):
        side = name.split("_")[0]
        return _end_frame(description.arm(side).chain, side, joints) @ WRIST_MOUNT.matrix
    raise ValueError(f"no camera {name!r} (cameras: {', '.join(CAMERA_NAMES)})")


def _joint_values(chain: Chain, part: str, joints: Mapping[str, float]) -> np.ndarray:
    return np.array([float(joints.get(f"{part}.{n}", 0.0)) for n in chain.names])


def _end_frame(chain: Chain, part: str, joints: Mapping[str, float]) -> np.ndarray:
    """The last joint's frame after its motion (no tool)."""
    q = _joint_values(chain, part, joints)
    return chain.frames(q)[-1] @ chain.joints[-1].motion(float(q[-1]))


@dataclass(frozen=True)
class _Primitive:
    depth: float  # mean distance along the optical axis: drawn far to near
    points: np.ndarray  # (N, 2) int32 pixel coordinates
    colour: RGB
    thickness: int = 0  # 0: a filled polygon, else a line of this width


class Renderer:
    """Draws the scene and a robot pose through one camera; reused frame after frame."""

    def __init__(self, intrinsics: CameraIntrinsics, scene: Scene = DEFAULT_SCENE) -> None:
        self.intrinsics = intrinsics
        self.scene = scene
        self._light = np.array(scene.light) / np.linalg.norm(scene.light)
        self._floor = self._floor_geometry()
        self._static = [(box, self._box_faces(box)) for box in (scene.table, *scene.blocks)]
        self._legs = self._table_legs()

    # -- fixed geometry ----------------------------------------------------------------
    def _floor_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        e, step = self.scene.floor_extent, self.scene.grid_step
        quad = np.array([[-e, -e, 0.0], [e, -e, 0.0], [e, e, 0.0], [-e, e, 0.0]])
        ticks = np.arange(-e, e + step / 2, step)
        lines = [((t, -e, 0.0), (t, e, 0.0)) for t in ticks]
        lines += [((-e, t, 0.0), (e, t, 0.0)) for t in ticks]
        return quad, np.array(lines)

    def _box_faces(self, box: Box) -> list[tuple[np.ndarray, np.ndarray, RGB]]:
        corners = box.corners
        faces = []
        for indices, normal in BOX_FACES:
            n = np.array(normal)
            shade = self.scene.ambient + (1.0 - self.scene.ambient) * max(0.0, n @ self._light)
            colour = tuple(round(c * shade) for c in box.colour)
            faces.append((corners[list(indices)], n, colour))
        return faces

    def _table_legs(self) -> np.ndarray:
        table = self.scene.table
        cx, cy, cz = table.centre
        dx, dy = (s / 2 - self.scene.table_leg_radius for s in table.size[:2])
        bottom = cz - table.size[2] / 2
        return np.array([((cx + sx * dx, cy + sy * dy, 0.0), (cx + sx * dx, cy + sy * dy, bottom))
                         for sx in (-1, 1) for sy in (-1, 1)])  # fmt: skip

    # -- drawing -----------------------------------------------------------------------
    def render(self, camera: np.ndarray, segments: list[Tube]) -> np.ndarray:
        """The image (height, width, 3) uint8 RGB seen by `camera` (4x4 in the base frame),
        with the robot's `segments` (start, end, radius m, colour) as tubes."""
        cv2 = require_cv2()
        k = self.intrinsics
        image = np.empty((k.height, k.width, 3), dtype=np.uint8)
        image[:] = self.scene.background
        rotation, position = camera[:3, :3], camera[:3, 3]
        to_camera = rotation.T
        offset = -to_camera @ position
        quad, grid = self._floor
        floor = self._polygon(quad @ to_camera.T + offset, self.scene.floor)
        if floor is not None:
            cv2.fillPoly(image, [floor.points], floor.colour)
        lines = self._lines(grid @ to_camera.T + offset)
        if len(lines):
            cv2.polylines(image, list(lines), False, self.scene.grid, 1)
        # The table lies on the floor and the blocks on the table: those layers go down in
        # that order; the blocks and the robot, far to near.
        tubes = [(a, b, self.scene.table_leg_radius, self.scene.table.colour)
                 for a, b in self._legs]  # fmt: skip
        layers = [self._tubes(tubes, to_camera, offset)]
        layers.append(self._faces(self._static[:1], position, to_camera, offset))
        primitives = self._faces(self._static[1:], position, to_camera, offset)
        primitives += self._tubes(segments, to_camera, offset)
        layers.append(sorted(primitives, key=lambda p: -p.depth))
        for p in (p for layer in layers for p in layer):
            if p.thickness:
                cv2.line(image, *map(tuple, p.points), p.colour, p.thickness)
            else:
                cv2.fillPoly(image, [p.points], p.colour)
        return image

    def _faces(self, boxes, position: np.ndarray, to_camera: np.ndarray, offset: np.ndarray,
               ) -> list[_Primitive]:  # fmt: skip
        out = []
        for _, faces in boxes:
            for corners, normal, colour in faces:
                if normal @ (corners[0] - position) >= 0.0:  # turned away from the camera
                    continue
                face = self._polygon(corners @ to_camera.T + offset, colour)
                if face is not None:
                    out.append(face)
        return out

    def _tubes(self, tubes, to_camera: np.ndarray, offset: np.ndarray) -> list[_Primitive]:
        out = []
        for start, end, radius, colour in tubes:
            tube = self._segment(to_camera @ start + offset, to_camera @ end + offset, radius,
                                 colour)  # fmt: skip
            if tube is not None:
                out.append(tube)
        return out

    def _lines(self, ends: np.ndarray) -> np.ndarray:
        """(N, 2, 3) line ends in the camera frame to (M, 2, 2) int32 pixels, near-clipped."""
        near = self.scene.near
        a, b = ends[:, 0], ends[:, 1]
        keep = (a[:, 2] >= near) | (b[:, 2] >= near)
        a, b = a[keep], b[keep]
        for p, other in ((a, b), (b, a)):  # move an end behind the near plane onto it
            behind = p[:, 2] < near
            s = (near - p[behind, 2]) / (other[behind, 2] - p[behind, 2])
            p[behind] += (other[behind] - p[behind]) * s[:, None]
        pixels = self._pixels(np.concatenate([a, b])).reshape(2, -1, 2)
        return np.ascontiguousarray(pixels.transpose(1, 0, 2))

    def _pixels(self, points: np.ndarray) -> np.ndarray:
        k = self.intrinsics
        z = points[:, 2]
        u = k.fx * points[:, 0] / z + k.cx
        v = k.fy * points[:, 1] / z + k.cy
        # cv2 draws pixel centres at integer coordinates, as the pinhole's cx, cy count them
        return np.clip(np.rint(np.stack([u, v], axis=1)), -1e6, 1e6).astype(np.int32)

    def _polygon(self, points: np.ndarray, colour: RGB) -> _Primitive | None:
        """A polygon (camera frame) clipped at the near plane, or None if nothing is left."""
        near = self.scene.near
        if np.all(points[:, 2] >= near):
            clipped = points
        else:
            kept = []
            for a, b in zip(points, np.roll(points, -1, axis=0), strict=True):
                if a[2] >= near:
                    kept.append(a)
                if (a[2] >= near) != (b[2] >= near):
                    kept.append(a + (b - a) * (near - a[2]) / (b[2] - a[2]))
            if len(kept) < 3:
                return None
            clipped = np.array(kept)
        return _Primitive(float(clipped[:, 2].mean()), self._pixels(clipped), colour)

    def _segment(self, a: np.ndarray, b: np.ndarray, radius: float, colour: RGB,
                 ) -> _Primitive | None:  # fmt: skip
        """A tube of `radius` (0: a 1 px line) from a to b (camera frame), near-clipped."""
        near = self.scene.near
        if a[2] < near and b[2] < near:
            return None
        if a[2] < near:
            a = a + (b - a) * (near - a[2]) / (b[2] - a[2])
        elif b[2] < near:
            b = b + (a - b) * (near - b[2]) / (a[2] - b[2])
        depth = float(a[2] + b[2]) / 2.0
        width = 1
        if radius > 0.0:
            width = max(1, min(255, math.ceil(2.0 * radius * self.intrinsics.fx / depth)))
        return _Primitive(depth, self._pixels(np.array([a, b])), colour, width)


def robot_segments(description: Description, joints: Mapping[str, float], scene: Scene,
                   skip_hand: str | None = None) -> list[Tube]:  # fmt: skip
    """Each arm as tubes: its lift rail, carriage to shoulder, upper arm, forearm, the
    wrist to the gripper's centre (left out for `skip_hand`, whose camera sits on it) and
    two fingers."""
    out: list[Tube] = []
    for side, arm in description.arms.items():
        chain = arm.chain
        q = _joint_values(chain, side, joints)
        frames = chain.frames(q)
        carriage = (frames[0] @ chain.joints[0].motion(float(q[0])))[:3, 3]
        rail_foot = frames[0][:3, 3] * np.array([1.0, 1.0, 0.0])
        rail_top = rail_foot + np.array([0.0, 0.0, scene.rail_top_z])
        out.append((rail_foot, rail_top, scene.rail_radius, scene.rail))
        points = [carriage] + [f[:3, 3] for f in frames[1:4]]
        out += [(a, b, scene.link_radius, scene.arm) for a, b in itertools.pairwise(points)]
        hand = frames[-1] @ chain.joints[-1].motion(float(q[-1]))
        centre = (hand @ chain.tool("gripper" if "gripper" in chain.tools else None))[:3, 3]
        if side != skip_hand:
            out.append((points[-1], centre, scene.link_radius, scene.arm))
        if arm.gripper is not None:
            base = hand @ arm.gripper.origin
            across = base[:3, :3] @ arm.gripper.axis
            along = hand[:3, 2]  # out of the hand, along the roll axis
            for sign in (1.0, -1.0):
                root = centre + sign * scene.finger_opening * across
                out.append((root, root + scene.finger_length * along, scene.finger_radius,
                            scene.gripper))  # fmt: skip
    return out


class SimulatedCamera:
    """A FrameSource that renders `scene` from the joint positions `positions()` returns
    (robot joint names, rad and m: `Robot.positions`), as camera `name` of CAMERA_NAMES."""

    def __init__(
        self,
        name: str,
        positions: Callable[[], Mapping[str, float]],
        description: Description | None = None,
        width: int = 320,
        height: int = 240,
        *,
        scene: Scene = DEFAULT_SCENE,
    ) -> None:
        if name not in CAMERA_NAMES:
            raise ValueError(f"no camera {name!r} (cameras: {', '.join(CAMERA_NAMES)})")
        if description is None:
            from ..kinematics import load

            description = load()
        self.name, self.width, self.height = name, width, height
        self.description, self.scene, self._positions = description, scene, positions
        hfov = scene.camera_hfov_deg["head" if name == "head" else "wrist"]
        self.intrinsics = CameraIntrinsics.from_fov(width, height, hfov)
        self._renderer = Renderer(self.intrinsics, scene)
        self._hand = name.split("_")[0] if name != "head" else None

    def pose(self, joints: Mapping[str, float] | None = None) -> np.ndarray:
        """The camera in the base frame (4x4, OpenCV axes) at `joints` (now by default)."""
        return camera_pose(self.name, self.description,
                           self._positions() if joints is None else joints)  # fmt: skip

    def render(self, joints: Mapping[str, float]) -> np.ndarray:
        """The frame with the robot at `joints`."""
        segments = robot_segments(self.description, joints, self.scene, self._hand)
        return self._renderer.render(self.pose(joints), segments)

    def read(self) -> np.ndarray:
        return self.render(self._positions())

    def close(self) -> None:
        pass
