"""The simulated cameras' world and their mounts, as data: every number the renderer
draws with is here (m, rad, RGB). Base frame of the robot description: x forward, y to
the robot's left, z up, the floor at z = 0.

The table stands in front of the robot with its top below the arms' working height (the
teleoperation start pose holds the tools 0.7 m up), the blocks on it where the head camera,
tilted down, and the wrist cameras, above the table, see them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre and full size (m), flat colour."""

    name: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    colour: RGB

    @property
    def corners(self) -> np.ndarray:
        """(8, 3): corner k has +half along axis i where bit i of k is set."""
        half = np.array(self.size) / 2.0
        signs = np.array([[1.0 if k >> i & 1 else -1.0 for i in range(3)] for k in range(8)])
        return np.array(self.centre) + signs * half


@dataclass(frozen=True)
class Mount:
    """A camera fixed in a robot frame: its optical centre at `offset` (m) and its axes
    (OpenCV's: x right, y down, z forward: `axes` lists x, y, z), all in that frame."""

    offset: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]

    @property
    def matrix(self) -> np.ndarray:
        """The camera frame in the robot frame (4x4)."""
        out = np.eye(4)
        out[:3, :3] = np.array(self.axes, dtype=float).T
        out[:3, 3] = self.offset
        return out


TABLE_TOP_Z = 0.55  # m above the floor
TABLE_THICKNESS = 0.04
BLOCK_EDGE = 0.05


def _block(name: str, x: float, y: float, colour: RGB) -> Box:
    return Box(name, (x, y, TABLE_TOP_Z + BLOCK_EDGE / 2), (BLOCK_EDGE,) * 3, colour)


@dataclass(frozen=True)
class Scene:
    floor_extent: float = 4.0  # the floor is drawn this far from the base in x and y
    grid_step: float = 0.25  # floor grid spacing
    background: RGB = (186, 198, 212)  # walls and sky: whatever is not the floor
    floor: RGB = (150, 140, 125)
    grid: RGB = (95, 90, 82)
    table: Box = Box("table", (0.62, 0.0, TABLE_TOP_Z - TABLE_THICKNESS / 2),
                     (0.50, 0.90, TABLE_THICKNESS), (168, 120, 72))  # fmt: skip
    table_leg_radius: float = 0.02
    blocks: tuple[Box, ...] = (
        _block("red", 0.55, 0.0, (220, 40, 40)),
        _block("green", 0.70, 0.22, (40, 180, 60)),
        _block("blue", 0.70, -0.22, (40, 70, 220)),
        _block("yellow", 0.45, 0.18, (230, 200, 30)),
    )
    arm: RGB = (60, 60, 66)  # links
    rail: RGB = (120, 120, 128)  # the lift rails, floor to the rail's top
    rail_top_z: float = 1.45
    gripper: RGB = (30, 30, 34)
    link_radius: float = 0.025  # the arm links are drawn as tubes this thick
    rail_radius: float = 0.02
    finger_radius: float = 0.008
    finger_length: float = 0.05
    finger_opening: float = 0.03  # each finger this far from the gripper's centre
    light: tuple[float, float, float] = (0.3, 0.4, 0.87)  # towards the light (unit-ish)
    ambient: float = 0.55  # a face turned away from the light keeps this share of its colour
    near: float = 0.02  # m: nearer than this in front of a camera is not drawn
    camera_hfov_deg: dict[str, float] = field(
        default_factory=lambda: {"head": 70.0, "wrist": 85.0})  # fmt: skip


# The head camera sits at the pan-tilt point, looking along the tilt frame's x axis (the
# base's x at pan = tilt = 0); that frame's y points down and its z to the left.
HEAD_MOUNT = Mount((0.0, 0.0, 0.0), ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)))
# A wrist camera on the last wrist frame (its z is the roll axis, pointing out of the hand;
# the gripper sits on its +x side): 5 cm out along the roll axis and 4 cm on the side away
# from the gripper, looking along the roll axis with the gripper at the image's bottom.
WRIST_MOUNT = Mount((-0.04, 0.0, 0.05), ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
DEFAULT_SCENE = Scene()
